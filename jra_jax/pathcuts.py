"""Path-cover inequalities: the orientation the directed subtour LP leaves open, and local cuts on edges.

On carry-cost instances the directed subtour LP runs chains of the tour
both ways at once (every pair half carry, half empty) and ties their ends
together in ways no tour can: it is 0.1-0.35 % below the optimum where the
typed LP is within 0.03 %. No comb on the undirected sums sees it.

Any tour restricted to a node set S ≠ V is a *path cover* of S: arcs inside
S with in- and out-degree at most one and no cycle (the fixed arc goal →
start included when both ends are in S). So for every S, any inequality

    Σ_{e ∈ A(S)} a_e x_e ≤ 1,   a ≥ 0,

that holds for every path cover of S holds for every tour. The subtour row
x(A(S)) ≤ |S| − 1 is one of them, scaled; the D_k inequalities of the ATSP
are others. Path covers are closed under taking subsets, so a zero
coefficient on every arc outside the LP point's support keeps the row valid:
the arcs a later pricing round adds simply do not enter it.

Separation (:func:`separate`) is exact for each chosen S, a local cut in
the sense of Applegate et al.: enumerate the maximal path covers F of the
support arcs inside S, and solve the polar LP

    max Σ_e x*_e a_e   s.t.   Σ_{e ∈ F} a_e ≤ 1 for every F,  a ≥ 0.

Its optimum exceeds 1 exactly when x* restricted to A(S) lies outside the
path-cover polytope of S; the optimal a is then a violated row. The sets
S are breadth-first balls of a few sizes in the undirected support graph,
grown from the nodes where the point is fractional.

Carry-cost n=100 (1.5×), experiments 1000 / 1002, with every pair in the
LP: the gap to the optimum 0.1423 → 0.0888 % and 0.1076 → 0.0761 %; n=20
experiment 1007 0.3503 → 0 %.

With one kind of pair (K = 1: the paper's symmetric instances, trays) the
same holds for edges: a tour restricted to S is a *path forest* (degree at
most two, no cycle; with spare placeholders on the slots it uses, an empty
slot has degree 0), as long as S misses a node every tour visits (an item).
:func:`maximal_path_forests` enumerates them. On the symmetric LP, after
the subtour cuts and the combs, they close another 15-30 % of the gap:
n=300 experiments 1000-1009, 0.0482 → 0.0412 % on average (1003: 0.0360 →
0.0177 %), for 0.3-0.9 s more.
"""

from __future__ import annotations

import time
from collections import deque
from itertools import combinations
from typing import NamedTuple

import numpy as np

#: Ball sizes around each seed node; larger sets cost more than they gain
#: (n=20: sizes up to 14 took 2.5-6x as long for 0.1234 → 0.1234 % and
#: 0.0609 → 0.0500 %).
SIZES = (4, 6, 8, 10)
#: A set whose support arcs have more maximal path covers than this is skipped.
MAX_COVERS = 4000
#: ...and so is a set with more support arcs than this: enumeration grows
#: about 2x per arc, and most violated rows have fewer (carry-cost n=100,
#: first round: 90 of 94 violated sets had at most 15 arcs).
MAX_ARCS = 16
#: Seconds the polar LP (:func:`_polar`) takes per block, which
#: :func:`separate` keeps in hand before its deadline: 261 / 1075 / 1114
#: blocks took 30 / 148 / 177 ms (carry-cost n=200), past a 1 s solve's
#: deadline by up to 0.18 s when only the enumeration watched the clock.
POLAR_SECONDS_PER_BLOCK = 1.6e-4


class PathCut(NamedTuple):
    """One row Σ coef · x[columns] ≤ 1 (``columns`` index the arrays given to :func:`separate`)."""

    columns: np.ndarray
    coef: np.ndarray
    violation: float


