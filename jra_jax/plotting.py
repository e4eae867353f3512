"""Pictures of instances and tours (matplotlib, imported only when used)."""

from __future__ import annotations

import os
import textwrap

import numpy as np

from .errors import InputError
from .instance import Instance
from .tour import Tour


def _type_colours(instance: Instance) -> dict[str, object]:
    import matplotlib

    types = sorted(set(instance.item_types or ()))
    cmap = matplotlib.colormaps["tab10" if len(types) <= 10 else "tab20"]
    return {t: cmap(k % cmap.N) for k, t in enumerate(types)}


def plot_tour(instance: Instance, tour: Tour | None = None, ax=None, title: str | None = None):
    """Draw items, placeholders, start/goal and, if given, the tour.

    Carry moves (an item to its placeholder) are arrows, coloured by item
    type when the instance has types; empty moves are thin dashed lines, and
    the first move from the start is an arrow too, so the direction of
    travel reads off the picture. The legend sits outside the square.
    Returns the matplotlib Axes.
    """
    import matplotlib

    if not instance.has_coordinates:
        raise InputError(f"{instance.label()}: no coordinates (cost matrices only), nothing to draw")
    if ax is None:
        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(8.5, 7))
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    I, P = instance.item_xy, instance.place_xy
    colours = _type_colours(instance)
    carry_colour = "tab:blue"
    handles = []
    if tour is not None:
        empty = np.stack([P[tour.q_P], I[np.roll(tour.q_I, -1)]], 1)
        if not instance.closed:
            empty = empty[:-1]  # an open tour ends at the last placeholder
        ax.add_collection(LineCollection(empty, colors="0.55", linewidths=0.7, linestyles=(0, (3, 2))))
        for i, p in zip(tour.q_I[1:], tour.q_P[1:]):
            c = colours[instance.item_types[i]] if colours else carry_colour
            ax.annotate("", xy=P[p], xytext=I[i], zorder=2,
                        arrowprops=dict(arrowstyle="-|>", color=c, lw=1.3, shrinkA=2, shrinkB=3, mutation_scale=9))
        first = tour.q_I[1]
        ax.annotate("", xy=I[first], xytext=P[tour.q_P[0]], zorder=2,
                    arrowprops=dict(arrowstyle="-|>", color="tab:red", lw=1.6, shrinkA=4, shrinkB=3,
                                    mutation_scale=12, linestyle=(0, (3, 2))))
        handles += [Line2D([], [], color="0.55", lw=0.8, ls=(0, (3, 2)), label="empty move"),
                    Line2D([], [], color="tab:red", lw=1.6, ls=(0, (3, 2)), label="first move from start")]
        if not colours:
            handles.insert(0, Line2D([], [], color=carry_colour, lw=1.3, marker=">", label="carry"))
    if colours:
        ci = [colours[t] for t in instance.item_types]
        cp = [colours[t] for t in instance.placeholder_types]
        for t, c in colours.items():
            handles.append(Line2D([], [], color=c, lw=1.3, marker="o", ms=5, label=f"type {t}"))
    else:
        ci, cp = "tab:orange", "tab:green"
        handles += [Line2D([], [], ls="", marker="o", color="tab:orange", label="items"),
                    Line2D([], [], ls="", marker="s", mfc="none", color="tab:green", label="placeholders")]
    ax.scatter(instance.items[:, 0], instance.items[:, 1], s=20, c=ci, zorder=3, edgecolors="k", linewidths=0.3)
    empty_slot = np.zeros(instance.p, bool)  # spare placeholders the tour leaves empty
    if tour is not None and instance.spares:
        empty_slot[instance.column_placeholder[tour.spare_columns(instance.mp)]] = True
    cp = np.broadcast_to(np.asarray(matplotlib.colors.to_rgba_array(cp)), (instance.p, 4))
    ax.scatter(instance.placeholders[~empty_slot, 0], instance.placeholders[~empty_slot, 1], s=26, marker="s",
               facecolors="none", edgecolors=cp[~empty_slot], linewidths=1.2, zorder=3)
    if empty_slot.any():
        ax.scatter(instance.placeholders[empty_slot, 0], instance.placeholders[empty_slot, 1], s=26, marker="s",
                   facecolors="none", edgecolors=cp[empty_slot], linewidths=0.8, alpha=0.35, zorder=3)
        handles.append(Line2D([], [], ls="", marker="s", mfc="none", color="0.3", alpha=0.35,
                              label=f"spare, empty ({int(empty_slot.sum())})"))
    ax.scatter(*instance.start, s=110, marker="*", c="tab:red", zorder=4)
    handles.append(Line2D([], [], ls="", marker="*", ms=10, color="tab:red", label="start/goal"))
    if not np.allclose(instance.start, instance.goal):
        ax.scatter(*instance.goal, s=90, marker="P", c="tab:red", zorder=4)
    ax.set_aspect("equal")
    ax.autoscale()
    ax.margins(0.03)
    if colours:
        handles.insert(0, Line2D([], [], ls="", marker="o", color="0.3", label="items (dots)"))
        handles.insert(1, Line2D([], [], ls="", marker="s", mfc="none", color="0.3", label="placeholders (squares)"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    if title:
        ax.set_title("\n".join(textwrap.wrap(title, 60)), fontsize=10)
    return ax


def save_tour_plot(path: str | os.PathLike, instance: Instance, tour: Tour | None = None,
                   title: str | None = None) -> None:
    """Write :func:`plot_tour` to an image file (PNG by the file's suffix)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.5, 7))
    plot_tour(instance, tour, ax=ax, title=title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
