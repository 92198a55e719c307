"""UTracking rewards (docs/task.md), per agent, from per-target quantities.

tracking: per target 1 if e < 10 m, exp(-2t/(1-t)) with t = (e-10)/40 for 10 <= e <= 50, 0 above.
follow:   per target 1 if its nearest agent is within the follow radius.
proximity (a training term, off by default): + weight per target, ramping from 1 with its nearest
          agent within `near` m down to 0 beyond `far` m. With one observer the range-only
          floor grows with the distance (bench/tracking_floor.py: 1v1fast 16 m at 60 m, 21 m at
          121 m, 31 m at 200 m), which the tracking score alone, ~0 above 40 m of error, hardly says.
All are averaged over targets and shared by the team; an agent that came closer than
`keep_clear` to any other agent at any time during the step gets -`penalty` instead (the paper: -1 below
d_safe = 10 m; training may ask for a margin and a harder penalty, since at -1 a collision is worth
giving up two steps of following, and the n-vs-n policies took that trade in 40 % of episodes).
"""
from __future__ import annotations

import jax.numpy as jnp

TRACKING, FOLLOW = 0, 1
ERR_GOOD, ERR_BAD = 10.0, 50.0


def tracking_score(err):
    t = jnp.clip((err - ERR_GOOD) / (ERR_BAD - ERR_GOOD), 0.0, 1.0)
    # t = 1 would divide by zero; the score there is exp(-inf) = 0 anyway.
    mid = jnp.exp(-2.0 * t / jnp.maximum(1.0 - t, 1e-6))
    return jnp.where(err < ERR_GOOD, 1.0, jnp.where(err <= ERR_BAD, mid, 0.0))


def follow_score(nearest_distance, radius):
    return (nearest_distance <= radius).astype(jnp.float32)


def proximity_score(nearest_distance, near, far):
    return jnp.clip((far - nearest_distance) / jnp.maximum(far - near, 1e-6), 0.0, 1.0)


def team_reward(kind, tracking_error, nearest_distance, follow_radius, min_dist_per_agent, keep_clear,
                penalty, proximity=(0.0, 50.0, 150.0)):
    """Reward [A] from tracking_error [T], nearest_distance [T], min_dist_per_agent [A];
    `proximity` = (weight, near m, far m) of the proximity term."""
    weight, near, far = proximity
    per_target = jnp.where(kind == FOLLOW, follow_score(nearest_distance, follow_radius),
                           tracking_score(tracking_error))
    per_target = per_target + weight * proximity_score(nearest_distance, near, far)
    team = jnp.mean(per_target)
    return jnp.where(min_dist_per_agent < keep_clear, -penalty, team).astype(jnp.float32)