def arcs(pairs: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """(tail, head) node of each (kind, item, column) pair: carry item → placeholder, empty placeholder → item."""
    k, i, p = pairs[:, 0], pairs[:, 1], pairs[:, 2] + m
    return np.where(k == 0, i, p), np.where(k == 0, p, i)


def _cycles(arc_list: list[tuple[int, int]]) -> list[int]:
    """Bit masks (over arc indices) of the simple directed cycles of ``arc_list``."""
    out: dict[int, list[tuple[int, int]]] = {}
    for a, (u, v) in enumerate(arc_list):
        out.setdefault(u, []).append((a, v))
    found = []

    def walk(start: int, u: int, mask: int, on_path: set) -> None:
        for a, v in out.get(u, ()):
            if v == start:
                found.append(mask | (1 << a))
            elif v > start and v not in on_path:  # each cycle once: from its smallest node
                on_path.add(v)
                walk(start, v, mask | (1 << a), on_path)
                on_path.discard(v)

    for s in sorted(out):
        walk(s, s, 0, {s})
    return found


def _edge_cycles(edge_list: list[tuple[int, int]]) -> list[int]:
    """Bit masks (over edge indices) of the simple cycles of the undirected ``edge_list``."""
    adj: dict[int, list[tuple[int, int]]] = {}
    for a, (u, v) in enumerate(edge_list):
        adj.setdefault(u, []).append((a, v))
        adj.setdefault(v, []).append((a, u))
    found: set[int] = set()

    def walk(start: int, u: int, mask: int, on_path: set) -> None:
        for a, v in adj.get(u, ()):
            if (mask >> a) & 1:
                continue
            if v == start and mask & (mask - 1):  # at least two edges before closing
                found.add(mask | (1 << a))
            elif v > start and v not in on_path:  # each cycle once, from its smallest node
                on_path.add(v)
                walk(start, v, mask | (1 << a), on_path)
                on_path.discard(v)

    for s in sorted(adj):
        walk(s, s, 0, {s})
    return list(found)


def _by_end(pairs: list[tuple[int, int]], end: int) -> list[list[int]]:
    """Indices of ``pairs`` grouped by their node at position ``end`` (0 or 1)."""
    groups: dict[int, list[int]] = {}
    for a, pair in enumerate(pairs):
        groups.setdefault(pair[end], []).append(a)
    return list(groups.values())


def _subsets(groups: list[list[int]], forced: frozenset, most: int) -> np.ndarray:
    """Bit masks of the arc sets that take at most ``most`` arcs of each group (the forced ones always)."""
    sub = np.zeros(1, np.int64)
    for group in groups:
        choice = [sum(1 << a for a in c) for k in range(most + 1) for c in combinations(group, k)]
        need = sum(1 << a for a in group if a in forced)
        choice = np.array([c for c in choice if c & need == need], np.int64)
        sub = (sub[:, None] | choice[None, :]).ravel()
    return sub


def _maximal_acyclic(pairs: list[tuple[int, int]], forced: frozenset, most: int, cycles: list[int],
                     limit: int) -> np.ndarray | None:
    """The inclusion-maximal sets of ``pairs`` with at most ``most`` at each first and each second node,
    holding ``forced`` and no set of ``cycles`` (bit masks), as (F, A) bool; None if more than ``limit``.

    The sets within the bound at the first nodes are built at once (one
    choice per node: far fewer than 2^A), then tested at the second nodes,
    for cycles and for maximality. A ≤ 62.
    """
    A = len(pairs)
    if A > 62:
        raise ValueError(f"{A} pairs: too many for 64-bit masks")
    sub = _subsets(_by_end(pairs, 0), forced, most)
    ok = np.ones(len(sub), bool)
    for group in _by_end(pairs, 1):
        for over in combinations(group, most + 1):
            bits = sum(1 << a for a in over)
            ok &= (sub & bits) != bits
    for cyc in cycles:
        ok &= (sub & cyc) != cyc
    cand = np.sort(sub[ok])
    maximal = np.ones(len(cand), bool)
    for a in range(A):  # adding any pair not yet in it breaks it
        bit = 1 << a
        grown = cand | bit
        at = np.minimum(np.searchsorted(cand, grown), len(cand) - 1)
        maximal &= ((cand & bit) != 0) | (cand[at] != grown)
    cand = cand[maximal]
    if len(cand) > limit:
        return None
    return ((cand[:, None] >> np.arange(A)) & 1).astype(bool)


def maximal_path_forests(edge_list: list[tuple[int, int]], forced: frozenset = frozenset(),
                         limit: int = MAX_COVERS) -> np.ndarray | None:
    """(F, E) bool: every maximal set of vertex-disjoint paths in the undirected ``edge_list`` holding ``forced``.

    The undirected form of :func:`maximal_path_covers`, for instances with
    one kind of pair (K = 1): degree at most two everywhere and no cycle.
    Edges are (item, placeholder): every node is the first end of its
    edges or the second end of all of them, so the bound of two at both ends
    is the bound at every node. None when there are more than ``limit``.
    E ≤ 62.
    """
    return _maximal_acyclic(edge_list, forced, 2, _edge_cycles(edge_list), limit)


def maximal_path_covers(arc_list: list[tuple[int, int]], forced: frozenset = frozenset(),
                        limit: int = MAX_COVERS) -> np.ndarray | None:
    """(F, A) bool: every maximal path cover of the directed ``arc_list`` that holds the ``forced`` arcs.

    A path cover has in- and out-degree at most one at every node and no
    cycle: out-degree at the tails, in-degree at the heads. None when there
    are more than ``limit`` maximal covers. A ≤ 62.
    """
    return _maximal_acyclic(arc_list, forced, 1, _cycles(arc_list), limit)


def _polar(blocks: list[tuple[np.ndarray, np.ndarray]], seconds: float | None = None) -> list[tuple[float, np.ndarray]]:
    """The polar LP max x*·a s.t. Σ_{e ∈ F} a_e ≤ 1, a ≥ 0 of each (x*, covers) block, as (value, a).

    All blocks go into one block-diagonal highspy LP: one solve of 2,000
    blocks takes a fraction of the 0.7-1 ms that HiGHS spends setting up each
    tiny LP on its own. The simplex ends on a vertex of every block, and each
    block is bounded (every arc is in some maximal cover, so a_e ≤ 1).
    Within ``seconds`` (None: no limit); cut short, no block gives a row.
    """
    import highspy as hs

    from .highs import new_highs

    width = np.array([len(x) for x, _ in blocks])
    height = np.array([len(c) for _, c in blocks])
    col0 = np.concatenate([[0], np.cumsum(width)])
    row0 = np.concatenate([[0], np.cumsum(height)])
    rows, cols = [], []
    for j, (_, covers) in enumerate(blocks):
        r, c = np.nonzero(covers)
        rows.append(r + row0[j])
        cols.append(c + col0[j])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    order = np.lexsort((rows, cols))
    k, r = int(col0[-1]), int(row0[-1])
    lp = hs.HighsLp()
    lp.num_col_, lp.num_row_ = k, r
    lp.col_cost_ = -np.concatenate([x for x, _ in blocks]).astype(float)
    lp.col_lower_, lp.col_upper_ = np.zeros(k), np.full(k, hs.kHighsInf)
    lp.row_lower_, lp.row_upper_ = np.full(r, -hs.kHighsInf), np.ones(r)
    lp.a_matrix_.format_ = hs.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=k))]).astype(np.int32)
    lp.a_matrix_.index_ = rows[order].astype(np.int32)
    lp.a_matrix_.value_ = np.ones(len(rows))
    from .highs import run_for

    h = new_highs(1, presolve="off")
    h.passModel(lp)
    run_for(h, seconds)
    if h.getModelStatus() != hs.HighsModelStatus.kOptimal:
        return [(0.0, np.zeros(len(x))) for x, _ in blocks]
    a = np.asarray(h.getSolution().col_value, float)
    return [(float(x @ a[col0[j]:col0[j + 1]]), a[col0[j]:col0[j + 1]]) for j, (x, _) in enumerate(blocks)]


