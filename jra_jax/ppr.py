"""Partial Path Reconstruction (paper 2.2, 2.4): break the tour around V_S and rejoin it optimally.

``ppr`` is G_PPR(tour, V_S) on the exact layer followed by the rebuild
L* = (L_n \\ L_t) ∪ L_r and CyclePath (paper eqs. 2-4). It never returns a
worse tour than it was given: if the exact layer runs out of time without an
improvement, the input tour comes back unchanged. ``jar_merge`` is PPR with
V_S = N_clc, the nodes the cycle merging touched.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Callable, Iterable

import numpy as np

from .exact.cuts import valid_rows
from .exact.model import ReconnectionProblem, expand, reconnection_problem
from .exact.solver import OPTIMAL, ExactResult, solve_problem
from .instance import Instance
from .merge import MergeResult
from .status import slack
from .stop import StoppingCriterion
from .tour import Tour


@dataclass(frozen=True)
class PPRResult:
    """One PPR step.

    Attributes
    ----------
    tour : Tour
        The better of the reconnected tour and the input tour.
    improved : bool
        Whether ``tour`` is strictly cheaper than the input.
    status : str
        The exact layer's status (``optimal``: no cheaper reconnection exists).
    lower_bound : float or None
        Bound on the cost of any tour that keeps L_r (full-tour terms).
    seconds : float
    n_nodes, n_edges : int
        Size of the reduced problem.
    """

    tour: Tour
    improved: bool
    status: str
    lower_bound: float | None
    seconds: float
    n_nodes: int = 0
    n_edges: int = 0


def ppr(instance: Instance, tour: Tour, free: np.ndarray, *, time_limit: float | None = None,
        alpha: float | None = None, candidates: np.ndarray | None = None,
        backend: str = "mip", threads: int = 1, tol: float = 1e-9,
        cuts: np.ndarray | None = None, blossoms: tuple | None = None, paths: tuple | None = None,
        race: bool = False, required: np.ndarray | None = None, reversible: bool | None = None) -> PPRResult:
    """Reconnect ``tour`` around the node set ``free`` (V_S) optimally.

    Parameters
    ----------
    instance, tour
        The instance and the current tour.
    free : array of int
        V_S in node numbering (items ``0..n``, placeholders ``m..2m-1``).
        Every tour edge touching it is broken, except the fixed start/goal pair.
    time_limit : float, optional
        Seconds for the exact layer.
    alpha : float, optional
        Add the Large-α row (keep ⌈2m(1-α)⌉ of the tour's edges).
    candidates : (m, m) bool array, optional
        Restrict new edges to these pairs (the tour's own edges stay allowed).
    backend, threads
        Exact-layer backend (``"mip"`` or ``"cpsat"``) and its thread count.
    tol : float
        Relative improvement below which a reconnection counts as no change.
    cuts : (s, 2m) bool array, optional
        Subtour sets S known to be useful (e.g. :attr:`jra_jax.bounds.LowerBound.cuts`);
        restricted to the reduced problem's nodes they seed its LP (MIP backends).
    blossoms : tuple, optional
        The bound's blossom rows (:attr:`jra_jax.bounds.LowerBound.blossoms`):
        rows of the problem when it holds every node.
    paths : tuple, optional
        The bound's path-cover rows (:attr:`jra_jax.bounds.LowerBound.paths`),
        likewise.
    race : bool
        Two SCIP runs side by side (:func:`jra_jax.exact.solver.solve_reconnection`).
    required : array of placeholder columns, optional
        With spare placeholders: columns the reconnection must use
        (:meth:`jra_jax.bounds.LowerBound.required_places`).
    reversible : bool, optional
        Directed instances: kept paths may be travelled backwards
        (:func:`jra_jax.exact.model.reconnection_problem`; default
        :data:`~jra_jax.exact.model.REVERSIBLE_PATHS`, off).
    """
    t0 = time.perf_counter()
    free = np.asarray(free, dtype=np.int64)
    if free.size == 0:
        return PPRResult(tour, False, OPTIMAL, None, 0.0)
    problem, seed_cuts = prepare(instance, tour, free, alpha=alpha, candidates=candidates, cuts=cuts,
                                 blossoms=blossoms, paths=paths, required=required, reversible=reversible)
    if time_limit is not None:  # building the reduced problem used part of the budget
        time_limit = max(0.0, time_limit - (time.perf_counter() - t0))
    res = solve_problem(problem, time_limit=time_limit, backend=backend, threads=threads, cuts=seed_cuts, race=race)
    return finish(instance, tour, problem, res, t0, tol)


def prepare(instance: Instance, tour: Tour, free: np.ndarray, *, alpha: float | None = None,
            candidates: np.ndarray | None = None,
            cuts: np.ndarray | None = None,
            blossoms: tuple | None = None,
            paths: tuple | None = None,
            required: np.ndarray | None = None,
            reversible: bool | None = None) -> tuple[ReconnectionProblem, list[np.ndarray] | None]:
    """The first half of :func:`ppr`: G_PPR(tour, V_S) and the bound's cuts restricted to it.

    ``blossoms`` (:attr:`jra_jax.bounds.LowerBound.blossoms`) become packing
    rows of the problem when it holds every node (certification). The bound's
    combs do not: as rows they slowed SCIP down (n=1000 seed 1: certification
    19 s without combs, 35 s with their rows, 13 s with them in the reduced
    costs only).
    """
    problem = reconnection_problem(instance, tour, np.asarray(free, dtype=np.int64), alpha=alpha,
                                   candidates=candidates, required=required, reversible=reversible)
    whole = problem.n_nodes == instance.m + instance.mp
    if blossoms is not None and len(blossoms[3]) and whole:
        problem = replace(problem, packings=_packings(instance, problem, blossoms))
    if paths is not None and len(paths[3]) and whole:
        problem = replace(problem, packings=problem.packings + _path_packings(instance, problem, paths))
    seed_cuts = None
    if cuts is not None and len(cuts):
        sub = np.asarray(cuts, bool)[:, problem.node_ids]
        size = sub.sum(1)
        ok = (size > 0) & (size < problem.n_nodes)
        if problem.mandatory is not None:
            # A set that keeps only optional nodes once restricted (its items
            # sit inside kept paths) would force a spare placeholder into the
            # tour: tray n=200, the settled cells were infeasible from it.
            ok &= valid_rows(sub, problem.mandatory)
        seed_cuts = [np.flatnonzero(r) for r in sub[ok]]
    return problem, seed_cuts


def finish(instance: Instance, tour: Tour, problem: ReconnectionProblem, res: ExactResult, t0: float,
           tol: float = 1e-9) -> PPRResult:
    """The second half of :func:`ppr`: rebuild the tour from ``res``, keep it only if cheaper."""
    old = tour.cost(instance)
    best, improved = tour, False
    if res.chosen is not None:
        new = expand(problem, res.chosen, instance.m)
        if new.cost(instance) < old - slack(old, tol):
            best, improved = new, True
    bound = None if res.bound is None else min(problem.base_cost + res.bound, best.cost(instance))
    return PPRResult(best, improved, res.status, bound, time.perf_counter() - t0,
                     problem.n_nodes, len(problem.edges))


@dataclass
class RegionTally:
    """What a pass over regions (SLPPR circles, LP-PPR cells) did.

    ``regions`` solved, ``improved`` (a cheaper tour kept), ``not_proven``
    (the exact layer stopped before proving its reconnection optimal),
    ``skipped`` (left alone by a memo), ``redone`` (parallel cells solved
    again on the current tour), ``failed`` (a worker died or raised: the
    region was left as it was).
    """

    regions: int = 0
    improved: int = 0
    not_proven: int = 0
    skipped: int = 0
    redone: int = 0
    failed: int = 0

    def count(self, res: PPRResult) -> None:
        self.regions += 1
        self.improved += res.improved
        self.not_proven += res.status != OPTIMAL


def reconnect_regions(instance: Instance, tour: Tour, regions: Iterable[np.ndarray], tally: RegionTally, *,
                      stop: StoppingCriterion, region_time_limit: float | None = None,
                      candidates: Callable[[Tour], np.ndarray | None] | None = None,
                      skip: Callable[[int, np.ndarray], bool] | None = None,
                      after: Callable[[int, Tour, PPRResult], None] | None = None, **ppr_options) -> Tour:
    """PPR on each region in turn, each on the tour the previous ones left; counts into ``tally``.

    ``candidates(tour)`` gives the allowed new pairs for the current tour;
    ``skip(k, free)`` leaves region k alone; ``after(k, old_tour, result)``
    sees each solve. Stops before a region when ``stop`` fires. Never
    returns a worse tour than it was given.
    """
    for k, free in enumerate(regions):
        if stop():
            break
        if free.size == 0:
            continue
        if skip is not None and skip(k, free):
            tally.skipped += 1
            continue
        res = ppr(instance, tour, free, time_limit=stop.time_limit(region_time_limit or None),
                  candidates=candidates(tour) if candidates is not None else None, **ppr_options)
        tally.count(res)
        if after is not None:
            after(k, tour, res)
        tour = res.tour
    return tour


def jar_merge(instance: Instance, merged: MergeResult, **kwargs) -> PPRResult:
    """JAR-merge (paper 2.4): PPR on the merged tour with V_S = N_clc."""
    return ppr(instance, merged.tour, merged.n_clc, **kwargs)


def _pair_columns(instance: Instance, problem: ReconnectionProblem):
    """A lookup (kind, item, placeholder column) arrays → the problem's column of each pair, −1 where none."""
    m, mp = instance.m, instance.mp
    ids = problem.node_ids
    code = (problem.kind * m + ids[problem.edges[:, 0]]) * mp + ids[problem.edges[:, 1]] - m
    order = np.argsort(code)
    ordered = code[order]

    def column(kind: np.ndarray, item: np.ndarray, place: np.ndarray) -> np.ndarray:
        want = (np.asarray(kind, np.int64) * m + item) * mp + place
        if not len(ordered):
            return -np.ones(len(want), np.int64)
        pos = np.minimum(np.searchsorted(ordered, want), len(ordered) - 1)
        return np.where(ordered[pos] == want, order[pos], -1).astype(np.int64)

    return column


def _packings(instance: Instance, problem: ReconnectionProblem, blossoms: tuple) -> tuple:
    """The bound's blossom rows over the problem's columns (a problem on every node of ``instance``).

    Kept edges (the fixed pair) are not columns: one inside H or in F is a
    constant 1 on the left, so the right side drops by one.
    """
    H_all, F_all, rhs_all, _ = blossoms
    m, mp = instance.m, instance.mp
    ids = problem.node_ids
    E = len(problem.edges)
    column = _pair_columns(instance, problem)
    slack_of = -np.ones(problem.n_nodes, np.int64)
    slack_of[problem.slack_nodes] = E + np.arange(len(problem.slack_nodes))
    kept = problem.kept_edges
    out = []
    for H, F, rhs in zip(H_all, F_all, rhs_all):
        Hs = H[ids]
        inside = np.flatnonzero(Hs[problem.edges[:, 0]] & Hs[problem.edges[:, 1]])
        fc = F[:, 1] * mp + F[:, 2]
        teeth = column(np.zeros(len(F), np.int64), F[:, 1], F[:, 2])  # K = 1: kind 0
        teeth = teeth[teeth >= 0]
        slack = slack_of[np.flatnonzero(Hs)]
        const = int((H[kept[:, 0]] & H[kept[:, 1] + m]).sum()) + int(np.isin(kept[:, 0] * mp + kept[:, 1], fc).sum())
        cols = np.unique(np.concatenate([inside, teeth, slack[slack >= 0]])).astype(np.int64)
        out.append((cols, np.ones(len(cols)), float(rhs) - const))
    return tuple(out)


def _path_packings(instance: Instance, problem: ReconnectionProblem, paths: tuple) -> tuple:
    """The bound's path-cover rows Σ a_e x_e ≤ 1 over the problem's columns (a problem on every node).

    A pair that is not a column is either kept (the fixed pair: a constant
    a_e on the left, taken off the right side) or absent from every solution
    of the problem (its term is 0).
    """
    pairs, row, a, _ = paths
    mp = instance.mp
    col = _pair_columns(instance, problem)(pairs[:, 0], pairs[:, 1], pairs[:, 2])
    hit = col >= 0
    kept = problem.kept_edges
    is_kept = np.isin(pairs[:, 1] * mp + pairs[:, 2], kept[:, 0] * mp + kept[:, 1]) & (pairs[:, 0] == 0)
    out = []
    for r in range(int(row.max()) + 1 if len(row) else 0):
        mine = row == r
        rhs = 1.0 - float(a[mine & is_kept].sum())
        take = mine & hit & ~is_kept
        out.append((col[take], a[take].astype(float), rhs))
    return tuple(out)
