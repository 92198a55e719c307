"""Generalised advantage estimation over a time-major batch of (env, agent) sequences."""
from __future__ import annotations

import jax
import jax.numpy as jnp


def gae(rewards, values, dones, last_value, gamma: float, lam: float):
    """Advantages and value targets.

    rewards, values, dones: [T, B] (dones[t] True when step t ended an episode, so step t+1 is the
    first of a new one and contributes nothing to step t); last_value: [B], the value of the
    observation after the last step. Returns (advantages [T, B], targets = advantages + values).
    """
    not_done = 1.0 - dones.astype(values.dtype)
    next_values = jnp.concatenate([values[1:], last_value[None]], axis=0)
    deltas = rewards + gamma * next_values * not_done - values

    def backward(carry, x):
        delta, nd = x
        carry = delta + gamma * lam * nd * carry
        return carry, carry

    _, adv = jax.lax.scan(backward, jnp.zeros_like(last_value), (deltas, not_done), reverse=True)
    return adv, adv + values
