"""Curriculum presets (docs/task.md, "How the agents learn") and the environment each config builds.

Stages (`task` -> `rl.task.TaskConfig`, `task_params` -> `UTracking.default_params`):
'1v1' (tracking, erratic fast 0.6x target, horizon 128) and '1v1slow' (0.3x target);
horizon extensions '1v1_h256', '1v1_h512', '1v1_h1024'; '1v1_near' (1v1_h1024 with the
training-only proximity term: the 1v1fast policy); n-vs-n follow '2v2'..'5v5' (0.5x
targets, as the 3v3 and 5v5 eval configs); n-vs-1 very fast (0.8x) tracking '2v1', '3v1'; the fleet rows fine-tuned from the imitation start
(rl.learn.imitate) '3v1_ft', '3v3_ft', '5v5_ft'.
`STAGES[name]` is one row of the stage table: its TrainConfig over `BASE`, the stage whose checkpoint it
starts from (`python -m rl.learn.train --preset 2v2 --init runs/1v1_h1024/checkpoint.msgpack
--reset-critic`), whether the critic is reset there (where the paper resets it), its env steps in
`python -m rl.learn.curriculum` and the scenario its policy ships as.
Defaults are sized for one H100: TransfMAPPO 1v1 at 2048 envs trains at ~100k env steps/s there
(BENCHMARKS.md), so '1v1slow' (30M env steps, 114 updates of 2048 envs x 128 steps) takes ~5 min
and `--minutes 2` stops it after ~12M. One progress line (and a chance to stop) every 2 updates.
`CPU_OVERRIDES` (--cpu, the default where JAX sees no GPU) shrinks a run to a laptop, with a progress
line after every update.
"""
from __future__ import annotations

from dataclasses import dataclass

from rl.learn.config import TrainConfig
from rl.task.scenarios import SCENARIOS, make

# Everything the stages share (GPU-sized).
BASE = dict(network="transformer", num_envs=2048, num_steps=128, update_epochs=4,
            num_minibatches=4, actor_lr=5e-4, critic_lr=5e-4, ent_coef=0.01, total_steps=100_000_000,
            log_every=2)

# Particles per filter in training: the filter's cost is linear in them and 2000 track as well on
# average as the task's (the paper's) 5000, which the evaluation keeps for its tails (rl.task.TaskConfig).
TRAIN_PARTICLES = 2000


def _stage(scenario, horizon=128, view="all", team=None, reward=None, **train):
    """A stage on the eval scenario `scenario` (rl.task.scenarios.SCENARIOS): its team (or `team`,
    (agents, targets), for a curriculum step between scenarios), its reward (or `reward`) and its
    targets' speed, at the training horizon `horizon`."""
    row = SCENARIOS[scenario]
    n_agents, n_targets = team or (row.n_agents, row.n_targets)
    return dict(task=dict(n_agents=n_agents, n_targets=n_targets, target_view=view,
                          n_particles=TRAIN_PARTICLES),
                task_params=dict(reward_kind=reward or row.reward, target_speed=row.target_speed,
                                 horizon=horizon), **train)


def _team_stage(scenario, horizon, view, team=None, reward=None, **train):
    """A stage with teammates. More gradient steps per sample at a constant learning rate: with the
    base's 4 minibatches, annealed, the GPU 2v2 / 3v3 stages (23 / 30 updates) did not learn where a
    CPU run of 7.7x the gradient steps on half the samples did (BENCHMARKS.md, "Learned policies and
    curriculum"); a gradient step replays 128 sequential steps, ~75 ms on an H100 whatever its width. The
    reward's keep-clear distance is 25 m (the collision metric stays at d_safe = 10 m), as the
    shipped 3v3 policy was fine-tuned."""
    stage = _stage(scenario, horizon, view, team, reward, num_minibatches=8, anneal_lr=False, **train)
    stage["task_params"]["keep_clear"] = 25.0
    return stage


