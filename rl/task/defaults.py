"""The defaults of the task's traced settings (`rl.task.env.TaskParams`, the paper's values), apart
from the env so that the trackers, which the env imports, read the range noise from here too."""
from __future__ import annotations

import jax.numpy as jnp

from rl.task import rewards

PARAM_DEFAULTS = dict(horizon=(256, jnp.int32), target_speed=(0.6, jnp.float32),
                      reward_kind=(rewards.TRACKING, jnp.int32), follow_radius=(50.0, jnp.float32),
                      d_safe=(10.0, jnp.float32), keep_clear=(10.0, jnp.float32),
                      collision_penalty=(1.0, jnp.float32), lost_distance=(50.0, jnp.float32),
                      proximity_weight=(0.0, jnp.float32), proximity_near=(50.0, jnp.float32),
                      proximity_far=(150.0, jnp.float32),
                      range_sigma=(10.0, jnp.float32), range_loss=(0.1, jnp.float32),
                      range_max=(450.0, jnp.float32), comm_loss=(0.1, jnp.float32),
                      comm_max=(1500.0, jnp.float32), spawn_min=(50.0, jnp.float32),
                      spawn_max=(200.0, jnp.float32), depth_min=(5.0, jnp.float32),
                      depth_max=(20.0, jnp.float32))
RANGE_SIGMA = float(PARAM_DEFAULTS["range_sigma"][0])  # m: what a tracker used on its own assumes
