"""The trainers' --cpu / --full-size: the presets are sized for a GPU, so a run where JAX sees only a
CPU is CPU-sized (rl.learn.presets.CPU_OVERRIDES) unless the user asks for the preset's own sizes.
`python -m rl.learn.train` and `python -m rl.learn.curriculum` share it."""
from __future__ import annotations

import argparse


def add_size_args(parser: argparse.ArgumentParser) -> None:
    """--cpu / --full-size of the trainers: the presets are sized for a GPU (thousands of envs per
    update), which on a CPU runs for many minutes before the first update's line; so on a CPU they
    run CPU-sized (rl.learn.presets.CPU_OVERRIDES) unless --full-size is given."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--cpu", action="store_true",
                       help="CPU-sized run (rl.learn.presets.CPU_OVERRIDES), on any device; the default where "
                            "JAX has no GPU")
    group.add_argument("--full-size", action="store_true",
                       help="the preset's own (GPU) sizes even where JAX has only a CPU; the default "
                            "where it has a GPU")


def cpu_sized(args: argparse.Namespace, backend: str) -> tuple[bool, str | None]:
    """(run CPU-sized?, a note to print when that was chosen for the user) from the flags of
    `add_size_args` and JAX's backend ('cpu', 'gpu', 'tpu')."""
    if args.cpu or args.full_size:
        return bool(args.cpu), None
    if backend == "cpu":
        return True, ("note: JAX sees no GPU, so the run is CPU-sized (rl.learn.presets.CPU_OVERRIDES); "
                      "--full-size keeps the preset's GPU sizes")
    return False, None
