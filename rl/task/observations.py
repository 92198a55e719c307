"""Builds the actor tokens, action mask and critic (world) tokens of `rl.task.spaces` from task arrays.

Pure functions of arrays (no task state), so the layout is written once and can be tested alone.
"""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from rl.task import spaces

KM = 1e-3
# m: the clearance features stop here (well above every keep-clear margin, so nothing is lost)
CLEARANCE_CAP = 200.0
# m: a track's spread features stop here (a cloud this wide is a ring: no track to speak of)
SPREAD_CAP = 500.0


def others_index(n_agents: int) -> np.ndarray:
    """[A, A-1]: agent i's view lists the other agents in index order, skipping itself."""
    idx = np.arange(n_agents - 1)
    rows = [np.where(idx < i, idx, idx + 1) for i in range(n_agents)]
    return np.stack(rows).reshape(n_agents, n_agents - 1)


def assigned_target(agent_index, n_targets: int):
    """The target agent i is assigned to: i mod T (the 'assigned' view, the circle baseline)."""
    return agent_index % n_targets


def visible_targets(n_agents: int, n_targets: int) -> np.ndarray:
    """[A, T] bool of the 'assigned' target view: agent i sees its assigned target, and target j is
    seen by agent j mod A, so every agent has a target and every target an agent (3v3: the
    diagonal; 3v1: everyone sees the one target)."""
    i, j = np.arange(n_agents)[:, None], np.arange(n_targets)[None, :]
    return (assigned_target(i, n_targets) == j) | (j % n_agents == i)


def action_mask(last_action):
    """[A, N_ACTIONS]: from the last index i only i-1, i, i+1 are allowed."""
    return jnp.abs(jnp.arange(spaces.N_ACTIONS)[None, :] - last_action[:, None]) <= 1


def team_rank(n_agents: int, n_targets: int) -> np.ndarray:
    """[A]: agent i's rank among the agents assigned its target (targets are i mod T): i // T."""
    return np.arange(n_agents) // n_targets


def spread_features(cov):
    """A track's covariance [..., 3] ([var_x, var_y, cov_xy], m^2) as the token's spread features
    [..., 4]: the standard deviations (km) along its major and minor axes, at most SPREAD_CAP, and
    cos, sin of twice the major axis' angle (an axis and its opposite are one)."""
    a, c, b = cov[..., 0], cov[..., 1], cov[..., 2]
    half, mid = 0.5 * (a - c), 0.5 * (a + c)
    root = jnp.sqrt(half * half + b * b)
    major = jnp.sqrt(jnp.maximum(mid + root, 0.0))
    minor = jnp.sqrt(jnp.maximum(mid - root, 0.0))
    safe = jnp.maximum(root, 1e-6)  # a round cloud has no axis: angle 0
    cos2, sin2 = jnp.where(root > 1e-6, half / safe, 1.0), jnp.where(root > 1e-6, b / safe, 0.0)
    return jnp.stack([jnp.minimum(major, SPREAD_CAP) * KM, jnp.minimum(minor, SPREAD_CAP) * KM, cos2, sin2], -1)


def spread_covariance(features):
    """The covariance [..., 2, 2] (m^2) that `spread_features` [..., 4] encodes (capped axes)."""
    major, minor = features[..., 0] / KM, features[..., 1] / KM
    cos2, sin2 = features[..., 2], features[..., 3]
    mid, half = 0.5 * (major**2 + minor**2), 0.5 * (major**2 - minor**2)
    a, c, b = mid + half * cos2, mid - half * cos2, half * sin2
    return jnp.stack([jnp.stack([a, b], -1), jnp.stack([b, c], -1)], -2)


