"""The MAPPO core, top to bottom: GAE and PPO's clipped losses, initialisation, one update (rollout,
GAE, PPO epochs over minibatches of whole (env, agent) sequences, separate actor and critic
optimisers), and whole runs as `lax.scan`.

`MAPPO(config, env, env_params)` is network-agnostic: the family comes from `rl.learn.networks`.
`train(key)` is one pure function of the key, so `jax.jit(jax.vmap(algo.train))(keys)` trains
several seeds at once; `run(state, n)` advances a `RunnerState` by n updates (checkpointed runs).

With a `mesh` (`rl.learn.sharding.env_mesh()`), the env carry, the rollout's transitions and each
shuffled minibatch are kept split over the devices along their env / (env, agent) axis by sharding
constraints; the maths is unchanged, so the result is the one-device result up to the order of
float sums (`rl.learn.train` places the state: env batch sharded, networks replicated).
"""
from __future__ import annotations

from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct
from flax.training.train_state import TrainState

from rl.learn.config import TrainConfig
from rl.learn.networks import hidden_dim, make_networks
from rl.learn.rollout import EnvCarry, flat_obs, log_prob, replay, rollout
from rl.learn.sharding import constrain_batch

# -- the maths: generalised advantage estimation and PPO's clipped losses (pure functions) --------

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


@struct.dataclass
class RunnerState:
    """Everything a run carries from one update to the next (and what a checkpoint stores)."""

    actor: TrainState
    critic: TrainState
    env: EnvCarry
    key: jax.Array
    update: jax.Array  # int32, updates done so far


def make_optimizer(config: TrainConfig, lr: float):
    """Global-norm clip then Adam, with the learning rate annealed linearly to 0 if configured."""
    if config.anneal_lr:
        n = config.num_updates * config.update_epochs * config.num_minibatches
        lr = optax.linear_schedule(lr, 0.0, n)
    return optax.chain(optax.clip_by_global_norm(config.max_grad_norm), optax.adam(lr, eps=1e-5))


