"""The trained actor as a plain function for evaluation.

    policy = Policy.load("policies/1v1slow.msgpack")
    hidden = policy.initial_hidden(n_agents)            # at every episode start
    action, hidden = policy.act(obs, hidden)            # argmax
    action, hidden = policy.act(obs, hidden, key)       # sampled

`obs` is an `rl.task.spaces.Observation` with agents on axis -3 of the tokens ([..., A, E, TOKEN_DIM];
any leading batch axes, any number of agents and targets for TransfMAPPO); the action mask inside
it is applied. `hidden` is [..., A, H]. Only the actor is used; `world_tokens` are ignored.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from rl.learn import checkpoint
from rl.learn.config import TrainConfig
from rl.learn.networks import hidden_dim, make_networks
from rl.task.actor import Actor
from rl.task.spaces import SELF, Observation


class Policy:
    """A loaded actor: `act(obs, hidden, key=None) -> (action int32 [..., A], hidden [..., A, H])`."""

    def __init__(self, config: TrainConfig, params, legacy: bool = False):
        self.config = config
        self.params = params
        # trained on the token layout before the broadcast heading (rl.task.spaces.LEGACY_TOKEN_DIM):
        # it is shown the observation of that layout, mates' heading slots zero
        self.legacy = legacy
        self.actor, _ = make_networks(config)
        self.hidden_dim = hidden_dim(config)
        self._act = jax.jit(self._act_impl)
        self._logits = jax.jit(self._logits_impl)

    @classmethod
    def load(cls, path: str) -> "Policy":
        """The actor of the checkpoint at `path` (raises `CheckpointError` if unusable)."""
        ckpt = checkpoint.load(path)
        params = ckpt.state.get("actor", {}).get("params")
        if params is None:
            raise checkpoint.CheckpointError(f"checkpoint {path} holds no actor parameters")
        upgraded = jax.tree.map(jnp.asarray, checkpoint.upgrade_actor_params(params))
        return cls(ckpt.config, upgraded, checkpoint.legacy_layout(params))

    def initial_hidden(self, n_agents: int, batch_shape: tuple = ()) -> jax.Array:
        """The hidden state of every agent at the start of an episode."""
        return jnp.zeros((*batch_shape, n_agents, self.hidden_dim))

    def logits(self, obs: Observation, hidden):
        """(masked logits [..., A, N_ACTIONS], next hidden [..., A, H])."""
        return self._logits(obs, hidden)

    def _logits_impl(self, obs: Observation, hidden):
        lead = obs.tokens.shape[:-2]
        flat = lambda x, keep: x.reshape((-1,) + x.shape[len(x.shape) - keep:])  # noqa: E731
        tokens = jnp.asarray(obs.tokens)
        if self.legacy:  # the older layout: only the self token carried a heading
            own = tokens[..., 3 + SELF:4 + SELF] > 0.5
            tokens = tokens.at[..., 7:9].set(jnp.where(own, tokens[..., 7:9], 0.0))
        h, logits = self.actor.apply(
            self.params, flat(hidden, 1), flat(tokens, 2), flat(obs.token_mask, 1),
            flat(obs.action_mask, 1), jnp.zeros((flat(hidden, 1).shape[0],), bool))
        return logits.reshape(lead + logits.shape[-1:]), h.reshape(lead + h.shape[-1:])

    def _act_impl(self, obs, hidden, key):
        logits, hidden = self._logits_impl(obs, hidden)
        if key is None:
            action = jnp.argmax(logits, axis=-1)
        else:
            action = jax.random.categorical(key, logits)
        return action.astype(jnp.int32), hidden

    def act(self, obs: Observation, hidden, key=None):
        """Greedy (`key` None) or sampled actions for every agent, and the next hidden state."""
        return self._act(obs, hidden, key)

    def as_actor(self, name: str, target_view: str, greedy: bool = True) -> Actor:
        """This policy as an `rl.task.actor.Actor`, acting greedily (argmax) or, with `greedy` off,
        sampling with the key it is given."""
        return Actor(lambda obs, hidden, key: self.act(obs, hidden, None if greedy else key), self.hidden_dim,
                     name, target_view)
