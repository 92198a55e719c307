"""Drift of the JaxLrauv surrogate (rl.task.worlds.surrogate) from the MJX world over autoregressive steps.

Episodes start cruising straight at the propeller speed's steady speed (last action: rudder 0) with
a random heading and depth; rudder commands follow the task's action mask (a random walk over the
five actions, one index at most per step). The same commands drive the MJX world (all episodes as
one batch of independent vehicles) and the surrogate, each feeding on its own previous state; the
errors are measured at every step boundary, the heading's against the MJX angle the models were
fitted on (the course, or the yaw for files of the yaw fit).
"""
from __future__ import annotations

from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from rl.task import heading_models as hm
from rl.task.worlds.surrogate import SurrogateDynamics, SurrogateParams
from sim.world import World
from surrogate_fit.collect import DEPTH_RANGE, DISCRETE_RUDDER, course_of, steady_speed


def rudder_walks(rng: np.random.Generator, n: int, steps: int) -> np.ndarray:
    """[steps, n] rudder angles: from index 2 (rudder 0), each step moves -1, 0 or +1 (clipped)."""
    idx = np.full(n, 2)
    out = []
    for _ in range(steps):
        idx = np.clip(idx + rng.integers(-1, 2, n), 0, len(DISCRETE_RUDDER) - 1)
        out.append(np.asarray(DISCRETE_RUDDER)[idx])
    return np.asarray(out, np.float32)


def drift(world: World, models: dict, props: Sequence[float], dt: float = 30.0, steps: int = 10,
          n_per_prop: int = 256, seed: int = 0, modes: Sequence[str] = ("arc", "turn_then_move")) -> dict:
    """{'prop': [N], 'pos_err': {mode: [steps, N] m}, 'heading_err': {mode: [steps, N] rad}}."""
    rng = np.random.default_rng(seed)
    prop = np.repeat(np.asarray(props, np.float32), n_per_prop)
    n = prop.size
    heading = rng.uniform(-np.pi, np.pi, n).astype(np.float32)
    pos = np.zeros((n, 3), np.float32)
    pos[:, 2] = -rng.uniform(*DEPTH_RANGE, n)
    v0 = steady_speed(world, prop).astype(np.float32)
    rudders = rudder_walks(rng, n, steps)

    advance = jax.jit(lambda d, r, p: world.advance(d, r, p, dt)[0])
    data = world.init(jnp.asarray(pos), jnp.asarray(heading), jnp.asarray(v0))
    # the surrogate's heading is the angle its models were fitted on: the course, or the yaw
    course = hm.measure_of(models) == "course"
    truth_pos, truth_heading = [], []
    for r in rudders:
        data = advance(data, jnp.asarray(r), jnp.asarray(prop))
        s = world.state_summary(data)
        truth_pos.append(np.asarray(s["pos"]))
        truth_heading.append(np.asarray(course_of(s["vel"]) if course else s["heading"]))

    params = SurrogateParams.still(hm.to_params(models))
    out = {"prop": prop, "pos_err": {}, "heading_err": {}}
    for mode in modes:
        dyn = SurrogateDynamics(mode=mode)
        step = jax.jit(lambda st, r, p, dyn=dyn: dyn.step(None, st, r, p, dt, 1, params)[0])
        state = dyn.init(None, jnp.asarray(pos), jnp.asarray(heading), jnp.asarray(v0), params)
        pe, he = [], []
        for k, r in enumerate(rudders):
            state = step(state, jnp.asarray(r), jnp.asarray(prop))
            pe.append(np.linalg.norm(np.asarray(state.pos) - truth_pos[k], axis=-1))
            dh = truth_heading[k] - np.asarray(state.heading)
            he.append(np.abs(np.arctan2(np.sin(dh), np.cos(dh))))
        out["pos_err"][mode], out["heading_err"][mode] = np.asarray(pe), np.asarray(he)
    return out
