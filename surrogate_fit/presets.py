"""Collection presets: which propeller speeds and step lengths, how many samples per model."""
from __future__ import annotations

FULL_PROPS = tuple(float(p) for p in (*range(5, 16), 20, 25, 30))  # rad/s
FULL_DTS = (20.0, 30.0, 60.0)  # s

PRESETS = {
    # Every model the task can ask for, 2048 samples each (86k samples, 63M physics steps):
    # minutes on a GPU, about 6-10 minutes on 2 CPU cores.
    "full": {"props": FULL_PROPS, "dts": FULL_DTS, "n": 2048},
    # Every model, fewer samples: a complete file in about 2-4 CPU minutes.
    "reduced": {"props": FULL_PROPS, "dts": FULL_DTS, "n": 256},
    # The (dt, prop) pairs of Gazebo's fit (surrogate_fit.gazebo) and the grid they span, 2048
    # samples each: a few minutes per protocol on one CPU core.
    "gazebo": {"props": (5.0, 10.0, 15.0, 30.0), "dts": FULL_DTS, "n": 2048},
    # CPU tests: two speeds, the task's default step only (one compile, seconds of physics).
    "small": {"props": (10.0, 30.0), "dts": (30.0,), "n": 64},
}
