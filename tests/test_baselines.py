"""The circle baseline: keeping clear of teammates (synthetic encounters, no MJX) and its memory."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eval.configs import get_config
from eval.policies import load as load_policy
from eval.runner import make_env, rollout
from rl import baselines
from rl.baselines import agent_speed, heading_gain
from rl.task import clearance, observations, spaces
from rl.task.worlds.surrogate import SurrogateDynamics

GAIN = heading_gain()
SPEED = agent_speed()
ACT = jax.jit(baselines.circle_act(GAIN, SPEED))  # one compile for the two-agent tests


def observe(pos, heading, last_action, comm_ok=None):
    """A one-env Observation of agents at pos [A, 2] (surface) hearing each other where comm_ok
    [A, A], and one target nobody has a track of yet."""
    return _observe(jnp.asarray(pos, jnp.float32), jnp.asarray(heading, jnp.float32),
                    jnp.asarray(last_action, jnp.int32),
                    jnp.ones((len(pos),) * 2, bool) if comm_ok is None else jnp.asarray(comm_ok))


@jax.jit
def _observe(pos, heading, last_action, comm_ok):
    n, n_targets = pos.shape[0], 1
    pos3 = jnp.concatenate([pos, jnp.zeros((n, 1))], axis=1)
    est3 = jnp.zeros((n, n_targets, 3))
    est_ok = jnp.zeros((n, n_targets), bool)
    tokens, mask = observations.actor_tokens(
        pos3, heading, last_action, jnp.broadcast_to(pos3, (n, n, 3)), jnp.broadcast_to(heading, (n, n)), comm_ok,
        est3, est_ok, jnp.full(n_targets, -10.0), jnp.full((n, 2, spaces.N_ACTIONS), observations.CLEARANCE_CAP),
        jnp.zeros((n, n_targets, 5)))
    return spaces.Observation(tokens=tokens[None], token_mask=mask[None],
                              action_mask=observations.action_mask(last_action)[None],
                              world_tokens=jnp.zeros(tokens.shape[:2] + (spaces.WORLD_TOKEN_DIM,))[None])


def move(pos, heading, action, pieces=30):
    """The surrogate's motion over one step (constant-rate arcs), sampled: (end pos, end heading, path)."""
    dpsi = GAIN * np.asarray(spaces.RUDDER_ACTIONS)[np.asarray(action)]
    s = np.arange(1, pieces + 1) / pieces
    length = SPEED * baselines.STEP_S * s[None] * np.sinc(dpsi[:, None] * s[None] / (2 * np.pi))
    mid = heading[:, None] + 0.5 * dpsi[:, None] * s[None]
    path = pos[:, None] + length[..., None] * np.stack([np.cos(mid), np.sin(mid)], -1)
    return path[:, -1], heading + dpsi, path


def test_head_on_agents_turn_apart():
    """Two agents without tracks (the orbit rule would hold course) meet head-on: both turn to the
    same side of their own course, so they pass apart instead of colliding."""
    act = ACT
    pos = np.array([[0.0, 0.0], [200.0, 0.0]])
    heading = np.array([0.0, np.pi])
    last = np.array([2, 2])
    hidden = jnp.zeros((1, 2, baselines.HIDDEN_DIM))
    closest, turned = np.inf, False
    for _ in range(8):
        action, hidden = act(observe(pos, heading, last), hidden, None)
        action = np.asarray(action[0])
        turned |= bool(np.any(action != 2))
        pos, heading, path = move(pos, heading, action)
        closest = min(closest, float(np.linalg.norm(path[0] - path[1], axis=-1).min()))
        last = action
    assert turned
    assert closest > 20.0, closest
    # point symmetry: each agent went to its own right (or each to its left), i.e. apart
    assert pos[0, 1] * pos[1, 1] < 0


