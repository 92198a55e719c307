"""Rollouts as one `lax.scan`, with a behaviour hook (who acts, what is recorded: PPO's sampling
or imitation's DAgger mixture), and the replay of stored sequences through recurrent networks.

Batch layout, used everywhere: environments are vmapped on axis 0 and agents stay on axis 1 of
each env ([N, A, ...]); the learners see them flattened **env-major**, row b = env * A + agent
([B = N*A, ...]). Per-env quantities (done) are repeated per agent in that same order, so
observations, world state, rewards, dones, hidden states and values of row b all belong to the
same (env, agent). `tests/test_alignment.py` checks this.
"""
from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

from rl.task.spaces import Observation


def flatten_agents(x):
    """[N, A, ...] -> [N*A, ...], env-major."""
    return x.reshape((x.shape[0] * x.shape[1],) + x.shape[2:])


def unflatten_agents(x, n_agents: int):
    """[N*A, ...] -> [N, A, ...], inverse of `flatten_agents`."""
    return x.reshape((x.shape[0] // n_agents, n_agents) + x.shape[1:])


def per_agent(x, n_agents: int):
    """A per-env array [N, ...] repeated for each agent, as rows [N*A, ...] in env-major order."""
    return jnp.repeat(x, n_agents, axis=0)


@struct.dataclass
class EnvCarry:
    """What a rollout advances: the envs and everything recurrent about the learners in them."""

    env_state: Any  # [N] env states
    obs: Observation  # [N, A, ...] the current observation
    reset: jax.Array  # [B] bool, True where `obs` is the first of an episode
    actor_h: jax.Array  # [B, H]
    critic_h: jax.Array  # [B, H]
    ep_return: jax.Array  # [N] running undiscounted return (mean over agents) of the current episode


@struct.dataclass
class Transition:
    """One step of every (env, agent) row; stacked by the scan to [T, B, ...]."""

    obs: Observation  # [B, ...] flattened observation the action was taken on
    reset: jax.Array  # [B] bool
    action: jax.Array  # [B] int32
    logp: jax.Array  # [B]
    value: jax.Array  # [B]
    reward: jax.Array  # [B]
    done: jax.Array  # [B] bool, the episode ended with this step


def log_prob(logits, actions):
    """log pi(action) per row."""
    return jnp.take_along_axis(jax.nn.log_softmax(logits), actions[..., None], axis=-1)[..., 0]


def flat_obs(obs: Observation) -> Observation:
    return jax.tree.map(flatten_agents, obs)


class Step(NamedTuple):
    """What one step of the rollout gives its behaviour to record: the flattened observation acted
    on, the actor's logits and the critic's value there, the executed action [B] and what the
    behaviour's `act` returned beside it, the rewards [N, A], the dones per row [B] and per env [N],
    and the task's infos."""

    obs: Observation
    logits: jax.Array
    value: jax.Array
    action: jax.Array
    aux: Any
    reward: jax.Array
    done_rows: jax.Array
    done: jax.Array
    info: dict


class Sample:
    """PPO's behaviour: every row samples the actor's logits; a `Transition` is recorded, with the
    running episode return (`EnvCarry.ep_return`) kept for the metrics."""

    def split(self, key):
        """(the acting key, the envs' key) of one step."""
        k_act, k_env = jax.random.split(key)
        return k_act, k_env

    def act(self, key, carry, logits):
        """(action [B], log-probability [B]): a sample of the actor."""
        action = jax.random.categorical(key, logits).astype(jnp.int32)
        return action, log_prob(logits, action)

    def finish(self, before, after, step: Step):
        """(carry, record, metrics) of a step: `after` is `before` advanced past the step."""
        ep_return = before.ep_return + step.reward.mean(axis=1)
        metrics = {
            "tracking_error": step.info["tracking_error"].mean(),
            "collision": step.info["collision"].astype(jnp.float32).mean(),
            "episodes": step.done.sum(),
            "return_sum": jnp.where(step.done, ep_return, 0.0).sum(),
        }
        transition = Transition(step.obs, before.reset, step.action, step.aux, step.value,
                                flatten_agents(step.reward), step.done_rows)
        return after.replace(ep_return=jnp.where(step.done, 0.0, ep_return)), transition, metrics


SAMPLE = Sample()


def rollout(env, env_params, actor_fn: Callable, critic_fn: Callable, carry, key, num_steps: int,
            behaviour=SAMPLE):
    """Run `num_steps` steps of every env, the actor and critic stepped on every row.

    actor_fn(h, tokens, token_mask, action_mask, reset) -> (h, logits) and
    critic_fn(h, world_tokens, reset) -> (h, value) act on flattened [B, ...] rows. `behaviour` is
    the hook that says who acts and what is recorded: its `split(key)` gives a step's acting and env
    keys, `act(key, carry, logits) -> (action [B], aux)` chooses the executed actions, and
    `finish(before, after, Step) -> (carry, record, metrics)` keeps its own part of the carry and
    records the step. `carry` is an `EnvCarry` or any struct with its env_state, obs, reset,
    actor_h and critic_h fields. The default, `SAMPLE` (PPO's), returns (carry, transitions
    [T, B], last_value [B], metrics) where metrics are per-step means [T] ('tracking_error',
    'collision') and per-step sums over finished episodes ('episodes', 'return_sum'); imitation
    (rl.learn.imitate) runs its DAgger mixture of teacher and student through the same loop.
    """
    n_agents = carry.obs.tokens.shape[1]
    step_env = jax.vmap(env.step, in_axes=(0, 0, 0, None))

    def step(carry, key):
        k_act, k_env = behaviour.split(key)
        obs = flat_obs(carry.obs)
        actor_h, logits = actor_fn(carry.actor_h, obs.tokens, obs.token_mask, obs.action_mask,
                                   carry.reset)
        critic_h, value = critic_fn(carry.critic_h, obs.world_tokens, carry.reset)
        action, aux = behaviour.act(k_act, carry, logits)
        env_keys = jax.random.split(k_env, carry.obs.tokens.shape[0])
        next_obs, env_state, reward, done, info = step_env(
            env_keys, carry.env_state, unflatten_agents(action, n_agents), env_params)
        done_rows = per_agent(done, n_agents)
        after = carry.replace(env_state=env_state, obs=next_obs, reset=done_rows, actor_h=actor_h,
                              critic_h=critic_h)
        carry, record, metrics = behaviour.finish(
            carry, after, Step(obs, logits, value, action, aux, reward, done_rows, done, info))
        return carry, (record, metrics)

    carry, (records, metrics) = jax.lax.scan(step, carry, jax.random.split(key, num_steps))
    _, last_value = critic_fn(carry.critic_h, flat_obs(carry.obs).world_tokens, carry.reset)
    return carry, records, last_value, metrics


def replay(net_fn: Callable, h0, inputs: tuple, reset):
    """Re-run a recurrent network over stored sequences: inputs are [T, B', ...] arrays, reset
    [T, B'], h0 [B', H] the hidden state the rollout started from.

    Returns the network's per-step outputs [T, B', ...]; with unchanged parameters they equal what
    the rollout computed, which is what makes PPO's ratio start at 1.
    """
    def step(h, x):
        h, out = net_fn(h, *x)
        return h, out

    _, outputs = jax.lax.scan(step, h0, (*inputs, reset))
    return outputs
