"""TransfMAPPO body (docs/task.md, "How the agents learn"): a Transformer over the entity tokens plus one recurrent
hidden-state token.

The previous hidden state enters as an extra token; after the blocks, the transformed hidden token
(LayerNormed) is both the new hidden state and the features the head reads. There is no positional
encoding and the output is read from the hidden token only, so the body is invariant to the order
of the entity tokens and serves any number of agents and targets with one weight set.
"""
from __future__ import annotations

import flax.linen as nn
import jax.numpy as jnp

from rl.learn.networks.layers import TransformerBlock


class TransformerBody(nn.Module):
    """body(hidden [B,D], tokens [B,E,F], token_mask [B,E]) -> (hidden [B,D], features [B,D])."""

    embed_dim: int = 64
    n_heads: int = 8
    n_blocks: int = 2
    ff_dim: int = 128

    @property
    def hidden_dim(self) -> int:
        return self.embed_dim

    @nn.compact
    def __call__(self, hidden, tokens, token_mask):
        entities = nn.LayerNorm()(nn.Dense(self.embed_dim)(tokens))
        hidden_type = self.param("hidden_type", nn.initializers.normal(0.02), (self.embed_dim,))
        hidden_token = nn.LayerNorm()(hidden + hidden_type)[:, None, :]
        x = jnp.concatenate([hidden_token, entities], axis=1)
        key_mask = jnp.concatenate([jnp.ones_like(token_mask[:, :1]), token_mask], axis=1)
        for _ in range(self.n_blocks):
            x = TransformerBlock(self.embed_dim, self.n_heads, self.ff_dim)(x, key_mask)
        out = nn.LayerNorm()(x[:, 0])
        return out, out
