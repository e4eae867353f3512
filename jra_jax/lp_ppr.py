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
from concurrent.futures import BrokenExecutor, Executor, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .errors import InputError, TourError
from .exact.solver import solve_problem
from .instance import Instance
from .nearest import nearest_pairs
from .ppr import RegionTally, finish, ppr, prepare, reconnect_regions
from .stop import NoLimit, StoppingCriterion
from .status import OPTIMAL
from .tour import Tour
from .workers import ResilientPool, WorkerDied

#: (k, items per cell) of the passes ``auto`` runs, in order: cheap and local
#: first, then larger cells that catch what crosses the small ones' borders.
SCHEDULE: tuple[tuple[int, int], ...] = ((4, 250), (6, 600), (8, 1000))

#: The passes ``auto`` runs from 150 to 499 items, in place of JAR-merge and
#: SLPPR: small cells first, then one cell of up to 300 items (the whole
#: instance at n=300), which catches the moves no cell border allows. A pass
#: of 150-item cells at k=6 between them used to come third; without it,
#: n=300 experiments 1000-1009 at 3 s went from +0.0407-0.0415 % to +0.0151 %
#: (two runs), and the certified median stayed where it was (5.15 / 5.50 s,
#: means 6.57 / 6.24 s; n=200 0.99 / 0.96 s; typed n=300 2.97 / 2.46 s).
SCHEDULE_MID: tuple[tuple[int, int], ...] = ((4, 50), (4, 100), (4, 300))

#: Grid offsets of the passes ``auto`` adds after its schedule, with the
#: schedule's last (k, items per cell), while certification would not fit
#: in the time left: each pair moves every cell border the earlier passes had.
EXTRA_SHIFTS: tuple[tuple[float, float], ...] = ((0.25, 0.75), (0.125, 0.625), (0.375, 0.875))

#: Seconds per cell by default (:func:`lp_ppr_pass`, :func:`lp_ppr_cells`; ``auto`` too).
CELL_TIME_LIMIT = 30.0

#: Under a time limit, each cell of a grid with several cells gets at most
#: this share of the time left when its grid starts (``auto``): one slow cell
#: otherwise held up the grid and the passes after it. Generated n=1000
#: seeds 1-3 at 10 s, two workers, cap on every cell: 30 s (the plain cell
#: limit) +0.0680 %, 2.5 s +0.0310 %, 1.25 s +0.0119 %, 0.6 s +0.0353 %.
#: A grid of one cell (the whole instance) is not capped: at 60 s, capping it
#: at 7.5 s took the mean from +0.0033 % to +0.0120 %.
CELL_SHARE_OF_LEFT = 1 / 6
#: ...and on directed instances (K = 2) below 500 items the whole-instance
#: cell too gets at most this share: there it rarely proves its cell (carry-cost n=200 at
#: 60 s hit the 30 s cap on 5 of 10), and certification, with the bound's
#: path-cover rows, makes better use of the time (see history.md).
DIRECTED_WHOLE_CELL_SHARE = 0.25


