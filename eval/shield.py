"""A keep-clear shield around a learned policy: the policy ranks the actions, the circle baseline's
collision planner (rl.baselines.keep_clear_action) picks the best-ranked one that keeps clear.

Why: the n-vs-n policies follow their targets at ~50 m and meet each other there; trained with the
the paper's -1 per collision step they took that trade in ~40 % of 3v3 episodes (BENCHMARKS.md,
"Learned policies and curriculum"). The shield reads only each agent's own observation tokens and its memory
of its mates, like the baseline, so it runs unchanged in both worlds; with one agent it is the
greedy policy itself.

    actor = shielded(policy, heading_gain, speed, name, target_view)   # an rl.task.actor.Actor

The hidden state is the policy's followed by the planner's (zeros at the episode start).
"""
from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from rl import baselines
from rl.learn.policy import Policy
from rl.task.actor import Actor


def shielded(policy: Policy, heading_gain: float, speed: float, name: str, target_view: str) -> Actor:
    """`policy`, greedy, behind the keep-clear planner, as the Actor `name` + shield."""
    inner = policy.hidden_dim

    def act(obs, hidden, key):
        del key  # greedy: the planner needs a ranking, not a sample
        logits, policy_hidden = policy.logits(obs, hidden[..., :inner])
        n_agents = obs.tokens.shape[-3]
        if n_agents == 1:
            return jnp.argmax(logits, axis=-1).astype(jnp.int32), hidden.at[..., :inner].set(policy_hidden)
        baselines.check_team_size(n_agents, "the shield")
        # rank 0 = the policy's first choice; masked actions (-inf logits) are excluded by the mask
        rank = jnp.argsort(jnp.argsort(-logits, axis=-1), axis=-1).astype(jnp.float32)
        plan = partial(baselines.keep_clear_action, rule=baselines.SHIELD)
        per_agent = jax.vmap(plan, in_axes=(0, 0, 0, 0, 0, None, None, None))
        per_env = jax.vmap(lambda r, t, m, a, h: per_agent(r, t, m, a, h, n_agents, heading_gain, speed))
        action, planner_hidden = per_env(rank, obs.tokens, obs.token_mask, obs.action_mask,
                                         hidden[..., inner:])
        return action, jnp.concatenate([policy_hidden, planner_hidden], axis=-1)

    return Actor(act, inner + baselines.HIDDEN_DIM, f"{name} + shield", target_view)
