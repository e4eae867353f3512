"""Pictures of instances and tours (matplotlib, imported only when used)."""

from __future__ import annotations

import os

import numpy as np

from .instance import Instance
from .tour import Tour


def plot_tour(instance: Instance, tour: Tour | None = None, ax=None, title: str | None = None):
    """Draw items, placeholders, start/goal and, if given, the tour.

    Carrying moves (item to its placeholder) are solid, empty moves (placeholder
    to the next item) dashed, so the assignment reads off the picture.
    Returns the matplotlib Axes.
    """
    import matplotlib

    if ax is None:
        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(7, 7))
    I, P = instance.item_xy, instance.place_xy
    if tour is not None:
        carry = np.stack([I[tour.q_I[1:]], P[tour.q_P[1:]]], 1)
        empty = np.stack([P[tour.q_P], I[np.roll(tour.q_I, -1)]], 1)
        from matplotlib.collections import LineCollection

        ax.add_collection(LineCollection(carry, colors="tab:blue", linewidths=1.2, label="carry"))
        ax.add_collection(LineCollection(empty, colors="tab:gray", linewidths=0.8,
                                         linestyles="dashed", label="empty move"))
    ax.scatter(instance.items[:, 0], instance.items[:, 1], s=18, c="tab:orange", label="items", zorder=3)
    ax.scatter(instance.placeholders[:, 0], instance.placeholders[:, 1], s=18, marker="s",
               facecolors="none", edgecolors="tab:green", label="placeholders", zorder=3)
    ax.scatter(*instance.start, s=90, marker="*", c="tab:red", label="start/goal", zorder=4)
    if not np.allclose(instance.start, instance.goal):
        ax.scatter(*instance.goal, s=90, marker="P", c="tab:red", zorder=4)
    ax.set_aspect("equal")
    ax.autoscale()
    ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    if title:
        ax.set_title(title)
    return ax


def save_tour_plot(path: str | os.PathLike, instance: Instance, tour: Tour | None = None,
                   title: str | None = None) -> None:
    """Write :func:`plot_tour` to an image file (PNG by the file's suffix)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 7))
    plot_tour(instance, tour, ax=ax, title=title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
