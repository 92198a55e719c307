"""An option for the circle baseline's first step (`KeepClear.first_in_order`, off by default): its
agents decide in index order, so each can predict the ones before it.

At the spawn an agent knows its mates' positions (their tokens) but not their headings (a heading
needs a second fix), so the keep-clear planner of eval.baselines can only take a mate to be anywhere
within its travel over the step (a disk); two agents that each flee the other's disk may then flee
into a third, or hold course while a mate crosses their bow (BENCHMARKS.md "Session 17"). But at the
spawn every agent sees the same positions and runs the same rule, so the rule is made predictable:
agent j's first action depends only on its own heading and those positions. Agent k then computes,
for every agent j before it and each of `HEADINGS` headings j may have, the path j takes, and keeps
clear of all of them; the agents after it keep clear of it in turn, and are disks to it. For
j = 0 .. k, with own paths sampled `SAMPLES` times over the step (constant-rate arcs, the surrogate's
motion):

    score(a; j, h) = min(closest approach of j's path (a, h) to each i < j's chosen paths (all its
                         headings), its clearance to each i > j's disk (distance - travel so far))
    j's action at h = the allowed a (the spawn's mask, the same for all) of the largest score

and agent k takes its own at its true heading. The orbit preference is left out of the first step:
it depends on the agent's own target estimate, which its mates cannot know. From the second step
the planner of eval.baselines takes over with the mates' chords, and because the first step was
predictable, the chord tells which action a mate took (`first_turns`): a mate whose heading at the
spawn was h flew its first chord at h plus half its turn, so of the actions a whose heading (the
chord less a's half turn) the rule gives a, a single one is the mate's, and the planner takes it
as a turning mate (within one notch of that turn next: the action mask; `KeepClear.read_first_turns`).
A mate this agent did not hear at the spawn is left out of every agent's prediction (its mates may
have heard it: their views differ only through lost links).

Measured (BENCHMARKS.md "Session 17"): over 1000 fresh 5v5 spawns' first three steps (surrogate) the
order cut the collisions from 5.5 to 3.9 % (seed 2) and 4.6 to 3.4 % (seed 11), the reading to 3.7
and 2.4 %; over whole episodes the later meetings took most of that back (300 surrogate episodes
7.3 -> 7.0 % with both), and on the eval's MJX episodes the order collided in 10 of 100 (8 of them
at the spawn), with the reading 13, against the disks' 10 (6 at the spawn), so the circle keeps the
planner's disks at the spawn.
"""
from __future__ import annotations

import jax.numpy as jnp

from eval.kinematics import STEP_S, arc
from rl import observations, spaces

HEADINGS = 16  # headings a mate may have, evenly spaced
SAMPLES = 6  # points of the step at which two paths are compared (as the planner)
SPAWN_ACTION = 2  # every agent's last action at the spawn (rl.task: amidships)


def _decide(pos, heard, queries, action_mask, heading_gain, speed):
    """Every agent's first action at each of its query headings ([A, Q] rad -> [A, Q] action
    indices), the agents at `pos` [A, 2] (m, any common frame; `heard` [A]: the ones known). Each
    agent's rule sees the others' paths only on the heading grid, as its mates do."""
    n_agents = pos.shape[0]
    turn = heading_gain * jnp.asarray(spaces.RUDDER_ACTIONS)  # [N] rad per step
    s = jnp.arange(1, SAMPLES + 1) / SAMPLES
    travel = speed * STEP_S * s  # [S] m
    grid = jnp.arange(HEADINGS) * (2 * jnp.pi / HEADINGS) - jnp.pi
    chosen, picks = [], []  # per agent before j: its path at each grid heading, [H, S, 2]
    for j in range(n_agents):  # static: the index order
        headings = jnp.concatenate([grid, queries[j]])  # [H + Q]
        paths = pos[j] + arc(headings[:, None, None], turn[:, None], s, speed)  # [H + Q, N, S, 2]
        score = jnp.full(paths.shape[:2], jnp.inf)
        if j > 0:
            before = jnp.stack(chosen)  # [j, H, S, 2]
            gap = jnp.linalg.norm(paths[:, :, None, None] - before[None, None], axis=-1).min(-1)
            score = jnp.minimum(score, jnp.where(heard[None, None, :j, None], gap, jnp.inf).min(axis=(-1, -2)))
        if j < n_agents - 1:
            disk = jnp.linalg.norm(paths[:, :, None] - pos[None, None, j + 1:, None], axis=-1) - travel
            score = jnp.minimum(score, jnp.where(heard[None, None, j + 1:, None], disk, jnp.inf).min(axis=(-1, -2)))
        pick = jnp.argmax(jnp.where(action_mask[None], score, -jnp.inf), axis=-1)  # ties: starboard
        chosen.append(paths[jnp.arange(HEADINGS), pick[:HEADINGS]])
        picks.append(pick[HEADINGS:])
    return jnp.stack(picks)


def _spawn_view(rel, seen, agent_index, n_agents):
    """Every agent's position (m, from this agent) and whether it is known, [A, 2] and [A], from
    the mates' relative positions [A-1, 2] in token order and their flags [A-1]."""
    slots = jnp.asarray(observations.others_index(n_agents))[agent_index]  # the mates' agent indices
    pos = jnp.zeros((n_agents, 2)).at[slots].set(rel)
    heard = jnp.zeros(n_agents, bool).at[slots].set(seen).at[agent_index].set(True)
    return pos, heard, slots


def first_action(tokens, mask, action_mask, agent_index, n_agents, heading_gain, speed):
    """The first action of agent `agent_index` (traced) from its spawn observation: tokens [E, D],
    mask [E], action_mask [N_ACTIONS]; `n_agents` static."""
    heading = jnp.arctan2(tokens[0, 8], tokens[0, 7])
    pos, heard, _ = _spawn_view(tokens[1:n_agents, 0:2] * 1000.0, mask[1:n_agents], agent_index, n_agents)
    picks = _decide(pos, heard, jnp.full((n_agents, 1), heading), action_mask, heading_gain, speed)
    return picks[agent_index, 0].astype(jnp.int32)


def first_turns(spawn_fix, own_spawn, chord, seen, agent_index, n_agents, heading_gain, speed):
    """At the second step: each mate's first action, read off its first chord. The mate's heading
    at the spawn is its chord less half its turn; the one action a whose heading (chord - a's half
    turn) the rule itself would have given a is taken, else none (-1). spawn_fix [A-1, 2] and
    own_spawn [2]: the mates' and this agent's spawn positions in one frame (m); chord [A-1] rad;
    seen [A-1]: the mates with both fixes. Returns [A-1] action indices or -1."""
    pos, heard, slots = _spawn_view(spawn_fix - own_spawn, seen, agent_index, n_agents)
    half = 0.5 * heading_gain * jnp.asarray(spaces.RUDDER_ACTIONS)  # [N]
    queries = jnp.zeros((n_agents, half.shape[0])).at[slots].set(chord[:, None] - half[None])
    spawn_mask = jnp.abs(jnp.arange(spaces.N_ACTIONS) - SPAWN_ACTION) <= 1  # every agent starts amidships
    picks = _decide(pos, heard, queries, spawn_mask, heading_gain, speed)[slots]  # [A-1, N]
    consistent = picks == jnp.arange(half.shape[0])[None]
    unique = consistent.sum(-1) == 1
    return jnp.where(seen & unique, jnp.argmax(consistent, -1), -1).astype(jnp.int32)
