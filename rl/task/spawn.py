"""Episode start positions: agents at the surface, targets at 5-20 m depth, every pair of entities
between min_dist and max_dist apart (3D), random headings.

Entities are placed one at a time, in a random order, in a horizontal disk whose diameter keeps
every pair under max_dist even with the largest depth difference; each takes the first of
N_CANDIDATES uniform candidates that is at least min_dist from all placed ones (else the one
farthest from them). Ten entities in that disk jam about one time in five, so several independent
layouts are drawn and the first valid one is kept (failure odds ~1e-6 at 5A5T; the layout with the
largest smallest gap is used then). This runs every step for the auto-reset, and costs well under
the trackers.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

N_CANDIDATES = 64


def n_layouts(n_entities: int) -> int:
    return 1 if n_entities <= 6 else 8


def spawn(key: jax.Array, n_agents: int, n_targets: int, min_dist, max_dist, depth_min, depth_max):
    """Returns pos [A+T, 3] (agents first, z up) and heading [A+T]."""
    n = n_agents + n_targets
    k_depth, k_head, k_place = jax.random.split(key, 3)
    depth = jnp.concatenate([jnp.zeros(n_agents),
                             jax.random.uniform(k_depth, (n_targets,), minval=depth_min, maxval=depth_max)])
    # Horizontal diameter 2R with (2R)^2 + (depth span)^2 <= max_dist^2.
    radius = 0.5 * jnp.sqrt(jnp.maximum(max_dist**2 - depth_max**2, 0.0))

    def layout(key):
        k_order, k_place = jax.random.split(key)
        order = jax.random.permutation(k_order, n)

        def place(carry, inputs):
            pos, placed = carry
            idx, key = inputs
            k_r, k_a = jax.random.split(key)
            rad = radius * jnp.sqrt(jax.random.uniform(k_r, (N_CANDIDATES,)))
            ang = jax.random.uniform(k_a, (N_CANDIDATES,), maxval=2 * jnp.pi)
            cand = jnp.stack([rad * jnp.cos(ang), rad * jnp.sin(ang),
                              jnp.full(N_CANDIDATES, -depth[idx])], -1)
            dist = jnp.linalg.norm(cand[:, None, :] - pos[None, :, :], axis=-1)
            nearest = jnp.min(jnp.where(placed[None, :], dist, jnp.inf), axis=1)
            good = nearest >= min_dist
            pick = jnp.where(jnp.any(good), jnp.argmax(good), jnp.argmax(nearest))
            return (pos.at[idx].set(cand[pick]), placed.at[idx].set(True)), None

        init = (jnp.zeros((n, 3)), jnp.zeros(n, bool))
        (pos, _), _ = jax.lax.scan(place, init, (order, jax.random.split(k_place, n)))
        gaps = jnp.linalg.norm(pos[:, None] - pos[None], axis=-1) + jnp.where(jnp.eye(n), jnp.inf, 0.0)
        return pos, jnp.min(gaps)

    pos, gap = jax.vmap(layout)(jax.random.split(k_place, n_layouts(n)))
    valid = gap >= min_dist
    pos = pos[jnp.where(jnp.any(valid), jnp.argmax(valid), jnp.argmax(gap))]
    heading = jax.random.uniform(k_head, (n,), minval=-jnp.pi, maxval=jnp.pi)
    return pos, heading
