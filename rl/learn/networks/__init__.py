"""The two network families of MAPPO, behind one constructor.

`make_networks(config)` returns `(actor, critic)` flax modules with the calling conventions of
`rl.learn.networks.layers.Actor` / `Critic`; the family is `config.network` ('transformer' or 'rnn').
"""
from __future__ import annotations

from rl.learn.networks.layers import Actor, Critic
from rl.learn.networks.rnn import GRUBody
from rl.learn.networks.transformer import TransformerBody
from rl.task.observations import CLEARANCE_CAP, KM
from rl.task.spaces import CLEARANCE, SPREAD, TOKEN_DIM, WORLD_TOKEN_DIM

NETWORKS = ("transformer", "rnn")

# Positions arrive in km (rl.task.spaces); the networks see them in units of 100 m, so that the
# distances that matter (10-500 m) are of order 1 like the other features (the clearances too).
POSITION_SCALE = 10.0
_IN_KM = (0, 1, 2, 14, *range(CLEARANCE.start, CLEARANCE.stop), SPREAD.start, SPREAD.start + 1)
ACTOR_INPUT_SCALE = tuple(POSITION_SCALE if i in _IN_KM else 1.0 for i in range(TOKEN_DIM))
# The own token's clearances enter as their distance below the cap, so that "no mate near" reads 0
# (as in the other tokens, which have none), not a constant the body must learn to ignore.
ACTOR_INPUT_SHIFT = tuple(-POSITION_SCALE * CLEARANCE_CAP * KM if CLEARANCE.start <= i < CLEARANCE.stop else 0.0
                          for i in range(TOKEN_DIM))
WORLD_INPUT_SCALE = tuple(POSITION_SCALE if i in (0, 1, 2) else 1.0 for i in range(WORLD_TOKEN_DIM))


def make_body(config):
    """A fresh body module of the configured family."""
    if config.network == "transformer":
        return TransformerBody(config.embed_dim, config.n_heads, config.n_blocks, config.ff_dim)
    if config.network == "rnn":
        return GRUBody(config.rnn_hidden_dim, tuple(config.rnn_mlp_features))
    raise ValueError(f"unknown network {config.network!r}; expected one of {NETWORKS}")


def make_networks(config):
    """(actor, critic) for `config`; the hidden size of both is `hidden_dim(config)`."""
    return (Actor(make_body(config), ACTOR_INPUT_SCALE, ACTOR_INPUT_SHIFT),
            Critic(make_body(config), WORLD_INPUT_SCALE))


def hidden_dim(config) -> int:
    """Size of the recurrent state carried per (env, agent) by the actor and by the critic."""
    return make_body(config).hidden_dim