#: k of the cells on the LP's unsettled nodes (:func:`unsettled_nodes`) that
#: ``auto`` runs after its first pass under a time limit (from
#: :data:`~jra_jax.options.SETTLED_FROM_ITEMS` items), in turn. n=300
#: experiments 1000-1009, one process, cells before the second pass: k=4
#: +0.087 % at 1 s, +0.0028-0.0036 % at 3 s; k=3 +0.043 % / +0.0052 %; k=3
#: then 4 +0.039-0.069 % / +0.0044 % (k=2 then 3 +0.051 / +0.0068 %); none
#: +0.132 % / +0.0083 %. Without a limit they slowed certification (median
#: 6.24 → 6.72 s with k=4), so they are not run there.
SETTLED_KS: tuple[int, ...] = (3, 4)
#: ...unless more than this share of the nodes is unsettled: the cell is then
#: the whole instance in all but name, which the last pass already solves.
#: Euclidean instances leave 24-53 % unsettled after the first pass (n=300)
#: and 25-40 % (n=1000); the carry-cost ones (load 1.5x, n=200) 85-92 %,
#: whose LP is half chains at 0.5, and there the cells took the time
#: certification needed (60 s: 1003 unproven at 0.41 %, 1004 at 0.40 %).
SETTLED_MAX_SHARE = 0.6
#: More unsettled nodes than this and they are split into cells
#: (:func:`unsettled_pieces`: their connected pieces, packed up to
#: :data:`SETTLED_PIECE_CAP` nodes), the settled edges kept everywhere, solved
#: two at a time. One cell of 500-770 nodes rarely finished in a 10 s n=1000
#: solve; generated n=1000 seeds 1-3 at 10 s, four runs each: one cell
#: +0.0277 %, the quadrants of the instance +0.0117 % (+0.0229 % with a 3 x 3
#: grid). n=300 leaves 144-319 unsettled: one cell.
SETTLED_SPLIT_ABOVE = 400
#: ...and only when less than this many seconds per unsettled node are left:
#: with the time, the one cell finishes and catches what crosses the
#: quadrants (n=1000 seed 2 at 60 s: +0.0076 % with quadrants at both settled
#: stages, +0.0047 % after the first pass only, +0.0006 % with this rule).
#: At 10 s (about 5 s left for 500-770 nodes) the rule splits.
SETTLED_SPLIT_SECONDS_PER_NODE = 0.02
#: ...and always above this many unsettled nodes, whatever the time: at
#: n=10000 (1200 s) 0.02 s per node let one cell of the unsettled nodes (a
#: few thousand) take the 598 s that were left and return nothing (proven
#: gap 0.1039 % against 0.0397 % before the settled cells existed). n=2000
#: (at most 2,401 unsettled by :data:`SETTLED_MAX_SHARE`) keeps its one
#: cell: seed 1 at 600 s, 114.906933 → 114.894709 in 42 s.
SETTLED_ONE_CELL_MAX = 2500
#: Each split cell's share of the time left when its colour starts.
SETTLED_SPLIT_SHARE = 0.6
#: Nodes per cell of split unsettled nodes. The pieces follow what the LP
#: leaves open, where the quadrants cut through it: the tour's difference
#: from the optimum on n=1000 seed 1 (10 s) is one piece of 92-124 nodes
#: over 0.43-0.50 × 0.52-0.63 of the box, across a quadrant border, and
#: inside one unsettled piece of about 300 nodes. Seeds 1-3 at 10 s, in one
#: run: quadrants +0.0205 % (two runs), pieces up to 300 nodes +0.0129 %
#: (four), up to 450 +0.0091 % (four).
SETTLED_PIECE_CAP = 450


def priced_neighbours(rc: np.ndarray, k: int) -> np.ndarray:
    """(K, m, m) bool: pair (i, j) of kind κ is among the k lowest reduced costs of item i's or placeholder j's kind-κ pairs.

    The k-nearest candidate rule of :func:`jra_jax.kernels.nearest_candidates`
    with reduced costs in place of distances, per kind; forbidden arcs
    (``inf``) never qualify. ``rc`` may be (m, m) for one kind.
    """
    if k < 1:
        raise InputError(f"k (priced neighbours) must be at least 1, got {k}")
    return nearest_pairs(rc, int(k))


def _pair_codes(rows: np.ndarray, m: int, mp: int) -> np.ndarray:
    """One integer per (kind, item, placeholder column) row, for set operations on edge lists."""
    return np.asarray(rows, np.int64) @ np.array([m * mp, mp, 1])


def unsettled_nodes(instance: Instance, tour: Tour, support: np.ndarray, support_x: np.ndarray,
                    tol: float = 1e-3) -> np.ndarray:
    """The nodes (items ``0..n``, placeholders ``m..``) with fewer than two tour edges at x ≥ 1 − ``tol``.

    ``support``/``support_x`` are :attr:`jra_jax.bounds.LowerBound.support`
    and its values. An edge that the tour and the LP's point both hold at 1
    is in most optimal tours; PPR on the other nodes keeps every such edge
    between two settled nodes and reconnects the rest.
    """
    m, mp = tour.m, instance.mp
    whole = _whole_pairs(support, support_x, tol)
    e = tour.kind_edges(instance.kinds)
    e = e[np.isin(_pair_codes(e, m, mp), _pair_codes(whole, m, mp))] if len(whole) else e[:0]
    return np.flatnonzero(_pairs_at_nodes(e, m, mp) < 2)