def _near_stage():
    """1v1fast's shipped stage: 1v1_h1024 fine-tuned at a constant learning rate with the proximity
    term (rl/task/rewards.py: + 0.3 within 50 m of the target, none beyond 150 m). Its parent trailed the
    target at ~132 m, where one observer's range-only floor is ~21 m against ~16 m at 60 m
    (BENCHMARKS.md, "Learned policies and curriculum")."""
    stage = _stage("1v1fast", 1024, num_envs=512, anneal_lr=False, actor_lr=2.5e-4, critic_lr=2.5e-4)
    stage["task_params"].update(proximity_weight=0.3, proximity_near=50.0, proximity_far=150.0)
    return stage


def _fine_tune_stage(scenario: str):
    """A fleet row fine-tuned by PPO from the imitation start (rl.learn.imitate: a scripted planner
    cloned, policies/warmstart_imitate.msgpack): the tracking reward whatever the row (the rows are judged on the tracking error), a
    collision within the 25 m keep-clear margin at any instant of a step costs 3 (the policy runs
    without the shield), and a small constant learning rate so that the first updates, with a
    critic fitted to another reward, do not undo the cloned behaviour."""
    stage = _team_stage(scenario, 1024, "assigned", reward="tracking",
                        num_envs=1024 if SCENARIOS[scenario].n_agents <= 3 else 512, actor_lr=1e-4,
                        critic_lr=2.5e-4)
    stage["task_params"]["collision_penalty"] = 3.0
    return stage


# The fine-tunes sized for the 2-core CPU: 500 particles per filter (at 2000 the filters are most of
# a step; at 200 the fleet actor loses its 3v3 targets: 25.3 m and 8.3 % of steps lost against 17.05 m
# and 2.4 % at 500, 8 surrogate episodes of 300 steps), and one epoch over two minibatches: on the CPU
# the networks are most of an update (an epoch of actor and critic gradients is 18 MFLOP per 3v3 env
# step against 6 for the rollout's forward passes), so each sample is learned from once, and the
# second minibatch still sees PPO's clip. 32-step rollouts replay a little faster than 64-step ones.
# BENCHMARKS.md, "Training throughput".
FINE_TUNE_CPU = dict(num_envs=64, num_steps=32, num_minibatches=2, update_epochs=1, task=dict(n_particles=500))


@dataclass(frozen=True)
class Stage:
    config: dict  # TrainConfig fields over BASE
    parent: str | None = None  # the stage it starts from; IMITATION: an rl.learn.imitate checkpoint
    reset_critic: bool = False  # the critic starts afresh (where the paper resets it)
    curriculum_steps: int | None = None  # env steps in `python -m rl.learn.curriculum`; None: not a stage of it
    ships: str | None = None  # the eval scenario whose policy `rl.learn.curriculum --export` makes of it
    cpu: dict | None = None  # its CPU sizing over CPU_OVERRIDES (TrainConfig fields; `task` fields merged)


# The pseudo-parent of the fine-tune stages: the checkpoint of an rl.learn.imitate run (rl/learn/imitate.py).
IMITATION = "imitate"

