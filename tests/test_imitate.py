"""rl.learn.imitate: the DAgger mixture executes the teacher's actions at beta 1 and the student's at 0,
the actor fits the teacher's labels, and the CLI writes a checkpoint that rl.learn.policy and rl.learn.train
--init read, its history and its curves, and refuses bad settings."""
import json
import os

import jax
import numpy as np
import pytest

from rl.baselines import scripted
from rl.learn import checkpoint
from rl.learn.imitate import ImitateConfig, Imitation, _apply, main
from rl.learn.mappo import MAPPO
from rl.learn.policy import Policy
from rl.learn.presets import get_preset, make_env

pytestmark = pytest.mark.slow  # the fast tier (-m 'not slow') leaves this file out

SMALL = dict(num_envs=2, num_steps=6, n_particles=16, iterations=2, epochs=2, dagger_iterations=1)


@pytest.fixture(scope="module")
def run2v1():
    # 40 iterations of one gradient step: the learning rate's schedule spans the fitting test's 40 steps
    config = ImitateConfig(scenarios=("2v1",), **{**SMALL, "iterations": 40, "epochs": 1})
    run = Imitation(config, scripted("circle"))
    actor, critic, carries = run.init(jax.random.PRNGKey(0))
    return run, actor, critic, carries


def executed(batch):
    """The action each row took at step t, read off its last-action one-hot at step t+1 (rows that
    did not start a new episode there), and the teacher's label at step t."""
    took = np.asarray(batch.obs.tokens[1:, :, 0, 9:14]).argmax(-1)
    keep = ~np.asarray(batch.reset[1:])
    return took[keep], np.asarray(batch.label[:-1])[keep]


def test_dagger_mixture_executes_teacher_at_one_and_student_at_zero(run2v1):
    run, actor, critic, carries = run2v1
    _, batch, metrics = run.collect[0](actor.params, critic.params, carries[0], jax.random.PRNGKey(1), 1.0)
    took, label = executed(batch)
    assert took.size > 10
    np.testing.assert_array_equal(took, label)
    # the fresh student is near uniform over the allowed actions: it disagrees with the teacher often
    _, batch, _ = run.collect[0](actor.params, critic.params, carries[0], jax.random.PRNGKey(1), 0.0)
    took, label = executed(batch)
    assert (took != label).mean() > 0.3
    # the value targets are finite GAE targets of the scenario's reward
    assert np.isfinite(np.asarray(batch.value)).all() and 0.0 <= float(metrics["agree"]) <= 1.0


def test_actor_fits_the_teachers_labels(run2v1):
    run, actor, critic, carries = run2v1
    _, batch, _ = run.collect[0](actor.params, critic.params, carries[0], jax.random.PRNGKey(2), 1.0)
    losses = []
    for _ in range(40):
        g_actor, g_critic, info = run.grads(actor.params, critic.params, batch)
        losses.append((float(info["cross_entropy"]), float(info["value_loss"])))
        actor, critic = _apply(actor, critic, g_actor, g_critic)
    (ce0, vl0), (ce1, vl1) = losses[0], losses[-1]
    assert ce1 < 0.5 * ce0, losses[::10]
    assert vl1 < vl0


def test_cli_checkpoint_history_curves_and_init(tmp_path, capsys):
    out, png = tmp_path / "run", tmp_path / "curves.png"
    sets = [f"{k}={json.dumps(v)}" for k, v in {**SMALL, "scenarios": ["1v1slow"]}.items()]
    main(["--out", str(out), "--plot", str(png), "--set", *sets])
    with open(out / "history.jsonl") as f:
        history = [json.loads(line) for line in f]
    assert [h["iteration"] for h in history] == [1, 2] and history[0]["beta"] == 1.0
    assert png.stat().st_size > 1000
    policy = Policy.load(str(out / "checkpoint.msgpack"))
    assert policy.config.task["target_view"] == "assigned"
    # a PPO stage starts from it (rl.learn.train --init): actor and critic fit the curriculum's networks
    config = get_preset("2v1", cpu=True)
    env, params = make_env(config)
    fresh = jax.eval_shape(MAPPO(config, env, params).init, jax.random.PRNGKey(0))
    ckpt = checkpoint.load(str(out / "checkpoint.msgpack"))
    for name in ("actor", "critic"):
        checkpoint.restore_params(ckpt, name, getattr(fresh, name).params)
    # so does its slim warm-start file (rl.learn.export --critic: the parameters, no optimiser states)
    from rl.learn.export import export
    export(str(out / "checkpoint.msgpack"), str(tmp_path / "warm.msgpack"), "test", critic=True)
    warm = checkpoint.load(str(tmp_path / "warm.msgpack"))
    for name in ("actor", "critic"):
        checkpoint.restore_params(warm, name, getattr(fresh, name).params)
    assert os.path.getsize(tmp_path / "warm.msgpack") < 0.5 * os.path.getsize(out / "checkpoint.msgpack")
    # the same command again finds the run finished; other settings are refused for that folder
    main(["--out", str(out), "--plot", "", "--set", *sets])
    with pytest.raises(SystemExit) as err:
        main(["--out", str(out), "--plot", "", "--set", *sets, "iterations=3"])
    assert err.value.code == 2 and "another imitation config" in capsys.readouterr().err
    # an actor-only file (the shipped fleet actor) starts a run with a fresh critic
    fleet = os.path.join(os.path.dirname(__file__), "..", "policies", "fleet.msgpack")
    main(["--out", str(tmp_path / "from_fleet"), "--plot", "", "--init", fleet, "--set", *sets])
    assert "actor only: a fresh critic" in capsys.readouterr().out
    assert Policy.load(str(tmp_path / "from_fleet" / "checkpoint.msgpack")).config.task["target_view"] == "assigned"


@pytest.mark.parametrize("args", [["--set", "iterations=0"], ["--set", "bogus=1"],
                                  ["--set", 'scenarios=["9v9"]'], ["--set", 'teacher="oracle"'],
                                  ["--minutes", "-1"]])
def test_cli_refuses_bad_settings(args, tmp_path, capsys):
    with pytest.raises(SystemExit) as err:
        main(["--out", str(tmp_path / "x"), *args])
    assert err.value.code == 2
    assert "error:" in capsys.readouterr().err
    assert not os.path.exists(tmp_path / "x")