def _balls(n_nodes: int, tail: np.ndarray, head: np.ndarray, seeds: np.ndarray, sizes) -> list[np.ndarray]:
    """Breadth-first balls of each size in ``sizes`` around each seed, in the undirected graph of the arcs."""
    order = np.argsort(np.concatenate([tail, head]), kind="stable")
    other = np.concatenate([head, tail])[order]
    start = np.searchsorted(np.concatenate([tail, head])[order], np.arange(n_nodes + 1))
    big = max(sizes)
    out = []
    for s in seeds:
        seen, queue, mark = [int(s)], deque([int(s)]), {int(s)}
        while queue and len(seen) < big:
            u = queue.popleft()
            for v in other[start[u]:start[u + 1]]:
                v = int(v)
                if v not in mark:
                    mark.add(v)
                    seen.append(v)
                    queue.append(v)
                    if len(seen) >= big:
                        break
        out += [np.sort(seen[:k]) for k in sizes if len(seen) >= k]
    return out


def separate(n_nodes: int, tail: np.ndarray, head: np.ndarray, x: np.ndarray, fixed: int | None,
             seen: set | None = None, sizes=SIZES, eps: float = 1e-6, max_cuts: int = 200,
             deadline: float | None = None, undirected: bool = False,
             required: int | None = None) -> list[PathCut]:
    """Violated path-cover rows of the LP point ``x`` on the arcs ``tail → head``, most violated first.

    Parameters
    ----------
    n_nodes : int
    tail, head, x : (E,) arrays
        The LP's columns as arcs, and their values.
    fixed : int or None
        The column of the fixed goal → start arc, in every tour.
    seen : set, optional
        Arc sets already tried (their bytes); updated, so a later round skips them.
    sizes : tuple of int
        Ball sizes (:data:`SIZES`).
    max_cuts : int
        At most this many rows, the most violated.
    deadline : float, optional
        ``time.perf_counter()`` value after which no further set is tried.
    undirected : bool
        The columns are edges (tail an item, head a placeholder) of an
        instance with one kind of pair: the rows hold for every path forest
        (:func:`maximal_path_forests`).
    required : int, optional
        Nodes 0..required-1 are on every tour (all nodes if None). A set
        that holds all of them can hold a whole tour, a cycle: it is skipped.
    """
    seen = set() if seen is None else seen
    on = np.flatnonzero(x > eps)
    t, h, xv = tail[on], head[on], x[on]
    frac = (xv < 1 - eps)
    seeds = np.unique(np.concatenate([t[frac], h[frac]]))
    if not len(seeds):
        return []
    required = n_nodes if required is None else required
    enumerate_covers = maximal_path_forests if undirected else maximal_path_covers
    inside = np.zeros(n_nodes, bool)
    blocks, columns = [], []
    for S in _balls(n_nodes, t, h, seeds, sizes):
        if deadline is not None and time.perf_counter() + POLAR_SECONDS_PER_BLOCK * len(blocks) > deadline:
            break
        if np.count_nonzero(S < required) == required:
            continue
        inside[:] = False
        inside[S] = True
        local = np.flatnonzero(inside[t] & inside[h])
        if not frac[local].any() or len(local) > MAX_ARCS:
            continue  # an integral point inside S is itself a path cover
        key = on[local].tobytes()
        if key in seen:
            continue
        seen.add(key)
        forced = frozenset(np.flatnonzero(on[local] == fixed).tolist()) if fixed is not None else frozenset()
        covers = enumerate_covers(list(zip(t[local].tolist(), h[local].tolist())), forced)
        if covers is None or len(covers) < 2:
            continue  # one maximal cover holds the point below it
        # An arc in no cover with the fixed arc is in no tour: coefficient 0 (it would make the LP unbounded).
        used = covers.any(0)
        blocks.append((xv[local][used], covers[:, used]))
        columns.append(on[local][used])
    cuts = []
    left = None if deadline is None else max(0.0, deadline - time.perf_counter())
    for cols, (value, a) in zip(columns, _polar(blocks, left) if blocks else []):
        if value > 1 + 1e-6:
            nz = a > 1e-9
            cuts.append(PathCut(cols[nz], a[nz], value - 1))
    cuts.sort(key=lambda c: -c.violation)
    return cuts[:max_cuts]
