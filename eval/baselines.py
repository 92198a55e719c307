"""Non-learned policies with the `act_fn(obs, hidden, key) -> (action, hidden)` form of rl.evaluate.

`circle`: each agent circles its current estimate of its target (target i mod n_targets, else the
nearest one it has a track of) counter-clockwise at a fixed radius, and turns away from any
teammate closer than a keep-clear distance. It reads only the agent's own observation tokens, so it
runs unchanged in both worlds. The rudder for a heading change comes from the fitted heading model.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from rl import spaces
from rl.evaluate import random_act

ORBIT_RADIUS = 80.0  # m: just above the tightest turn (about 73 m at 0.24 rad and 1 m/s)
KEEP_CLEAR = 40.0  # m: turn away from a teammate closer than this
CORRECTION_GAIN = 1.5  # radians of heading correction per orbit radius of distance error


def _agent_action(tokens, mask, action_mask, agent_index, n_agents, heading_gain):
    """One agent: tokens [E, D], mask [E], action_mask [N_ACTIONS] -> action index."""
    heading = jnp.arctan2(tokens[0, 8], tokens[0, 7])
    rel = tokens[:, 0:2] * 1000.0  # km -> m
    dist = jnp.linalg.norm(rel, axis=-1)
    n_targets = tokens.shape[0] - n_agents
    is_target = jnp.arange(tokens.shape[0]) >= n_agents
    has_track = is_target & mask
    assigned = n_agents + agent_index % n_targets
    nearest = jnp.argmin(jnp.where(has_track, dist, jnp.inf))
    goal = jnp.where(mask[assigned], assigned, nearest)
    bearing = jnp.arctan2(rel[goal, 1], rel[goal, 0])
    correction = jnp.clip(CORRECTION_GAIN * (dist[goal] - ORBIT_RADIUS) / ORBIT_RADIUS, -1.4, 1.4)
    desired = bearing - jnp.pi / 2 + correction
    desired = jnp.where(jnp.any(has_track), desired, heading)  # no track yet: hold course
    is_mate = (jnp.arange(tokens.shape[0]) >= 1) & ~is_target & mask
    mate_dist = jnp.where(is_mate, dist, jnp.inf)
    closest = jnp.argmin(mate_dist)
    away = jnp.arctan2(-rel[closest, 1], -rel[closest, 0])
    desired = jnp.where(mate_dist[closest] < KEEP_CLEAR, away, desired)
    error = jnp.arctan2(jnp.sin(desired - heading), jnp.cos(desired - heading))
    rudder = error / heading_gain
    cost = jnp.abs(jnp.asarray(spaces.RUDDER_ACTIONS) - rudder)  # the mask keeps it to last +- 1
    return jnp.argmin(jnp.where(action_mask, cost, jnp.inf)).astype(jnp.int32)


def circle_act(heading_gain: float):
    """The circle baseline; `heading_gain` is the heading model's rad of turn per rad of rudder per step."""

    def act(obs, hidden, key):
        del key
        n_agents = obs.tokens.shape[-3]
        per_env = jax.vmap(_agent_action, in_axes=(0, 0, 0, 0, None, None))
        fn = lambda t, m, a: per_env(t, m, a, jnp.arange(n_agents), n_agents, heading_gain)  # noqa: E731
        return jax.vmap(fn)(obs.tokens, obs.token_mask, obs.action_mask), hidden

    return act


BASELINES = {"circle": circle_act, "random": lambda heading_gain: random_act}
