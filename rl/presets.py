"""Curriculum presets (docs/task.md, "How the agents learn") and the environment each config builds.

Stages (`task` -> `rl.task.TaskConfig`, `task_params` -> `UTracking.default_params`):
'1v1' (tracking, erratic fast 0.6x target, horizon 128) and '1v1slow' (0.3x target);
horizon extensions '1v1_h256', '1v1_h512', '1v1_h1024'; '1v1_near' (1v1_h1024 with the
training-only proximity term: the 1v1fast policy); n-vs-n follow '2v2'..'5v5' (0.5x
targets, as the 3v3 and 5v5 eval configs); n-vs-1 very fast (0.8x) tracking '2v1', '3v1'; the fleet rows fine-tuned from the imitation start
(rl.imitate) '3v1_ft', '3v3_ft', '5v5_ft'.
`PARENT[name]` is the stage whose checkpoint a stage is meant to start from (`python -m rl.train
--preset 2v2 --init runs/1v1_h1024/checkpoint.msgpack --reset-critic`); `RESET_CRITIC` lists the
stages where the paper resets the critic.
Defaults are sized for one H100: TransfMAPPO 1v1 at 2048 envs trains at ~100k env steps/s there
(BENCHMARKS.md), so '1v1slow' (30M env steps, 114 updates of 2048 envs x 128 steps) takes ~5 min
and `--minutes 2` stops it after ~12M. One progress line (and a chance to stop) every 2 updates.
`CPU_OVERRIDES` (--cpu, the default where JAX sees no GPU) shrinks a run to a laptop, with a progress
line after every update.
"""
from __future__ import annotations

from rl.config import TrainConfig

# Everything the stages share (GPU-sized).
BASE = dict(network="transformer", num_envs=2048, num_steps=128, update_epochs=4,
            num_minibatches=4, actor_lr=5e-4, critic_lr=5e-4, ent_coef=0.01, total_steps=100_000_000,
            log_every=2)

# Target speed as a fraction of the agents' speed (docs/task.md).
SLOW, MODERATE, FAST, VERY_FAST = 0.3, 0.5, 0.6, 0.8


# Particles per filter in training: the filter's cost is linear in them and 2000 track as well on
# average as the task's (the paper's) 5000, which the evaluation keeps for its tails (rl.task.TaskConfig).
TRAIN_PARTICLES = 2000


def _stage(n_agents, n_targets, reward, speed, horizon=128, view="all", **train):
    return dict(task=dict(n_agents=n_agents, n_targets=n_targets, target_view=view,
                          n_particles=TRAIN_PARTICLES),
                task_params=dict(reward_kind=reward, target_speed=speed, horizon=horizon), **train)


def _team_stage(n_agents, n_targets, reward, speed, horizon, view, **train):
    """A stage with teammates. More gradient steps per sample at a constant learning rate: with the
    base's 4 minibatches, annealed, the GPU 2v2 / 3v3 stages (23 / 30 updates) did not learn where a
    CPU run of 7.7x the gradient steps on half the samples did (BENCHMARKS.md, "Curriculum, session
    6"); a gradient step replays 128 sequential steps, ~75 ms on an H100 whatever its width. The
    reward's keep-clear distance is 25 m (the collision metric stays at d_safe = 10 m), as the
    shipped 3v3 policy was fine-tuned."""
    stage = _stage(n_agents, n_targets, reward, speed, horizon, view, num_minibatches=8,
                   anneal_lr=False, **train)
    stage["task_params"]["keep_clear"] = 25.0
    return stage


def _near_stage():
    """1v1fast's shipped stage: 1v1_h1024 fine-tuned at a constant learning rate with the proximity
    term (rl/task/rewards.py: + 0.3 within 50 m of the target, none beyond 150 m). Its parent trailed the
    target at ~132 m, where one observer's range-only floor is ~21 m against ~16 m at 60 m
    (BENCHMARKS.md "Session 13")."""
    stage = _stage(1, 1, "tracking", FAST, 1024, num_envs=512, anneal_lr=False, actor_lr=2.5e-4,
                   critic_lr=2.5e-4)
    stage["task_params"].update(proximity_weight=0.3, proximity_near=50.0, proximity_far=150.0)
    return stage


