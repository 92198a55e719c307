"""The learner: MAPPO / TransfMAPPO (`mappo`, `rollout`, `networks`), its stage table (`presets`)
and config, the trainers (`python -m rl.learn.train`, `rl.learn.curriculum`, `rl.learn.imitate`),
checkpoints and the shipped policy (`checkpoint`, `policy`, `export`), the one episode loop
(`episodes`) and the device mesh it splits envs over (`sharding`). It builds on `rl.task` and the
planners; only `eval`, `bench` and `scripts` import it."""
