"""The UTracking task, written once for every world: the environment (`env`), what it is made of
(spawn, targets, acoustics, trackers, observations, rewards, the clearance forecast) and the worlds
behind its `Dynamics` seam (`worlds.surrogate`, the fitted fast world; `worlds.mjx`, full physics),
and the targets' motions behind its `TargetMotion` seam (`targets`, `TARGET_MOTIONS`); the scenario
table and the one env builder (`scenarios.make`); the `Actor` record of whatever acts in the task
(`actor`). Nothing here knows of the learner."""
from rl.task.env import (PARAM_DEFAULTS, REWARD_KINDS, TARGET_MOTIONS, TARGET_VIEWS, TaskConfig, TaskParams,
                         TaskState, UTracking)

__all__ = ["PARAM_DEFAULTS", "REWARD_KINDS", "TARGET_MOTIONS", "TARGET_VIEWS", "TaskConfig", "TaskParams",
           "TaskState", "UTracking"]
