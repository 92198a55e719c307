"""Sharding the env batch over devices (rl.learn.sharding): a tiny training and a tiny evaluation run in a
subprocess that sees 4 forced CPU devices give the one-device results of this process, with the env
batch really split over the 4 devices and the networks replicated."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

from rl.learn import sharding

pytestmark = pytest.mark.slow  # the fast tier (-m 'not slow') leaves this file out

N_DEVICES = 4
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# Shared by this process (1 device) and the subprocess (4 devices): a tiny 1v1slow training of
# 2 updates over 8 envs (2 per device; minibatches of 4 rows) with MAPPO-RNN (hidden states in the
# carry), and 6 episodes of 4 steps of the random policy on the surrogate world (padded to 8 on 4
# devices). The training uses the least-squares tracker: the partitioned program rounds a few
# floats differently, and the particle filter's resampling turns such last-bit differences into
# other particle sets within one rollout (metres apart after 8 steps), which is the filter's
# sensitivity, not sharding's. The evaluation, with the particle filter, comes out bit-identical.
COMMON = textwrap.dedent("""
    import jax
    import numpy as np
    from rl.learn.presets import get_preset

    CONFIG = get_preset("1v1slow", cpu=True, num_envs=8, num_steps=8, num_minibatches=2,
                        update_epochs=2, total_steps=2 * 8 * 8, log_every=2, embed_dim=16,
                        network="rnn", rnn_hidden_dim=16, rnn_mlp_features=(16,), checkpoint_every_s=1e9,
                        task={"n_agents": 1, "n_targets": 1, "tracker": "ls"})
    EPISODES, STEPS = 6, 4

    def train_tiny(out):
        from rl.learn.train import train
        state, metrics = train(CONFIG, out, quiet=True)
        return state, metrics

    def eval_tiny():
        import dataclasses
        from eval.configs import get_config
        from eval.runner import evaluate_world
        from rl.baselines import random_act
        from rl.task.actor import Actor
        from rl.task.worlds.surrogate import SurrogateDynamics
        cfg = dataclasses.replace(get_config("1v1slow"), steps=STEPS)
        metrics, pos = evaluate_world(cfg, SurrogateDynamics(), Actor(random_act, 1, "random", "all"), EPISODES, seed=3,
                                      n_particles=32)
        metrics.pop("wall_s")
        return metrics, pos

    def flat(tree):
        return {jax.tree_util.keystr(k): np.asarray(v) for k, v in
                jax.tree_util.tree_flatten_with_path(jax.device_get(tree))[0]}
""")

CHILD = COMMON + textwrap.dedent("""
    import json, sys
    from rl.learn import sharding
    out = sys.argv[1]
    report = {"devices": jax.device_count()}
    try:
        from rl.learn.train import train
        train(CONFIG.replace(num_envs=6), out + "/bad", quiet=True)
    except ValueError as e:
        report["indivisible_error"] = str(e)
    state, metrics = train_tiny(out + "/run")
    report["env_devices"] = sorted({len(x.sharding.device_set) for x in jax.tree.leaves(state.env)})
    report["env_split"] = all(not x.sharding.is_fully_replicated for x in jax.tree.leaves(state.env))
    report["params_devices"] = sorted({len(x.sharding.device_set) for x in jax.tree.leaves(state.actor)})
    report["params_replicated"] = all(x.sharding.is_fully_replicated
                                      for x in jax.tree.leaves((state.actor, state.critic)))
    report["train_metrics"] = metrics
    np.savez(out + "/train.npz", **flat({"actor": state.actor.params, "critic": state.critic.params,
                                         "env": state.env, "key": state.key}))
    seen = []  # the shardings of what the evaluation hands back to the host
    to_host = sharding.to_host
    def spy(tree):
        seen.extend(len(x.sharding.device_set) for x in jax.tree.leaves(tree) if isinstance(x, jax.Array))
        return to_host(tree)
    sharding.to_host = spy
    eval_metrics, pos = eval_tiny()
    report["eval_devices"] = sorted(set(seen))
    report["eval_metrics"] = eval_metrics
    np.save(out + "/pos.npy", pos)
    json.dump(report, open(out + "/report.json", "w"))
