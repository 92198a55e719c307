"""PPO's clipped losses, the masked entropy and advantage normalisation (pure functions)."""
from __future__ import annotations

import jax
import jax.numpy as jnp


def normalise(adv, eps: float = 1e-8):
    """Zero mean, unit standard deviation over the whole array."""
    return (adv - adv.mean()) / (adv.std() + eps)


def policy_loss(logp, old_logp, adv, clip_eps: float):
    """Clipped surrogate objective, negated to a loss: -mean(min(r A, clip(r, 1±eps) A))."""
    ratio = jnp.exp(logp - old_logp)
    clipped = jnp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps)
    return -jnp.minimum(ratio * adv, clipped * adv).mean()


def value_loss(value, old_value, target, clip_eps: float):
    """Clipped value loss: 0.5 mean(max((v - R)^2, (v_old + clip(v - v_old, ±eps) - R)^2))."""
    clipped = old_value + jnp.clip(value - old_value, -clip_eps, clip_eps)
    return 0.5 * jnp.maximum((value - target) ** 2, (clipped - target) ** 2).mean()


def entropy(logits):
    """Entropy of the categorical with these (already masked) logits, per row."""
    logp = jax.nn.log_softmax(logits)
    return -(jnp.exp(logp) * logp).sum(-1)


def log_prob(logits, actions):
    """log pi(action) per row."""
    return jnp.take_along_axis(jax.nn.log_softmax(logits), actions[..., None], axis=-1)[..., 0]
