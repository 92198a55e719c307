"""Ocean currents: the water's velocity as a field over space and time, the same for both worlds.

`CurrentField` is a pytree of arrays (traced, vmappable over episodes, e.g. one random direction
per episode and one magnitude per grid point of a sweep). At a position x (m, world ENU) and time
t (s since the episode start) the water moves at

    s(x, t) = sin(k . x - omega t + phase)
    c(x, t) = Rz(swing * s) @ (velocity * (1 + variation * s))

a mean current `velocity` whose speed is modulated by +-`variation` (relative) and whose direction
swings by +-`swing` radians, along a travelling wave of wavevector k (wavelength 2 pi / |k|) and
angular frequency omega. variation = swing = 0 is a uniform, steady current.

- MJX world (`sim.world.World.advance`, `rl.task.worlds.mjx.MjxParams.current`): the field is evaluated
  at every vehicle's position and the simulated time at every physics substep, and `sim.hydro`
  computes drag, fin forces and added mass on the velocity relative to that water.
- Surrogate (`rl.task.worlds.surrogate.SurrogateParams.current`): each step the vehicle is displaced by the
  water it sits in (the field at mid-step times the step length) and its heading turns by minus the
  field's vertical vorticity times the step length (an empirical match to the MJX vehicle).

Only `at(pos, t)` is asked of a field by either world, so any pytree with that method can stand in.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class CurrentField:
    velocity: jax.Array  # [3] mean water velocity, world frame, m/s
    variation: jax.Array  # [] relative amplitude of the speed modulation
    swing: jax.Array  # [] amplitude of the direction modulation, rad
    wavevector: jax.Array  # [3] rad/m
    omega: jax.Array  # [] rad/s
    phase: jax.Array  # [] rad

    @classmethod
    def uniform(cls, velocity) -> "CurrentField":
        """A steady current of the same velocity [3] (m/s) everywhere."""
        z = jnp.zeros((), jnp.float32)
        return cls(velocity=jnp.asarray(velocity, jnp.float32) * jnp.ones(3, jnp.float32), variation=z,
                   swing=z, wavevector=jnp.zeros(3, jnp.float32), omega=z, phase=z)

    @classmethod
    def random(cls, key: jax.Array, magnitude, variation=0.3, swing=0.3, wavelength=1000.0,
               period=3600.0) -> "CurrentField":
        """A horizontal current of mean speed `magnitude` (m/s) in a random direction, slowly varying
        along a wave of random direction and phase (`wavelength` m, `period` s). Traced arguments
        are fine (vmap over keys and magnitudes)."""
        k_dir, k_wave, k_phase = jax.random.split(key, 3)
        heading = jax.random.uniform(k_dir, (), minval=-jnp.pi, maxval=jnp.pi)
        wave_dir = jax.random.uniform(k_wave, (), minval=-jnp.pi, maxval=jnp.pi)
        k = 2 * jnp.pi / jnp.asarray(wavelength, jnp.float32)
        f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
        return cls(velocity=f32(magnitude) * jnp.stack([jnp.cos(heading), jnp.sin(heading), 0.0 * heading]),
                   variation=f32(variation), swing=f32(swing),
                   wavevector=k * jnp.stack([jnp.cos(wave_dir), jnp.sin(wave_dir), 0.0 * wave_dir]),
                   omega=2 * jnp.pi / f32(period),
                   phase=jax.random.uniform(k_phase, (), minval=-jnp.pi, maxval=jnp.pi))

    def at(self, pos: jax.Array, t) -> jax.Array:
        """Water velocity [..., 3] at positions pos [..., 3] and time(s) t (broadcast to pos[..., 0])."""
        s = jnp.sin(pos @ self.wavevector - self.omega * t + self.phase)
        v = self.velocity * (1.0 + self.variation * s)[..., None]
        a = self.swing * s
        c, n = jnp.cos(a), jnp.sin(a)
        return jnp.stack([c * v[..., 0] - n * v[..., 1], n * v[..., 0] + c * v[..., 1], v[..., 2]], -1)