def _fine_tune_stage(n_agents, n_targets, speed, view):
    """A fleet row fine-tuned by PPO from the imitation start (rl.imitate: the circle planner
    cloned): the tracking reward whatever the row (the rows are judged on the tracking error), a
    collision within the 25 m keep-clear margin at any instant of a step costs 3 (the policy runs
    without the shield), and a small constant learning rate so that the first updates, with a
    critic fitted to another reward, do not undo the cloned behaviour."""
    stage = _team_stage(n_agents, n_targets, "tracking", speed, 1024, view,
                        num_envs=1024 if n_agents <= 3 else 512, actor_lr=1e-4, critic_lr=2.5e-4)
    stage["task_params"]["collision_penalty"] = 3.0
    return stage


PRESETS: dict[str, dict] = {
    "1v1": _stage(1, 1, "tracking", FAST),
    "1v1slow": _stage(1, 1, "tracking", SLOW, total_steps=30_000_000),
    **{f"1v1_h{h}": _stage(1, 1, "tracking", FAST, h, num_envs=max(512, 2048 * 128 // h))
       for h in (256, 512, 1024)},
    "1v1_near": _near_stage(),
    # at the speed of the 3v3 / 5v5 eval configs (eval.configs, the paper's Table II); each agent is
    # shown only its assigned target (rl.task.TaskConfig.target_view; BENCHMARKS.md "Curriculum":
    # with every target shown, 2v2-4v4 learned to flee, while the 1v1 policy tracks one assigned target)
    **{f"{n}v{n}": _team_stage(n, n, "follow", MODERATE, 1024, "assigned", num_envs=envs)
       for n, envs in ((2, 1024), (3, 640), (4, 512), (5, 384))},
    **{f"{n}v1": _team_stage(n, 1, "tracking", VERY_FAST, 1024, "all", num_envs=1024) for n in (2, 3)},
    # the shipped fleet rows: PPO from `python -m rl.imitate` (PARENT "imitate")
    "3v1_ft": _fine_tune_stage(3, 1, VERY_FAST, "assigned"),
    "3v3_ft": _fine_tune_stage(3, 3, MODERATE, "assigned"),
    "5v5_ft": _fine_tune_stage(5, 5, MODERATE, "assigned"),
}

PARENT = {"1v1": None, "1v1slow": None, "1v1_h256": "1v1", "1v1_h512": "1v1_h256",
          "1v1_h1024": "1v1_h512", "1v1_near": "1v1_h1024", "2v2": "1v1_h1024", "3v3": "2v2",
          "4v4": "3v3", "5v5": "4v4", "2v1": "1v1_h1024", "3v1": "2v1",
          "3v1_ft": "imitate", "3v3_ft": "imitate", "5v5_ft": "imitate"}
# The pseudo-parent of the fine-tune stages: the checkpoint of an rl.imitate run (rl/imitate.py).
IMITATION = "imitate"
RESET_CRITIC = ("2v2", "2v1")

CPU_OVERRIDES = dict(num_envs=16, num_steps=64, num_minibatches=2, log_every=1)
CPU_EVAL_ENVS = 16  # the greedy evaluation at the end of a CPU-sized run (256 on a GPU)


def get_preset(name: str, cpu: bool = False, **overrides) -> TrainConfig:
    """The TrainConfig of stage `name`, optionally CPU-sized, with `overrides` on top."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; known: {sorted(PRESETS)}")
    values = {**BASE, **PRESETS[name], "preset": name, **(CPU_OVERRIDES if cpu else {}), **overrides}
    return TrainConfig.from_dict(values)


def _tuples(value):
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def make_env(config: TrainConfig):
    """(env, env_params) of `config`: the UTracking task on the fitted surrogate."""
    from rl.task.worlds.surrogate import SurrogateDynamics
    from rl.task import TaskConfig, UTracking

    env = UTracking(TaskConfig(**{k: _tuples(v) for k, v in config.task.items()}),
                    dynamics=SurrogateDynamics())
    return env, env.default_params(**config.task_params)