def never_settled(instance: Instance, support: np.ndarray, support_x: np.ndarray, tol: float = 1e-3) -> np.ndarray:
    """The nodes that no tour settles (:func:`unsettled_nodes`): fewer than two of their LP support edges at 1.

    A property of the LP point alone. Where it covers most nodes (carry-cost
    instances, whose LP runs chains both ways at 0.5: 77-83 % at n=200,
    against 21-37 % on uniform n=300 and 5-12 % typed), no settled cell runs.
    """
    whole = _whole_pairs(support, support_x, tol)
    return np.flatnonzero(_pairs_at_nodes(whole, instance.m, instance.mp) < 2)


def _whole_pairs(support: np.ndarray, support_x: np.ndarray, tol: float) -> np.ndarray:
    """The (kind, item, column) rows of the LP support at x ≥ 1 − ``tol``."""
    return np.asarray(support, np.int64).reshape(-1, 3)[np.asarray(support_x) >= 1 - tol]


def _pairs_at_nodes(pairs: np.ndarray, m: int, mp: int) -> np.ndarray:
    """(m + mp,) how many of the (kind, item, column) rows ``pairs`` meet each node."""
    return np.concatenate([np.bincount(pairs[:, 1], minlength=m), np.bincount(pairs[:, 2], minlength=mp)])


def tour_windows(tour: Tour, per_cell: float, shift: float = 0.0) -> tuple[list[np.ndarray], np.ndarray]:
    """V_S of consecutive runs of about ``per_cell`` pairs along the tour, for instances without coordinates.

    The neighbourhood that needs no geometry (and no symmetry): the nodes of
    pairs close on the tour. ``shift`` (in windows) moves the window borders.
    Returns the windows and, like :func:`grid`, a (windows, 2) array whose
    row sums alternate in parity from window to window.
    """
    m = tour.m
    size = max(1, int(round(per_cell)))
    count = max(1, math.ceil(m / size))
    size = math.ceil(m / count)
    start = int(round(shift * size)) % m
    order = np.roll(np.arange(m), -start)
    parts = [order[k * size:(k + 1) * size] for k in range(count)]
    cells = [np.sort(np.concatenate([tour.q_I[p], tour.q_P[p] + m])) for p in parts if len(p)]
    where = np.stack([np.arange(len(cells)), np.zeros(len(cells), np.int64)], 1)
    return cells, where


def cells_for(instance: Instance, tour: Tour, per_cell: float, shift: float) -> tuple[list[np.ndarray], np.ndarray]:
    """Grid cells where the instance has coordinates, windows along the tour where it has only matrices."""
    if instance.has_coordinates:
        return grid(instance, per_cell, shift)
    return tour_windows(tour, per_cell, shift)


def grid_cells(instance: Instance, per_cell: float, shift: float = 0.0) -> list[np.ndarray]:
    """V_S of each cell of a g × g grid over the bounding box, g = ⌈√(n / per_cell)⌉; see :func:`grid`."""
    return grid(instance, per_cell, shift)[0]


def grid_side(n: int, per_cell: float) -> int:
    """g of :func:`grid`'s g × g grid for n items and about ``per_cell`` items per cell."""
    return max(1, math.ceil(math.sqrt(n / per_cell)))


def grid(instance: Instance, per_cell: float, shift: float = 0.0) -> tuple[list[np.ndarray], np.ndarray]:
    """V_S of each cell of a g × g grid over the bounding box, g = ⌈√(n / per_cell)⌉.

    ``shift`` (in cells) moves the grid; with 0.5 the cells straddle the
    borders of the unshifted grid, and an extra row and column cover the edge.
    Node numbering: items ``0..n``, placeholders ``m..2m-1``. Also returns
    each non-empty cell's (row, column) as a (cells, 2) array.
    """
    if not per_cell > 0:
        raise InputError(f"items per cell must be positive, got {per_cell!r}")
    points = np.concatenate([instance.item_xy, instance.place_xy])
    g = grid_side(instance.n, per_cell)
    lo, hi = points.min(0), points.max(0)
    size = np.maximum(hi - lo, 1e-12) / g
    # Cell index of every point; the last cell is closed so the top edge belongs to it.
    idx = np.minimum(np.floor((points - lo) / size + shift), g - 1 + (shift > 0)).astype(np.int64)
    key = idx[:, 0] * (g + 2) + idx[:, 1]
    order = np.argsort(key, kind="stable")
    bounds = np.flatnonzero(np.diff(key[order])) + 1
    parts = np.split(order, bounds)
    return [np.sort(part) for part in parts], np.array([idx[part[0]] for part in parts]).reshape(-1, 2)