def test_spawn_pair_heading_at_each_other_with_a_mate_beside_passes_clear():
    """Five agents as spawned in the 5v5 eval's episode 28 (seed 0), without tracks: agents 2 and 4
    start 55 m apart heading at each other, agent 0 beside them. Before the heading broadcast, a
    once-seen mate taken to be anywhere within its travel for two steps blocked every plan, and the
    pair fled each other's start points to the same side and met at 4.8 m; with the mates'
    headings known from the spawn they pass clear."""
    pos = np.array([[45.4, -34.1], [96.6, -2.7], [-9.0, -45.5], [41.1, 38.6], [9.7, -96.9]])
    heading = np.array([1.89, 0.3, -1.49, 1.77, 1.88])
    last = np.full(5, 2)
    hidden = jnp.zeros((1, 5, baselines.HIDDEN_DIM))
    closest = np.inf
    for _ in range(5):
        action, hidden = ACT(observe(pos, heading, last), hidden, None)
        last = np.asarray(action[0])
        pos, heading, path = move(pos, heading, last)
        gap = np.linalg.norm(path[:, None] - path[None], axis=-1).min(-1)
        closest = min(closest, gap[~np.eye(5, dtype=bool)].min())
    assert closest > 20.0, closest


def test_margin_sets_how_wide_a_pass_is_accepted():
    """A mate seen on three steps comes head-on on a course 34 m off the agent's own (the agent's
    preference: straight on). A 25 m margin (the shield's) lets it hold course and pass at ~34 m;
    35 m (the circle's) turns it away one notch to starboard now (measured on the shipped models:
    the shield holds course from 30 m off, the circle turns to at least 38 m)."""
    rank = jnp.abs(jnp.arange(spaces.N_ACTIONS) - 2.0)  # straight on is preferred
    keep_clear = jax.jit(baselines.keep_clear_action, static_argnums=(5, 8))  # op by op: 9 s of a CPU

    def choose(rule, hidden, obs, i):
        return keep_clear(rank, obs.tokens[0, i], obs.token_mask[0, i], obs.action_mask[0, i],
                          hidden[i], 2, GAIN, SPEED, rule)

    pos, heading, last = np.array([[0.0, 0.0], [260.0, 34.0]]), np.array([0.0, np.pi]), np.array([2, 2])
    hidden = jnp.zeros((2, baselines.HIDDEN_DIM))
    for _ in range(2):  # two fixes and a straight chord: the mate's course and turn are known
        obs = observe(pos, heading, last)
        hidden = jnp.stack([choose(baselines.CIRCLE, hidden, obs, i)[1] for i in range(2)])
        pos, heading, _ = move(pos, heading, last)
    obs = observe(pos, heading, last)
    assert baselines.SHIELD.margin == 25.0 and baselines.CIRCLE.margin == 35.0
    assert int(choose(baselines.SHIELD, hidden, obs, 0)[0]) == 2
    assert int(choose(baselines.CIRCLE, hidden, obs, 0)[0]) == 1


def test_memory_dead_reckons_a_mate_whose_link_is_lost():
    """A mate seen on two steps and then lost is kept at its dead-reckoned position."""
    act = ACT
    pos = np.array([[0.0, 0.0], [150.0, 120.0]])
    heading = np.array([0.0, -0.5 * np.pi])  # agent 1 heads south, across agent 0's bow
    hidden = jnp.zeros((1, 2, baselines.HIDDEN_DIM))
    last = np.array([2, 2])
    for step in range(3):
        comm_ok = np.ones((2, 2), bool)
        if step == 2:
            comm_ok[0, 1] = False  # agent 0 does not hear agent 1 this step
        obs = observe(pos, heading, last, comm_ok=comm_ok)
        assert bool(obs.token_mask[0, 0, 1]) == (step < 2)
        action, hidden = act(obs, hidden, None)
        if step == 2:
            break
        pos, heading, _ = move(pos, heading, np.array([2, 2]))  # both straight, whatever they chose
        last = np.array([2, 2])
    mates = hidden[0, 0, 2:2 + baselines.MATE_FIELDS].reshape(1, baselines.MATE_FIELDS)
    est, est_heading, _ = clearance.mate_forecast(mates, GAIN, SPEED, baselines.STEP_S)
    assert float(mates[0, 4]) == 1.0  # one step since the last fix
    np.testing.assert_allclose(np.asarray(est[0]), pos[1] - pos[0], atol=1.0)
    assert abs(float(est_heading[0]) + 0.5 * np.pi) < 0.05