def actor_tokens(own_pos, heading, last_action, comm_pos, comm_heading, comm_ok, est, est_ok, target_z,
                 clear, est_track):
    """own_pos [A,3], heading [A], last_action [A], comm_pos [A,A,3] and comm_heading [A,A] (position
    and heading of k as received by i), comm_ok [A,A], est [A,T,3], est_ok [A,T], target_z [T],
    clear [A,2,N_ACTIONS] (m: worst-case and likeliest clearance of each action, rl.task.clearance),
    est_track [A,T,5] (each track's covariance, m^2, and velocity, m/s) -> tokens [A,E,D], mask [A,E]."""
    n_agents, n_targets = est_ok.shape
    d = spaces.TOKEN_DIM
    eye = jnp.eye(spaces.N_TYPES)

    self_tok = jnp.zeros((n_agents, 1, d))
    self_tok = self_tok.at[:, 0, 3:6].set(eye[spaces.SELF])
    self_tok = self_tok.at[:, 0, 6].set(1.0)
    self_tok = self_tok.at[:, 0, 7].set(jnp.cos(heading))
    self_tok = self_tok.at[:, 0, 8].set(jnp.sin(heading))
    self_tok = self_tok.at[:, 0, 9:14].set(jnp.eye(spaces.N_ACTIONS)[last_action])
    self_tok = self_tok.at[:, 0, 14].set(-own_pos[:, 2] * KM)
    self_tok = self_tok.at[:, 0, 15].set(team_rank(n_agents, n_targets).astype(np.float32))
    self_tok = self_tok.at[:, 0, spaces.CLEARANCE].set(
        jnp.minimum(clear, CLEARANCE_CAP).reshape(n_agents, -1) * KM)

    oth = others_index(n_agents)
    rows = np.arange(n_agents)[:, None]
    o_pos, o_ok = comm_pos[rows, oth], comm_ok[rows, oth]  # [A, A-1, 3], [A, A-1]
    o_head = comm_heading[rows, oth]
    o_rel = jnp.where(o_ok[..., None], (o_pos - own_pos[:, None, :]) * KM, 0.0)
    agent_tok = jnp.zeros((n_agents, n_agents - 1, d))
    agent_tok = agent_tok.at[..., 0:3].set(o_rel)
    agent_tok = agent_tok.at[..., 3:6].set(eye[spaces.AGENT])
    agent_tok = agent_tok.at[..., 6].set(o_ok.astype(jnp.float32))
    agent_tok = agent_tok.at[..., 7].set(jnp.where(o_ok, jnp.cos(o_head), 0.0))
    agent_tok = agent_tok.at[..., 8].set(jnp.where(o_ok, jnp.sin(o_head), 0.0))
    agent_tok = agent_tok.at[..., 14].set(jnp.where(o_ok, -o_pos[..., 2] * KM, 0.0))

    t_rel = jnp.where(est_ok[..., None], (est - own_pos[:, None, :]) * KM, 0.0)
    target_tok = jnp.zeros((n_agents, n_targets, d))
    target_tok = target_tok.at[..., 0:3].set(t_rel)
    target_tok = target_tok.at[..., 3:6].set(eye[spaces.TARGET])
    target_tok = target_tok.at[..., 6].set(est_ok.astype(jnp.float32))
    # The targets' depth is known to the agents even before there is a track.
    target_tok = target_tok.at[..., 14].set(jnp.broadcast_to(-target_z * KM, (n_agents, n_targets)))
    target_tok = target_tok.at[..., spaces.SPREAD].set(
        jnp.where(est_ok[..., None], spread_features(est_track[..., :3]), 0.0))
    target_tok = target_tok.at[..., spaces.TRACK_VELOCITY].set(jnp.where(est_ok[..., None], est_track[..., 3:5], 0.0))

    tokens = jnp.concatenate([self_tok, agent_tok, target_tok], axis=1).astype(jnp.float32)
    mask = jnp.concatenate([jnp.ones((n_agents, 1), bool), o_ok, est_ok], axis=1)
    return tokens, mask


def world_tokens(pos, vel, heading, n_agents, system_error, time_left):
    """True state of every entity (agents then targets) for the critic of each agent.
    pos/vel [V,3], heading [V], system_error [T] m, time_left [] in [0, 1] -> [A, V, WORLD_TOKEN_DIM]."""
    n = pos.shape[0]
    eye = jnp.eye(spaces.N_TYPES)
    base = jnp.zeros((n, spaces.WORLD_TOKEN_DIM))
    base = base.at[:, 0:3].set(pos * KM)
    base = base.at[:, 3:6].set(vel)
    base = base.at[:, 6].set(jnp.cos(heading))
    base = base.at[:, 7].set(jnp.sin(heading))
    is_agent = jnp.arange(n) < n_agents
    base = base.at[:, 8:11].set(jnp.where(is_agent[:, None], eye[spaces.AGENT], eye[spaces.TARGET]))
    err = jnp.concatenate([jnp.zeros(n_agents), jnp.minimum(system_error / 100.0, 2.0)])
    base = base.at[:, 11].set(err)
    base = base.at[:, 12].set(time_left)
    per_agent = jnp.broadcast_to(base, (n_agents,) + base.shape)
    diag = jnp.arange(n_agents)
    return per_agent.at[diag, diag, 8:11].set(eye[spaces.SELF]).astype(jnp.float32)