class MAPPO:
    """PPO with a centralised critic for one (config, env, env_params)."""

    def __init__(self, config: TrainConfig, env: Any, env_params: Any, mesh=None):
        if config.stagger_episodes and not hasattr(env, "stagger"):
            raise ValueError(f"stagger_episodes needs the env to have stagger(key, state, params); "
                             f"{type(env).__name__} has none: give it one or set "
                             f"stagger_episodes=false")
        self.config = config
        self.mesh = mesh  # a 1-D `rl.learn.sharding.env_mesh()` to split the env batch over, or None
        self.env = env
        self.env_params = env_params
        self.actor, self.critic = make_networks(config)
        self.hidden_dim = hidden_dim(config)

    def reset_envs(self, key) -> EnvCarry:
        """Fresh episodes in every env (at staggered steps, `stagger_episodes`), zero hidden states."""
        c = self.config
        k_reset, k_stagger = jax.random.split(key)
        obs, env_state = jax.vmap(self.env.reset, in_axes=(0, None))(
            jax.random.split(k_reset, c.num_envs), self.env_params)
        if c.stagger_episodes:
            obs, env_state = jax.vmap(self.env.stagger, in_axes=(0, 0, None))(
                jax.random.split(k_stagger, c.num_envs), env_state, self.env_params)
        h = jnp.zeros((c.batch_size, self.hidden_dim))
        return EnvCarry(env_state, obs, jnp.ones((c.batch_size,), bool), h, h,
                        jnp.zeros((c.num_envs,)))

    def init(self, key) -> RunnerState:
        c = self.config
        k_env, k_actor, k_critic, k_run = jax.random.split(key, 4)
        carry = constrain_batch(self.reset_envs(k_env), self.mesh, 0)
        obs = flat_obs(carry.obs)
        actor_params = self.actor.init(k_actor, carry.actor_h, obs.tokens, obs.token_mask,
                                       obs.action_mask, carry.reset)
        critic_params = self.critic.init(k_critic, carry.critic_h, obs.world_tokens, carry.reset)
        actor = TrainState.create(apply_fn=self.actor.apply, params=actor_params,
                                  tx=make_optimizer(c, c.actor_lr))
        critic = TrainState.create(apply_fn=self.critic.apply, params=critic_params,
                                   tx=make_optimizer(c, c.critic_lr))
        return RunnerState(actor, critic, carry, k_run, jnp.zeros((), jnp.int32))

    def update(self, state: RunnerState):
        """One PPO update. Returns (state, metrics: dict of scalars)."""
        c = self.config
        key, k_roll, k_epochs = jax.random.split(state.key, 3)
        shard = partial(constrain_batch, mesh=self.mesh)  # keep the env axis split over devices
        env_carry = shard(state.env, axis=0)
        actor_h0, critic_h0 = env_carry.actor_h, env_carry.critic_h
        carry, tr, last_value, roll_metrics = rollout(
            self.env, self.env_params, partial(self.actor.apply, state.actor.params),
            partial(self.critic.apply, state.critic.params), env_carry, k_roll, c.num_steps)
        carry, tr = shard(carry, axis=0), shard(tr, axis=1)
        adv, targets = shard(gae(tr.reward * c.reward_scale, tr.value, tr.done, last_value,
                                 c.gamma, c.gae_lambda), axis=1)

        def actor_loss(params, tr_mb, h0, adv_mb):
            obs = tr_mb.obs
            logits = replay(partial(self.actor.apply, params), h0,
                            (obs.tokens, obs.token_mask, obs.action_mask), tr_mb.reset)
            logp = log_prob(logits, tr_mb.action)
            pg = policy_loss(logp, tr_mb.logp, normalise(adv_mb), c.clip_eps)
            ent = entropy(logits).mean()
            kl = (tr_mb.logp - logp).mean()
            return pg - c.ent_coef * ent, {"policy_loss": pg, "entropy": ent, "approx_kl": kl}

        def critic_loss(params, tr_mb, h0, targets_mb):
            values = replay(partial(self.critic.apply, params), h0, (tr_mb.obs.world_tokens,),
                            tr_mb.reset)
            loss = value_loss(values, tr_mb.value, targets_mb, c.value_clip_eps)
            return loss, {"value_loss": loss}

        def minibatch(nets, idx):
            actor, critic = nets
            # sequences are columns of [T, B]; the gathered minibatch is split over devices again
            take = lambda x: shard(x[:, idx], axis=1)  # noqa: E731
            tr_mb = jax.tree.map(take, tr)
            a_grad, a_info = jax.grad(actor_loss, has_aux=True)(
                actor.params, tr_mb, shard(actor_h0[idx], axis=0), take(adv))
            c_grad, c_info = jax.grad(critic_loss, has_aux=True)(
                critic.params, tr_mb, shard(critic_h0[idx], axis=0), take(targets))
            return (actor.apply_gradients(grads=a_grad),
                    critic.apply_gradients(grads=c_grad)), {**a_info, **c_info}

        def epoch(nets, k):
            perm = jax.random.permutation(k, c.batch_size)
            return jax.lax.scan(minibatch, nets, perm.reshape(c.num_minibatches, -1))

        (actor, critic), losses = jax.lax.scan(
            epoch, (state.actor, state.critic), jax.random.split(k_epochs, c.update_epochs))
        episodes = roll_metrics["episodes"].sum()
        metrics = {
            **jax.tree.map(jnp.mean, losses),
            "return": roll_metrics["return_sum"].sum() / jnp.maximum(episodes, 1),
            "episodes": episodes,
            "tracking_error": roll_metrics["tracking_error"].mean(),
            "collision_rate": roll_metrics["collision"].mean(),
        }
        return RunnerState(actor, critic, carry, key, state.update + 1), metrics

    def run(self, state: RunnerState, n_updates: int):
        """`n_updates` updates as one scan. Returns (state, metrics stacked over updates)."""
        return jax.lax.scan(lambda s, _: self.update(s), state, None, length=n_updates)

    def train(self, key):
        """The whole run from `key`: (final state, per-update metrics). Jit and vmap freely."""
        return self.run(self.init(key), self.config.num_updates)
