"""The reconnection model: one exact problem for PPR sub-problems, Large-α and whole instances.

A :class:`ReconnectionProblem` is the paper's reduced JRA (sections 2.2, 2.5,
2.6) stated on a small node set:

* nodes are the free nodes V_S and the two end nodes of every partial path
  kept from the current tour; a node needs ``degree`` new edges (2 if free,
  1 if it ends a kept path);
* candidate edges join an item node and a placeholder node, with costs;
* every kept path contributes one temporary edge L_t between its two ends.
  For ends of opposite sides this is the paper's L_t; for ends of one side it
  is not an item-placeholder edge, so it lives only in the connectivity rows
  (the paper's "linking constraint");
* fixed edges (the start/goal pair), a Large-α row (at least ``min_kept`` of
  the ``tour_edge`` candidates stay) and a warm-start hint.

Nodes are numbered in one range: items ``0..n_items-1``, then placeholders
``n_items..n_items+n_places-1``; ``node_ids`` maps them back to the full
instance's nodes (items ``0..n``, placeholders ``m..2m-1``, m = n + 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, TourError
from ..instance import Instance
from ..tour import Tour


@dataclass(frozen=True, eq=False)
class ReconnectionProblem:
    """A reduced JRA instance; see the module docstring for the meaning of each part.

    Attributes
    ----------
    n_items, n_places : int
        Node counts per side.
    degree : (N,) int array
        New edges each node needs (1 or 2), N = n_items + n_places.
    edges : (E, 2) int array
        Candidate edges as (item node, placeholder node) in the unified numbering.
    cost : (E,) float array
    links : (L, 2) int array
        L_t: the two ends of each kept path (unified numbering).
    fixed : (E,) bool array
        Candidates that must be chosen. The builder sets none: the start/goal
        pair is always in L_r, never a candidate.
    tour_edge : (E,) bool array
        Candidates that are edges of the current tour (for Large-α and the hint).
    min_kept : int
        Large-α: at least this many ``tour_edge`` candidates must be chosen (0: off).
    hint : (E,) bool array or None
        A feasible choice to warm-start from (usually the current tour's edges).
    node_ids : (N,) int array
        Full-instance node of each sub-problem node.
    kept_edges : (K, 2) int array
        Full-instance local (item, placeholder) edges kept from the tour (L_r).
    base_cost : float
        Cost of ``kept_edges``: the full tour costs ``base_cost`` plus the chosen edges.
    """

    n_items: int
    n_places: int
    degree: np.ndarray
    edges: np.ndarray
    cost: np.ndarray
    links: np.ndarray
    fixed: np.ndarray
    tour_edge: np.ndarray
    min_kept: int = 0
    hint: np.ndarray | None = None
    node_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    kept_edges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    base_cost: float = 0.0

    @property
    def n_nodes(self) -> int:
        return self.n_items + self.n_places


def large_alpha_min_kept(m: int, alpha: float) -> int:
    """Paper eq. 5: at least ⌈2m(1-α)⌉ of the tour's 2m edges stay (m = n + 1)."""
    if not 0.0 <= alpha <= 1.0:
        raise InputError(f"alpha must lie in [0, 1], got {alpha!r}")
    return int(math.ceil(2 * m * (1.0 - alpha) - 1e-9))


def reconnection_problem(instance: Instance, tour: Tour | None = None, free: np.ndarray | None = None,
                         alpha: float | None = None, candidates: np.ndarray | None = None,
                         forbidden: np.ndarray | None = None) -> ReconnectionProblem:
    """Build the reduced problem G_PPR(tour, V_S) (paper eqs. 2-3).

    Parameters
    ----------
    instance : Instance
    tour : Tour, optional
        The current tour. Without it, the whole instance is the problem (every
        node free, only the fixed pair kept).
    free : array of node ids, optional
        V_S in node numbering (items ``0..n``, placeholders ``m..2m-1``);
        default every node. Edges incident to V_S are broken, except the fixed
        start/goal pair, which is never broken.
    alpha : float, optional
        Large-α: keep at least ⌈2m(1-α)⌉ of the tour's edges (needs ``tour``).
    candidates : (m, m) bool array, optional
        Restrict new edges to these local (item, placeholder) pairs; the tour's
        edges are always allowed so that the current tour stays feasible.
    forbidden : (m, m) bool array, optional
        Local (item, placeholder) pairs that may not be used.
    """
    m = instance.m
    n = m - 1
    if tour is None:
        if alpha is not None:
            raise InputError("Large-α needs a current tour")
        tour_edges = np.array([[n, n]], np.int64)  # only the fixed pair is known
        free_mask = np.ones(2 * m, bool)
    else:
        tour_edges = tour.edges()
        free_mask = np.zeros(2 * m, bool)
        if free is None:
            free_mask[:] = True
        else:
            free = np.asarray(free, dtype=np.int64)
            if free.size and (free.min() < 0 or free.max() >= 2 * m):
                raise InputError(f"free node ids must lie in 0..{2 * m - 1}")
            free_mask[free] = True
    # L_r: tour edges not touching V_S; the fixed pair always stays.
    touch = free_mask[tour_edges[:, 0]] | free_mask[tour_edges[:, 1] + m]
    is_fixed = (tour_edges[:, 0] == n) & (tour_edges[:, 1] == n)
    kept = tour_edges[~touch | is_fixed]
    kept_deg = np.bincount(np.concatenate([kept[:, 0], kept[:, 1] + m]), minlength=2 * m)
    need = 2 - kept_deg
    active = np.flatnonzero(need > 0)
    if tour is not None and len(active) == 0:
        raise InputError("V_S breaks no edge of the tour: nothing to reconnect")
    links = _kept_path_ends(kept, kept_deg, m)

    items = active[active < m]
    places = active[active >= m] - m
    ni, npl = len(items), len(places)
    uid = -np.ones(2 * m, np.int64)
    uid[items] = np.arange(ni)
    uid[places + m] = ni + np.arange(npl)
    ii, pp = np.meshgrid(items, places, indexing="ij")
    ii, pp = ii.ravel(), pp.ravel()
    allowed = np.ones(len(ii), bool)
    if forbidden is not None:
        allowed &= ~np.asarray(forbidden, bool)[ii, pp]
    in_tour = np.zeros((m, m), bool)
    in_tour[tour_edges[:, 0], tour_edges[:, 1]] = True
    if candidates is not None:
        allowed &= np.asarray(candidates, bool)[ii, pp] | in_tour[ii, pp]
    # A kept edge between two active nodes would only close its own path.
    in_kept = np.zeros((m, m), bool)
    in_kept[kept[:, 0], kept[:, 1]] = True
    allowed &= ~in_kept[ii, pp]
    ii, pp = ii[allowed], pp[allowed]
    is_tour = in_tour[ii, pp]
    edges = np.stack([uid[ii], uid[pp + m]], 1)
    fixed = np.zeros(len(ii), bool)  # the fixed pair is in L_r, never a candidate
    min_kept = 0
    if alpha is not None:  # kept edges are tour edges that stay by construction
        min_kept = max(0, large_alpha_min_kept(m, alpha) - len(kept))
    hint = is_tour.copy() if tour is not None else None
    degree = np.concatenate([need[items], need[places + m]])
    return ReconnectionProblem(
        n_items=ni, n_places=npl, degree=degree, edges=edges, cost=instance.costs[ii, pp].copy(),
        links=np.array([[uid[a], uid[b]] for a, b in links], dtype=np.int64).reshape(-1, 2),
        fixed=fixed, tour_edge=is_tour, min_kept=min_kept, hint=hint,
        node_ids=np.concatenate([items, places + m]), kept_edges=kept,
        base_cost=float(instance.costs[kept[:, 0], kept[:, 1]].sum()))


def _kept_path_ends(kept: np.ndarray, kept_deg: np.ndarray, m: int) -> list[tuple[int, int]]:
    """The two end nodes of each path of kept edges (node numbering)."""
    adj: dict[int, list[int]] = {}
    for i, p in kept:
        adj.setdefault(int(i), []).append(int(p) + m)
        adj.setdefault(int(p) + m, []).append(int(i))
    ends, seen = [], set()
    for start in np.flatnonzero(kept_deg == 1):
        start = int(start)
        if start in seen:
            continue
        prev, cur = -1, start
        while True:
            seen.add(cur)
            nxt = [v for v in adj[cur] if v != prev]
            if not nxt:
                break
            prev, cur = cur, nxt[0]
        seen.add(cur)
        ends.append((start, cur))
    return ends


def expand(problem: ReconnectionProblem, chosen: np.ndarray, m: int) -> Tour:
    """L* = (L_n \\ L_t) ∪ L_r, then CyclePath (paper eq. 4).

    ``chosen`` is a bool mask over ``problem.edges``; temporary edges L_t were
    never candidates, so removing them is implicit.
    """
    e = problem.edges[np.asarray(chosen, bool)]
    ids = problem.node_ids
    new = np.stack([ids[e[:, 0]], ids[e[:, 1]] - m], 1)
    try:
        return Tour.from_edges(m, np.concatenate([problem.kept_edges, new]))
    except TourError as exc:
        raise TourError(f"bug: the reconnection does not rebuild one tour: {exc}") from None
