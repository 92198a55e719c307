"""MAPPO-RNN body: an MLP and a GRU on the flattened token set.

Missing tokens are zeroed, the set is flattened in its fixed order (self, other agents, targets),
so the weights are tied to one scenario size, unlike the Transformer.
"""
from __future__ import annotations

from typing import Sequence

import flax.linen as nn

from rl.learn.networks.layers import MLP


class GRUBody(nn.Module):
    """body(hidden [B,H], tokens [B,E,F], token_mask [B,E]) -> (hidden [B,H], features [B,H])."""

    hidden_dim: int = 128
    mlp_features: Sequence[int] = (128,)

    @nn.compact
    def __call__(self, hidden, tokens, token_mask):
        x = (tokens * token_mask[..., None]).reshape(tokens.shape[0], -1)
        x = MLP(self.mlp_features)(x)
        hidden, _ = nn.GRUCell(self.hidden_dim)(hidden, x)
        return hidden, nn.LayerNorm()(hidden)
