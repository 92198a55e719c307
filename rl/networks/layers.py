"""Layers shared by both network families: the MLP, the pre-LayerNorm Transformer block, and the
actor and critic wrappers that turn a recurrent body into a policy or a value function.

A *body* is a module `body(hidden [B,H], tokens [B,E,F], token_mask [B,E]) -> (hidden, features)`;
both families (`rl.networks.rnn`, `rl.networks.transformer`) provide one, and `Actor` / `Critic`
add what is common: the hidden-state reset at episode starts, the action mask, and the heads.
"""
from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax.numpy as jnp

from rl.spaces import N_ACTIONS

# Logit given to masked-out actions: far below any real logit, yet finite, so that
# probabilities are exactly 0 and entropies stay free of NaN.
MASKED_LOGIT = -1e9


class MLP(nn.Module):
    """Dense -> LayerNorm -> ReLU, once per entry of `features`."""

    features: Sequence[int]

    @nn.compact
    def __call__(self, x):
        for width in self.features:
            x = nn.relu(nn.LayerNorm()(nn.Dense(width)(x)))
        return x


class TransformerBlock(nn.Module):
    """Pre-LayerNorm self-attention block over a token set (no positional encoding)."""

    embed_dim: int
    n_heads: int
    ff_dim: int

    @nn.compact
    def __call__(self, x, key_mask):
        """x [B, L, D]; key_mask [B, L] bool, True where a token may be attended to."""
        attn_mask = key_mask[:, None, None, :]
        y = nn.MultiHeadDotProductAttention(num_heads=self.n_heads, qkv_features=self.embed_dim)(
            nn.LayerNorm()(x), mask=attn_mask)
        x = x + y
        y = nn.Dense(self.embed_dim)(nn.relu(nn.Dense(self.ff_dim)(nn.LayerNorm()(x))))
        return x + y


def reset_hidden(hidden, reset):
    """Zero the hidden state of every row whose `reset` [B] flag is set (first step of an episode)."""
    return jnp.where(reset[:, None], jnp.zeros_like(hidden), hidden)


class Actor(nn.Module):
    """Shared-weight policy: one row per (env, agent). Returns (hidden, masked logits [B, N_ACTIONS]).
    `input_scale` [TOKEN_DIM] multiplies the token features first."""

    body: nn.Module
    input_scale: tuple

    @nn.compact
    def __call__(self, hidden, tokens, token_mask, action_mask, reset):
        tokens = tokens * jnp.asarray(self.input_scale, tokens.dtype)
        hidden, features = self.body(reset_hidden(hidden, reset), tokens, token_mask)
        logits = nn.Dense(N_ACTIONS, kernel_init=nn.initializers.orthogonal(0.01))(features)
        return hidden, jnp.where(action_mask, logits, MASKED_LOGIT)


class Critic(nn.Module):
    """Centralised value function on the global-state tokens. Returns (hidden, value [B]).
    `input_scale` [WORLD_TOKEN_DIM] multiplies the token features first."""

    body: nn.Module
    input_scale: tuple

    @nn.compact
    def __call__(self, hidden, world_tokens, reset):
        world_tokens = world_tokens * jnp.asarray(self.input_scale, world_tokens.dtype)
        token_mask = jnp.ones(world_tokens.shape[:2], bool)
        hidden, features = self.body(reset_hidden(hidden, reset), world_tokens, token_mask)
        value = nn.Dense(1, kernel_init=nn.initializers.orthogonal(1.0))(features)
        return hidden, value[:, 0]
