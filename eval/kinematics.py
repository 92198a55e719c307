"""The agents' motion as the keep-clear planners model it: constant-rate arcs at the speed law's
speed, one rudder notch's turn per step from the fitted heading model (the surrogate world's motion)."""
from __future__ import annotations

import jax.numpy as jnp

from rl.task import TaskConfig

STEP_S = TaskConfig.step_s  # s per task step


def arc(heading, dpsi, s, speed):
    """Displacement after a fraction s of a step turning by dpsi at constant rate at `speed` m/s
    (m, [..., 2])."""
    length = speed * STEP_S * s * jnp.sinc(dpsi * s / (2 * jnp.pi))
    mid = heading + 0.5 * dpsi * s
    return length[..., None] * jnp.stack([jnp.cos(mid), jnp.sin(mid)], -1)
