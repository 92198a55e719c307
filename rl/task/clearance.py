"""Keep-clear forecasts: how close each action would bring an agent to its mates over the next steps.

One agent's view of its mates is a memory (`update_memory`): per mate the last received position
and heading (the fix), its turn over the step before the fix, the steps since the fix and a status.
From it `plan_clearance` simulates the agent's own arcs for every action now and every one-notch
change after it, and each mate's plausible arcs (`mate_forecast`: heading errors x rudder notches),
and gives the closest approach, worst over the mates' hypotheses and for their likeliest motion.
`action_clearance` reduces that to one pair of numbers per action (the best continuation).

Both the task (rl.task: the clearance features of each agent's observation, what it knows of its
mates) and the scripted planners (rl.baselines' circle, eval.shield) use these; the motion model is
the fitted surrogate's (constant-rate arcs at the speed law's speed, `heading_gain` rad of turn per
rad of rudder per step).
"""
from __future__ import annotations

import jax.numpy as jnp

from rl.task import spaces

HORIZON = 3  # task steps of look-ahead
SAMPLES = 6  # points per step at which the clearance is checked
HEADING_OFFSETS = (-0.8, -0.4, 0.0, 0.4, 0.8)  # rad: hypotheses about a mate's heading error
SPREAD_TURNING = 0.4  # rad: heading error of a mate fixed this step (the broadcast yaw is not the course it will fly)
SPREAD_COURSE = 0.8  # rad: of one dead-reckoned since its last fix (half the largest turn in a step)
MAX_AGE = 3  # steps: a mate not heard from for longer is forgotten
CONTINUATIONS = (-1, 0, 1)  # notches: the changes of action the mask allows after the first step
MATE_FIELDS = 6  # per mate: fix x, y (m), heading at the fix, turn, age (steps), status
# status: 0 unknown, 2 position and heading, 3 position, heading and turn (two consecutive fixes)


def wrap(angle):
    return jnp.arctan2(jnp.sin(angle), jnp.cos(angle))


def arc(heading, dpsi, s, speed, step_s):
    """Displacement after a fraction s of a step of `step_s` seconds turning by dpsi at constant
    rate at `speed` m/s (m, [..., 2])."""
    length = speed * step_s * s * jnp.sinc(dpsi * s / (2 * jnp.pi))
    mid = heading + 0.5 * dpsi * s
    return length[..., None] * jnp.stack([jnp.cos(mid), jnp.sin(mid)], -1)


def update_memory(mates, seen, obs_pos, obs_head, heading_gain):
    """The memory [M, MATE_FIELDS] one step later, given this step's fixes: `seen` [M] bool, the
    received positions `obs_pos` [M, 2] (m, in the frame of `mates`' fixes) and headings `obs_head`
    [M]. A mate fixed at two consecutive steps has a measured turn; one not heard from for more
    than `MAX_AGE` steps is forgotten."""
    fix, head, turn, age, status = mates[:, 0:2], mates[:, 2], mates[:, 3], mates[:, 4] + 1.0, mates[:, 5]
    known = (status > 0.5) & (age <= MAX_AGE)
    consecutive = known & (age < 1.5)  # also seen at the step before
    max_turn = heading_gain * max(spaces.RUDDER_ACTIONS)
    new_turn = jnp.where(consecutive, jnp.clip(wrap(obs_head - head), -max_turn, max_turn), 0.0)
    turn = jnp.where(seen, new_turn, turn)
    status = jnp.where(seen, jnp.where(consecutive, 3.0, 2.0), jnp.where(known, status, 0.0))
    head = jnp.where(seen, obs_head, head)
    fix = jnp.where(seen[:, None], obs_pos, fix)
    age = jnp.where(seen, 0.0, age)
    return jnp.concatenate([fix, head[:, None], turn[:, None], age[:, None], status[:, None]], axis=1)


def mate_forecast(mates, heading_gain, speed, step_s):
    """Each mate's position now (the fix's frame), its heading now, and which (heading offset,
    rudder notch) pairs of `HEADING_OFFSETS` x the five notches it may follow next ([M, 2], [M],
    [M, O, N_ACTIONS] bool). A mate fixed this step is within `SPREAD_TURNING` of its broadcast
    heading, and within a notch of its measured turn where it has one; a lost one is dead-reckoned
    straight on, within `SPREAD_COURSE`, and may have changed its turn."""
    fix, head, turn, age, status = mates[:, 0:2], mates[:, 2], mates[:, 3], mates[:, 4], mates[:, 5]
    pos = fix + arc(head, jnp.zeros_like(turn), age, speed, step_s)
    rudder = jnp.asarray(spaces.RUDDER_ACTIONS)
    notch = jnp.argmin(jnp.abs(turn[:, None] / heading_gain - rudder[None, :]), axis=1)
    near = jnp.abs(jnp.arange(rudder.shape[0])[None, :] - notch[:, None]) <= 1
    fresh = age < 0.5
    turning = (status > 2.5) & fresh
    notches = jnp.where(turning[:, None], near, True)  # [M, N_ACTIONS]
    spread = jnp.where(fresh, SPREAD_TURNING, SPREAD_COURSE)
    offsets = jnp.abs(jnp.asarray(HEADING_OFFSETS))[None, :] <= spread[:, None]  # [M, O]
    plausible = offsets[:, :, None] & notches[:, None, :]
    return pos, head, plausible & (status > 1.5)[:, None, None]


