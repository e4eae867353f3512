"""The reconnection model: one exact problem for PPR sub-problems, Large-α and whole instances.

A :class:`ReconnectionProblem` is the paper's reduced JRA (sections 2.2, 2.5,
2.6) stated on a small node set:

* nodes are the free nodes V_S and the two end nodes of every partial path
  kept from the current tour; a node needs ``degree`` new edges (2 if free,
  1 if it ends a kept path);
* candidate edges join an item node and a placeholder node, with costs.
  On directed instances (K = 2, see :mod:`jra_jax.instance`) every pair has
  two candidates, a carry arc and an empty arc, and a node needs at most
  one of each kind: the degree rows are per node and kind, while the subtour
  rows stay undirected (with one arc of each kind at every node, the flow
  into a set equals the flow out of it, so x(δ(S)) ≥ 2 is the directed cut);
* every kept path contributes one temporary edge L_t between its two ends.
  For ends of opposite sides this is the paper's L_t; for ends of one side it
  is not an item-placeholder edge, so it lives only in the connectivity rows
  (the paper's "linking constraint");
* with K = 2 a kept path may be *reversed* (``flips``): travelled backwards,
  its carry arcs become empty moves and the other way round, at a cost
  difference the instance fixes. Its first end a then leaves by an arc of
  the kind it would have entered by, and its last end b likewise, so a's
  and b's four degree rows become "one arc of either kind at a", "one at
  b" and "a enters iff b leaves" (:meth:`ReconnectionProblem.degree_rows`);
  the cost difference rides on a's arcs of the reversed kind, which a uses
  exactly when the path is reversed. On a symmetric instance (K = 1) a link
  has no direction and nothing changes;
* fixed edges (the start/goal pair), a Large-α row (at least ``min_kept`` of
  the ``tour_edge`` candidates stay) and a warm-start hint.

Nodes are numbered in one range: items ``0..n_items-1``, then placeholders
``n_items..n_items+n_places-1``; ``node_ids`` maps them back to the full
instance's nodes (items ``0..n``, placeholder columns ``m..m+mp-1``).

Spare placeholders (p > n) make some placeholder nodes *optional*: a
0/1 slack s_v per optional node v (s_v = 1 - y_v, y_v the paper-style
"placeholder v is used") joins its degree rows, x(δ_k(v)) + deg·s_v = deg,
and Σ s_v = ``n_unused``. Slack columns come after the edge columns.
Subtour rows x(δ(S)) ≥ 2 are valid exactly for sets S with a mandatory
node (an item, the start, a kept path's end) on both sides; the separation
(:mod:`jra_jax.exact.cuts`) only returns such sets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.sparse import csr_matrix

from ..errors import InputError, TourError
from ..instance import Instance
from ..tour import Tour
from .cuts import components, cut_coefficients, incidence, slack_block


@dataclass(frozen=True, eq=False)
class ReconnectionProblem:
    """A reduced JRA instance; see the module docstring for the meaning of each part.

    Attributes
    ----------
    n_items, n_places : int
        Node counts per side.
    degree : (N, K) int array
        New edges of each kind each node needs, N = n_items + n_places. With
        K = 1 (symmetric instances) 1 or 2 undirected edges; with K = 2 one
        carry arc (kind 0) and one empty arc (kind 1) at most.
    edges : (E, 2) int array
        Candidate edges as (item node, placeholder node) in the unified numbering.
    kind : (E,) int array
        Kind of each candidate (0 with K = 1; 0 carry, 1 empty with K = 2).
    cost : (E,) float array
    links : (L, 2) int array
        L_t: the two ends of each kept path (unified numbering), in the
        path's direction of travel when K = 2.
    fixed : (E,) bool array
        Candidates that must be chosen. The builder sets none: the start/goal
        pair is always in L_r, never a candidate.
    tour_edge : (E,) bool array
        Candidates that are edges of the current tour, of the same kind (for Large-α and the hint).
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
    optional : (N,) bool array or None
        Placeholder nodes that may stay empty (spare placeholders); None: all mandatory.
    n_unused : int
        How many optional nodes stay empty.
    places : int or None
        The full instance's number of placeholder columns ``mp`` (None: m).
    packings : tuple of (columns, coef, rhs)
        Extra rows Σ_c coef_c x_c ≤ rhs over all columns (edges, then
        slacks; coef ≥ 0), e.g. the bound's blossoms with slot use or its
        path-cover rows; valid for every tour.
    flips : (L,) float array or None
        K = 2: what travelling each kept path backwards adds to the cost
        (``inf``: it stays as it is, e.g. the fixed pair's path or a reverse
        with a forbidden arc); already added to the costs of the reversed
        kind's candidates at the link's first end. None: no path reverses.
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
    kind: np.ndarray | None = None
    optional: np.ndarray | None = None
    n_unused: int = 0
    places: int | None = None
    packings: tuple = ()
    flips: np.ndarray | None = None

    def __post_init__(self) -> None:
        degree = np.asarray(self.degree)
        if degree.ndim == 1:
            object.__setattr__(self, "degree", degree[:, None])
        if self.kind is None:
            object.__setattr__(self, "kind", np.zeros(len(self.edges), np.int64))
        if self.optional is not None and not np.asarray(self.optional).any():
            object.__setattr__(self, "optional", None)

    @property
    def slack_nodes(self) -> np.ndarray:
        """The optional nodes, in the order of their slack columns."""
        return np.zeros(0, np.int64) if self.optional is None else np.flatnonzero(self.optional)

    @property
    def n_columns(self) -> int:
        """Edge columns, then one slack column per optional node."""
        return len(self.edges) + len(self.slack_nodes)

    @property
    def mandatory(self) -> np.ndarray | None:
        """(N,) bool: nodes every solution visits (None: all of them)."""
        return None if self.optional is None else ~np.asarray(self.optional, bool)

    def column_cost(self) -> np.ndarray:
        """Costs of all columns (slack columns cost nothing)."""
        return np.concatenate([np.asarray(self.cost, float), np.zeros(len(self.slack_nodes))])

    def column_hint(self) -> np.ndarray | None:
        """The hint over all columns: an optional node the hint does not touch stays empty."""
        if self.hint is None:
            return None
        touched = np.zeros(self.n_nodes, bool)
        touched[self.edges[self.hint].ravel()] = True
        return np.concatenate([self.hint, ~touched[self.slack_nodes]])

    @property
    def n_nodes(self) -> int:
        return self.n_items + self.n_places

    @property
    def kinds(self) -> int:
        return int(self.degree.shape[1])

    def degree_rows(self) -> tuple[csr_matrix, np.ndarray]:
        """The degree constraints as (A, b) with A x = b over all columns: one row per node and kind.

        Row ``k·N + v`` holds the kind-k candidates at node v and asks for
        ``degree[v, k]`` of them; with optional nodes, their slack columns
        join their rows and one last row asks for ``n_unused`` slacks.
        """
        A = incidence(self.n_nodes, self.edges, self.kind, self.kinds)
        b = self.degree.T.reshape(-1).astype(float)
        T = self._flip_rows()
        if T is not None:
            A, b = (T @ A).tocsr(), T @ b
        slack = self.slack_nodes
        if len(slack) == 0:
            return A, b
        from scipy.sparse import hstack, vstack

        S = slack_block(self.n_nodes, slack, self.degree[slack].T)
        A = vstack([A, csr_matrix((1, len(self.edges)))])  # the count row holds slacks only
        return hstack([A, S]).tocsr(), np.concatenate([b, [float(self.n_unused)]])

    def reversible(self) -> np.ndarray:
        """Indices of the links that may be travelled backwards."""
        if self.flips is None:
            return np.zeros(0, np.int64)
        return np.flatnonzero(np.isfinite(self.flips))

    def _flip_rows(self) -> csr_matrix | None:
        """The (2N, 2N) row map that turns the four degree rows of each reversible link's ends into three.

        With κ the kind end a enters by going forward (its degree row asks
        for 1) and λ the kind end b leaves by: rows (κ, a) ← (κ, a) + (κ̄, a),
        (κ̄, a) ← (κ, a) − (λ, b), (λ, b) ← (λ, b) + (λ̄, b), (λ̄, b) ← 0.
        """
        flip = self.reversible()
        if not len(flip):
            return None
        N = self.n_nodes
        keep = np.ones(2 * N, bool)
        rows, cols, vals = [], [], []
        for a, b in self.links[flip]:
            ka, kb = int(np.argmax(self.degree[a])), int(np.argmax(self.degree[b]))
            ra, rb = ka * N + a, kb * N + b  # the forward rows (right side 1)
            ra2, rb2 = (1 - ka) * N + a, (1 - kb) * N + b  # the reversed kind's rows (right side 0)
            keep[[ra, ra2, rb, rb2]] = False
            rows += [ra, ra, ra2, ra2, rb, rb]
            cols += [ra, ra2, ra, rb, rb, rb2]
            vals += [1.0, 1.0, 1.0, -1.0, 1.0, 1.0]
        ident = np.flatnonzero(keep)
        rows = np.concatenate([ident, np.asarray(rows, np.int64)])
        cols = np.concatenate([ident, np.asarray(cols, np.int64)])
        vals = np.concatenate([np.ones(len(ident)), np.asarray(vals)])
        return csr_matrix((vals, (rows, cols)), shape=(2 * N, 2 * N))

    def cut_row(self, S: np.ndarray) -> tuple[np.ndarray, float]:
        """The subtour row of node set S: the columns crossing it, and its right side 2 − (links crossing)."""
        cross, k = cut_coefficients(S, self.n_nodes, self.edges, self.links)
        return cross, float(2 - k)

    def base_rows(self) -> tuple[csr_matrix, np.ndarray, np.ndarray]:
        """The rows every solve has, as (A, lower, upper): degree (=), Large-α (≥ min_kept), packings (≤)."""
        A, b = self.degree_rows()
        extra = []
        if self.min_kept > 0:
            tour = np.flatnonzero(self.tour_edge)
            extra.append((tour, np.ones(len(tour)), float(self.min_kept), np.inf))
        extra += [(np.asarray(cols, np.int64), np.asarray(coef, float), -np.inf, float(rhs))
                  for cols, coef, rhs in self.packings]
        return _stack((A.tocsr(), b, b.copy()), extra, self.n_columns)

    def rows(self, cut_rows: list[tuple[np.ndarray, float]] = (),
             base: tuple[csr_matrix, np.ndarray, np.ndarray] | None = None) -> tuple[csr_matrix, np.ndarray, np.ndarray]:
        """:meth:`base_rows` (or ``base``, computed once by the caller) followed by subtour rows (≥).

        ``cut_rows`` are :meth:`cut_row` results. They become one sparse
        block at once: a csr_matrix per row took 0.1 s of every 1 s n=300
        solve in scipy's argument checks.
        """
        base = self.base_rows() if base is None else base
        return _stack(base, [(cols, np.ones(len(cols)), rhs, np.inf) for cols, rhs in cut_rows], self.n_columns)

    def restrict(self, keep: np.ndarray) -> "ReconnectionProblem":
        """The same problem on the candidates ``keep`` (a bool mask), e.g. after reduced-cost fixing."""
        keep = np.asarray(keep, bool)
        E, E_new = len(self.edges), int(keep.sum())
        new_index = np.cumsum(keep) - 1
        packings = []
        for cols, coef, rhs in self.packings:  # a dropped edge is 0 in every cheaper solution: leave it out
            stays = (cols >= E) | keep[np.minimum(cols, E - 1)]
            cols, coef = cols[stays], coef[stays]
            packings.append((np.where(cols < E, new_index[np.minimum(cols, E - 1)], cols - E + E_new), coef, rhs))
        return replace(self, edges=self.edges[keep], cost=self.cost[keep], fixed=self.fixed[keep],
                       tour_edge=self.tour_edge[keep], kind=self.kind[keep],
                       hint=None if self.hint is None else self.hint[keep], packings=tuple(packings))