@dataclass(frozen=True)
class LPPPRPass:
    """What one pass did: cost after it, seconds, cells solved, improved, not proven, its k and cell size.

    ``redone``: cells solved in parallel whose reconnection no longer fitted
    the tour and were solved again on it.
    """

    cost: float
    seconds: float
    regions: int
    improved: int
    not_proven: int
    k: int
    per_cell: float
    redone: int = 0
    failed: int = 0


def lp_ppr_pass(instance: Instance, tour: Tour, rc: np.ndarray, k: int = 4, per_cell: float = 250, *,
                cuts: np.ndarray | None = None, stop: StoppingCriterion | None = None,
                cell_time_limit: float | None = CELL_TIME_LIMIT, backend: str = "mip",
                threads: int = 1, pool: Executor | None = None,
                shifts: tuple[float, ...] = (0.0, 0.5),
                cell_share: float | None = None, blossoms: tuple | None = None,
                paths: tuple | None = None) -> tuple[Tour, LPPPRPass]:
    """One pass of PPR over grid cells, new edges restricted to the k lowest-rc pairs per node.

    Parameters
    ----------
    rc : (K, m, m) array
        Reduced costs, e.g. :meth:`jra_jax.bounds.LowerBound.reduced_costs`.
    k : int
        Priced neighbours per node (both sides).
    per_cell : float
        At most about this many items per cell: the grid is g × g with g = ⌈√(n / per_cell)⌉
        (windows of that many pairs along the tour when the instance has no coordinates).
    cuts : (s, 2m) bool array, optional
        The bound's subtour sets, to seed each cell's LP.
    stop : StoppingCriterion, optional
        Checked before every cell.
    cell_time_limit : float, optional
        Seconds per cell (also capped by ``stop``); a cell cut short keeps
        the best reconnection found, never a worse tour.
    pool : ResilientPool or concurrent.futures.Executor, optional
        Solve the cells of each grid in these workers (:func:`cell_pool`, which
        replaces a dead worker and loses only its cell); see :func:`_parallel_grid`.
    shifts : tuple of float
        Grid offsets in cells, run in turn: by default the grid, then the
        grid shifted by half a cell.
    cell_share : float, optional
        Under a time limit, cap each cell of a grid with more than one cell
        at this share of the time left when the grid starts
        (:data:`CELL_SHARE_OF_LEFT` in ``auto``); None: ``cell_time_limit`` only.
    blossoms, paths : tuple, optional
        The bound's blossom and path-cover rows (:attr:`jra_jax.bounds.LowerBound.blossoms`,
        ``.paths``): rows of a cell that holds every node, as in certification.
    """
    grids = [lambda t, shift=shift: cells_for(instance, t, per_cell, shift) for shift in shifts]
    return _run_grids(instance, tour, rc, k, per_cell, grids, cuts, stop, cell_time_limit, backend, threads, pool,
                      cell_share, blossoms, paths)


def lp_ppr_cells(instance: Instance, tour: Tour, rc: np.ndarray, k: int, cells: list[np.ndarray], where: np.ndarray,
                 *, cuts: np.ndarray | None = None, stop: StoppingCriterion | None = None,
                 cell_time_limit: float | None = CELL_TIME_LIMIT, backend: str = "mip", threads: int = 1,
                 pool: Executor | None = None, cell_share: float | None = None, blossoms: tuple | None = None,
                 paths: tuple | None = None) -> tuple[Tour, LPPPRPass]:
    """:func:`lp_ppr_pass` on given cells: node arrays, and their (row, column) for the checkerboard colours.

    ``per_cell`` of the returned :class:`LPPPRPass` is the largest cell's item count.
    """
    per_cell = max((int((c < tour.m).sum()) for c in cells), default=0)
    return _run_grids(instance, tour, rc, k, per_cell, [lambda t: (cells, np.asarray(where))], cuts, stop,
                      cell_time_limit, backend, threads, pool, cell_share, blossoms, paths)