def plan_clearance(heading, mates, heading_gain, speed, step_s):
    """([N_ACTIONS, 3], [N_ACTIONS, 3]) smallest predicted distance to any known mate over the
    look-ahead when taking action a0 now and a1 = a0 + `CONTINUATIONS`[j] (held) afterwards, the
    worst over each mate's plausible headings and rudders (inf where no mate is known), and the same
    for each mate's likeliest motion; an a1 out of range repeats the nearest valid one. Only the
    continuations the action mask allows are scored: 15 plans, not all 25.
    `mates` holds fixes relative to the agent now."""
    pos, head, plausible = mate_forecast(mates, heading_gain, speed, step_s)
    rudder = jnp.asarray(spaces.RUDDER_ACTIONS)
    n = rudder.shape[0]
    a0, a1 = jnp.meshgrid(jnp.arange(n), jnp.arange(n), indexing="ij")
    s = jnp.arange(1, SAMPLES + 1) / SAMPLES  # [S]
    t = (jnp.arange(HORIZON)[:, None] + s[None, :]).reshape(-1)  # [K*S] in steps
    h0 = head[:, None, None, None] + jnp.asarray(HEADING_OFFSETS)[None, :, None, None]
    turns = heading_gain * rudder[None, None, :, None]
    mate_pts = pos[:, None, None, None, :] + arc(h0, turns, t, speed, step_s)  # [M, O, n, KS, 2]
    own, psi, pts = jnp.zeros(a0.shape + (2,)), jnp.broadcast_to(heading, a0.shape), []
    for k in range(HORIZON):
        dpsi = heading_gain * rudder[a0 if k == 0 else a1]  # [n, n]
        points = own[..., None, :] + arc(psi[..., None], dpsi[..., None], s, speed, step_s)  # [n, n, S, 2]
        pts.append(points)
        own, psi = points[..., -1, :], psi + dpsi
    own_pts = jnp.concatenate(pts, axis=-2)  # [n, n, K*S, 2]
    own_pts = own_pts[jnp.arange(n)[:, None], continuations(n)[0]]  # [n, 3, K*S, 2]
    gap = jnp.linalg.norm(own_pts[:, :, None, None, None] - mate_pts[None, None], axis=-1).min(-1)
    clear = jnp.where(plausible[None, None], gap, jnp.inf).min(axis=(-1, -2, -3))
    # the likeliest motion: the estimated heading, and the estimated turn (else straight on)
    status = mates[:, 5]
    notch = jnp.argmin(jnp.abs(mates[:, 3:4] / heading_gain - rudder[None, :]), axis=1)
    likely = gap[:, :, jnp.arange(gap.shape[2]), len(HEADING_OFFSETS) // 2, notch]  # [n, 3, M]
    likely = jnp.where((status > 1.5)[None, None], likely, jnp.inf).min(-1)
    return clear, likely


def continuations(n: int):
    """([n, 3] int: the action after a0, a0 + `CONTINUATIONS`, clipped to 0..n-1; [n, 3] bool: not
    clipped), the one-notch changes the action mask allows."""
    a1 = jnp.arange(n)[:, None] + jnp.asarray(CONTINUATIONS)[None, :]
    return jnp.clip(a1, 0, n - 1), (a1 >= 0) & (a1 < n)


def action_clearance(heading, mates, heading_gain, speed, step_s, cap=1e4):
    """(worst [N_ACTIONS], likeliest [N_ACTIONS]) clearance (m, at most `cap`) of each action now,
    with the best of the continuations the action mask then allows (one notch either way)."""
    worst, likely = plan_clearance(heading, mates, heading_gain, speed, step_s)  # [a0, continuation]
    _, valid = continuations(spaces.N_ACTIONS)
    best = lambda c: jnp.minimum(jnp.where(valid, c, -jnp.inf).max(axis=1), cap)  # noqa: E731
    return best(worst), best(likely)
