"""Checkpoints: round trip, exact resume through `rl.learn.train.train`, --init across stage sizes with a
reset critic, and clear errors for missing, corrupt and mismatched files."""
import json
import os

import jax
import numpy as np
import pytest

from fake_env import FakeEnv
from rl.learn import checkpoint
from rl.learn.checkpoint import CheckpointError
from rl.learn.config import TrainConfig
from rl.learn.mappo import MAPPO
from rl.learn.policy import Policy
from rl.learn.train import CHECKPOINT, initial_state, train

# A constant learning rate: runs of other lengths then compile to the same program (a schedule's
# length is a constant of it), so the fixture's run serves the SIGTERM test's too.
SMALL = dict(embed_dim=16, n_heads=2, ff_dim=32, num_envs=4, num_steps=8, num_minibatches=2,
             update_epochs=2, log_every=2, checkpoint_every_s=1e9, anneal_lr=False)


def config_for(n=2, **kw):
    return TrainConfig(**{**SMALL, "task": {"n_agents": n}, "total_steps": 4 * 32, **kw})


def env_for(n=2):
    env = FakeEnv(n, n, horizon=6)
    return env, env.default_params()


def leaves_equal(a, b):
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    return len(la) == len(lb) and all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(la, lb))


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("full"))
    config = config_for()
    env, params = env_for()
    state, _ = train(config, out, env=env, env_params=params, quiet=True,
                     results=os.path.join(out, "results.jsonl"))
    return config, out, state


def test_round_trip(uninterrupted, tmp_path):
    config, out, state = uninterrupted
    ckpt = checkpoint.load(os.path.join(out, CHECKPOINT))
    assert ckpt.config == config and ckpt.update == config.num_updates and ckpt.has_env
    env, params = env_for()
    template = jax.eval_shape(MAPPO(config, env, params).init, jax.random.PRNGKey(99))
    restored = checkpoint.restore(ckpt, template)
    assert leaves_equal(restored, state)
    record = json.loads(open(os.path.join(out, "results.jsonl")).read().splitlines()[-1])
    assert record["complete"] and record["steps"] == config.num_updates * config.steps_per_update
    assert {"preset", "seed", "wall_s", "device", "metrics"} <= set(record)