def _run_grids(instance: Instance, tour: Tour, rc: np.ndarray, k: int, per_cell: float, grids: list,
               cuts, stop: StoppingCriterion | None, cell_time_limit: float | None, backend: str, threads: int,
               pool: Executor | None, cell_share: float | None, blossoms: tuple | None = None,
               paths: tuple | None = None) -> tuple[Tour, LPPPRPass]:
    """Each grid in turn (a function of the current tour giving its cells and their (row, column))."""
    stop = stop if stop is not None else NoLimit()
    t0 = time.perf_counter()
    allowed = priced_neighbours(np.asarray(rc), int(k))
    tally = RegionTally()
    opts = {"cuts": cuts, "backend": backend, "threads": threads, "blossoms": blossoms, "paths": paths}
    for cells_of in grids:
        if stop():
            break
        cells, where = cells_of(tour)
        tour = _cell_round(instance, tour, cells, where, allowed, stop, cell_time_limit, cell_share, pool, opts, tally)
    return tour, LPPPRPass(tour.cost(instance), time.perf_counter() - t0, tally.regions, tally.improved,
                           tally.not_proven, int(k), float(per_cell), tally.redone, tally.failed)


def _cell_round(instance: Instance, tour: Tour, cells: list[np.ndarray], where: np.ndarray, allowed: np.ndarray,
                stop: StoppingCriterion, cell_time_limit: float | None, cell_share: float | None,
                pool: Executor | None, opts: dict, tally: RegionTally) -> Tour:
    """One grid's cells (``where``: their (row, column), for the checkerboard colours), serial or in ``pool``."""
    # Fewer than 4 nodes cannot hold a cheaper reconnection worth a solve.
    big = [i for i, free in enumerate(cells) if free.size >= 4]
    cells, where = [cells[i] for i in big], where[big]
    limit = cell_time_limit
    left = stop.time_limit()
    if cell_share is not None and left is not None and len(cells) > 1:
        limit = min(limit or np.inf, cell_share * left)
    if pool is not None and len(cells) > 1:
        # Cells that share a side share tour edges, and a reconnection of
        # one rarely fits after the other's (n=1000, 2 x 2 grid: 2 of 4
        # redone). Checkerboard colours: same-colour cells touch at
        # corners at most, so each colour is solved side by side.
        colour = where.sum(1) % 2
        for c in (0, 1):
            if stop():
                break
            group = [free for free, col in zip(cells, colour) if col == c]
            if group:
                tour = _parallel_grid(instance, tour, group, allowed, stop, limit, pool, opts, tally)
        return tour
    # A lone cell with workers to spare: two SCIP settings race on it.
    race = pool is not None and len(cells) == 1
    return reconnect_regions(instance, tour, cells, tally, stop=stop, region_time_limit=limit,
                             candidates=lambda t: with_tour(allowed, t), race=race, **opts)


