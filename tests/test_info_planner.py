"""The info planner: its Fisher information by hand, its velocity memory, the symmetry of its plan
costs, and whole episodes in the eval's rollout (no MJX)."""

import jax
import jax.numpy as jnp
import numpy as np

from eval.configs import get_config
from eval.policies import load as load_policy
from eval.runner import make_env, rollout
from rl import baselines, info_planner
from rl.task.clearance import MATE_FIELDS
from rl.task.worlds.surrogate import SurrogateDynamics

GAIN, SPEED = baselines.heading_gain(), baselines.agent_speed()


def test_hidden_size_is_the_registrys():
    assert baselines.HIDDEN_DIMS["info"] == info_planner.HIDDEN_DIM


def test_fisher_information_by_hand():
    """A target 100 m due east at the pinger's depth: a range at t = 0 informs the east position by
    1/sigma^2 and nothing else; one at t = 30 s from the same place informs the east velocity by
    t^2/sigma^2 and the position-velocity pair by t/sigma^2. Past the sensor's range: nothing."""
    fisher = jax.jit(info_planner._fisher)
    s2 = info_planner.SIGMA**2
    one = fisher(jnp.zeros((1, 2)), jnp.zeros(1), jnp.ones(1), jnp.array([100.0, 0.0]), jnp.zeros(2), 0.0)
    want = np.zeros((4, 4))
    want[0, 0] = 1 / s2
    np.testing.assert_allclose(one, want, atol=1e-9)
    later = fisher(jnp.zeros((1, 2)), jnp.full(1, 30.0), jnp.ones(1), jnp.array([100.0, 0.0]), jnp.zeros(2), 0.0)
    want[[0, 2], [2, 0]] = 30.0 / s2
    want[2, 2] = 900.0 / s2
    np.testing.assert_allclose(later, want, rtol=1e-5, atol=1e-9)
    # 30 m below a pinger 40 m off: the horizontal gradient is 40 / 50 of a unit
    deep = fisher(jnp.zeros((1, 2)), jnp.zeros(1), jnp.ones(1), jnp.array([0.0, 40.0]), jnp.zeros(2), 30.0)
    np.testing.assert_allclose(deep[1, 1], 0.64 / s2, rtol=1e-5)
    far = fisher(jnp.zeros((1, 2)), jnp.zeros(1), jnp.ones(1), jnp.array([500.0, 0.0]), jnp.zeros(2), 0.0)
    assert not np.asarray(far).any()


def test_plan_costs_follow_the_tracks_velocity():
    """A target 60 m ahead running north at 0.5 m/s with a spread long across the line of sight: the
    costs move with the velocity the token gives (the predicted geometry), and mirror with it: a
    target running south costs each plan what the northbound one costs its mirror image."""
    spread = jnp.array([[100.0, 0.0], [0.0, 900.0]])
    args = (jnp.float32(0.0), jnp.array([60.0, 0.0]), spread)
    rest = (jnp.float32(10.0), jnp.zeros((0, MATE_FIELDS)), GAIN, SPEED)
    plan = jax.jit(info_planner.plan_costs)
    north = np.asarray(plan(*args, jnp.array([0.0, 0.5]), *rest))
    south = np.asarray(plan(*args, jnp.array([0.0, -0.5]), *rest))
    still = np.asarray(plan(*args, jnp.zeros(2), *rest))
    np.testing.assert_allclose(north, south[::-1, ::-1], rtol=1e-4)
    assert np.abs(north - still).max() > 0.1


def test_plan_costs_are_mirror_symmetric_and_prefer_turning_across_the_line_of_sight():
    """A still target dead ahead at 50 m with a round spread: a turn to port and the same turn to
    starboard cost the same; running straight at it (ranges along one line, no new bearing) costs
    more than either turn."""
    costs = jax.jit(info_planner.plan_costs)(
        jnp.float32(0.0), jnp.array([50.0, 0.0]), 400.0 * jnp.eye(2), jnp.zeros(2), jnp.float32(10.0),
        jnp.zeros((0, MATE_FIELDS)), GAIN, SPEED)
    costs = np.asarray(costs)
    np.testing.assert_allclose(costs, costs[::-1, ::-1], rtol=1e-4)  # notch i <-> 4 - i
    assert costs[2, 2] > costs[1, 1] and costs[2, 2] > costs[1, 0]


def test_info_runs_whole_episodes_and_keeps_closer_than_the_circle():
    """3v3 on the surrogate, the same few short episodes for both planners: finite metrics, no
    collision, and the info planner's median distance to the targets well under the circle's (which
    orbits at 80 m and more; measured 59 m against 107 m): it closes to where bearings change."""
    cfg = get_config("3v3")
    near = {}
    for name in ("info", "circle"):
        actor = load_policy(name, "3v3")
        env, params = make_env(actor.on(cfg), SurrogateDynamics(), n_particles=200)
        infos, _, _ = rollout(env, params, actor, 4, 40, seed=3)
        assert np.isfinite(np.asarray(infos["tracking_error"])).all() and not np.asarray(infos["collision"]).any()
        near[name] = float(np.median(np.asarray(infos["nearest_distance"])[20:]))
    assert near["info"] < 0.75 * near["circle"], near
