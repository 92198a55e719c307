"""The evaluation scenarios of the paper's Table II and the paper's values for each.

Each config fixes the team (agents vs targets), the targets' speed as a fraction of the agents',
the episode length, the reward the policy was trained for, and the follow radius (100 m for fast
targets, docs/task.md). `PAPER[config]` holds Table II's (JaxLrauv, Gazebo) pairs.
"""
from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass

from rl.task import LOST_PINGS, TaskConfig
from rl.task.trackers.particle_filter import ESTIMATES, MOTION_PRESETS


@dataclass(frozen=True)
class EvalConfig:
    n_agents: int
    n_targets: int
    target_speed: float  # fraction of the agents' speed
    steps: int  # task steps per episode
    reward: str  # 'tracking' | 'follow'
    follow_radius: float  # m
    policy: str  # shipped checkpoint, relative to the repository root
    target_view: str = "all"  # rl.task.TaskConfig.target_view: set from the policy's checkpoint
    lost_pings: str = TaskConfig.pf_lost_pings  # 'ignore' (the paper's filter) | 'weigh'
    estimate: str = TaskConfig.pf_estimate  # the particle filter's point estimate: 'mean' | 'median'
    motion: str = TaskConfig.pf_motion  # the particle filter's motion model (MOTION_PRESETS)


CONFIGS = {
    "1v1slow": EvalConfig(1, 1, 0.3, 300, "tracking", 50.0, "policies/1v1slow.msgpack"),
    "1v1fast": EvalConfig(1, 1, 0.6, 1000, "tracking", 100.0, "policies/1v1fast.msgpack"),
    # one actor for every team (policies/README.md)
    "3v1": EvalConfig(3, 1, 0.8, 1000, "tracking", 100.0, "policies/fleet.msgpack"),
    "3v3": EvalConfig(3, 3, 0.5, 300, "follow", 50.0, "policies/fleet.msgpack"),
    "5v5": EvalConfig(5, 5, 0.5, 300, "follow", 50.0, "policies/fleet.msgpack"),
}

# Paper Table II: metric -> (JaxLrauv, Gazebo). Distances and errors in m, probabilities in %.
PAPER = {
    "1v1slow": {"distance": (55.2, 59.1), "tracking_error": (5.12, 5.89), "p_collision": (0, 0), "p_lose_target": (0, 0)},
    "1v1fast": {"distance": (110.2, 121.0), "tracking_error": (17.40, 20.33), "p_collision": (0, 0), "p_lose_target": (5.00, 7.14)},
    "3v1": {"distance": (200.1, 217.6), "tracking_error": (2.65, 3.03), "p_collision": (0, 15.32), "p_lose_target": (0, 0)},
    "3v3": {"distance": (42.2, 45.3), "tracking_error": (4.85, 5.29), "p_collision": (0.5, 5.00), "p_lose_target": (3.50, 5.00)},
    "5v5": {"distance": (46.1, 49.2), "tracking_error": (3.80, 4.25), "p_collision": (2.1, 10.00), "p_lose_target": (4.10, 5.26)},
}


def get_config(name: str) -> EvalConfig:
    if name not in CONFIGS:
        raise ValueError(f"unknown config {name!r}; valid configs: {', '.join(CONFIGS)}")
    return CONFIGS[name]


def get_team_config(name: str) -> EvalConfig:
    """A config whose agents can collide (two or more of them), for the collision benchmarks."""
    cfg = get_config(name)
    if cfg.n_agents < 2:
        raise ValueError(f"{name} has one agent: no pair can collide")
    return cfg


def add_filter_args(ap: argparse.ArgumentParser) -> None:
    """The particle filter's settings as command-line flags (default: the task's)."""
    ap.add_argument("--lost-pings", choices=LOST_PINGS,
                    help="what the particle filter makes of a ping it knows was lost: 'ignore' "
                         "(the paper's filter) or 'weigh' (evidence that the target is out of range); "
                         "default: the task's")
    ap.add_argument("--estimate", choices=ESTIMATES,
                    help="the particle filter's point estimate: the particles' 'mean' or spatial "
                         "'median'; default: the task's")
    ap.add_argument("--motion", choices=sorted(MOTION_PRESETS),
                    help="the particle filter's motion model (rl/task/trackers/particle_filter.py: 'paper' "
                         "is the paper's); default: the task's")


def with_filter_args(cfg: EvalConfig, args: argparse.Namespace) -> EvalConfig:
    """cfg with the filter flags of `add_filter_args` that were given."""
    return dataclasses.replace(cfg, lost_pings=args.lost_pings or cfg.lost_pings,
                               estimate=args.estimate or cfg.estimate, motion=args.motion or cfg.motion)


def filter_settings(cfg: EvalConfig) -> dict:
    """The filter settings for a results file."""
    return {"lost_pings": cfg.lost_pings, "estimate": cfg.estimate, "motion": cfg.motion}
