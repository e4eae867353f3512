"""LP rounding: a tour built from the bound's LP point (beyond the paper).

Most of the subtour LP's support sits at x = 1 (n=100 experiments
1000-1019: 70-100 % of its pairs), and those pairs are mostly the optimum's.
:func:`lp_rounding` keeps them, highest x first, while they form
node-disjoint paths; then one assignment joins the paths' free ends (the
paper's two-way assignment, on the slots the paths leave free), and the
merge's exchanges join the cycles that leaves, as Algorithm 1 does from
scratch. Every pair joins an item and a placeholder, so every cycle
alternates: no parity rule is needed.

From a converged LP, after 2-opt, the mean deviation from the optimum
(the merge's tour after 2-opt in brackets): n=100 experiments 1000-1009
+0.056 % (+0.580 %), n=300 1000-1009 +0.181 % (+0.770 %), generated
n=1000 seeds 1-3 +0.169 % (+0.686 %), n=2000 +0.150 % (+0.575 %). Joining
the ends greedily instead, cheapest pair first (the greedy edge heuristic),
gave +0.194 / +0.310 / +0.375 / +0.563 %: its last joins are long.
"""

from __future__ import annotations

import numpy as np
from scipy.cluster.hierarchy import DisjointSet
from scipy.optimize import linear_sum_assignment

from .errors import TourError
from .instance import Instance
from .merge import near_slots, greedy_merge_numpy, label_cycles
from .options import MERGE_NEAR_ABOVE_PAIRS, MERGE_NEAR_K
from .tour import Tour

#: The paths' free ends are joined by one assignment over their free degree
#: slots (a node with no pair yet has two) up to this many slots; above,
#: no tour is rounded (the dense assignment would be slots² costs).
ASSIGN_UP_TO_SLOTS = 4000
#: Cost of joining two nodes the paths already join (a double pair).
_TAKEN = 1e9


class _Paths:
    """Node-disjoint paths under construction: degrees, and which path each node lies on."""

    def __init__(self, m: int):
        self.m = m
        self.deg_I = np.zeros(m, np.int64)
        self.deg_P = np.zeros(m, np.int64)
        self.paths = DisjointSet(range(2 * m))
        self.edges: list[tuple[int, int]] = []

    def add(self, i: int, j: int) -> bool:
        """Pair (item i, column j) if both have a free end and it joins two paths."""
        if self.deg_I[i] >= 2 or self.deg_P[j] >= 2 or not self.paths.merge(i, self.m + j):
            return False
        self.deg_I[i] += 1
        self.deg_P[j] += 1
        self.edges.append((i, j))
        return True


def _joins(instance: Instance, paths: _Paths) -> Tour | None:
    """Close the paths into one tour: the cheapest assignment of free item slots to free column slots, then
    the merge's exchanges between the cycles it leaves (:func:`~jra_jax.merge.greedy_merge_numpy`)."""
    m = instance.m
    costs = instance.arc_costs[0]
    rows = np.repeat(np.arange(m), 2 - paths.deg_I)
    cols = np.repeat(np.arange(m), 2 - paths.deg_P)
    if len(rows) > ASSIGN_UP_TO_SLOTS:
        return None
    sub = costs[np.ix_(rows, cols)]
    # A node the paths already pair has one free slot, so each pair between
    # two such nodes is one cell of ``sub``: mark those without an (m, m) mask.
    slot_I, slot_P = np.full(m, -1), np.full(m, -1)
    slot_I[rows], slot_P[cols] = np.arange(len(rows)), np.arange(len(cols))
    e = np.array(paths.edges)
    a, b = slot_I[e[:, 0]], slot_P[e[:, 1]]
    both = (a >= 0) & (b >= 0)
    sub[a[both], b[both]] = _TAKEN
    r, c = linear_sum_assignment(sub)
    edges = np.concatenate([e, np.stack([rows[r], cols[c]], 1)]) if len(r) else e
    ei, ep = edges[:, 0].copy(), edges[:, 1].copy()
    movable = np.ones(len(ei), bool)
    # The paths' own pairs may be exchanged too: keeping them fixed left the
    # tours after 2-opt at +0.185 / +0.263 / +0.260 % (n=100 / 300 / 1000)
    # against +0.056 / +0.170 / +0.148 %.
    movable[0] = False  # the fixed pair, added first
    near = near_slots(instance, ei, ep, MERGE_NEAR_K) if m > MERGE_NEAR_ABOVE_PAIRS else None
    ei, ep, _, _ = greedy_merge_numpy(costs, ei, ep, label_cycles(ei, ep, m), movable, near)
    try:  # a double pair left by the assignment fails here
        return Tour.from_edges(m, np.stack([ei, ep], 1))
    except TourError:
        return None


def lp_rounding(instance: Instance, support: np.ndarray, support_x: np.ndarray) -> Tour | None:
    """A tour from an LP point: its pairs by decreasing x while they form paths, then the paths joined.

    Parameters
    ----------
    instance : Instance
        One kind of pair (K = 1: symmetric, untyped, nothing forbidden) and
        no spare placeholders; otherwise None is returned (an unvisited slot
        or a carry arc's direction needs rules this does not have).
    support, support_x : (q, 3) int and (q,) float arrays
        The LP's (kind, item, column) pairs with x > 0 and their x, as
        :class:`~jra_jax.bounds.LowerBound` keeps them.

    Returns
    -------
    Tour or None
        When the LP point is a tour, it is that tour. None above
        :data:`ASSIGN_UP_TO_SLOTS` free slots, or when the assignment
        doubles a pair that no exchange undoes.
    """
    if instance.kinds != 1 or instance.spares:
        return None
    m = instance.m
    n = m - 1
    costs = instance.arc_costs[0]
    pairs = np.asarray(support, np.int64).reshape(-1, 3)[:, 1:]
    x = np.asarray(support_x, np.float64)
    paths = _Paths(m)
    paths.add(n, n)
    for i, j in pairs[np.lexsort((costs[pairs[:, 0], pairs[:, 1]], -x))].tolist():
        paths.add(i, j)
    return _joins(instance, paths)
