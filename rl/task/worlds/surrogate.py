"""JaxLrauv: the fitted linear heading models as a `rl.task.dynamics.Dynamics` (fast, no physics).

Each task step a vehicle turns by dpsi = a*rudder + a'*previous rudder + b (a, a', b from its
propeller speed and the step length, `rl.task.heading_models`; the previous rudder is the last step's,
0 at the start, where every vehicle cruises straight) and travels v*dt at the speed law's v, at
constant depth.

Motion within the step (`mode`):
- 'arc' (default): the vehicle ends where a constant-yaw-rate turn would put it: along the chord at
  the mid-step heading, of length v*dt*sinc(dpsi/2). The MJX vehicle turns continuously during the
  step, so this is the closer match; turning first overstates the sideways offset by about
  v*dt*dpsi/2 (6 m for a 0.4 rad turn over 30 m).
- 'turn_then_move': the paper's JaxLrauv (turn by dpsi, then go straight v*dt).
Ocean currents: the params are `SurrogateParams(heading, current)`; the current field displaces
every vehicle by the water it sits in and turns it where the water is sheared (see
`SurrogateDynamics._current`, and `sim.current` for the field the MJX world sees too). Still water
is the zero field (`SurrogateParams.still`, the default), whose drift and turn are exact zeros.

Agent-agent closest approach is exact along straight pieces, all vehicles moving at constant speed
in step: the path is cut into N_PIECES chords (one piece suffices for 'turn_then_move'). With the
fitted models a full-rudder step turns ~1.6 rad on a ~18 m radius, whose single chord strays 5.6 m
from the arc (half the 10 m safety distance); eight chords stray under 0.1 m.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from rl.task import heading_models as hm
from rl.task.dynamics import Kinematics, StepTrace
from sim.current import CurrentField

N_PIECES = 8


@struct.dataclass
class SurrogateState:
    pos: jax.Array  # [V, 3]
    heading: jax.Array  # [V]
    speed: jax.Array  # [V] m/s
    t: jax.Array  # [] s since the episode start (for time-varying currents)
    drift: jax.Array  # [V, 3] m/s: the water velocity the vehicles moved in last step (for `vel`)
    rudder: jax.Array  # [V] rad: the rudder of the last step (the heading models' previous rudder)


@struct.dataclass
class SurrogateParams:
    """Heading models plus an ocean current: a pytree with `at(pos [V,3], t) -> [V,3]` m/s, e.g.
    `sim.current.CurrentField`."""

    heading: hm.HeadingParams
    current: Any

    @classmethod
    def still(cls, heading: hm.HeadingParams) -> "SurrogateParams":
        """The heading models in still water (the zero field)."""
        return cls(heading=heading, current=CurrentField.uniform(jnp.zeros(3, jnp.float32)))


def _wrap(angle: jax.Array) -> jax.Array:
    return jnp.arctan2(jnp.sin(angle), jnp.cos(angle))


def segment_closest_approach(p0: jax.Array, p1: jax.Array) -> jax.Array:
    """[n, n] smallest distance between vehicles i, j moving at constant velocity from p0 [n,3] to
    p1 [n,3] over the same interval (inf on the diagonal)."""
    d0 = p0[:, None, :] - p0[None, :, :]
    dd = (p1[:, None, :] - p1[None, :, :]) - d0
    # d(s) = d0 + s*dd, s in [0, 1]: minimised at s* = -d0.dd / |dd|^2, clipped to the step.
    s = jnp.clip(-jnp.sum(d0 * dd, -1) / jnp.maximum(jnp.sum(dd * dd, -1), 1e-12), 0.0, 1.0)
    dist = jnp.linalg.norm(d0 + s[..., None] * dd, axis=-1)
    return jnp.where(jnp.eye(p0.shape[0], dtype=bool), jnp.inf, dist)


@dataclass(frozen=True)
class SurrogateDynamics:
    """`Dynamics` over the linear heading models; `params` is a `SurrogateParams` (heading models and current)."""

    mode: str = "arc"  # 'arc' | 'turn_then_move'

    def __post_init__(self):
        if self.mode not in ("arc", "turn_then_move"):
            raise ValueError(f"SurrogateDynamics.mode must be 'arc' or 'turn_then_move', got {self.mode!r}")

    @staticmethod
    def default_params(path: str | None = None) -> SurrogateParams:
        """The coefficients file's heading models (default: the shipped one), in still water."""
        return SurrogateParams.still(hm.to_params(hm.load(path)))

    def init(self, key, pos, heading, speed, params) -> SurrogateState:
        del key
        pos = jnp.asarray(pos, jnp.float32)
        return SurrogateState(pos=pos, heading=_wrap(heading), speed=jnp.asarray(speed, jnp.float32),
                              t=jnp.zeros((), jnp.float32), drift=jnp.zeros_like(pos),
                              rudder=jnp.zeros(pos.shape[:1], jnp.float32))

    def kinematics(self, state: SurrogateState) -> Kinematics:
        c, s = jnp.cos(state.heading), jnp.sin(state.heading)
        vel = state.speed[:, None] * jnp.stack([c, s, jnp.zeros_like(c)], -1) + state.drift
        return Kinematics(pos=state.pos, heading=state.heading, vel=vel)

    def _current(self, state: SurrogateState, field, dpsi, length, step_s):
        """(drift velocity [V,3], heading perturbation [V]) of a step in the water `field`, taken at
        the mid-step point of the vehicle's own path and the mid-step time: the drift is the water's
        velocity there, and the heading turns at minus the field's vertical vorticity (an empirical
        law: the MJX vehicle, whose fins keep it pointed into the water it moves through, turned so
        in the default sweep field, and end positions then agree within a few metres over 300 m in a
        0.3 m/s current, against up to 25 m without a heading term; a uniform current turns nothing)."""
        mid = self._along(state, dpsi, length, 0.5)
        t_mid = state.t + 0.5 * step_s
        c = field.at(mid, t_mid)
        jac = jax.vmap(jax.jacfwd(lambda p: field.at(p, t_mid)))(mid)  # [V, 3 (c), 3 (x)]
        vorticity = jac[:, 1, 0] - jac[:, 0, 1]
        return c, -vorticity * step_s

    def _along(self, state: SurrogateState, dpsi, length, s: float):
        """Positions [V,3] after the fraction s of the step (dpsi turn, `length` metres in all)."""
        if self.mode == "arc":
            # Constant yaw rate: after s the heading has turned s*dpsi and the chord is
            # s*length*sinc(s*dpsi/2) long at the mean heading (jnp.sinc(x) = sin(pi x)/(pi x)).
            course = state.heading + 0.5 * s * dpsi
            dist = s * length * jnp.sinc(s * dpsi / (2 * jnp.pi))
        else:
            course, dist = state.heading + dpsi, s * length
        return state.pos + dist[:, None] * jnp.stack([jnp.cos(course), jnp.sin(course),
                                                      jnp.zeros_like(course)], -1)

    def step(self, key, state: SurrogateState, rudder, prop, step_s, n_agents, params: SurrogateParams):
        del key
        a, a_prev, b = hm.lookup(params.heading, prop, step_s)
        rudder = jnp.asarray(rudder, jnp.float32)
        dpsi = a * rudder + a_prev * state.rudder + b
        v = hm.speed(params.heading, prop)
        # The water carries the vehicle (position) and, where it is sheared, turns it (heading);
        # in still water both are exact zeros, so the step is the heading models' alone.
        drift, turn = self._current(state, params.current, dpsi, v * step_s, step_s)
        new = SurrogateState(pos=self._along(state, dpsi, v * step_s, 1.0) + drift * step_s,
                             heading=_wrap(state.heading + dpsi + turn), speed=v, t=state.t + step_s,
                             drift=drift, rudder=rudder)
        pieces = N_PIECES if self.mode == "arc" else 1
        agents = state.replace(pos=state.pos[:n_agents], heading=state.heading[:n_agents], speed=v[:n_agents])
        waypoints = [self._along(agents, dpsi[:n_agents], v[:n_agents] * step_s, k / pieces)
                     + drift[:n_agents] * (step_s * k / pieces) for k in range(pieces + 1)]
        pair = jnp.min(jnp.stack([segment_closest_approach(p0, p1)
                                  for p0, p1 in zip(waypoints[:-1], waypoints[1:])]), axis=0)
        per_agent = jnp.min(pair, axis=1)
        return new, StepTrace(end=self.kinematics(new), min_agent_distance=jnp.min(per_agent),
                              min_agent_distance_per_agent=per_agent)