def test_agents_sharing_a_target_orbit_apart():
    """n agents on one target take concentric orbits ORBIT_SPACING apart: from 180 m out on the
    tangent, the first steers in hardest (80 m orbit), the second less (120 m), the third least
    (160 m); with a target each (3v3) two agents steer alike. (At 180 m their rudders, ~0.21, 0.11
    and 0.03 rad, sit far from the midpoints between the notches.)"""
    def preferred(agent_index, n_agents, n_targets):
        tokens = jnp.zeros((n_agents + n_targets, spaces.TOKEN_DIM))
        tokens = tokens.at[0, 7].set(0.0).at[0, 8].set(-1.0)  # heading -pi/2: the orbit's tangent
        tokens = tokens.at[n_agents:, 0].set(0.18)  # each target 180 m ahead on the x axis
        mask = jnp.ones(n_agents + n_targets, bool)
        return int(baselines._preferred_action(tokens, mask, jnp.ones(spaces.N_ACTIONS, bool), agent_index,
                                               n_agents, GAIN))

    shared = [preferred(i, 3, 1) for i in range(3)]
    assert shared[0] > shared[1] > shared[2], shared
    assert preferred(0, 3, 3) == preferred(1, 3, 3) == shared[0]


@pytest.mark.slow
def test_short_surrogate_run_keeps_agents_apart():
    """3v3 in the surrogate: the agents never come within 10 m of each other (the collision
    distance), spawn encounters included."""
    cfg = get_config("3v3")
    actor = load_policy("circle", "3v3")
    assert actor.name == "circle" and actor.hidden_dim == baselines.HIDDEN_DIM and actor.target_view == "all"
    env, params = make_env(cfg, SurrogateDynamics(), n_particles=32)
    infos, _, _ = rollout(env, params, actor, n_episodes=4, n_steps=40, seed=1)
    assert float(np.min(infos["min_agent_distance"])) > 10.0


class HoldCourse:
    """A stand-in for a learned policy (eval.shield needs `hidden_dim` and `logits`) that always
    ranks the actions straight ahead first, then by closeness to it."""
    hidden_dim = 3

    def logits(self, obs, hidden):
        pref = -jnp.abs(jnp.arange(spaces.N_ACTIONS) - 2.0)
        logits = jnp.where(obs.action_mask, pref, -jnp.inf)
        return logits, hidden + 1.0  # the policy's own memory, to check it is passed through


def test_shield_keeps_a_head_on_policy_clear_and_defers_to_it_otherwise():
    from eval.shield import shielded
    actor = shielded(HoldCourse(), GAIN, SPEED, "hold", "all")
    act, hidden_dim = jax.jit(actor.act), actor.hidden_dim
    assert hidden_dim == HoldCourse.hidden_dim + baselines.HIDDEN_DIM and actor.name == "hold + shield"
    pos = np.array([[0.0, 0.0], [200.0, 0.0]])
    heading = np.array([0.0, np.pi])
    last = np.array([2, 2])
    hidden = jnp.zeros((1, 2, hidden_dim))
    closest, first = np.inf, None
    for step in range(8):
        action, hidden = act(observe(pos, heading, last), hidden, None)
        action = np.asarray(action[0])
        if first is None:
            first = action  # 200 m apart, no course known yet: the policy's choice stands
        pos, heading, path = move(pos, heading, action)
        closest = min(closest, float(np.linalg.norm(path[0] - path[1], axis=-1).min()))
        last = action
    np.testing.assert_array_equal(first, [2, 2])
    np.testing.assert_allclose(np.asarray(hidden)[0, :, :3], 8.0)  # the policy's memory, stepped 8 times
    # unshielded, both hold course along one line and meet (closest approach 0); shielded they pass apart
    assert closest > 20.0, closest


def test_shield_is_the_greedy_policy_for_one_agent():
    from eval.shield import shielded
    actor = shielded(HoldCourse(), GAIN, SPEED, "hold", "all")
    act, hidden_dim = actor.act, actor.hidden_dim
    action, hidden = act(observe(np.zeros((1, 2)), np.zeros(1), np.array([0])), jnp.zeros((1, 1, hidden_dim)), None)
    assert int(action[0, 0]) == 1  # the mask allows one notch from the last action (0): 1 is nearest to 2
