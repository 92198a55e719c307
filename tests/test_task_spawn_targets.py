"""Spawn constraints and the target motion model."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rl.task import TaskConfig, UTracking, targets
from rl.task.spawn import spawn
from rl.task.worlds.surrogate import SurrogateDynamics


@pytest.mark.parametrize("n", [1, 3, 5])
def test_spawn_constraints(n):
    keys = jax.random.split(jax.random.PRNGKey(n), 200)
    pos, heading = jax.jit(jax.vmap(lambda k: spawn(k, n, n, 50.0, 200.0, 5.0, 20.0)))(keys)
    pos, heading = np.asarray(pos), np.asarray(heading)
    d = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1)
    off = ~np.eye(2 * n, dtype=bool)
    assert d[:, off].min() >= 50.0 and d[:, off].max() <= 200.0
    assert np.all(pos[:, :n, 2] == 0.0)  # agents at the surface
    depth = -pos[:, n:, 2]
    assert depth.min() >= 5.0 and depth.max() <= 20.0 and depth.std() > 3.0
    assert heading.min() >= -np.pi and heading.max() <= np.pi and heading.std() > 1.5


def test_direction_changes():
    countdown = jnp.full(4, 3, jnp.int32)
    key = jax.random.PRNGKey(0)
    rudders, gaps, last = [], [], np.full(4, -1)
    for t in range(2000):
        key, k = jax.random.split(key)
        rudder, countdown = targets.rudder_step(k, countdown, 5, 15, 0.10, 0.25)
        rudder = np.asarray(rudder)
        for j in np.nonzero(rudder)[0]:
            if last[j] >= 0:
                gaps.append(t - last[j])
            last[j] = t
        rudders.append(rudder)
    rudders = np.concatenate(rudders)
    turns = rudders[rudders != 0]
    assert np.abs(turns).min() >= 0.10 and np.abs(turns).max() <= 0.25
    assert abs(np.mean(turns > 0) - 0.5) < 0.08
    assert min(gaps) == 5 and max(gaps) == 15 and abs(np.mean(gaps) - 10) < 0.5


def test_target_speed_fraction():
    env = UTracking(TaskConfig(n_agents=1, n_targets=2, n_particles=16), SurrogateDynamics())

    @jax.jit
    def speeds(params):
        _, state = env.reset(jax.random.PRNGKey(0), params)
        _, state, *_ = env.step(jax.random.PRNGKey(1), state, jnp.array([2]), params)
        return jnp.linalg.norm(env.dynamics.kinematics(state.dyn).vel, axis=-1)

    for preset, fraction in targets.SPEED_PRESETS.items():
        speed = np.asarray(speeds(env.default_params(target_speed=preset)))
        np.testing.assert_allclose(speed[1:] / speed[0], fraction, rtol=1e-5)
    params = env.default_params()
    np.testing.assert_allclose(speed[0], params.speed_coef * 30.0 + params.speed_intercept, rtol=1e-5)


def test_constant_turn_circles_at_the_fitted_rate():
    """TaskConfig.target_motion "constant_turn": every target holds a rudder of +-r all episode. In
    the surrogate a held rudder turns a vehicle by a*r + b on its first step and (a + a')*r + b on
    every later one (the fitted heading models at the targets' propeller speed), along an arc, so
    from the second step on a target runs on one circle of radius v*dt / dpsi: its heading grows by
    dpsi a step and the circle's centre, a radius to its port (starboard for a negative turn), stays."""
    from rl.task import heading_models

    with pytest.raises(ValueError, match="target_motion.*turns, constant_turn"):
        UTracking(TaskConfig(target_motion="zigzag"), SurrogateDynamics())
    env = UTracking(TaskConfig(n_agents=1, n_targets=2, n_particles=16, target_motion="constant_turn"),
                    SurrogateDynamics())
    with pytest.raises(ValueError, match="interval_min"):  # the turns' parameter, not this motion's
        env.default_params(interval_min=3)
    r, n_steps = 0.08, 8
    params = env.default_params(rudder=r)

    @jax.jit
    def run(params):
        _, state = env.reset(jax.random.PRNGKey(3), params)

        def step(state, key):
            _, state, *_ = env.step(key, state, jnp.array([2]), params)
            kin = env.dynamics.kinematics(state.dyn)
            return state, (kin.pos[1:, :2], kin.heading[1:], state.est_ok)

        return state.motion, jax.lax.scan(step, state, jax.random.split(jax.random.PRNGKey(4), n_steps))[1]

    held, (pos, heading, est_ok) = jax.device_get(run(params))
    np.testing.assert_allclose(np.abs(held), r)
    a, a_prev, b = (float(c) for c in heading_models.lookup(params.dyn.heading, env._target_prop(params),
                                                           env.config.step_s))
    v = float(params.target_speed * env._agent_speed(params))
    turn = np.diff(np.unwrap(heading, axis=0), axis=0)  # [n_steps - 1, T]: steps 2..n
    dpsi = (a + a_prev) * held + b
    np.testing.assert_allclose(turn, np.broadcast_to(dpsi, turn.shape), rtol=1e-4)
    radius = v * env.config.step_s / dpsi  # signed: positive to port
    centre = pos + radius[None, :, None] * np.stack([-np.sin(heading), np.cos(heading)], -1)
    np.testing.assert_allclose(centre, np.broadcast_to(centre[0], centre.shape), atol=0.05)
    assert np.all(np.abs(radius) < 200.0)  # a circle the agents can follow, not a straight line
    assert est_ok[-1].all()  # the filter keeps a track of circling targets
