"""Non-learned policies with the `act_fn(obs, hidden, key) -> (action, hidden)` form of rl.evaluate.

`circle`: each agent circles its current estimate of its target (target i mod n_targets, else the
nearest one it has a track of) counter-clockwise at a fixed radius, and keeps clear of teammates.
It reads only the agent's own observation tokens and its memory (the hidden state), so it runs
unchanged in both worlds. Every step:

1. Orbit: the heading that circles the target (tangent, corrected towards the orbit radius, which
   grows by `ORBIT_SPACING` for each further agent assigned the same target) gives
   the preferred rudder through the fitted heading model (turn = `heading_gain` * rudder per
   step), the nearest one the action mask allows. Without teammates this is the whole rule.
2. Memory (`update_mates`): per mate, the last received relative position (the fix), the
   direction of its chord between its last two fixes, its turn per step (from two chords) and the
   steps since the fix. The agent's own displacement over a step is the arc between its heading
   before and after, so a fix stays put while the agent moves; a mate whose link is lost is
   dead-reckoned straight on from its last fix (`mate_forecast`) and forgotten after `MAX_AGE`.
3. Forecast of each mate over the look-ahead (`mate_forecast`): it starts from its estimated
   position and heading and holds one rudder notch. Which (heading error, notch) hypotheses count:
   within one notch of its measured turn and `SPREAD_TURNING` of its heading when the turn is known
   and fresh; any notch within `SPREAD_COURSE` of its chord otherwise. A mate seen only once (the
   spawn, a reacquired link) has no course: it holds a notch on any of `ONCE_HEADINGS` headings,
   and counts as a risk, not a bound.
4. Keep clear (`plan_clearance`, `keep_clear_action`): for each action the mask allows now and
   each one-notch change after it (all the mask allows), held for the rest of `HORIZON` steps, the
   agent's own arc is simulated with the heading model; the closest approach to any mate with a
   course, worst over its hypotheses, is that plan's clearance (also kept: the clearance for each
   mate's likeliest motion: its estimated heading and turn). The agent takes the allowed action nearest to
   the preferred one that has a plan clearing every such mate by `MARGIN` in the worst case;
   failing that, by `MARGIN` for the likeliest motions; failing that, the action with the largest
   likeliest clearance; within each tier the once-seen mates' risk (how deep their hypotheses come
   inside `RISK_DIST`) outweighs the preference. Planning in notches means a turn the mask cannot
   undo in time is not started, and full rudder (an ~18 m circle) is held only while it is the
   preferred or the safest choice. Ties go to the lower notch (starboard), and at the spawn a mate
   nearly dead ahead turns the agent to starboard, so two agents meeting head-on turn to the same
   side of their own courses and pass apart.

The other baseline, `random`, takes a uniformly random allowed action. `BASELINES[name]` builds the
act function from the heading gain and the agents' speed; `HIDDEN_DIMS[name]` is the hidden size it needs (zeros at the
start of an episode).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from rl import observations, spaces
from rl.evaluate import random_act
from rl.task import TaskConfig

# m. The tightest turn is ~18 m (0.24 rad held at 1 m/s, surrogate), but the rudder moves one notch
# (0.12 rad) per 30 s step, so a tight orbit only oscillates: set to 30 m the baseline holds ~60 m
# and tracks no better (1v1slow, surrogate, 8 episodes: 15.75 m against 15.08 m at 80 m).
ORBIT_RADIUS = 80.0
# m: agents that share a target (n agents vs fewer targets) orbit it on concentric circles this far
# apart, the k-th of them at ORBIT_RADIUS + k * ORBIT_SPACING, so they never share one orbit and meet
# on it (3v1 in MJX: 24% of episodes collided on one orbit, BENCHMARKS.md)
ORBIT_SPACING = 40.0
CORRECTION_GAIN = 1.5  # radians of heading correction per orbit radius of distance error
STEP_S = TaskConfig.step_s  # s per task step
HORIZON = 3  # task steps of look-ahead
SAMPLES = 6  # points per step at which the clearance is checked
MARGIN = 25.0  # m: the clearance a plan must keep to every mate
HEADING_OFFSETS = (-0.8, -0.4, 0.0, 0.4, 0.8)  # rad: hypotheses about a mate's heading error
SPREAD_TURNING = 0.4  # rad: heading error of a mate whose turn is known
SPREAD_COURSE = 0.8  # rad: of one whose turn is not (half the largest turn in a step)
# A mate seen once (the spawn, a reacquired link) has a position but no course: it is taken to
# hold one notch on any of ONCE_HEADINGS headings, and a plan's risk from it is the mean over those
# hypotheses of how far inside RISK_DIST they come within RISK_STEPS steps (0 clear, 1 contact),
# summed over such mates; RISK_WEIGHT per unit of risk outweighs any rank. This replaced "anywhere
# within its travel" (a disk), under which every mate near a spawn blocked every plan and agents
# fled the mates' start points into each other (1000 fresh 5v5 spawns, seed 7, surrogate, first 6
# steps: P(coll) 7.3 % with the disk, 4.7 % with the risk; BENCHMARKS.md "Session 10").
ONCE_HEADINGS = 16
RISK_DIST = 30.0  # m
RISK_STEPS = 2
RISK_WEIGHT = 1000.0
# At the spawn an agent with a mate nearly dead ahead (within HEAD_ON_BEARING of its bow, closer
# than HEAD_ON_DIST) turns one notch to starboard, as both vessels do head-on at sea: each sees the
# other ahead, so both turn and pass port to port, where planning alone may turn one each way
# (5v5 spawns as above: 4.7 -> 3.7 %).
HEAD_ON_DIST = 70.0  # m
HEAD_ON_BEARING = 0.3  # rad
MAX_AGE = 3  # steps: a mate not heard from for longer is forgotten
MAX_AGENTS = 16  # the hidden state has room for this many agents
MATE_FIELDS = 6  # per mate: fix x, y (m, from the agent now), chord direction, turn, age, status
HIDDEN_DIM = 2 + MATE_FIELDS * (MAX_AGENTS - 1)  # previous heading, steps flown, mates


def _wrap(angle):
    return jnp.arctan2(jnp.sin(angle), jnp.cos(angle))


def arc(heading, dpsi, s, speed):
    """Displacement after a fraction s of a step turning by dpsi at constant rate at `speed` m/s
    (m, [..., 2])."""
    length = speed * STEP_S * s * jnp.sinc(dpsi * s / (2 * jnp.pi))
    mid = heading + 0.5 * dpsi * s
    return length[..., None] * jnp.stack([jnp.cos(mid), jnp.sin(mid)], -1)


def _preferred_action(tokens, mask, action_mask, agent_index, n_agents, heading_gain):
    """The orbit rule's action: the allowed rudder nearest to the one that turns onto the orbit."""
    heading = jnp.arctan2(tokens[0, 8], tokens[0, 7])
    rel = tokens[:, 0:2] * 1000.0  # km -> m
    dist = jnp.linalg.norm(rel, axis=-1)
    n_targets = tokens.shape[0] - n_agents
    is_target = jnp.arange(tokens.shape[0]) >= n_agents
    has_track = is_target & mask
    assigned = n_agents + observations.assigned_target(agent_index, n_targets)
    nearest = jnp.argmin(jnp.where(has_track, dist, jnp.inf))
    goal = jnp.where(mask[assigned], assigned, nearest)
    bearing = jnp.arctan2(rel[goal, 1], rel[goal, 0])
    radius = ORBIT_RADIUS + ORBIT_SPACING * (agent_index // n_targets)  # its rank among the target's agents
    correction = jnp.clip(CORRECTION_GAIN * (dist[goal] - radius) / radius, -1.4, 1.4)
    desired = bearing - jnp.pi / 2 + correction
    desired = jnp.where(jnp.any(has_track), desired, heading)  # no track yet: hold course
    rudder = _wrap(desired - heading) / heading_gain
    cost = jnp.abs(jnp.asarray(spaces.RUDDER_ACTIONS) - rudder)  # the mask keeps it to last +- 1
    return jnp.argmin(jnp.where(action_mask, cost, jnp.inf)).astype(jnp.int32)


def update_mates(tokens, mask, hidden, n_agents, heading_gain, speed):
    """The mates' memory after this step's observation, [M, MATE_FIELDS] (M = n_agents - 1): the
    last fix (m, relative to the agent now), the direction of the mate's last chord between two
    fixes (rad), its turn per step (rad), the steps since the fix, and a status: 0 unknown,
    1 position, 2 position and course, 3 position, course and turn."""
    m = n_agents - 1
    heading = jnp.arctan2(tokens[0, 8], tokens[0, 7])
    started = hidden[1] > 0.5
    moved = jnp.where(started, arc(hidden[0], _wrap(heading - hidden[0]), jnp.float32(1.0), speed), 0.0)
    mates = hidden[2:2 + MATE_FIELDS * m].reshape(m, MATE_FIELDS)
    fix, chord, turn, age, status = mates[:, 0:2] - moved, mates[:, 2], mates[:, 3], mates[:, 4] + 1.0, mates[:, 5]
    known = (status > 0.5) & (age <= MAX_AGE)
    seen = mask[1:n_agents]
    obs = tokens[1:n_agents, 0:2] * 1000.0
    step = obs - fix
    new_chord = jnp.arctan2(step[:, 1], step[:, 0])
    consecutive = (status > 1.5) & (age < 1.5)
    max_turn = heading_gain * max(spaces.RUDDER_ACTIONS)
    new_turn = jnp.where(consecutive, jnp.clip(_wrap(new_chord - chord), -max_turn, max_turn), 0.0)
    new_status = jnp.where(known, jnp.where(consecutive, 3.0, 2.0), 1.0)
    chord = jnp.where(seen & known, new_chord, chord)
    turn = jnp.where(seen, new_turn, turn)
    status = jnp.where(seen, new_status, jnp.where(known, status, 0.0))
    fix = jnp.where(seen[:, None], obs, fix)
    age = jnp.where(seen, 0.0, age)
    return jnp.concatenate([fix, chord[:, None], turn[:, None], age[:, None], status[:, None]], axis=1)


def _pack(heading, mates, steps):
    mates = mates.reshape(-1)
    head = jnp.stack([heading, jnp.asarray(steps, jnp.float32)])
    return jnp.concatenate([head, mates, jnp.zeros(HIDDEN_DIM - 2 - mates.shape[0])])


def mate_forecast(mates, heading_gain, speed):
    """Each mate's position now (relative to the agent), its heading now, and which (heading
    offset, rudder notch) pairs of `HEADING_OFFSETS` x the five notches it may follow next
    ([M, 2], [M], [M, O, N_ACTIONS] bool). A mate whose turn was measured at this step's fix keeps
    within a notch of it and within `SPREAD_TURNING` of the heading that turn implies; any other
    may turn any way from within `SPREAD_COURSE` of its course (a lost one is dead-reckoned
    straight on); a mate seen once is a risk instead (`plan_clearance`)."""
    fix, chord, turn, age, status = mates[:, 0:2], mates[:, 2], mates[:, 3], mates[:, 4], mates[:, 5]
    course = chord + 0.5 * turn  # heading at the fix
    pos = jnp.where(status[:, None] > 1.5, fix + arc(course, jnp.zeros_like(turn), age, speed), fix)
    head = course
    rudder = jnp.asarray(spaces.RUDDER_ACTIONS)
    notch = jnp.argmin(jnp.abs(turn[:, None] / heading_gain - rudder[None, :]), axis=1)
    near = jnp.abs(jnp.arange(rudder.shape[0])[None, :] - notch[:, None]) <= 1
    offsets = jnp.abs(jnp.asarray(HEADING_OFFSETS))
    turning = ((status > 2.5) & (age < 0.5))[:, None, None]  # a lost mate may have changed its turn
    any_notch = jnp.ones_like(near)
    plausible = jnp.where(turning, near[:, None, :] & (offsets[None, :, None] <= SPREAD_TURNING),
                          any_notch[:, None, :] & (offsets[None, :, None] <= SPREAD_COURSE))
    return pos, head, plausible & (status > 1.5)[:, None, None]


def plan_clearance(heading, mates, heading_gain, speed, steps_flown):
    """For taking action a0 now and a1 (held) afterwards ([N_ACTIONS, N_ACTIONS] each): the
    smallest predicted distance to any mate with a course over the look-ahead, the worst over its
    plausible headings and rudders; the same for each one's likeliest motion (inf where there is
    none); and the risk from the mates seen once (see RISK_DIST)."""
    pos, head, plausible = mate_forecast(mates, heading_gain, speed)
    rudder = jnp.asarray(spaces.RUDDER_ACTIONS)
    n = rudder.shape[0]
    notch = jnp.arange(n)
    a0, a1 = jnp.meshgrid(notch, notch, indexing="ij")
    s = jnp.arange(1, SAMPLES + 1) / SAMPLES  # [S]
    t = (jnp.arange(HORIZON)[:, None] + s[None, :]).reshape(-1)  # [K*S] in steps
    own, psi, pts = jnp.zeros(a0.shape + (2,)), jnp.broadcast_to(heading, a0.shape), []
    for k in range(HORIZON):
        dpsi = heading_gain * rudder[a0 if k == 0 else a1]  # [n, n]
        points = own[..., None, :] + arc(psi[..., None], dpsi[..., None], s, speed)  # [n, n, S, 2]
        pts.append(points)
        own, psi = points[..., -1, :], psi + dpsi
    own_pts = jnp.concatenate(pts, axis=-2)  # [n, n, K*S, 2]

    h0 = head[:, None, None, None] + jnp.asarray(HEADING_OFFSETS)[None, :, None, None]
    mate_pts = pos[:, None, None, None, :] + arc(h0, heading_gain * rudder[None, None, :, None], t, speed)  # [M, O, N, KS, 2]
    gap = jnp.linalg.norm(own_pts[:, :, None, None, None] - mate_pts[None, None], axis=-1).min(-1)
    clear = jnp.where(plausible[None, None], gap, jnp.inf).min(axis=(-1, -2, -3))
    status = mates[:, 5]
    # the likeliest motion: the estimated heading, and the estimated turn (else straight on)
    turn_notch = jnp.argmin(jnp.abs(mates[:, 3:4] / heading_gain - rudder[None, :]), axis=1)
    likely = gap[:, :, jnp.arange(gap.shape[2]), len(HEADING_OFFSETS) // 2, turn_notch]  # [n, n, M]
    likely = jnp.where((status > 1.5)[None, None], likely, jnp.inf).min(-1)

    once = (status > 0.5) & (status < 1.5)
    window = SAMPLES * RISK_STEPS
    theta = 2 * jnp.pi * jnp.arange(ONCE_HEADINGS) / ONCE_HEADINGS
    once_pts = pos[:, None, None, None, :] + arc(theta[None, :, None, None], heading_gain * rudder[None, None, :, None],
                                                 t[:window], speed)  # [M, H, N, W, 2]
    once_gap = jnp.linalg.norm(own_pts[:, :, None, None, None, :window] - once_pts[None, None], axis=-1).min(-1)
    held = jnp.where(steps_flown < 0.5, jnp.abs(notch - n // 2) <= 1, True)  # every rudder starts amidships
    depth = jnp.where(held, jnp.clip((RISK_DIST - once_gap) / RISK_DIST, 0.0, 1.0), 0.0)  # [n, n, M, H, N]
    risk = jnp.where(once[None, None], depth.sum((-1, -2)) / (held.sum() * ONCE_HEADINGS), 0.0).sum(-1)
    return clear, likely, risk


def keep_clear_action(rank, tokens, mask, action_mask, hidden, n_agents, heading_gain, speed):
    """The keep-clear choice of one agent (steps 2-4 above) and its new memory. Each plan (a0 now,
    a1 after) is tiered: clearing every mate with a course by `MARGIN` in the worst case; else by
    `MARGIN` for their likeliest motions; else neither (the larger likeliest clearance the better);
    within a tier the mates seen once add their risk. Each allowed a0 takes its best continuation,
    plus its `rank` ([N_ACTIONS], each below 10; the lowest wins, ties to the larger worst-case
    clearance). At the spawn, a mate nearly dead ahead turns the agent to starboard (HEAD_ON_*).
    Shared by the circle baseline (rank: notches from its orbit action) and eval.shield (rank: the
    order of a learned policy's logits)."""
    heading = jnp.arctan2(tokens[0, 8], tokens[0, 7])
    mates = update_mates(tokens, mask, hidden, n_agents, heading_gain, speed)
    steps_flown = hidden[1]
    worst, likely, risk = plan_clearance(heading, mates, heading_gain, speed, steps_flown)  # [a0, a1]
    idx = jnp.arange(spaces.N_ACTIONS)
    reachable = jnp.abs(idx[:, None] - idx[None, :]) <= 1
    worst, likely = jnp.minimum(worst, 1e4), jnp.minimum(likely, 1e4)
    # with neither clearance kept, the likeliest clearance alone decides (a rank, below 10, is
    # worth under a centimetre of it)
    plan_cost = (jnp.where(worst >= MARGIN, 0.0, jnp.where(likely >= MARGIN, 1e5, 2e5 - 1e3 * likely))
                 + RISK_WEIGHT * risk - 1e-6 * worst)
    cost = jnp.where(reachable, plan_cost, jnp.inf).min(axis=1) + rank  # best continuation of each a0
    rel = mates[:, 0:2]
    bearing = _wrap(jnp.arctan2(rel[:, 1], rel[:, 0]) - heading)
    ahead = ((mates[:, 5] > 0.5) & (jnp.linalg.norm(rel, axis=-1) < HEAD_ON_DIST)
             & (jnp.abs(bearing) < HEAD_ON_BEARING))
    starboard = spaces.N_ACTIONS // 2 - 1  # one notch to starboard of amidships
    cost = jnp.where(jnp.any(ahead) & (steps_flown < 0.5), jnp.where(idx == starboard, -jnp.inf, cost), cost)
    action = jnp.argmin(jnp.where(action_mask, cost, jnp.inf)).astype(jnp.int32)
    return action, _pack(heading, mates, steps_flown + 1.0)


def _agent_action(tokens, mask, action_mask, hidden, agent_index, n_agents, heading_gain, speed):
    """One agent: tokens [E, D], mask [E], action_mask [N_ACTIONS], hidden [HIDDEN_DIM] ->
    (action index, new hidden)."""
    preferred = _preferred_action(tokens, mask, action_mask, agent_index, n_agents, heading_gain)
    if n_agents == 1:
        heading = jnp.arctan2(tokens[0, 8], tokens[0, 7])
        return preferred, hidden.at[0].set(heading).at[1].set(1.0)
    deviation = jnp.abs(jnp.arange(spaces.N_ACTIONS) - preferred).astype(jnp.float32)
    return keep_clear_action(deviation, tokens, mask, action_mask, hidden, n_agents, heading_gain, speed)


def check_team_size(n_agents: int, who: str) -> None:
    """The planner's memory (the hidden state) has room for MAX_AGENTS agents."""
    if n_agents > MAX_AGENTS:
        raise ValueError(f"{who} remembers at most {MAX_AGENTS} agents, got {n_agents}")


def circle_act(heading_gain: float, speed: float):
    """The circle baseline; `heading_gain` is the heading model's rad of turn per rad of rudder per
    step and `speed` the agents' speed (m/s) from the speed law, both of the fitted coefficients
    file. The hidden state must be HIDDEN_DIM wide (zeros at the episode start)."""

    def act(obs, hidden, key):
        del key
        n_agents = obs.tokens.shape[-3]
        check_team_size(n_agents, "the circle baseline")
        if hidden.shape[-1] != HIDDEN_DIM:
            raise ValueError(f"the circle baseline needs a hidden state of {HIDDEN_DIM}, got {hidden.shape[-1]}")
        per_env = jax.vmap(_agent_action, in_axes=(0, 0, 0, 0, 0, None, None, None))
        fn = lambda t, m, a, h: per_env(t, m, a, h, jnp.arange(n_agents), n_agents, heading_gain, speed)  # noqa: E731
        return jax.vmap(fn)(obs.tokens, obs.token_mask, obs.action_mask, hidden)

    return act


BASELINES = {"circle": circle_act, "random": lambda heading_gain, speed: random_act}
HIDDEN_DIMS = {"circle": HIDDEN_DIM, "random": 1}
