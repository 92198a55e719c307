"""Non-learned policies with the `act_fn(obs, hidden, key) -> (action, hidden)` form of rl.learn.evaluate.

`circle`: each agent circles its current estimate of its target (target i mod n_targets, else the
nearest one it has a track of) counter-clockwise at a fixed radius, and keeps clear of teammates.
It reads only the agent's own observation tokens and its memory (the hidden state), so it runs
unchanged in both worlds. Every step:

1. Orbit: the heading that circles the target (tangent, corrected towards the orbit radius, which
   grows by `ORBIT_SPACING` for each further agent assigned the same target) gives
   the preferred rudder through the fitted heading model (turn = `heading_gain` * rudder per
   step), the nearest one the action mask allows. Without teammates this is the whole rule.
2. Memory (`update_mates`): per mate, the last received relative position and heading (the fix;
   agents broadcast both, rl.task), its turn over the last step (from two consecutive fixes' headings)
   and the steps since the fix. The agent's own displacement over a step is the arc between its
   heading before and after, so a fix stays put while the agent moves; a mate whose link is lost is
   dead-reckoned straight on from its last fix (`mate_forecast`) and forgotten after `MAX_AGE`.
   Steps 3 and 4 are rl.task.clearance's, which also gives every agent's observation the same forecast
   (its clearance features, from the task's memory of the broadcasts).
3. Forecast of each mate over the look-ahead: it starts from its estimated position and heading
   and holds one rudder notch. Which (heading error, notch) hypotheses count: within one notch of
   its measured turn when the turn is fresh, any notch otherwise (the spawn, a reacquired link);
   within `SPREAD_TURNING` of its heading when the fix is this step's, `SPREAD_COURSE` when it was
   dead-reckoned.
4. Keep clear (`plan_clearance`): for each action the mask allows now and each one-notch change
   after it (all the mask allows), held for the rest of `HORIZON` steps, the agent's own arc is
   simulated with the heading model; the closest approach to any mate, worst over the hypotheses,
   is that plan's clearance (also kept: the clearance for each mate's likeliest motion). The agent
   takes the allowed action nearest to the preferred one that has a plan clearing every mate by
   `CIRCLE.margin` in the worst case; failing that, by that margin for the likeliest motions;
   failing that, the action with the largest likeliest clearance. Planning in notches means a turn the mask
   cannot undo in time is not started, and full rudder (an ~18 m circle) is held only while it is
   the preferred or the safest choice. Ties go to the lower notch (starboard), so two agents
   meeting head-on turn to the same side of their own courses and pass apart.

`info` (rl.info_planner) picks the plan whose ranges would tell it most about its target, under the
same keep-clear rule. The other baseline, `random`, takes a uniformly random allowed action. `BASELINES[name]` builds the
act function from the heading gain and the agents' speed (`heading_gain()`, `agent_speed()`: the
fitted coefficients file's); `HIDDEN_DIMS[name]` is the hidden size it needs (zeros at the start of
an episode). The circle is also the teacher that rl.learn.imitate clones and the planner of eval's shield.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp

from rl.task import TaskConfig, clearance, heading_models, observations, spaces
from rl.task.actor import Actor
from rl.task.clearance import MATE_FIELDS, arc, wrap as _wrap

# m. The tightest turn is ~18 m (0.24 rad held at 1 m/s, surrogate), but the rudder moves one notch
# (0.12 rad) per 30 s step, so a tight orbit only oscillates: set to 30 m the baseline holds ~60 m
# and tracks no better (1v1slow, surrogate, 8 episodes: 15.75 m against 15.08 m at 80 m).
ORBIT_RADIUS = 80.0
# m: agents that share a target (n agents vs fewer targets) orbit it on concentric circles this far
# apart, the k-th of them at ORBIT_RADIUS + k * ORBIT_SPACING, so they never share one orbit and meet
# on it (3v1 in MJX: 24% of episodes collided on one orbit, BENCHMARKS.md)
ORBIT_SPACING = 40.0
CORRECTION_GAIN = 1.5  # radians of heading correction per orbit radius of distance error


@dataclass(frozen=True)
class KeepClear:
    """How cautious the keep-clear planner is, for one of its users (static)."""

    margin: float  # m: the clearance a plan must keep to every mate in the worst case


# The margin, 35 m: over 1000 whole 5v5 episodes (surrogate, seed 2, 500 particles,
# bench/spawn_collisions.py --steps 0, before the heading broadcast) P(coll) 9.5 % at 25 m, 7.4 at
# 30, 6.9 at 35; 3v1 (400 episodes) 4.0 / 2.25 / 1.25 %, tracking no worse (BENCHMARKS.md, the
# circle's margin).
CIRCLE = KeepClear(margin=35.0)
# Shield: no collision in the 3v3 rows at 25 m behind the 3v3 policy.
SHIELD = KeepClear(margin=25.0)
STEP_S = TaskConfig.step_s
MAX_AGENTS = 16  # the hidden state has room for this many agents
HIDDEN_DIM = 2 + MATE_FIELDS * (MAX_AGENTS - 1)  # previous heading, steps taken (to 2), mates


def goal_target(tokens, mask, agent_index, n_agents):
    """The token index of the target an agent plans for (its assigned one, i mod T, where it has a
    track of it, else its nearest track) and whether it has any track (the circle's and info's)."""
    dist = jnp.linalg.norm(tokens[:, 0:2] * 1000.0, axis=-1)  # km -> m
    n_targets = tokens.shape[0] - n_agents
    has_track = (jnp.arange(tokens.shape[0]) >= n_agents) & mask
    assigned = n_agents + observations.assigned_target(agent_index, n_targets)
    nearest = jnp.argmin(jnp.where(has_track, dist, jnp.inf))
    return jnp.where(mask[assigned], assigned, nearest), jnp.any(has_track)


def _preferred_action(tokens, mask, action_mask, agent_index, n_agents, heading_gain):
    """The orbit rule's action: the allowed rudder nearest to the one that turns onto the orbit."""
    heading = jnp.arctan2(tokens[0, 8], tokens[0, 7])
    rel = tokens[:, 0:2] * 1000.0  # km -> m
    dist = jnp.linalg.norm(rel, axis=-1)
    n_targets = tokens.shape[0] - n_agents
    goal, any_track = goal_target(tokens, mask, agent_index, n_agents)
    bearing = jnp.arctan2(rel[goal, 1], rel[goal, 0])
    radius = ORBIT_RADIUS + ORBIT_SPACING * (agent_index // n_targets)  # its rank among the target's agents
    correction = jnp.clip(CORRECTION_GAIN * (dist[goal] - radius) / radius, -1.4, 1.4)
    desired = bearing - jnp.pi / 2 + correction
    desired = jnp.where(any_track, desired, heading)  # no track yet: hold course
    rudder = _wrap(desired - heading) / heading_gain
    cost = jnp.abs(jnp.asarray(spaces.RUDDER_ACTIONS) - rudder)  # the mask keeps it to last +- 1
    return jnp.argmin(jnp.where(action_mask, cost, jnp.inf)).astype(jnp.int32)


def _own_move(hidden, heading, speed):
    """The agent's own displacement over the last step (m, [2]): the arc between its heading then
    (in the hidden state) and now; none at the spawn."""
    started = hidden[1] > 0.5
    return jnp.where(started, arc(hidden[0], _wrap(heading - hidden[0]), jnp.float32(1.0), speed, STEP_S), 0.0)


def update_mates(tokens, mask, hidden, n_agents, heading_gain, speed):
    """The mates' memory after this step's observation, [M, MATE_FIELDS] (M = n_agents - 1,
    rl.task.clearance.update_memory): fixes relative to the agent now, its own move over the last step
    dead-reckoned."""
    m = n_agents - 1
    heading = jnp.arctan2(tokens[0, 8], tokens[0, 7])
    mates = hidden[2:2 + MATE_FIELDS * m].reshape(m, MATE_FIELDS)
    mates = mates.at[:, 0:2].add(-_own_move(hidden, heading, speed))
    obs_head = jnp.arctan2(tokens[1:n_agents, 8], tokens[1:n_agents, 7])
    return clearance.update_memory(mates, mask[1:n_agents], tokens[1:n_agents, 0:2] * 1000.0, obs_head,
                                   heading_gain)


def _pack(heading, mates, steps):
    """The hidden state: the heading, the steps taken (capped at 2: 0 is the spawn, 1 the step
    after it) and the mates' memory."""
    mates = mates.reshape(-1)
    head = jnp.stack([heading, jnp.minimum(steps + 1.0, 2.0)])
    return jnp.concatenate([head, mates, jnp.zeros(HIDDEN_DIM - 2 - mates.shape[0])])


def keep_clear_action(rank, tokens, mask, action_mask, hidden, n_agents, heading_gain, speed,
                      rule: KeepClear):
    """The keep-clear choice of one agent (steps 2-4 above) and its new memory: among the allowed
    actions, the one of lowest `rank` ([N_ACTIONS], each below 10; ties go to the larger worst-case
    clearance) whose plan clears every mate by `rule.margin` in the worst case; failing that, by
    the margin for the likeliest motions; failing that, the one with the largest likeliest
    clearance. Shared by the circle baseline (rank: notches from its orbit action; `CIRCLE`) and
    eval.shield (rank: the order of a learned policy's logits; `SHIELD`)."""
    heading = jnp.arctan2(tokens[0, 8], tokens[0, 7])
    mates = update_mates(tokens, mask, hidden, n_agents, heading_gain, speed)
    worst, likely = clearance.action_clearance(heading, mates, heading_gain, speed, STEP_S)
    cost = jnp.where(worst >= rule.margin, rank - 1e-6 * worst,
                     jnp.where(likely >= rule.margin, 10.0 + rank - 1e-6 * likely, 100.0 - likely))
    action = jnp.argmin(jnp.where(action_mask, cost, jnp.inf)).astype(jnp.int32)
    return action, _pack(heading, mates, hidden[1])


def _agent_action(tokens, mask, action_mask, hidden, agent_index, n_agents, heading_gain, speed, rule):
    """One agent: tokens [E, D], mask [E], action_mask [N_ACTIONS], hidden [HIDDEN_DIM] ->
    (action index, new hidden)."""
    preferred = _preferred_action(tokens, mask, action_mask, agent_index, n_agents, heading_gain)
    if n_agents == 1:
        heading = jnp.arctan2(tokens[0, 8], tokens[0, 7])
        return preferred, hidden.at[0].set(heading).at[1].set(1.0)
    deviation = jnp.abs(jnp.arange(spaces.N_ACTIONS) - preferred).astype(jnp.float32)
    return keep_clear_action(deviation, tokens, mask, action_mask, hidden, n_agents, heading_gain,
                             speed, rule)


def check_team_size(n_agents: int, who: str) -> None:
    """The planner's memory (the hidden state) has room for MAX_AGENTS agents."""
    if n_agents > MAX_AGENTS:
        raise ValueError(f"{who} remembers at most {MAX_AGENTS} agents, got {n_agents}")


def per_agent_act(agent_action, who: str, heading_gain: float, speed: float, rule: KeepClear):
    """The `act_fn` of a planner that decides agent by agent, `agent_action(tokens, mask,
    action_mask, hidden, agent_index, n_agents, heading_gain, speed, rule) -> (action, hidden)` on
    one agent's observation and memory (HIDDEN_DIM wide, zeros at the episode start)."""

    def act(obs, hidden, key):
        del key
        n_agents = obs.tokens.shape[-3]
        check_team_size(n_agents, who)
        if hidden.shape[-1] != HIDDEN_DIM:
            raise ValueError(f"{who} needs a hidden state of {HIDDEN_DIM}, got {hidden.shape[-1]}")
        per_env = jax.vmap(partial(agent_action, rule=rule), in_axes=(0, 0, 0, 0, 0, None, None, None))
        fn = lambda t, m, a, h: per_env(t, m, a, h, jnp.arange(n_agents), n_agents, heading_gain, speed)  # noqa: E731
        return jax.vmap(fn)(obs.tokens, obs.token_mask, obs.action_mask, hidden)

    return act


def circle_act(heading_gain: float, speed: float, rule: KeepClear = CIRCLE):
    """The circle baseline; `heading_gain` is the heading model's rad of turn per rad of rudder per
    step and `speed` the agents' speed (m/s) from the speed law, both of the fitted coefficients
    file; `rule` its keep-clear caution. The hidden state must be HIDDEN_DIM wide (zeros at the
    episode start)."""
    return per_agent_act(_agent_action, "the circle baseline", heading_gain, speed, rule)


def heading_gain() -> float:
    """The agents' turn per rad of a held rudder per 30 s step (prop 30), from the coefficients file."""
    fitted = heading_models.to_params(heading_models.load())
    return float(heading_models.held_gain(fitted, TaskConfig.agent_prop, STEP_S))


def agent_speed() -> float:
    """The agents' speed (m/s) at their propeller speed, from the coefficients file's speed law."""
    law = heading_models.load()["speed"]
    return float(law["coef"] * TaskConfig.agent_prop + law["intercept"])


def random_act(obs, hidden, key):
    """The random baseline: a uniformly random allowed action for every agent."""
    logits = jnp.where(obs.action_mask, 0.0, -jnp.inf)
    return jax.random.categorical(key, logits).astype(jnp.int32), hidden


def _info_act(heading_gain: float, speed: float):
    """rl.info_planner's planner (imported here on use: it builds on this module)."""
    from rl.info_planner import info_act
    return info_act(heading_gain, speed)


BASELINES = {"circle": circle_act, "info": _info_act, "random": lambda heading_gain, speed: random_act}
HIDDEN_DIMS = {"circle": HIDDEN_DIM, "info": HIDDEN_DIM, "random": 1}  # info keeps the circle's memory


def scripted(name: str) -> Actor:
    """The baseline `name` as an Actor, with the fitted heading model's gain and the agents' speed."""
    return Actor(BASELINES[name](heading_gain(), agent_speed()), HIDDEN_DIMS[name], name, "all")
