"""What an evaluation runs: a scenario of the table (rl.task.scenarios, with its Table II row) and
the settings an eval run adds to it (the target view its policy was trained with, the particle
filter's settings). Filter flags for the command lines that evaluate.
"""
from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass

from rl.task import TaskConfig
from rl.task.scenarios import Scenario, get as get_scenario
from rl.task.trackers.particle_filter import FILTERS


@dataclass(frozen=True)
class EvalConfig(Scenario):
    target_view: str = "all"  # rl.task.TaskConfig.target_view: set from the policy's checkpoint
    filter: str = TaskConfig.pf_filter  # the particle filter: 'ours' | 'paper' (FILTERS)

    def task_fields(self) -> dict:
        """The TaskConfig fields this run sets beyond the team."""
        return dict(target_view=self.target_view, pf_filter=self.filter)


def get_config(name: str) -> EvalConfig:
    """The eval config of scenario `name`, with the task's default filter and the 'all' view."""
    scenario = get_scenario(name)
    return EvalConfig(**{f.name: getattr(scenario, f.name) for f in dataclasses.fields(Scenario)})


def get_team_config(name: str) -> EvalConfig:
    """A config whose agents can collide (two or more of them), for the collision benchmarks."""
    cfg = get_config(name)
    if cfg.n_agents < 2:
        raise ValueError(f"{name} has one agent: no pair can collide")
    return cfg


def add_filter_args(ap: argparse.ArgumentParser) -> None:
    """The particle filter as a command-line switch (default: the task's)."""
    ap.add_argument("--filter", choices=tuple(FILTERS),
                    help="the particle filter: 'ours' (the targets' turns on their schedule, spatial median, lost "
                         "pings weighed; docs/tracker.md) or 'paper' (the paper's, for reference); default: the task's")


def with_filter_args(cfg: EvalConfig, args: argparse.Namespace) -> EvalConfig:
    """cfg with the filter switch of `add_filter_args`, where it was given."""
    return dataclasses.replace(cfg, filter=args.filter or cfg.filter)


def filter_settings(cfg: EvalConfig) -> dict:
    """The filter setting for a results file."""
    return {"filter": cfg.filter}