@pytest.mark.slow
def test_exact_resume(uninterrupted, tmp_path):
    config, _, full_state = uninterrupted
    env, params = env_for()
    algo = MAPPO(config, env, params)
    state = jax.jit(algo.init)(jax.random.PRNGKey(config.seed))
    state, _ = jax.jit(algo.run, static_argnums=1, donate_argnums=0)(state, config.num_updates // 2)
    checkpoint.save(os.path.join(tmp_path, CHECKPOINT), state, config)
    resumed, _ = train(config, str(tmp_path), env=env, env_params=params, quiet=True)
    assert int(resumed.update) == config.num_updates
    assert leaves_equal(resumed.actor, full_state.actor)
    assert leaves_equal(resumed.critic, full_state.critic)
    assert leaves_equal(resumed.key, full_state.key)


@pytest.mark.slow
def test_init_from_other_stage_with_reset_critic(uninterrupted):
    config, out, state = uninterrupted
    ckpt_path = os.path.join(out, CHECKPOINT)
    env, params = env_for()
    algo = MAPPO(config, env, params)
    fresh, _ = initial_state(algo, config, "/nonexistent/ckpt", None, False)
    new, meta = initial_state(algo, config, "/nonexistent/ckpt", ckpt_path, True)
    assert meta == {"init": ckpt_path, "reset_critic": True} and int(new.update) == 0
    assert leaves_equal(new.actor.params, state.actor.params)
    assert leaves_equal(new.critic.params, fresh.critic.params)
    assert not leaves_equal(new.critic.params, state.critic.params)
    kept, _ = initial_state(algo, config, "/nonexistent/ckpt", ckpt_path, False)
    assert leaves_equal(kept.critic.params, state.critic.params)
    # the policy of the 2-agent run acts in a 3-agent env (size invariance)
    policy = Policy.load(ckpt_path)
    env3, params3 = env_for(3)
    obs, _ = env3.reset(jax.random.PRNGKey(0), params3)
    action, hidden = policy.act(obs, policy.initial_hidden(3))
    assert action.shape == (3,)


def test_missing_checkpoint(tmp_path):
    with pytest.raises(CheckpointError, match="not found"):
        checkpoint.load(os.path.join(tmp_path, "nope.msgpack"))


@pytest.mark.parametrize("damage", ["garbage", "truncate", "flip"])
def test_corrupt_checkpoint(uninterrupted, tmp_path, damage):
    raw = open(os.path.join(uninterrupted[1], CHECKPOINT), "rb").read()
    if damage == "garbage":
        raw = b"\x00not a checkpoint at all"
    elif damage == "truncate":
        raw = raw[: len(raw) // 2]
    else:
        raw = bytearray(raw)
        raw[-100] ^= 0xFF
        raw = bytes(raw)
    path = os.path.join(tmp_path, "bad.msgpack")
    open(path, "wb").write(raw)
    with pytest.raises(CheckpointError, match="corrupt"):
        checkpoint.load(path)


def test_resume_with_other_config_is_refused(uninterrupted, tmp_path):
    _, out, _ = uninterrupted
    env, params = env_for()
    with pytest.raises(CheckpointError, match="num_envs"):
        train(config_for(num_envs=8), out, env=env, env_params=params, quiet=True)


def test_init_with_other_network_is_refused(uninterrupted, tmp_path):
    _, out, _ = uninterrupted
    env, params = env_for()
    with pytest.raises(CheckpointError, match="network"):
        train(config_for(network="rnn"), str(tmp_path), init=os.path.join(out, CHECKPOINT),
              env=env, env_params=params, quiet=True)


def test_restore_into_other_shapes_is_refused(uninterrupted):
    ckpt = checkpoint.load(os.path.join(uninterrupted[1], CHECKPOINT))
    env, params = env_for()
    template = jax.eval_shape(MAPPO(config_for(embed_dim=8, n_heads=2), env, params).init,
                              jax.random.PRNGKey(0))
    with pytest.raises(CheckpointError, match="shapes"):
        checkpoint.restore(ckpt, template)


@pytest.mark.slow
def test_non_finite_training_stops_without_writing(tmp_path):
    """A run whose losses turn NaN stops with an error naming them and writes no checkpoint."""
    env, params = env_for()
    with pytest.raises(FloatingPointError, match="non-finite .*policy_loss"):
        train(config_for(actor_lr=float("nan")), str(tmp_path), env=env, env_params=params,
              quiet=True)
    assert not os.path.exists(os.path.join(tmp_path, CHECKPOINT))


@pytest.mark.slow
def test_an_actor_of_the_older_token_layout_acts_as_before():
    """The shipped 1v1 policies were trained on 15 token features: they load with a zero row for the
    rank (feature 15), so their logits do not depend on it; a team actor of that layout is shown its
    mates' tokens without the broadcast heading (slots 7:9 zero, as in its training)."""
    from rl.task import spaces
    policy = Policy.load(os.path.join(os.path.dirname(__file__), "..", "policies", "1v1slow.msgpack"))
    kernel = np.asarray(policy.params["params"]["body"]["Dense_0"]["kernel"])
    assert kernel.shape[0] == spaces.TOKEN_DIM and not kernel[spaces.LEGACY_TOKEN_DIM:].any()
    rng = np.random.default_rng(0)
    tokens = rng.normal(size=(1, 2, spaces.TOKEN_DIM)).astype(np.float32)
    obs = spaces.Observation(tokens=tokens, token_mask=np.ones((1, 2), bool),
                             action_mask=np.ones((1, spaces.N_ACTIONS), bool),
                             world_tokens=np.zeros((1, 2, spaces.WORLD_TOKEN_DIM), np.float32))
    other = obs.replace(tokens=tokens.copy())
    other.tokens[..., 15] += 3.0
    h = policy.initial_hidden(1)
    np.testing.assert_array_equal(policy.logits(obs, h)[0], policy.logits(other, h)[0])
    # a team actor of that layout (the shipped fleet actor cut back to 15 features)
    from flax import traverse_util

    from rl.learn import checkpoint as ckpt_lib
    fleet = Policy.load(os.path.join(os.path.dirname(__file__), "..", "policies", "fleet.msgpack"))
    flat = traverse_util.flatten_dict(jax.tree.map(np.asarray, fleet.params), sep="/")
    cut = traverse_util.unflatten_dict({k: (v[:spaces.LEGACY_TOKEN_DIM] if k.endswith(ckpt_lib.EMBEDDING) else v)
                                        for k, v in flat.items()}, sep="/")
    assert ckpt_lib.legacy_layout(cut)
    team = Policy(fleet.config, ckpt_lib.upgrade_actor_params(cut), legacy=True)
    tokens = np.zeros((3, 6, spaces.TOKEN_DIM), np.float32)
    tokens[:, 0, 3 + spaces.SELF] = tokens[:, 1:3, 3 + spaces.AGENT] = tokens[:, 3:, 3 + spaces.TARGET] = 1.0
    tokens[..., 0:2] = rng.normal(size=(3, 6, 2)) * 0.1
    tokens[:, 0, 7:9] = [1.0, 0.0]
    obs = _team_observation(tokens)
    heard = obs.replace(tokens=tokens.copy())
    heard.tokens[:, 1:3, 7:9] = [0.6, 0.8]  # the mates' broadcast headings
    h = team.initial_hidden(3)
    np.testing.assert_array_equal(team.logits(obs, h)[0], team.logits(heard, h)[0])
    assert not Policy(team.config, team.params).legacy  # a policy of today's layout reads them


@pytest.mark.slow
def _team_observation(tokens):
    """An Observation of one 3v3 env's agents from their tokens [3, 6, TOKEN_DIM], every action allowed."""
    from rl.task import spaces
    return spaces.Observation(tokens=tokens, token_mask=np.ones((3, 6), bool),
                              action_mask=np.ones((3, spaces.N_ACTIONS), bool),
                              world_tokens=np.zeros((3, 6, spaces.WORLD_TOKEN_DIM), np.float32))


def test_an_actor_before_the_clearance_features_acts_as_before():
    """An actor of the 16-feature layout (no clearance features, no clearance term: here the fleet
    actor cut back to it) loads with zero rows and a zero term: its logits are those of its 16
    features, whatever the clearances say."""
    from flax import traverse_util

    from rl.learn.checkpoint import EMBEDDING, token_layout, upgrade_actor_params
    from rl.learn.networks.layers import CLEARANCE_HEAD
    from rl.task import spaces
    fleet = Policy.load(os.path.join(os.path.dirname(__file__), "..", "policies", "fleet.msgpack"))
    flat = traverse_util.flatten_dict(jax.tree.map(np.asarray, fleet.params), sep="/")
    old = {k: (v[:16] if k.endswith(EMBEDDING) else v) for k, v in flat.items() if CLEARANCE_HEAD not in k}
    old = traverse_util.unflatten_dict(old, sep="/")
    assert token_layout(old) == 16
    upgraded = upgrade_actor_params(old)
    again = traverse_util.flatten_dict(upgraded, sep="/")
    assert sorted(again) == sorted(flat)
    assert not again[f"params/{CLEARANCE_HEAD}/kernel"].any()
    policy = Policy(fleet.config, jax.tree.map(np.asarray, upgraded))
    rng = np.random.default_rng(1)
    tokens = rng.normal(size=(3, 6, spaces.TOKEN_DIM)).astype(np.float32) * 0.1
    obs = _team_observation(tokens)
    close = obs.replace(tokens=tokens.copy())
    close.tokens[:, 0, spaces.CLEARANCE] = 0.005  # every action passes a mate at 5 m
    h = policy.initial_hidden(3)
    np.testing.assert_array_equal(policy.logits(obs, h)[0], policy.logits(close, h)[0])


@pytest.mark.slow
def test_sigterm_during_training_writes_a_checkpoint_and_returns(tmp_path):
    """A job's time limit (SIGTERM) ends the run after the chunk in flight, with its checkpoint
    written, the handler given back and the exit status of a signalled process."""
    import signal
    import threading
    import time
    env, params = env_for()
    config = config_for(total_steps=4 * 8 * 10_000)  # far more than a few seconds of updates
    before = signal.getsignal(signal.SIGTERM)

    def send_once_the_run_listens():
        deadline = time.time() + 300
        while signal.getsignal(signal.SIGTERM) is before and time.time() < deadline:
            time.sleep(0.05)
        time.sleep(2.0)  # into the run's first chunks
        os.kill(os.getpid(), signal.SIGTERM)

    sender = threading.Thread(target=send_once_the_run_listens, daemon=True)
    sender.start()
    with pytest.raises(SystemExit) as e:
        train(config, str(tmp_path), env=env, env_params=params, quiet=True)
    sender.join()
    assert e.value.code == 128 + signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is before
    ckpt = checkpoint.load(os.path.join(tmp_path, CHECKPOINT))
    assert ckpt.update < config.num_updates


def test_an_actor_before_the_track_features_acts_as_before():
    """An actor of the 26-feature layout (before the track's spread and velocity: the fleet actor of
    2026-12-18; here today's cut back to it) loads with zero rows for them: its logits do not
    depend on what the tracks' spread and velocity say, where today's fleet actor's do."""
    from flax import traverse_util

    from rl.learn.checkpoint import EMBEDDING, token_layout, upgrade_actor_params
    from rl.task import spaces
    fleet = Policy.load(os.path.join(os.path.dirname(__file__), "..", "policies", "fleet.msgpack"))
    flat = traverse_util.flatten_dict(jax.tree.map(np.asarray, fleet.params), sep="/")
    old = traverse_util.unflatten_dict({k: (v[:26] if k.endswith(EMBEDDING) else v) for k, v in flat.items()}, sep="/")
    assert token_layout(old) == 26 and 26 in spaces.OLDER_TOKEN_DIMS
    policy = Policy(fleet.config, jax.tree.map(np.asarray, upgrade_actor_params(old)))
    rng = np.random.default_rng(2)
    tokens = rng.normal(size=(3, 6, spaces.TOKEN_DIM)).astype(np.float32) * 0.1
    obs = _team_observation(tokens)
    other = obs.replace(tokens=tokens.copy())
    other.tokens[:, 3:, spaces.SPREAD.start:spaces.TRACK_VELOCITY.stop] += 0.7
    h = policy.initial_hidden(3)
    np.testing.assert_array_equal(policy.logits(obs, h)[0], policy.logits(other, h)[0])
    assert np.abs(np.asarray(fleet.logits(obs, h)[0]) - np.asarray(fleet.logits(other, h)[0])).max() > 1e-4
