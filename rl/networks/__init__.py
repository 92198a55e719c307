"""The two network families of MAPPO, behind one constructor.

`make_networks(config)` returns `(actor, critic)` flax modules with the calling conventions of
`rl.networks.layers.Actor` / `Critic`; the family is `config.network` ('transformer' or 'rnn').
"""
from __future__ import annotations

from rl.networks.layers import Actor, Critic
from rl.networks.rnn import GRUBody
from rl.networks.transformer import TransformerBody

NETWORKS = ("transformer", "rnn")


def make_body(config):
    """A fresh body module of the configured family."""
    if config.network == "transformer":
        return TransformerBody(config.embed_dim, config.n_heads, config.n_blocks, config.ff_dim)
    if config.network == "rnn":
        return GRUBody(config.rnn_hidden_dim, tuple(config.rnn_mlp_features))
    raise ValueError(f"unknown network {config.network!r}; expected one of {NETWORKS}")


def make_networks(config):
    """(actor, critic) for `config`; the hidden size of both is `hidden_dim(config)`."""
    return Actor(make_body(config)), Critic(make_body(config))


def hidden_dim(config) -> int:
    """Size of the recurrent state carried per (env, agent) by the actor and by the critic."""
    return make_body(config).hidden_dim
