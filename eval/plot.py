"""A PNG of one episode's trajectories (agents and targets, seen from above) in each world."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sim import atomic  # noqa: E402


def trajectories_png(path: str, positions: dict[str, np.ndarray], n_agents: int, title: str) -> None:
    """positions: world name -> [S, V, 3] of one episode. Written atomically."""
    fig, axes = plt.subplots(1, len(positions), figsize=(5.5 * len(positions), 5), squeeze=False)
    for ax, (world, pos) in zip(axes[0], positions.items()):
        for v in range(pos.shape[1]):
            agent = v < n_agents
            ax.plot(pos[:, v, 0], pos[:, v, 1], lw=1.2 if agent else 2.0, ls="-" if agent else "--",
                    label=f"agent {v}" if agent else f"target {v - n_agents}")
            ax.plot(pos[0, v, 0], pos[0, v, 1], "o", ms=4, color=ax.lines[-1].get_color())
        ax.set_title(f"{world}")
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle(title)
    fig.tight_layout()
    atomic.save_figure(path, fig, dpi=90)
    plt.close(fig)