# The curriculum's env steps (whole updates of each preset), first sized for three 10-minute device
# calls from two measured rates. Measured on one H200 (2026-12-13, BENCHMARKS.md): the stages to
# 1v1_h1024 took 161 / 95 / 148 / 128 s (25-34 s of each compiling), 2v2 ~38k env steps/s, 3v3 ~19k,
# 4v4 ~17k: the whole list is ~24 minutes of device time (1v1_near included), too long to run with
# an eval within 30 minutes. The team stages now take 8 minibatches (`_team_stage`): on an H100, 3v3
# at 640 envs measured 5.4 s per update against 4.2 s with 4, so they cost ~30 % more wall time than
# these rates. 1v1_near: the shipped 1v1fast fine-tune (126 updates in 254 s on one H200,
# 2026-12-16). The table's order is the curriculum's: every stage after its parent.
STAGES: dict[str, Stage] = {
    "1v1": Stage(_stage("1v1fast"), curriculum_steps=12_058_624),
    "1v1slow": Stage(_stage("1v1slow", total_steps=30_000_000)),
    "1v1_h256": Stage(_stage("1v1fast", 256, num_envs=1024), "1v1", curriculum_steps=3_932_160),
    "1v1_h512": Stage(_stage("1v1fast", 512, num_envs=512), "1v1_h256", curriculum_steps=3_932_160),
    "1v1_h1024": Stage(_stage("1v1fast", 1024, num_envs=512), "1v1_h512", curriculum_steps=3_670_016),
    "1v1_near": Stage(_near_stage(), "1v1_h1024", curriculum_steps=8_257_536, ships="1v1fast"),
    # at the speed of the 3v3 / 5v5 eval scenarios; each agent is shown only its assigned target
    # (rl.task.TaskConfig.target_view; BENCHMARKS.md, "Learned policies and curriculum": with every target
    # shown, 2v2-4v4 learned to flee, while the 1v1 policy tracks one assigned target)
    "2v2": Stage(_team_stage("3v3", 1024, "assigned", (2, 2), num_envs=1024), "1v1_h1024",
                 reset_critic=True, curriculum_steps=3_014_656),
    "3v3": Stage(_team_stage("3v3", 1024, "assigned", num_envs=640), "2v2",
                 curriculum_steps=2_457_600, ships="3v3"),
    "4v4": Stage(_team_stage("5v5", 1024, "assigned", (4, 4), num_envs=512), "3v3",
                 curriculum_steps=1_310_720),
    "5v5": Stage(_team_stage("5v5", 1024, "assigned", num_envs=384), "4v4",
                 curriculum_steps=1_572_864, ships="5v5"),
    "2v1": Stage(_team_stage("3v1", 1024, "all", (2, 1), num_envs=1024), "1v1_h1024",
                 reset_critic=True, curriculum_steps=3_014_656),
    "3v1": Stage(_team_stage("3v1", 1024, "all", num_envs=1024), "2v1",
                 curriculum_steps=3_014_656, ships="3v1"),
    # the shipped fleet rows: PPO from `python -m rl.learn.imitate`
    **{f"{name}_ft": Stage(_fine_tune_stage(name), IMITATION, cpu=FINE_TUNE_CPU) for name in ("3v1", "3v3", "5v5")},
}


def get_stage(name: str) -> Stage:
    if name not in STAGES:
        raise ValueError(f"unknown preset {name!r}; known: {sorted(STAGES)}")
    return STAGES[name]


CPU_OVERRIDES = dict(num_envs=16, num_steps=64, num_minibatches=2, log_every=1)
CPU_EVAL_ENVS = 16  # the greedy evaluation at the end of a CPU-sized run (256 on a GPU)


def get_preset(name: str, cpu: bool = False, **overrides) -> TrainConfig:
    """The TrainConfig of stage `name`, optionally CPU-sized, with `overrides` on top."""
    stage = get_stage(name)
    values = {**BASE, **stage.config, "preset": name}
    if cpu:
        sizing = {**CPU_OVERRIDES, **(stage.cpu or {})}
        values.update(sizing, task={**values.get("task", {}), **sizing.get("task", {})})
    return TrainConfig.from_dict({**values, **overrides})


def _tuples(value):
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def make_env(config: TrainConfig):
    """(env, env_params) of `config`: the UTracking task on the fitted surrogate, built by
    rl.task.scenarios.make from the stage's task fields (its scenario's team, reward and speed)."""
    from rl.task.worlds.surrogate import SurrogateDynamics

    return make(None, SurrogateDynamics(), config.task_params,
                **{k: _tuples(v) for k, v in config.task.items()})
