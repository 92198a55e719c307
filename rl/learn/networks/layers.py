"""Layers shared by both network families: the MLP, the pre-LayerNorm Transformer block, and the
actor and critic wrappers that turn a recurrent body into a policy or a value function.

The actor's logits have a second, per-action term: each action's own forecast clearance to the
nearest mate (the self token's `rl.task.spaces.CLEARANCE` features, worst case and likeliest) through
hinges at `CLEARANCE_KNOTS`, weighed by learned weights shared by all actions. A body sees the
features too, but only mixed into one vector for all actions; this term lets a policy learn "this
action comes too close" as directly as the keep-clear planners compute it. It starts at zero and
is zero for an agent without mates (every clearance at its cap).

A *body* is a module `body(hidden [B,H], tokens [B,E,F], token_mask [B,E]) -> (hidden, features)`;
both families (`rl.learn.networks.rnn`, `rl.learn.networks.transformer`) provide one, and `Actor` / `Critic`
add what is common: the hidden-state reset at episode starts, the action mask, and the heads.
"""
from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax.numpy as jnp

from rl.task.spaces import CLEARANCE, N_ACTIONS

# Logit given to masked-out actions: far below any real logit, yet finite, so that
# probabilities are exactly 0 and entropies stay free of NaN.
MASKED_LOGIT = -1e9
# m: the clearances at which the actor's clearance term has a hinge, relu(1 - clearance / knot)
CLEARANCE_KNOTS = (10.0, 20.0, 30.0, 40.0, 50.0, 75.0, 100.0, 150.0)
CLEARANCE_HEAD = "clearance_logit"  # the term's parameters: [2 * len(CLEARANCE_KNOTS), 1]
# Logits per unit of hinge at unit weight. An action that comes too close needs a term of ~-10;
# Adam moves a weight by about its learning rate per step, so at 1e-3 an unscaled term would need
# ~10,000 steps to get there.
HINGE_SCALE = 50.0


def clearance_basis(tokens):
    """[B, N_ACTIONS, 2 * K] hinge features (times `HINGE_SCALE`) of each action's worst-case and
    likeliest clearance, from the (unscaled, km) tokens [B, E, TOKEN_DIM]."""
    clear = tokens[:, 0, CLEARANCE].reshape(tokens.shape[0], 2, N_ACTIONS) * 1000.0  # km -> m
    hinge = nn.relu(1.0 - jnp.swapaxes(clear, 1, 2)[..., None] / jnp.asarray(CLEARANCE_KNOTS))
    return HINGE_SCALE * hinge.reshape(tokens.shape[0], N_ACTIONS, -1)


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
    `input_scale` [TOKEN_DIM] multiplies the token features first, then `input_shift` is added to
    the agent's own token (the first)."""

    body: nn.Module
    input_scale: tuple
    input_shift: tuple

    @nn.compact
    def __call__(self, hidden, tokens, token_mask, action_mask, reset):
        near = nn.Dense(1, use_bias=False, kernel_init=nn.initializers.zeros, name=CLEARANCE_HEAD)(
            clearance_basis(tokens))[..., 0]
        tokens = tokens * jnp.asarray(self.input_scale, tokens.dtype)
        tokens = tokens.at[:, 0].add(jnp.asarray(self.input_shift, tokens.dtype))
        hidden, features = self.body(reset_hidden(hidden, reset), tokens, token_mask)
        logits = nn.Dense(N_ACTIONS, kernel_init=nn.initializers.orthogonal(0.01))(features) + near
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
