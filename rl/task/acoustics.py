"""Acoustic ranging (agent -> target pings) and communication (agent -> agent broadcasts).

Ranging: the true 3D range plus N(0, sigma); a ping is lost with probability p_loss or when the
true range exceeds max_range. Communication: each receiver-sender link is lost independently with
probability p_loss or beyond max_range; an agent always "receives" itself.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp


def pairwise_distance(a: jax.Array, b: jax.Array) -> jax.Array:
    """[n, m] Euclidean distances between points a [n,3] and b [m,3]."""
    return jnp.sqrt(jnp.sum((a[:, None, :] - b[None, :, :]) ** 2, -1))


def ranges(key: jax.Array, agent_pos: jax.Array, target_pos: jax.Array, sigma, p_loss, max_range):
    """Noisy ranges [A, T] (m) and which of them arrived [A, T] bool."""
    k_noise, k_loss = jax.random.split(key)
    true = pairwise_distance(agent_pos, target_pos)
    measured = true + sigma * jax.random.normal(k_noise, true.shape)
    ok = (true <= max_range) & ~jax.random.bernoulli(k_loss, p_loss, true.shape)
    return measured, ok


def links(key: jax.Array, agent_pos: jax.Array, p_loss, max_range) -> jax.Array:
    """received[i, k]: agent i got agent k's broadcast this step [A, A] bool (diagonal True)."""
    n = agent_pos.shape[0]
    ok = (pairwise_distance(agent_pos, agent_pos) <= max_range) & ~jax.random.bernoulli(key, p_loss, (n, n))
    return ok | jnp.eye(n, dtype=bool)


def heard(received: jax.Array, range_ok: jax.Array) -> tuple[jax.Array, jax.Array]:
    """What each receiver knows of the team's pings, from links received [A, A] and pings range_ok
    [A, T]: (mask, missed), both [A, T, A] (receiver i, target j, sender k): i has k's range to j /
    i knows k's ping to j was lost (k said so over a link that held, or k is i)."""
    link = received[:, None, :]
    return link & range_ok.T[None, :, :], link & ~range_ok.T[None, :, :]