def _stack(top: tuple[csr_matrix, np.ndarray, np.ndarray],
           extra: list[tuple[np.ndarray, np.ndarray, float, float]],
           n_columns: int) -> tuple[csr_matrix, np.ndarray, np.ndarray]:
    """(A, lower, upper) with one row per ``(columns, coef, lower, upper)`` of ``extra`` below ``top``'s rows."""
    if not extra:
        return top
    from scipy.sparse import vstack

    A, lower, upper = top
    rows = np.repeat(np.arange(len(extra)), [len(c) for c, _, _, _ in extra])
    cols = np.concatenate([c for c, _, _, _ in extra])
    vals = np.concatenate([v for _, v, _, _ in extra])
    B = csr_matrix((vals, (rows, cols)), shape=(len(extra), n_columns))
    return (vstack([A, B]).tocsr(), np.concatenate([lower, [lo for _, _, lo, _ in extra]]),
            np.concatenate([upper, [hi for _, _, _, hi in extra]]))


def large_alpha_min_kept(m: int, alpha: float) -> int:
    """Paper eq. 5: at least ⌈2m(1-α)⌉ of the tour's 2m edges stay (m = n + 1)."""
    if not 0.0 <= alpha <= 1.0:
        raise InputError(f"alpha must lie in [0, 1], got {alpha!r}")
    return int(math.ceil(2 * m * (1.0 - alpha) - 1e-9))


