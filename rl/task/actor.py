"""The `Actor` record: one thing that acts in the task, whatever made it (a scripted planner,
rl.baselines.scripted; a trained checkpoint, rl.learn.policy.Policy.as_actor; a checkpoint behind the
keep-clear shield, eval.shield): its acting function, the width of the hidden state it carries,
its name, and the target view it reads. It travels whole from where it is made through the runner
to the episode loop (rl.learn.episodes) and to imitation's teacher, so the function and its hidden
width never part. It names only the task's terms, so every floor above the task may hold one."""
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