def unsettled_pieces(instance: Instance, tour: Tour, support: np.ndarray, support_x: np.ndarray,
                     free: np.ndarray, cap: int) -> tuple[list[np.ndarray], np.ndarray]:
    """The unsettled nodes ``free`` as cells: their connected pieces, packed up to ``cap`` nodes per cell.

    Two free nodes are joined by a tour edge or an LP support edge between
    them, so no tour edge joins two cells and the cells can be solved side by
    side. A piece of more than ``cap`` nodes is split by the quadrants of the
    instance (the tour's quarters without coordinates). Returns the cells
    and their (row, column): the quadrant's for the parts of a split piece,
    (0, 0) for the rest, so that :func:`lp_ppr_cells` solves the parts of a
    split piece in checkerboard order.
    """
    from .exact.cuts import components

    m, N = tour.m, tour.m + instance.mp
    is_free = np.zeros(N, bool)
    is_free[free] = True
    sup = np.asarray(support, np.int64)[np.asarray(support_x) > 1e-6]
    e = tour.kind_edges(instance.kinds)
    ends = np.stack([np.concatenate([sup[:, 1], e[:, 1]]), np.concatenate([sup[:, 2], e[:, 2]]) + m], 1)
    ends = ends[is_free[ends[:, 0]] & is_free[ends[:, 1]]]
    _, label = components(N, ends, np.ones(len(ends)), np.zeros((0, 2), np.int64))
    pieces = sorted((np.flatnonzero(is_free & (label == c)) for c in np.unique(label[free])), key=len, reverse=True)
    quads, quad_at = cells_for(instance, tour, instance.n / 4, 0.0)
    cells: list[np.ndarray] = []
    where: list[np.ndarray] = []
    packed: list[np.ndarray] = []
    for piece in pieces:
        if len(piece) > cap:
            for quad, at in zip(quads, quad_at):
                part = np.intersect1d(piece, quad)
                if len(part):
                    cells.append(part)
                    where.append(at)
            continue
        if packed and sum(map(len, packed)) + len(piece) > cap:
            cells.append(np.sort(np.concatenate(packed)))
            where.append(np.zeros(2, np.int64))
            packed = []
        packed.append(piece)
    if packed:
        cells.append(np.sort(np.concatenate(packed)))
        where.append(np.zeros(2, np.int64))
    return cells, np.array(where, np.int64).reshape(-1, 2)


def with_tour(allowed: np.ndarray, tour: Tour) -> np.ndarray:
    """``allowed`` (K, m, mp) with the tour's own edges added: the current tour stays a solution of the cell."""
    cand = allowed.copy()
    e = tour.kind_edges(len(cand))
    cand[e[:, 0], e[:, 1], e[:, 2]] = True
    return cand


def _solve_cell(problem, seed_cuts, deadline: float | None, cell_time_limit: float | None,
                backend: str, threads: int):
    """Worker side: the exact layer on one cell's reduced problem, within the shared wall-clock deadline."""
    limit = cell_time_limit or None
    if deadline is not None:
        left = deadline - time.time()
        if left <= 0:  # queued behind cells that used the time: never started
            return None
        limit = left if limit is None else min(limit, left)
    return solve_problem(problem, time_limit=limit, backend=backend, threads=threads, cuts=seed_cuts)


def solve_cell_job(job: tuple):
    """:func:`_solve_cell` on one packed job, for a :class:`~jra_jax.workers.ResilientPool`.

    A failure in the worker comes back as the exception object, not as a dead worker.
    """
    try:
        return _solve_cell(*job)
    except Exception as exc:  # noqa: BLE001  (reported to the parent, which keeps its tour)
        return exc


class CellThreads(ThreadPoolExecutor):
    """Threads for the cells of one grid: the exact layer's solvers release the GIL while they run.

    ``close()`` (the :class:`~jra_jax.workers.ResilientPool` spelling) waits for the running cells.
    """

    def close(self) -> None:
        self.shutdown(wait=True, cancel_futures=True)


def cell_pool(workers: int, kind: str = "processes") -> "ResilientPool | CellThreads":
    """The pool ``auto`` hands to :func:`lp_ppr_pass`.

    ``kind="processes"``: spawned workers, where a dead worker costs one
    cell, not the pass. ``kind="threads"``: threads in this process, which
    start at once (a spawned worker takes about 1.5 s to import the solvers).
    """
    if kind == "threads":
        return CellThreads(workers, thread_name_prefix="jra-cell")
    if kind != "processes":
        raise InputError(f"cell_pool: kind must be 'threads' or 'processes', got {kind!r}")
    return ResilientPool(workers, solve_cell_job)


def _run_cells(pool: "ResilientPool | Executor", jobs: list[tuple], stop: StoppingCriterion) -> list:
    """Every job's result, in order: an ExactResult, a WorkerDied / exception for a lost cell, None for one never started."""
    if isinstance(pool, ResilientPool):
        return pool.map(jobs)
    # solve_cell_job hands a cell's exception back as its result: one failed
    # cell, not a failed pass (as with the ResilientPool).
    futures = [pool.submit(solve_cell_job, job) for job in jobs]
    out = []
    for fut in futures:
        if stop():
            fut.cancel()  # cells not started stay unsolved; running ones end by the shared deadline
        if fut.cancelled():
            out.append(None)
            continue
        try:
            out.append(fut.result())
        except BrokenExecutor as exc:
            out.append(WorkerDied(f"an LP-PPR worker process failed: {exc}"))
    return out


