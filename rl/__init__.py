"""Multi-agent RL for acoustic target tracking, in floors that import only downward: the task
(`rl.task`: the UTracking env, its worlds, trackers and scenarios), the scripted planners on it
(`rl.baselines`, `rl.info_planner`), and the learner (`rl.learn`: MAPPO, the stages, training,
imitation, checkpoints). docs/architecture.md gives the rule and where each change goes."""
