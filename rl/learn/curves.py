"""Learning curves as PNGs, written by the training code itself (rl.learn.train per stage, rl.learn.imitate).

`history` is a list of dicts, one per logged chunk (and scenario, where a run has several), each with
`env_steps` and `wall_s` and the plotted metrics; every metric gets a column, plotted against env
steps (top) and wall time (bottom), one line per value of `group` (e.g. the scenario).
"""
from __future__ import annotations

from sim import atomic


def plot_curves(path: str, history: list[dict], panels: tuple, title: str, group: str | None = None) -> None:
    """panels: ((metric key, axis label), ...). Written atomically."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(panels), figsize=(4.2 * len(panels), 6.4), squeeze=False)
    names = list(dict.fromkeys(h.get(group) for h in history)) if group else [None]
    for name in names:
        rows = [h for h in history if group is None or h.get(group) == name]
        for col, (key, label) in enumerate(panels):
            for row, x in enumerate(("env_steps", "wall_s")):
                ax = axes[row, col]
                ax.plot([r[x] for r in rows], [r[key] for r in rows], label=name, lw=1)
                ax.set_xlabel("env steps" if x == "env_steps" else "wall time (s)")
                ax.set_ylabel(label)
    if group:
        axes[0, 0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    atomic.save_figure(path, fig, dpi=90)
    plt.close(fig)