def pair_mask(instance: Instance, mask: np.ndarray | None, name: str) -> np.ndarray | None:
    """A (K, m, mp) bool mask from ``mask`` given as (K, m, mp) or, for K = 1, (m, mp)."""
    if mask is None:
        return None
    mask = np.asarray(mask, bool)
    K, m, mp = instance.kinds, instance.m, instance.mp
    if mask.shape == (m, mp) and K == 1:
        return mask[None]
    if mask.shape != (K, m, mp):
        raise InputError(f"{name}: expected a ({K}, {m}, {mp}) mask of pairs per kind, got shape {mask.shape}")
    return mask


#: Whether kept paths of directed instances may be travelled backwards
#: (``flips``) by default. Off: the reconnections are better per cell (150
#: random PPR cells on n=4-11 directed instances, strictly cheaper in 12,
#: never dearer), but the cells' LP leaves a path half forward and half
#: backward, as the directed subtour LP does with chains, and the solves
#: under a limit end worse: carry-cost n=200 1000-1003 and 1005-1008 at 10 s, equal on 6
#: and dearer on 2 (1001 37.060164 against 37.020050), none cheaper; typed
#: n=300 1000-1009 at 1 s +0.0083 % against +0.0001 % over the better of
#: the two; carry-cost 1004 at 60 s 35.582803 against 35.534688.
REVERSIBLE_PATHS = False


