"""Observation, action and global-state layouts shared by the task, the networks and eval.

Each agent sees a set of entity tokens, one per entity, in this order: itself, the other agents
(in index order, skipping itself), then the targets. The critic sees the true world as a set of
entity tokens too, agents then targets in index order, with the evaluated agent flagged. Token
counts follow the scenario (n_agents + n_targets), so one network serves every size.
"""
from __future__ import annotations

import jax
from flax import struct

# Rudder angles (rad) of the five discrete actions. From the last action index i only
# {i-1, i, i+1} are allowed (the action mask).
RUDDER_ACTIONS = (-0.24, -0.12, 0.0, 0.12, 0.24)
N_ACTIONS = len(RUDDER_ACTIONS)

# Entity types (one-hot in tokens).
SELF, AGENT, TARGET = 0, 1, 2
N_TYPES = 3

# Actor token features, in order:
#   0:3   relative position (km) of the entity, in the world frame, from this agent
#         (other agents: their communicated position, zero when missing; targets: this agent's
#         own tracker estimate)
#   3:6   one-hot entity type (SELF, AGENT, TARGET)
#   6     present flag (1 when the information exists this step, 0 when missing)
#   7:9   cos, sin of the entity's heading: self, its own; other agents, the heading they broadcast
#         with their position (0 when missing); targets 0
#   9:14  one-hot of this agent's last action (self token only, else 0)
#   14    depth (km, positive down) of the entity (self: own; targets: known depth; agents: comm)
#   15    this agent's rank among the agents assigned its target (i // n_targets: 0 for the first,
#         1 for the next, ...; self token only): the role that tells agents sharing one target apart
#   16:21 worst-case forecast clearance (km, capped at 0.2) to the nearest mate of each of the five
#         actions now, with the best continuation after it (rl.task.clearance, from this agent's memory
#         of its mates' broadcasts; self token only)
#   21:26 the same for the mates' likeliest motion
#   26:30 how uncertain this agent's own track of the entity is (targets only, 0 without a track):
#         the standard deviations (km) of its particle cloud along its major and minor axes at the
#         estimate's time, and cos, sin of twice the major axis' angle (an axis has no sign)
#         (rl.task.observations.spread_features; the least-squares tracker gives its fix's covariance)
#   30:32 the track's velocity (m/s, world frame: the particles' mean; targets only, 0 without a
#         track; the least-squares tracker takes its target to be still)
TOKEN_DIM = 32
CLEARANCE = slice(16, 26)  # the self token's clearance features, [worst-case x5, likeliest x5]
SPREAD = slice(26, 30)  # a target token's track spread: [major std km, minor std km, cos 2a, sin 2a]
TRACK_VELOCITY = slice(30, 32)  # a target token's track velocity, m/s
# Older layouts, by their feature count: 15 before the broadcast heading and the rank, 16 before the
# clearance, 26 before the track spread, 30 before the track velocity. Their checkpoints load with zero weights for the features
# added since (rl.learn.checkpoint.upgrade_actor_params), i.e. unchanged behaviour.
LEGACY_TOKEN_DIM = 15
OLDER_TOKEN_DIMS = (15, 16, 26, 30)

# Critic (global state) token features, in order:
#   0:3   true position (km)
#   3:6   true velocity (m/s)
#   6:8   cos, sin of heading
#   8:11  one-hot type (SELF marks the evaluated agent; AGENT for the others; TARGET)
#   11    tracking error of this target by the system (agent nearest to it), in units of 100 m,
#         clipped to 2 (targets only, else 0)
#   12    time left in the episode, as a fraction of the horizon
WORLD_TOKEN_DIM = 13


@struct.dataclass
class Observation:
    """Everything one environment step gives the learners. Agents on the leading axis."""

    tokens: jax.Array  # [A, E, TOKEN_DIM] float32, E = n_agents + n_targets
    token_mask: jax.Array  # [A, E] bool, True where the token carries information
    action_mask: jax.Array  # [A, N_ACTIONS] bool, True where the action is allowed
    world_tokens: jax.Array  # [A, E, WORLD_TOKEN_DIM] float32, the critic's input for each agent
