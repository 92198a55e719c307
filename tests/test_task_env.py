"""UTracking as a whole: API shapes, action mask, permutation equivariance of observations,
determinism, auto-reset, metrics, and a long run without NaN."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rl.task import TaskConfig, UTracking, observations, spaces
from rl.task.worlds.surrogate import SurrogateDynamics


def make(n_agents=2, n_targets=2, tracker="pf", n_particles=64, **params):
    env = UTracking(TaskConfig(n_agents=n_agents, n_targets=n_targets, n_particles=n_particles,
                               tracker=tracker), SurrogateDynamics())
    return env, env.default_params(**params)


@pytest.fixture(scope="module")
def env23():
    env, params = make(2, 3, horizon=6)
    return env, params, jax.jit(env.reset), jax.jit(env.step)


def test_shapes_and_types(env23):
    env, params, reset, step = env23
    obs, state = reset(jax.random.PRNGKey(0), params)
    e = 5
    assert obs.tokens.shape == (2, e, spaces.TOKEN_DIM) and obs.tokens.dtype == jnp.float32
    assert obs.token_mask.shape == (2, e) and obs.action_mask.shape == (2, spaces.N_ACTIONS)
    assert obs.world_tokens.shape == (2, e, spaces.WORLD_TOKEN_DIM)
    obs, state, reward, done, info = step(jax.random.PRNGKey(1), state, jnp.array([2, 2]), params)
    assert reward.shape == (2,) and reward.dtype == jnp.float32 and done.shape == ()
    shapes = {k: v.shape for k, v in info.items()}
    assert shapes == dict(tracking_error=(3,), nearest_distance=(3,), all_pairs_distance=(2, 3),
                          min_agent_distance=(), collision=(), lost=(3,), follow=(3,))
    # Metric definitions: nearest distance and system error use the nearest agent.
    np.testing.assert_allclose(info["nearest_distance"], info["all_pairs_distance"].min(0))
    np.testing.assert_array_equal(info["lost"], info["tracking_error"] > 50.0)
    np.testing.assert_array_equal(info["follow"], info["nearest_distance"] <= 50.0)
    kin = env.dynamics.kinematics(state.dyn)
    near = np.argmin(info["all_pairs_distance"], 0)
    own_err = np.where(state.est_ok, np.linalg.norm(state.est - kin.pos[None, 2:], axis=-1),
                       info["all_pairs_distance"])
    np.testing.assert_allclose(info["tracking_error"], own_err[near, np.arange(3)], rtol=1e-5)


def test_action_mask_and_projection(env23):
    env, params, reset, step = env23
    obs, state = reset(jax.random.PRNGKey(0), params)
    np.testing.assert_array_equal(obs.action_mask, [[0, 1, 1, 1, 0]] * 2)
    np.testing.assert_array_equal(observations.action_mask(jnp.array([0, 4])),
                                  [[1, 1, 0, 0, 0], [0, 0, 0, 1, 1]])
    # A disallowed action is moved to the nearest allowed one.
    obs, state, *_ = step(jax.random.PRNGKey(1), state, jnp.array([4, 0]), params)
    np.testing.assert_array_equal(state.last_action, [3, 1])
    np.testing.assert_array_equal(obs.action_mask, [[0, 0, 1, 1, 1], [1, 1, 1, 0, 0]])
    np.testing.assert_array_equal(obs.tokens[:, 0, 9:14], np.eye(5)[[3, 1]])


def test_permuting_agents_permutes_observations():
    rng = np.random.default_rng(0)
    a, t = 4, 2
    args = dict(own_pos=rng.normal(size=(a, 3)) * 100, heading=rng.normal(size=a),
                last_action=rng.integers(0, 5, a), comm_pos=rng.normal(size=(a, a, 3)) * 100,
                comm_heading=rng.normal(size=(a, a)), comm_ok=rng.random((a, a)) > 0.3, est=rng.normal(size=(a, t, 3)) * 100,
                est_ok=rng.random((a, t)) > 0.3, target_z=-rng.random(t) * 20,
                clear=rng.random((a, 2, spaces.N_ACTIONS)) * 300, est_track=rng.random((a, t, 5)) * 400)
    actor_tokens = jax.jit(observations.actor_tokens)  # op by op: 8 s of a CPU
    tok, mask = actor_tokens(**{k: jnp.asarray(v) for k, v in args.items()})
    perm = np.array([2, 0, 3, 1])
    p = dict(args, own_pos=args["own_pos"][perm], heading=args["heading"][perm],
             last_action=args["last_action"][perm], comm_pos=args["comm_pos"][perm][:, perm],
             comm_heading=args["comm_heading"][perm][:, perm], comm_ok=args["comm_ok"][perm][:, perm], est=args["est"][perm], est_ok=args["est_ok"][perm],
             clear=args["clear"][perm], est_track=args["est_track"][perm])
    tok_p, mask_p = actor_tokens(**{k: jnp.asarray(v) for k, v in p.items()})
    for i in range(a):  # agent i of the permuted world is agent perm[i] of the original
        j = perm[i]
        # the self token, but for the rank among the agents sharing a target, which is the index's
        np.testing.assert_allclose(tok_p[i, 0, :15], tok[j, 0, :15], rtol=1e-6)
        assert float(tok_p[i, 0, 15]) == i // t and float(tok[j, 0, 15]) == j // t
        np.testing.assert_allclose(tok_p[i, 0, 16:], tok[j, 0, 16:], rtol=1e-6)
        np.testing.assert_allclose(tok_p[i, a:], tok[j, a:], rtol=1e-6)  # targets
        # Other agents: the same set, listed in the permuted index order.
        others_p = [perm[k] for k in range(a) if k != i]
        others = [k for k in range(a) if k != j]
        order = [others.index(k) for k in others_p]
        np.testing.assert_allclose(tok_p[i, 1:a], np.asarray(tok[j, 1:a])[order], rtol=1e-6)
        np.testing.assert_array_equal(mask_p[i, 1:a], np.asarray(mask[j, 1:a])[order])
    # World tokens: the same entities in index order, the self flag on the evaluated agent.
    pos = rng.normal(size=(a + t, 3))
    w = observations.world_tokens(jnp.asarray(pos), jnp.zeros((a + t, 3)), jnp.zeros(a + t), a,
                                  jnp.array([30.0, 400.0]), 0.5)
    np.testing.assert_array_equal(w[:, :a, 8], np.eye(a))
    np.testing.assert_allclose(w[0, a:, 11], [0.3, 2.0])
    np.testing.assert_allclose(w[..., 12], 0.5)


def test_mates_tokens_carry_their_broadcast_heading(env23):
    """From the spawn on, each agent's token of a mate it hears holds that mate's true heading
    (cos, sin), and zeros where the link was lost; its own token holds its own."""
    env, params, reset, step = env23
    obs, state = reset(jax.random.PRNGKey(3), params)
    for k in range(3):
        head = np.asarray(env.dynamics.kinematics(state.dyn).heading[:2])
        ok = np.asarray(state.comm_ok)
        np.testing.assert_allclose(obs.tokens[:, 0, 7:9], np.stack([np.cos(head), np.sin(head)], -1), atol=1e-6)
        for i in range(2):
            j = 1 - i  # agent i's one mate
            want = np.array([np.cos(head[j]), np.sin(head[j])]) if ok[i, j] else np.zeros(2)
            np.testing.assert_allclose(obs.tokens[i, 1, 7:9], want, atol=1e-6)
            assert bool(obs.token_mask[i, 1]) == bool(ok[i, j])
        obs, state, *_ = step(jax.random.PRNGKey(10 + k), state, jnp.array([1, 3]), params)


def test_determinism(env23):
    env, params, reset, step = env23

    def run(seed):
        obs, state = reset(jax.random.PRNGKey(seed), params)
        key = jax.random.PRNGKey(seed + 100)
        out = []
        for _ in range(4):
            key, k = jax.random.split(key)
            obs, state, r, d, info = step(k, state, jnp.array([1, 3]), params)
            out.append((obs.tokens, r, info["tracking_error"]))
        return jax.tree.leaves(out)

    for x, y in zip(run(0), run(0)):
        np.testing.assert_array_equal(x, y)
    assert any(not np.array_equal(x, y) for x, y in zip(run(0), run(1)))


def test_auto_reset(env23):
    env, params, reset, step = env23  # horizon 6
    obs, state = reset(jax.random.PRNGKey(0), params)
    start = np.asarray(env.dynamics.kinematics(state.dyn).pos)
    dones = []
    for i in range(6):
        obs, state, r, done, info = step(jax.random.PRNGKey(i + 1), state, jnp.array([2, 2]), params)
        dones.append(bool(done))
    assert dones == [False] * 5 + [True]
    assert int(state.t) == 0 and not state.est_ok.any() and not state.tracker.ready.any()
    assert not obs.token_mask[:, 2:].any()  # no target tracks in the fresh episode
    np.testing.assert_allclose(obs.world_tokens[..., 12], 1.0)
    pos = np.asarray(env.dynamics.kinematics(state.dyn).pos)
    assert not np.allclose(pos, start)  # a new spawn
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)[~np.eye(5, dtype=bool)]
    assert d.min() >= 50.0 and d.max() <= 200.0
    np.testing.assert_array_equal(state.last_action, [2, 2])


@pytest.mark.slow
def test_collision_along_the_step():
    """Two agents driven through each other: the crash penalty and the flag fire even though they
    are far apart at both ends of the step."""
    env, params = make(2, 1, tracker="ls")
    _, state = jax.jit(env.reset)(jax.random.PRNGKey(0), params)
    pos = state.dyn.pos.at[0].set(jnp.array([-15.0, 0, 0])).at[1].set(jnp.array([15.0, 0.5, 0]))
    dyn = state.dyn.replace(pos=pos, heading=jnp.array([0.0, jnp.pi, 0.0]))
    obs, state, reward, done, info = jax.jit(env.step)(jax.random.PRNGKey(1), state.replace(dyn=dyn),
                                                       jnp.array([2, 2]), params)
    end = env.dynamics.kinematics(state.dyn).pos
    assert np.linalg.norm(end[0] - end[1]) > 10.0
    assert bool(info["collision"]) and float(info["min_agent_distance"]) < 1.0
    np.testing.assert_array_equal(reward, [-1.0, -1.0])


@pytest.mark.slow
@pytest.mark.parametrize("tracker, n_steps", [("pf", 2500), ("ls", 500)])
def test_long_run_without_nan(tracker, n_steps):
    """10,000 env steps with the particle filter (4 envs x 2500, horizon 100, random valid
    actions, very fast targets), 2,000 with least squares: all finite."""
    env, params = make(2, 2, tracker=tracker, n_particles=32, horizon=100, target_speed="very_fast")

    def one(carry, key):
        obs, state = carry
        k_a, k_s = jax.random.split(key)
        act = jax.random.categorical(k_a, jnp.where(obs.action_mask, 0.0, -jnp.inf)).astype(jnp.int32)
        obs, state, r, d, info = env.step(k_s, state, act, params)
        bad = sum(jnp.sum(~jnp.isfinite(x)) for x in jax.tree.leaves((obs, r)))
        bad += jnp.sum(~jnp.isfinite(info["tracking_error"])) + jnp.sum(~jnp.isfinite(state.est))
        return (obs, state), (bad, d, r.min())

    @jax.jit
    def run(key):
        obs, state = env.reset(key, params)
        _, (bad, d, rmin) = jax.lax.scan(one, (obs, state), jax.random.split(key, n_steps))
        return bad.sum(), d.sum(), rmin.min()

    bad, dones, rmin = jax.vmap(run)(jax.random.split(jax.random.PRNGKey(7), 4))
    assert int(bad.sum()) == 0
    np.testing.assert_array_equal(dones, [n_steps // 100] * 4)
    assert float(rmin.min()) >= -1.0


@pytest.mark.slow
def test_clearance_features_match_the_circle_planners_forecast():
    """The task's clearance features (each agent's memory of its mates, in the world frame) give the
    forecast the circle planner makes from its own memory (fixes moved by its dead-reckoned arc)
    along a 5-agent circle episode; and an agent without mates reads the cap."""
    from rl import baselines
    from rl.task import clearance
    env, params = make(5, 5, n_particles=32)
    gain, speed = float(params.heading_gain), float(params.speed_coef * 30.0 + params.speed_intercept)
    act = jax.jit(baselines.circle_act(gain, speed))  # op by op: 15 s of a CPU
    obs, state = jax.jit(env.reset)(jax.random.PRNGKey(4), params)
    step = jax.jit(env.step)
    hidden = jnp.zeros((1, 5, baselines.HIDDEN_DIM))
    plan = jax.jit(jax.vmap(lambda t, m, h: clearance.action_clearance(
        jnp.arctan2(t[0, 8], t[0, 7]), baselines.update_mates(t, m, h, 5, gain, speed), gain, speed,
        30.0, observations.CLEARANCE_CAP)))
    compared = 0
    for k in range(12):
        worst, likely = plan(obs.tokens, obs.token_mask, hidden[0])
        feats = np.asarray(obs.tokens[:, 0, 16:26]).reshape(5, 2, 5) * 1000.0
        np.testing.assert_allclose(feats[:, 0], np.asarray(worst), atol=2.0)
        np.testing.assert_allclose(feats[:, 1], np.asarray(likely), atol=2.0)
        compared += int((np.asarray(worst) < observations.CLEARANCE_CAP).sum())
        one = jax.tree.map(lambda x: x[None], obs)
        action, hidden = act(one, hidden, None)
        obs, state, *_ = step(jax.random.PRNGKey(100 + k), state, action[0], params)
    assert compared > 20  # mates came within the features' range, so the comparison had content
    env1, params1 = make(1, 1, n_particles=32)
    obs1, _ = jax.jit(env1.reset)(jax.random.PRNGKey(0), params1)
    np.testing.assert_allclose(obs1.tokens[0, 0, 16:26], observations.CLEARANCE_CAP / 1000.0)


def test_spread_features_hand_derived():
    """A track's covariance as the token's spread: axes' standard deviations (km) and the doubled
    angle of the major axis, which decodes back to the same covariance."""
    cov = jnp.array([[400.0, 100.0, 0.0],  # 20 m along x, 10 m along y
                     [250.0, 250.0, 150.0],  # 20 m and 10 m, the major axis at 45 degrees
                     [100.0, 400.0, 0.0]])  # the major axis along y: 90 degrees, cos 2a = -1
    f = jax.jit(observations.spread_features)(cov)
    np.testing.assert_allclose(f, [[0.02, 0.01, 1.0, 0.0], [0.02, 0.01, 0.0, 1.0], [0.02, 0.01, -1.0, 0.0]],
                               atol=1e-6)
    back = observations.spread_covariance(f)
    np.testing.assert_allclose(back[:, 0, 0], cov[:, 0], rtol=1e-4)
    np.testing.assert_allclose(back[:, 1, 1], cov[:, 1], rtol=1e-4)
    np.testing.assert_allclose(back[:, 0, 1], cov[:, 2], rtol=1e-4, atol=1e-3)
    # a round cloud has no axis; a huge one is capped
    np.testing.assert_allclose(observations.spread_features(jnp.array([100.0, 100.0, 0.0])), [0.01, 0.01, 1.0, 0.0])
    assert float(observations.spread_features(jnp.array([1e8, 1.0, 0.0]))[0]) == observations.SPREAD_CAP * 1e-3


def test_target_tokens_carry_the_tracks_spread_and_velocity(env23):
    """After a step, each target token holds its own tracker's spread and velocity (zeros without a
    track)."""
    env, params, reset, step = env23
    obs, state = reset(jax.random.PRNGKey(0), params)
    assert not np.asarray(obs.tokens[..., spaces.SPREAD]).any()  # no track yet
    for k in range(3):
        obs, state, *_ = step(jax.random.PRNGKey(10 + k), state, jnp.array([2, 2]), params)
    ok = np.asarray(state.est_ok)[..., None]
    want = np.where(ok, np.asarray(observations.spread_features(state.est_track[..., :3])), 0.0)
    np.testing.assert_allclose(obs.tokens[:, 2:, spaces.SPREAD], want, rtol=1e-6)
    np.testing.assert_allclose(obs.tokens[:, 2:, spaces.TRACK_VELOCITY], np.where(ok, state.est_track[..., 3:5], 0.0),
                               rtol=1e-6)
    assert np.asarray(state.est_ok).any() and (np.asarray(obs.tokens[:, 2:, 26])[np.asarray(state.est_ok)] > 0).all()
