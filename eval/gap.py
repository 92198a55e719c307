"""The closed-loop gap between the worlds: surrogate minus MJX tracking error on the same episodes.

Both worlds run the same seeds, so the episodes pair. A lost track's error grows without bound
(hundreds of metres) and the worlds lose different episodes, so a few lost tracks make the mean
gap and its standard error (13 m at 30 episodes of 5v5, against a 2.5 % band of 0.4 m): the
fidelity criterion is the gap of the median episode, with a paired bootstrap interval, and the
lost tracks are compared on their own, as P(lose) in each world. The mean gap is reported beside it.
"""
from __future__ import annotations

import numpy as np

BOOTSTRAP = 2000  # paired resamples of the episodes
CONFIDENCE = 0.95


def closed_loop_gap(surrogate, mjx, seed: int = 0) -> dict:
    """The gap of per-episode tracking errors `surrogate` and `mjx` (m, the same episodes in the
    same order): by the median episode (m, and relative to MJX's median, with the paired bootstrap
    interval at `CONFIDENCE`) and by the mean (m, with its paired standard error)."""
    s, m = np.asarray(surrogate, dtype=np.float64), np.asarray(mjx, dtype=np.float64)
    if s.shape != m.shape or s.ndim != 1 or s.size == 0:
        raise ValueError(f"need per-episode errors of the same episodes in both worlds, got {s.shape} and {m.shape}")
    d = s - m
    median_gap = float(np.median(s) - np.median(m))
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, s.size, size=(BOOTSTRAP, s.size))
    rel = (np.median(s[idx], axis=1) - np.median(m[idx], axis=1)) / np.median(m[idx], axis=1)
    lo, hi = np.quantile(rel, [(1 - CONFIDENCE) / 2, (1 + CONFIDENCE) / 2])
    return {
        "episodes": int(s.size),
        "median_gap_m": median_gap,
        "median_gap_relative": median_gap / float(np.median(m)),
        "median_gap_relative_interval": [float(lo), float(hi)],
        "mean_gap_m": float(d.mean()),
        "mean_gap_relative": float(d.mean() / m.mean()),
        "mean_gap_standard_error_m": float(d.std(ddof=1) / np.sqrt(s.size)) if s.size > 1 else None,
    }


def describe(gap: dict) -> str:
    """One line for the eval's table."""
    lo, hi = gap["median_gap_relative_interval"]
    se = gap["mean_gap_standard_error_m"]
    mean = f"{gap['mean_gap_m']:+.2f} m" + (f" ± {se:.2f}" if se is not None else "")
    return (f"gap surrogate - mjx: median episode {gap['median_gap_m']:+.2f} m ({100 * gap['median_gap_relative']:+.1f} %, "
            f"{100 * CONFIDENCE:.0f} % interval {100 * lo:+.1f} to {100 * hi:+.1f} %); mean {mean} (paired s.e.)")
