"""Least-squares trilateration over the last W (= 32) ranges an agent has of a target.

Each (agent, target) keeps a ring buffer of (observer position, range). The estimate solves for
the horizontal position with the target's depth known: a linear solve of the differenced sphere
equations |p - o_k|^2 = r_k^2 gives a start, a few Gauss-Newton steps on sum (|p - o_k| - r_k)^2
refine it. A track exists once the buffer has 3 ranges from observers that are not collinear.
The target is assumed still over the window (the paper's baseline), so it lags a moving target.
"""
from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
from flax import struct

from rl.task.defaults import RANGE_SIGMA

GAUSS_NEWTON_STEPS = 3


@struct.dataclass
class LSState:
    obs: jax.Array  # [A, T, W, 3] observer positions
    r: jax.Array  # [A, T, W] ranges
    valid: jax.Array  # [A, T, W] bool
    head: jax.Array  # [A, T] int32: next slot to write


def _push(obs_buf, r_buf, valid_buf, head, obs, r, mask):
    """Append the masked entries of (obs [M,3], r [M]) to one ring buffer of length W."""
    w = r_buf.shape[0]
    rank = jnp.cumsum(mask) - 1
    slot = jnp.where(mask, (head + rank) % w, w)  # w = out of range: dropped
    obs_buf = obs_buf.at[slot].set(obs, mode="drop")
    r_buf = r_buf.at[slot].set(r, mode="drop")
    valid_buf = valid_buf.at[slot].set(True, mode="drop")
    return obs_buf, r_buf, valid_buf, (head + jnp.sum(mask)) % w


def solve(obs, r, valid, target_z, sigma=RANGE_SIGMA):
    """Estimate [3], ok [] and the fix's covariance [var_x, var_y, cov_xy] (m^2: sigma^2 (J'J)^-1 at
    the estimate, the Cramer-Rao bound of a still target) from W (observer, range) pairs with
    known target height target_z and range noise sigma."""
    wt = valid.astype(jnp.float32)
    cnt = jnp.maximum(jnp.sum(wt), 1.0)
    rh2 = jnp.maximum(r**2 - (target_z - obs[:, 2]) ** 2, 0.0)  # squared horizontal ranges
    o = obs[:, :2]
    mean_o = jnp.sum(wt[:, None] * o, 0) / cnt
    # |p|^2 - 2 o.p + |o|^2 = rh2; subtracting the weighted mean removes |p|^2:
    # 2 (o_k - mean_o).p = |o_k|^2 - mean|o|^2 - (rh2_k - mean rh2)
    a = 2.0 * (o - mean_o)
    oo = jnp.sum(o**2, 1)
    b = (oo - jnp.sum(wt * oo) / cnt) - (rh2 - jnp.sum(wt * rh2) / cnt)
    ata = (a * wt[:, None]).T @ a
    atb = (a * wt[:, None]).T @ b
    det = ata[0, 0] * ata[1, 1] - ata[0, 1] ** 2
    trace = ata[0, 0] + ata[1, 1]
    # Collinear observers make the horizontal position ambiguous: require a spread across.
    ok = (jnp.sum(wt) >= 3) & (det > 1e-3 * trace**2) & (trace > 1.0)
    safe_det = jnp.where(ok, det, 1.0)
    p = jnp.stack([ata[1, 1] * atb[0] - ata[0, 1] * atb[1],
                   ata[0, 0] * atb[1] - ata[0, 1] * atb[0]]) / safe_det
    p = jnp.where(ok, p, mean_o)

    rh = jnp.sqrt(rh2)

    def gauss_newton(p, _):
        diff = p[None, :] - o
        dist = jnp.maximum(jnp.linalg.norm(diff, axis=1), 1e-3)
        jac = diff / dist[:, None]
        res = dist - rh
        jtj = (jac * wt[:, None]).T @ jac + 1e-6 * jnp.eye(2)
        step = jnp.linalg.solve(jtj, (jac * wt[:, None]).T @ res)
        return p - step, None

    p, _ = jax.lax.scan(gauss_newton, p, None, length=GAUSS_NEWTON_STEPS)
    diff = p[None, :] - o
    jac = diff / jnp.maximum(jnp.linalg.norm(diff, axis=1), 1e-3)[:, None]
    cov = sigma**2 * jnp.linalg.inv((jac * wt[:, None]).T @ jac + 1e-6 * jnp.eye(2))
    return jnp.concatenate([p, target_z[None]]), ok, jnp.stack([cov[0, 0], cov[1, 1], cov[0, 1]])


@dataclass(frozen=True)
class LeastSquaresTracker:
    window: int = 32

    def init(self, n_agents: int, n_targets: int) -> LSState:
        a, t, w = n_agents, n_targets, self.window
        return LSState(obs=jnp.zeros((a, t, w, 3)), r=jnp.zeros((a, t, w)),
                       valid=jnp.zeros((a, t, w), bool), head=jnp.zeros((a, t), jnp.int32))

    def reset(self, state: LSState, done) -> LSState:
        return state.replace(valid=state.valid & ~done)

    def update(self, key, state: LSState, observer_pos, ranges, mask, target_z, step_s, silence=None,
               sigma=RANGE_SIGMA, turn_gain=None, schedule=None):
        # deterministic; the target is treated as still; lost pings unused; equal-noise ranges, so
        # the least-squares fix does not depend on their sigma (its covariance does)
        del key, step_s, silence, turn_gain, schedule
        push = jax.vmap(jax.vmap(_push, in_axes=(0, 0, 0, 0, None, 1, 0)),
                        in_axes=(0, 0, 0, 0, None, None, 0))
        obs, r, valid, head = push(state.obs, state.r, state.valid, state.head, observer_pos,
                                   ranges, mask)
        est, ok, spread = jax.vmap(jax.vmap(solve, in_axes=(0, 0, 0, 0, None)), in_axes=(0, 0, 0, None, None))(
            obs, r, valid, target_z, sigma)
        track = jnp.concatenate([spread, jnp.zeros(spread.shape[:-1] + (2,))], -1)  # a still target
        return LSState(obs=obs, r=r, valid=valid, head=head), est, ok, track