def _parallel_grid(instance: Instance, tour: Tour, cells: list[np.ndarray], allowed: np.ndarray,
                   stop: StoppingCriterion, cell_time_limit: float | None, pool: "ResilientPool | Executor", opts: dict,
                   tally: RegionTally) -> Tour:
    """The cells of one grid solved at once, all from the same tour, then applied in order.

    A cell's reconnection replaces the edges at its own nodes, so it usually
    carries over to a tour that other cells have changed since: its removed
    edges must still be there, its added ones not yet, and the result must
    be one cycle (:func:`transplant`). A cell that fails the test is solved
    again on the current tour, here. A change is kept only when it lowers the
    cost, so the tour is never worse than the one the grid started from; it
    may differ from the serial pass's (n=2000: 114.930789 against 114.934958).
    A cell whose worker died (or failed) is counted in ``tally.failed`` and
    left as it was; with a :class:`~jra_jax.workers.ResilientPool` the dead
    worker is replaced and the pass goes on.
    """
    base = tour
    left = stop.time_limit()
    deadline = None if left is None else time.time() + left
    cand = with_tour(allowed, base)
    prepared = [prepare(instance, base, free, candidates=cand, cuts=opts["cuts"], blossoms=opts["blossoms"],
                        paths=opts["paths"]) for free in cells]
    jobs = [(problem, seed_cuts, deadline, cell_time_limit, opts["backend"], opts["threads"])
            for problem, seed_cuts in prepared]
    results = _run_cells(pool, jobs, stop)
    for free, (problem, _), solved in zip(cells, prepared, results):
        if solved is None:  # not started before the stop
            continue
        if isinstance(solved, (WorkerDied, Exception)):
            tally.failed += 1
            continue
        res = finish(instance, base, problem, solved, time.perf_counter())  # its seconds go unused
        tally.regions += 1
        tally.not_proven += res.status != OPTIMAL
        if not res.improved:
            continue
        # A cell that finished is applied even once the limit has come (a
        # transplant takes milliseconds); only solving one again waits for time.
        moved = transplant(base, res.tour, tour, instance.kinds, instance.mp)
        if moved is None and stop():
            continue
        if moved is None:
            tally.redone += 1
            again = ppr(instance, tour, free, candidates=with_tour(allowed, tour),
                        time_limit=stop.time_limit(cell_time_limit or None), **opts)
            moved = again.tour if again.improved else None
        if moved is not None and moved.cost(instance) < tour.cost(instance):
            tour = moved
            tally.improved += 1
    return tour


def transplant(base: Tour, changed: Tour, current: Tour, kinds: int = 1, places: int | None = None) -> Tour | None:
    """Apply the edge exchange that turned ``base`` into ``changed`` to ``current``.

    Returns None when it does not fit: an edge it removes is gone from
    ``current``, an edge it adds is there already, or the result is not one
    Hamiltonian cycle through the fixed pair.
    """
    m = base.m
    mp = m if places is None else places  # placeholder columns (more than m with spare placeholders)
    # Edges are coded with their kind (carry or empty): a transplanted tour
    # whose edges swapped roles would be another tour, with another cost.
    code = lambda t: np.sort(_pair_codes(t.kind_edges(kinds), m, mp))  # noqa: E731
    b, c, cur = code(base), code(changed), code(current)
    removed, added = np.setdiff1d(b, c), np.setdiff1d(c, b)
    if not np.isin(removed, cur).all() or np.isin(added, cur).any():
        return None
    edges = np.concatenate([np.setdiff1d(cur, removed), added])
    try:
        out = Tour.from_edges(m, np.stack([(edges // mp) % m, edges % mp], 1), mp)
    except TourError:
        return None
    return out if np.array_equal(code(out), np.sort(edges)) else None
