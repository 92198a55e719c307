"""The `Actor` record: one thing that acts in the task, as the episode loop runs it, whatever made it
(a trained checkpoint, a checkpoint behind the keep-clear shield, a scripted planner): its acting
function, the width of the hidden state it carries, its name, and the target view it reads. It
travels whole from where it is made (eval.policies, eval.shield, the trainer's evaluation) through
the runner to the loop (rl.learn.episodes), so the function and its hidden width never part."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Actor:
    act: Callable  # act_fn(obs, hidden, key) -> (action, hidden), agents on the axis after the envs'
    hidden_dim: int  # width of the hidden state it carries (zeros at an episode's start)
    name: str  # as printed and written to results.json
    target_view: str  # rl.task.TaskConfig.target_view it was trained with ('all' for the scripted ones)

    def on(self, cfg):
        """An eval config with this actor's target view."""
        return dataclasses.replace(cfg, target_view=self.target_view)


def policy_act(policy, greedy: bool = True):
    """A `rl.learn.policy.Policy` as an `act_fn` (argmax when `greedy`, else sampled)."""
    return lambda obs, hidden, key: policy.act(obs, hidden, None if greedy else key)


def policy_actor(policy, name: str, target_view: str, greedy: bool = True) -> Actor:
    """A `rl.learn.policy.Policy` as an Actor (`policy_act`)."""
    return Actor(policy_act(policy, greedy), policy.hidden_dim, name, target_view)