def reconnection_problem(instance: Instance, tour: Tour | None = None, free: np.ndarray | None = None,
                         alpha: float | None = None, candidates: np.ndarray | None = None,
                         required: np.ndarray | None = None,
                         reversible: bool | None = None) -> ReconnectionProblem:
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
    candidates : (K, m, m) bool array, optional
        Restrict new edges to these (kind, item, placeholder) pairs ((m, m)
        when K = 1); the tour's edges are always allowed so that the current
        tour stays feasible. Forbidden arcs (infinite cost) never are.
    required : array of placeholder columns, optional
        With spare placeholders: columns the reconnection must use (not
        optional), e.g. :meth:`jra_jax.bounds.LowerBound.required_places`
        for every tour cheaper than ``tour``, which uses them.
    reversible : bool, optional
        K = 2: let kept paths be travelled backwards where the instance allows
        it (``flips``); default :data:`REVERSIBLE_PATHS` (off). A one-way
        kept path cannot follow a reconnection that turns the tour around
        it: on carry-cost n=200 experiment 1004 after 25 s, 169 of the tour's
        402 arcs differed from LKH-3's cheaper tour, 81 of them only in
        direction.
    """
    m, mp, K = instance.m, instance.mp, instance.kinds
    n = m - 1
    candidates = pair_mask(instance, candidates, "candidates")
    if tour is None:
        if alpha is not None:
            raise InputError("Large-α needs a current tour")
        tour_edges = np.array([[0, n, n]], np.int64)  # only the fixed pair is known
        free_mask = np.ones(m + mp, bool)
    else:
        tour_edges = tour.kind_edges(K)
        free_mask = _free_mask(free, m + mp)
    kept, need = _kept_and_need(tour_edges, free_mask, m, mp, K)
    # Spare placeholders: every free placeholder column but the start may
    # end up empty (a used one swapped for a spare); spares outside V_S stay so.
    optional = np.zeros(m + mp, bool)
    n_unused = 0
    if mp > m:
        used = np.zeros(m + mp, bool)
        used[tour_edges[:, 2] + m] = True
        spare = ~used
        spare[:m] = False
        need[spare & ~free_mask] = 0
        optional[m:] = free_mask[m:]
        optional[m + n] = False
        if required is not None:
            optional[m + np.asarray(required, np.int64)] = False
        n_unused = (mp - m) - int((spare & ~free_mask).sum())
    active = np.flatnonzero(need.sum(1) > 0)
    if tour is not None and len(active) == 0:
        raise InputError("V_S breaks no edge of the tour: nothing to reconnect")
    links = _kept_path_ends(kept, m, K)
    reversible = REVERSIBLE_PATHS if reversible is None else reversible
    flips = _flip_costs(instance, kept, links) if reversible and K == 2 and links else None
    turn = np.zeros((m + mp, K), bool)  # reversible ends: candidates of the kind a reversal needs
    if flips is not None:
        ends = np.array(links, np.int64)[np.isfinite(flips)]
        turn[ends.ravel()] = need[ends.ravel()] == 0
        flips = flips if np.isfinite(flips).any() else None
    items = active[active < m]
    places = active[active >= m] - m
    ni = len(items)
    uid = -np.ones(m + mp, np.int64)
    uid[items] = np.arange(ni)
    uid[places + m] = ni + np.arange(len(places))
    kk, ii, pp, is_tour = _candidate_pairs(instance, tour_edges, kept, items, places, need | turn, candidates)
    E = len(ii)
    costs = instance.arc_costs
    cost = costs[kk, ii, pp].copy()
    if flips is not None:  # the reversal's cost rides on its first end's arcs of the reversed kind
        for (a, _), delta in zip(links, flips):
            if np.isfinite(delta):
                at = ((ii == a) | (pp + m == a)) & turn[a, kk]
                cost[at] += delta
    min_kept = 0
    if alpha is not None:  # kept edges are tour edges that stay by construction
        min_kept = max(0, large_alpha_min_kept(m, alpha) - len(kept))
    return ReconnectionProblem(
        n_items=ni, n_places=len(places), degree=need[active], edges=np.stack([uid[ii], uid[pp + m]], 1),
        cost=cost, kind=kk,
        links=np.array([[uid[a], uid[b]] for a, b in links], dtype=np.int64).reshape(-1, 2),
        fixed=np.zeros(E, bool), tour_edge=is_tour, min_kept=min_kept,
        hint=is_tour.copy() if tour is not None else None,
        node_ids=np.concatenate([items, places + m]), kept_edges=kept[:, 1:],
        base_cost=float(costs[kept[:, 0], kept[:, 1], kept[:, 2]].sum()),
        optional=optional[active] if mp > m else None, n_unused=n_unused, places=mp, flips=flips)


def _free_mask(free: np.ndarray | None, nodes: int) -> np.ndarray:
    mask = np.zeros(nodes, bool)
    if free is None:
        mask[:] = True
        return mask
    free = np.asarray(free, dtype=np.int64)
    if free.size and (free.min() < 0 or free.max() >= nodes):
        raise InputError(f"free node ids must lie in 0..{nodes - 1}")
    mask[free] = True
    return mask


def _kept_and_need(tour_edges: np.ndarray, free_mask: np.ndarray, m: int, mp: int,
                   K: int) -> tuple[np.ndarray, np.ndarray]:
    """L_r (tour edges not touching V_S; the fixed pair always stays) and the (m + mp, K) edges each node still needs."""
    n = m - 1
    touch = free_mask[tour_edges[:, 1]] | free_mask[tour_edges[:, 2] + m]
    is_fixed = (tour_edges[:, 1] == n) & (tour_edges[:, 2] == n) & (tour_edges[:, 0] == 0)
    kept = tour_edges[~touch | is_fixed]
    need = np.full((m + mp, K), 2 // K, np.int64)
    np.subtract.at(need, (kept[:, 1], kept[:, 0]), 1)
    np.subtract.at(need, (kept[:, 2] + m, kept[:, 0]), 1)
    return kept, need


def _candidate_pairs(instance: Instance, tour_edges, kept, items, places, need, candidates):
    """(kind, item, placeholder) candidates among the active nodes, and which are tour edges.

    A pair is a candidate of kind k when both ends still need a kind-k edge,
    its cost is finite, it is allowed by ``candidates`` (or is a tour edge of
    that kind), and it is not already kept: a kept pair between two active
    nodes would only close its own path.
    """
    m, mp, K = instance.m, instance.mp, instance.kinds
    costs = instance.arc_costs
    in_tour = np.zeros((K, m, mp), bool)
    in_tour[tour_edges[:, 0], tour_edges[:, 1], tour_edges[:, 2]] = True
    in_kept = np.zeros((m, mp), bool)
    in_kept[kept[:, 1], kept[:, 2]] = True
    out = []
    for k in range(K):
        ik = items[need[items, k] > 0]
        pk = places[need[places + m, k] > 0]
        ii, pp = np.meshgrid(ik, pk, indexing="ij")
        ii, pp = ii.ravel(), pp.ravel()
        allowed = np.isfinite(costs[k, ii, pp]) & ~in_kept[ii, pp]
        if candidates is not None:
            allowed &= candidates[k, ii, pp] | in_tour[k, ii, pp]
        ii, pp = ii[allowed], pp[allowed]
        out.append((np.full(len(ii), k, np.int64), ii, pp))
    kk, ii, pp = (np.concatenate(parts) for parts in zip(*out))
    return kk, ii, pp, in_tour[kk, ii, pp]


def _path_labels(kept: np.ndarray, m: int) -> np.ndarray:
    """The kept path of every node up to the largest one on a kept edge (node numbering), as component labels."""
    u, v = kept[:, 1], kept[:, 2] + m
    size = int(max(u.max(), v.max())) + 1
    return components(size, np.stack([u, v], 1), np.ones(len(u)), np.zeros((0, 2), np.int64))[1]


def _kept_path_ends(kept: np.ndarray, m: int, K: int) -> list[tuple[int, int]]:
    """The two end nodes of each path of kept edges (node numbering), ordered by the smaller end.

    With K = 2 each pair is (first, last) in the direction of travel: a path
    leaves its first node by that node's outgoing arc, which is the carry arc
    of an item or the empty arc of a placeholder. Paths are components of
    the kept edges whose ends have degree 1; a walk node by node took 1.6 ms
    per call at n=300, most of an LP-PPR cell's set-up.
    """
    kept = np.asarray(kept, np.int64).reshape(-1, 3)
    if len(kept) == 0:
        return []
    k, u, v = kept[:, 0], kept[:, 1], kept[:, 2] + m
    label = _path_labels(kept, m)
    size = len(label)
    degree = np.bincount(np.concatenate([u, v]), minlength=size)
    ends = np.flatnonzero(degree == 1)  # ascending; two per path
    ends = ends[np.argsort(label[ends], kind="stable")].reshape(-1, 2)
    ends = ends[np.argsort(ends[:, 0])]
    first, last = ends[:, 0], ends[:, 1]
    if K == 2:
        kind_at = np.zeros(size, np.int64)
        kind_at[u], kind_at[v] = k, k  # an end has one kept edge: its own kind
        leaves = (kind_at[first] == 0) == (first < m)
        first, last = np.where(leaves, first, last), np.where(leaves, last, first)
    return [(int(a), int(b)) for a, b in zip(first, last)]


def _flip_costs(instance: Instance, kept: np.ndarray, links: list[tuple[int, int]]) -> np.ndarray:
    """(L,) what travelling each kept path backwards adds: its arcs' reversed kinds minus their kinds.

    ``inf`` for the fixed pair's path (the fixed arc is a carry arc) and for
    a path whose reverse uses a forbidden arc (another type's placeholder).
    """
    m = instance.m
    costs = instance.arc_costs
    k, u = kept[:, 0], kept[:, 1]
    label = _path_labels(kept, m)
    delta = costs[1 - k, kept[:, 1], kept[:, 2]] - costs[k, kept[:, 1], kept[:, 2]]
    per_path = np.zeros(int(label.max()) + 1)
    np.add.at(per_path, label[u], delta)
    n = m - 1
    fixed = (k == 0) & (kept[:, 1] == n) & (kept[:, 2] == n)
    per_path[label[u[fixed]]] = np.inf
    return per_path[label[np.array([a for a, _ in links], np.int64)]]


def expand(problem: ReconnectionProblem, chosen: np.ndarray, m: int) -> Tour:
    """L* = (L_n \\ L_t) ∪ L_r, then CyclePath (paper eq. 4).

    ``chosen`` is a bool mask over ``problem.edges`` (slack columns, if
    given, are ignored); temporary edges L_t were never candidates, so
    removing them is implicit.
    """
    e = problem.edges[np.asarray(chosen, bool)[:len(problem.edges)]]
    ids = problem.node_ids
    new = np.stack([ids[e[:, 0]], ids[e[:, 1]] - m], 1)
    try:
        return Tour.from_edges(m, np.concatenate([problem.kept_edges, new]), problem.places)
    except TourError as exc:
        raise TourError(f"bug: the reconnection does not rebuild one tour: {exc}") from None
