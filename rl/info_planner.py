"""`info`: a receding-horizon, information-seeking planner (a baseline beside the circle).

Each agent picks the rudder plan whose range measurements would leave the least uncertainty about
where its target will be, the Bayesian D-optimal design of range-only tracking (Moreno-Salinas,
Pascoal & Aranda, Sensors 2013: log-det of the range-only Fisher information; Hoffmann & Tomlin,
IEEE TAC 2010: mutual information of mobile range sensors). Every step, for each agent:

1. Belief: its own tracker's estimate of its target (target i mod T, else the nearest tracked one,
   as the circle), the track's spread (rl.task.observations.spread_features) as the position prior
   and the track's velocity, with `VELOCITY_STD` of prior uncertainty per axis (the targets turn
   every 5-15 steps), all from the observation.
2. Plans: each action the mask allows now, then any one-notch change held for the rest of
   `HORIZON` steps (rl.task.clearance's plans), flown with the fitted heading model; the pings come
   at each step's start, the first from where the agent is now.
3. Score: the Fisher information of the planned ranges about the constant-velocity target
   (position and velocity; a range's gradient is the horizontal unit vector from the target, times
   the ping's step time for the velocity, over sigma^2, times the chance it is heard), plus that of
   every known mate's ranges from its likeliest course (what it broadcast: the mates' plans as the
   agent can know them), added to the prior; the plan's cost is the log-determinant of the covariance
   of the target's position it predicts at the horizon's end, plus `FAR_WEIGHT` per `FAR` of
   predicted distance beyond `FAR` (the information is blind to an approach straight in: a far agent
   must first close).
4. Keep clear: the actions ranked by their best plan's cost go through the circle's keep-clear rule
   (rl.baselines.keep_clear_action, `CIRCLE`'s margin), which takes the best-ranked action that
   clears every mate.

It reads only the agent's observation and memory, so it runs unchanged in both worlds. Measured
against the circle in BENCHMARKS.md ("Scripted planners").
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from rl.baselines import (CIRCLE, HIDDEN_DIM, STEP_S, KeepClear, _preferred_action, goal_target,
                          keep_clear_action, per_agent_act, update_mates)
from rl.task import PARAM_DEFAULTS, observations, spaces
from rl.task.clearance import MATE_FIELDS, arc, mate_forecast

HORIZON = 3  # steps of look-ahead: pings at the start of each
SIGMA = float(PARAM_DEFAULTS["range_sigma"][0])  # m: range noise (the task's default)
P_HEARD = 1.0 - float(PARAM_DEFAULTS["range_loss"][0])  # a ping's chance to arrive within range...
P_LINK = 1.0 - float(PARAM_DEFAULTS["comm_loss"][0])  # ...and a mate's range's chance to reach this agent
RANGE_MAX = float(PARAM_DEFAULTS["range_max"][0])  # m: no ping arrives from further
VELOCITY_STD = 0.15  # m/s: prior uncertainty of the track's velocity per axis
FAR = 60.0  # m: beyond this predicted distance at the horizon's end...
FAR_WEIGHT = 1.0  # ...a plan costs this much log-det per FAR further


def _fisher(pings, times, heard, target, velocity, dz):
    """[4, 4] Fisher information about (position, velocity) now of ranges from `pings` [K, 2] (m,
    relative to the agent now) at `times` [K] (s), each heard with probability `heard` [K], of a
    target at `target` [2] moving at `velocity` [2], `dz` below the pingers."""
    where = target[None] + velocity[None] * times[:, None]
    diff = pings - where
    horizontal = jnp.linalg.norm(diff, axis=-1)
    slant = jnp.sqrt(horizontal**2 + dz**2)
    u = diff / jnp.maximum(slant, 1.0)[:, None]  # d range / d target position, sign irrelevant
    g = jnp.concatenate([u, u * times[:, None]], -1)  # [K, 4]
    w = heard * (slant <= RANGE_MAX) / SIGMA**2
    return jnp.einsum("k,ki,kj->ij", w, g, g)


def plan_costs(heading, goal_rel, goal_spread, velocity, dz, mates, heading_gain, speed):
    """[N_ACTIONS, N_ACTIONS] cost of taking a0 now and a1 held after (log-det of the predicted
    covariance of the goal's position at the horizon's end, m^2, plus the far term)."""
    rudder = jnp.asarray(spaces.RUDDER_ACTIONS)
    n = rudder.shape[0]
    a0, a1 = jnp.meshgrid(jnp.arange(n), jnp.arange(n), indexing="ij")
    pos, psi, own = jnp.zeros(a0.shape + (2,)), jnp.broadcast_to(heading, a0.shape), [jnp.zeros(a0.shape + (2,))]
    for k in range(HORIZON):
        dpsi = heading_gain * rudder[a0 if k == 0 else a1]
        pos = pos + arc(psi, dpsi, jnp.float32(1.0), speed, STEP_S)
        psi = psi + dpsi
        own.append(pos)
    own = jnp.stack(own, -2)  # [n, n, HORIZON + 1, 2]: the pings at steps 0..H-1, the end at H
    times = STEP_S * jnp.arange(HORIZON, dtype=jnp.float32)

    prior = jnp.zeros((4, 4))
    prior = prior.at[:2, :2].set(jnp.linalg.inv(goal_spread + jnp.eye(2)))
    prior = prior.at[2:, 2:].set(jnp.eye(2) / VELOCITY_STD**2)
    # the mates' pings from their likeliest course: the turn they were seen on, else straight on
    m_pos, m_head, _ = mate_forecast(mates, heading_gain, speed, STEP_S)
    known = mates[:, 5] > 1.5
    steps = jnp.arange(HORIZON, dtype=jnp.float32)
    m_pings = m_pos[:, None] + arc(m_head[:, None], mates[:, 3:4], steps[None], speed, STEP_S)  # [M, H, 2]
    m_heard = jnp.broadcast_to((known * P_HEARD * P_LINK)[:, None], m_pings.shape[:2])
    mate_info = _fisher(m_pings.reshape(-1, 2), jnp.tile(times, m_pings.shape[0]), m_heard.reshape(-1),
                        goal_rel, velocity, dz)

    def cost(pings, end):
        info = prior + mate_info + _fisher(pings, times, jnp.full(HORIZON, P_HEARD), goal_rel, velocity, dz)
        t = STEP_S * HORIZON
        a = jnp.concatenate([jnp.eye(2), t * jnp.eye(2)], 1)  # position at the horizon's end
        cov = a @ jnp.linalg.solve(info, a.T)
        far = jnp.linalg.norm(end - (goal_rel + velocity * t)) - FAR
        return jnp.linalg.slogdet(cov)[1] + FAR_WEIGHT * jnp.maximum(far, 0.0) / FAR

    return jax.vmap(jax.vmap(cost))(own[..., :HORIZON, :], own[..., HORIZON, :])


def _agent_action(tokens, mask, action_mask, hidden, agent_index, n_agents, heading_gain, speed,
                  rule: KeepClear):
    """One agent: tokens [E, D], mask [E], action_mask [N_ACTIONS], hidden [HIDDEN_DIM] ->
    (action index, new hidden)."""
    heading = jnp.arctan2(tokens[0, 8], tokens[0, 7])
    goal, tracked = goal_target(tokens, mask, agent_index, n_agents)
    token = tokens[goal]
    rel = token[0:2] * 1000.0
    mates = (update_mates(tokens, mask, hidden, n_agents, heading_gain, speed) if n_agents > 1
             else jnp.zeros((0, MATE_FIELDS)))
    costs = plan_costs(heading, rel, observations.spread_covariance(token[spaces.SPREAD]), token[spaces.TRACK_VELOCITY],
                       token[14] * 1000.0, mates, heading_gain, speed)
    idx = jnp.arange(spaces.N_ACTIONS)
    reachable = jnp.abs(idx[:, None] - idx[None, :]) <= 1
    best = jnp.where(reachable, costs, jnp.inf).min(axis=1)  # [N_ACTIONS] each action's best plan
    best = jnp.where(action_mask, best, jnp.inf)
    fallback = _preferred_action(tokens, mask, action_mask, agent_index, n_agents, heading_gain)
    rank = jnp.argsort(jnp.argsort(best)).astype(jnp.float32)  # 0 for the best allowed action
    rank = jnp.where(tracked, rank, jnp.abs(idx - fallback).astype(jnp.float32))  # no track: the circle's
    if n_agents == 1:
        action = jnp.argmin(jnp.where(action_mask, rank, jnp.inf)).astype(jnp.int32)
        return action, hidden.at[0].set(heading).at[1].set(1.0)
    return keep_clear_action(rank, tokens, mask, action_mask, hidden, n_agents, heading_gain, speed, rule)


def info_act(heading_gain: float, speed: float, rule: KeepClear = CIRCLE):
    """The info planner; `heading_gain` and `speed` as for rl.baselines.circle_act. The hidden state
    must be HIDDEN_DIM wide (zeros at the episode start): the circle's memory of the mates."""
    return per_agent_act(_agent_action, "the info planner", heading_gain, speed, rule)
