"""LP-guided PPR (beyond the paper): reconnect cells of the plane on the pairs the LP prices cheapest.

After the subtour LP bound (:mod:`jra_jax.bounds`) every pair has a reduced
cost rc_e, and the pairs of an optimal tour have rc_e ≤ U − L, most of them
near 0. Restricting new edges to each node's k lowest-rc pairs of the other
side (LKH's α-nearness, with the LP's duals in place of 1-trees) plus the
tour's own edges makes PPR sub-problems so sparse that a whole cell of
several hundred items is reconnected optimally in about a second. A pass
covers the instance's bounding box with a g × g grid of cells, then with the
grid shifted by half a cell, so that no move is lost along the borders.

Measured on a generated n=2000 instance (seed 1) from the 2-opt/JAR-merge
tour: one pass at k=4 with ~250 items per cell took the tour from 0.47 %
to 0.071 % above the bound in 15 s, where a full SLPPR pass with 38 items
per circle reached 0.086 % in 60 s.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from .errors import InputError
from .instance import Instance
from .kernels import nearest_candidates
from .ppr import ppr
from .stop import NoLimit, StoppingCriterion
from .tour import Tour

#: (k, items per cell) of the passes ``auto`` runs, in order: cheap and local
#: first, then larger cells that catch what crosses the small ones' borders.
SCHEDULE: tuple[tuple[int, int], ...] = ((4, 250), (6, 600), (8, 1000))

#: The passes ``auto`` runs from 150 to 499 items, in place of JAR-merge and
#: SLPPR: small cells first, then one cell of up to 300 items (the whole
#: instance at n=300), which catches the moves no cell border allows. n=300,
#: experiments 1000-1009: the tour reaches +0.0013 % of the optimum on
#: average in 4.8 s, and certification takes 4.2 s instead of 7.5 s.
SCHEDULE_MID: tuple[tuple[int, int], ...] = ((4, 50), (4, 100), (6, 150), (4, 300))


def priced_neighbours(rc: np.ndarray, k: int) -> np.ndarray:
    """(m, m) bool: pair (i, j) is among the k lowest reduced costs of item i's row or placeholder j's column.

    The k-nearest candidate rule of :func:`jra_jax.kernels.nearest_candidates`
    with reduced costs in place of distances.
    """
    if k < 1:
        raise InputError(f"k (priced neighbours) must be at least 1, got {k}")
    return np.asarray(nearest_candidates(jnp.asarray(rc), int(k)))


def grid_cells(instance: Instance, per_cell: float, shift: float = 0.0) -> list[np.ndarray]:
    """V_S of each cell of a g × g grid over the bounding box, g = ⌈√(n / per_cell)⌉.

    ``shift`` (in cells) moves the grid; with 0.5 the cells straddle the
    borders of the unshifted grid, and an extra row and column cover the edge.
    Node numbering: items ``0..n``, placeholders ``m..2m-1``.
    """
    if not per_cell > 0:
        raise InputError(f"items per cell must be positive, got {per_cell!r}")
    points = np.concatenate([instance.item_xy, instance.place_xy])
    g = max(1, math.ceil(math.sqrt(instance.n / per_cell)))
    lo, hi = points.min(0), points.max(0)
    size = np.maximum(hi - lo, 1e-12) / g
    # Cell index of every point; the last cell is closed so the top edge belongs to it.
    idx = np.minimum(np.floor((points - lo) / size + shift), g - 1 + (shift > 0)).astype(np.int64)
    key = idx[:, 0] * (g + 2) + idx[:, 1]
    order = np.argsort(key, kind="stable")
    bounds = np.flatnonzero(np.diff(key[order])) + 1
    return [np.sort(part) for part in np.split(order, bounds)]


@dataclass(frozen=True)
class LPPPRPass:
    """What one pass did: cost after it, seconds, cells solved, improved, not proven, its k and cell size."""

    cost: float
    seconds: float
    cells: int
    improved: int
    not_proven: int
    k: int
    per_cell: float


def lp_ppr_pass(instance: Instance, tour: Tour, rc: np.ndarray, k: int = 4, per_cell: float = 250, *,
                cuts: np.ndarray | None = None, stop: StoppingCriterion | None = None,
                cell_time_limit: float | None = 30.0, backend: str = "mip",
                threads: int = 1) -> tuple[Tour, LPPPRPass]:
    """One pass of PPR over grid cells, new edges restricted to the k lowest-rc pairs per node.

    Parameters
    ----------
    rc : (m, m) array
        Reduced costs, e.g. :meth:`jra_jax.bounds.LowerBound.reduced_costs`.
    k : int
        Priced neighbours per node (both sides).
    per_cell : float
        At most about this many items per cell: the grid is g × g with g = ⌈√(n / per_cell)⌉.
    cuts : (s, 2m) bool array, optional
        The bound's subtour sets, to seed each cell's LP.
    stop : StoppingCriterion, optional
        Checked before every cell.
    cell_time_limit : float, optional
        Seconds per cell (also capped by ``stop``); a cell cut short keeps
        the best reconnection found, never a worse tour.
    """
    stop = stop if stop is not None else NoLimit()
    t0 = time.perf_counter()
    allowed = priced_neighbours(np.asarray(rc), int(k))
    solved = improved = not_proven = 0
    for shift in (0.0, 0.5):
        for free in grid_cells(instance, per_cell, shift):
            if stop():
                break
            if free.size < 4:  # too few nodes to hold a cheaper reconnection worth a solve
                continue
            cand = allowed.copy()
            e = tour.edges()
            cand[e[:, 0], e[:, 1]] = True
            res = ppr(instance, tour, free, candidates=cand, cuts=cuts,
                      time_limit=stop.time_limit(cell_time_limit or None), backend=backend, threads=threads)
            solved += 1
            improved += res.improved
            not_proven += res.status != "optimal"
            tour = res.tour
    return tour, LPPPRPass(tour.cost(instance), time.perf_counter() - t0, solved, improved, not_proven,
                           int(k), float(per_cell))