""")

namespace: dict = {}
exec(COMMON, namespace)  # noqa: S102 - the same definitions in this (one-device) process


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The subprocess run on 4 forced CPU devices (report, trained arrays, eval positions) and, computed
    meanwhile (the two compile in parallel), this process's one-device run (train state, train
    metrics, eval metrics, eval positions)."""
    out = str(tmp_path_factory.mktemp("sharded"))
    env = {**os.environ, "XLA_FLAGS": f"--xla_force_host_platform_device_count={N_DEVICES}",
           "JAX_PLATFORMS": "cpu", "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}
    cache = jax.config.jax_compilation_cache_dir
    if cache:
        env["JAX_COMPILATION_CACHE_DIR"] = cache
    proc = subprocess.Popen([sys.executable, "-c", CHILD, out], env=env, cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert jax.device_count() == 1
        state, metrics = namespace["train_tiny"](str(tmp_path_factory.mktemp("one_device")))
        one = (state, metrics, *namespace["eval_tiny"]())
        _, stderr = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr[-4000:]
    with open(os.path.join(out, "report.json")) as f:
        report = json.load(f)
    sharded = report, dict(np.load(os.path.join(out, "train.npz"))), np.load(os.path.join(out, "pos.npy"))
    return sharded, one


@pytest.fixture(scope="module")
def sharded(runs):
    return runs[0]


@pytest.fixture(scope="module")
def one_device(runs):
    return runs[1]


def test_subprocess_saw_devices_and_split_the_envs(sharded):
    report, _, _ = sharded
    assert report["devices"] == N_DEVICES
    assert report["env_devices"] == [N_DEVICES] and report["env_split"]
    assert report["params_devices"] == [N_DEVICES] and report["params_replicated"]
    assert report["eval_devices"] == [N_DEVICES]


def test_indivisible_env_count_is_refused(sharded):
    message = sharded[0]["indivisible_error"]
    assert "num_envs = 6" in message and f"({N_DEVICES})" in message


def test_sharded_training_matches_one_device(sharded, one_device):
    report, arrays, _ = sharded
    state, metrics = one_device[:2]
    mine = namespace["flat"]({"actor": state.actor.params, "critic": state.critic.params,
                              "env": state.env, "key": state.key})
    assert mine.keys() == arrays.keys()
    for name, value in mine.items():
        if np.issubdtype(value.dtype, np.floating):
            # parameters to 1e-5; env quantities (positions in metres, returns) relative 1e-4
            tol = 1e-4 if name.startswith("['env']") else 1e-5
            np.testing.assert_allclose(arrays[name], value, rtol=tol, atol=tol, err_msg=name)
        else:
            np.testing.assert_array_equal(arrays[name], value, err_msg=name)
    for name, value in metrics.items():
        assert report["train_metrics"][name] == pytest.approx(value, rel=1e-4, abs=1e-5), name


def test_sharded_evaluation_matches_one_device(sharded, one_device):
    report, _, pos = sharded
    metrics, my_pos = one_device[2:]
    assert pos.shape == my_pos.shape == (namespace["STEPS"], namespace["EPISODES"], 2, 3)
    np.testing.assert_allclose(pos, my_pos, rtol=1e-5, atol=1e-4)
    assert report["eval_metrics"].keys() == metrics.keys()
    for name, value in metrics.items():
        if value is None:
            assert report["eval_metrics"][name] is None, name
        else:
            assert report["eval_metrics"][name] == pytest.approx(value, rel=1e-5, abs=1e-5), name


def test_mesh_helpers_on_one_device():
    mesh = sharding.env_mesh()
    assert mesh.axis_names == (sharding.AXIS,) and sharding.n_shards(mesh) == jax.device_count()
    sharding.check_divisible(8, mesh)
    assert sharding.padded_size(6, mesh) == 6
    x = sharding.put({"a": np.arange(8.0)}, sharding.batch_sharding(mesh, 0))["a"]
    assert x.sharding.spec == jax.sharding.PartitionSpec(sharding.AXIS)
    np.testing.assert_array_equal(sharding.to_host(x), np.arange(8.0))
    assert not sharding.initialize_distributed(False)
