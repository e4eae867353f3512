"""LP rounding: a tour built from the bound's LP point (beyond the paper).

Most of the subtour LP's support sits at x = 1 (n=100 experiments
1000-1019: 70-100 % of its pairs), and those pairs are mostly the optimum's.
:func:`lp_rounding` keeps them, greedily, highest x first, then joins the
paths they form by the cheapest pairs between path ends, as the greedy edge
heuristic for the TSP does. Every pair joins an item and a placeholder, so
any set of node-disjoint paths closed into one cycle alternates: the greedy
needs no parity rule. From the LP point of a converged bound, after 2-opt,
n=100 experiments 1000-1019 were +0.133 % above the optimum on average and
n=300 experiments 1000-1009 +0.310 %, where the merge's tour after 2-opt was
+0.649 % and +0.770 % (+0.628 % and +0.755 % with or-opt as well). Joining
path ends by their reduced costs instead of their costs gave +0.195 % at
n=100. The joins are greedy, so the last ones can be long: at n=2000 the
rounded tour after 2-opt was 0.22 % dearer than the merge's.
"""

from __future__ import annotations

import numpy as np

from .errors import TourError
from .instance import Instance
from .tour import Tour

#: Free path ends of one side joined through their this-many cheapest pairs
#: at a time, when all pairs between the ends would be more than
#: :data:`DENSE_ENDS_UP_TO` (n=10000 leaves thousands of ends).
ENDS_K = 16
DENSE_ENDS_UP_TO = 1_000_000


class _Paths:
    """Node-disjoint paths under construction: degrees and a union-find of the path each node lies on."""

    def __init__(self, m: int, mp: int):
        self.m = m
        self.deg_I = np.zeros(m, np.int64)
        self.deg_P = np.zeros(mp, np.int64)
        self.parent = list(range(m + mp))
        self.edges: list[tuple[int, int]] = []

    def _find(self, a: int) -> int:
        parent = self.parent
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    def add(self, i: int, j: int, closing: bool = False) -> bool:
        """Pair (item i, column j) if both have a free end and it joins two paths (or ``closing``, the last)."""
        if self.deg_I[i] >= 2 or self.deg_P[j] >= 2:
            return False
        a, b = self._find(i), self._find(self.m + j)
        if a == b and not closing:
            return False
        self.parent[a] = b
        self.deg_I[i] += 1
        self.deg_P[j] += 1
        self.edges.append((i, j))
        return True


def _end_pairs(costs: np.ndarray, items: np.ndarray, places: np.ndarray) -> np.ndarray:
    """(q, 2) (item, column) pairs between free ends, cheapest first (all of them, or each item's ENDS_K cheapest)."""
    sub = costs[np.ix_(items, places)]
    if sub.size > DENSE_ENDS_UP_TO:
        k = min(ENDS_K, len(places))
        cols = np.argpartition(sub, k - 1, axis=1)[:, :k]
        rows = np.repeat(np.arange(len(items)), k)
        flat = np.unique(rows * len(places) + cols.ravel())
    else:
        flat = np.arange(sub.size)
    flat = flat[np.argsort(sub.ravel()[flat], kind="stable")]
    return np.stack([items[flat // len(places)], places[flat % len(places)]], 1)


def lp_rounding(instance: Instance, support: np.ndarray, support_x: np.ndarray) -> Tour | None:
    """A tour from an LP point: its pairs by decreasing x, then the cheapest joins of the paths they leave.

    Parameters
    ----------
    instance : Instance
        One kind of pair (K = 1: symmetric, untyped, nothing forbidden) and
        no spare placeholders; otherwise None is returned (an unvisited slot
        or a carry arc's direction needs rules this greedy does not have).
    support, support_x : (q, 3) int and (q,) float arrays
        The LP's (kind, item, column) pairs with x > 0 and their x, as
        :class:`~jra_jax.bounds.LowerBound` keeps them.

    Returns
    -------
    Tour or None
        When the LP point is a tour, it is that tour. None when a round of
        joins between path ends adds nothing, which only the sparse joins
        (more than :data:`DENSE_ENDS_UP_TO` end pairs) can leave.
    """
    if instance.kinds != 1 or instance.spares:
        return None
    m, mp = instance.m, instance.mp
    n = m - 1
    costs = instance.arc_costs[0]
    pairs = np.asarray(support, np.int64).reshape(-1, 3)[:, 1:]
    x = np.asarray(support_x, np.float64)
    paths = _Paths(m, mp)
    paths.add(n, n)
    for i, j in pairs[np.lexsort((costs[pairs[:, 0], pairs[:, 1]], -x))].tolist():
        paths.add(i, j)
    # Joins only ever pair two free ends, so each round looks at those alone.
    while len(paths.edges) < 2 * m - 1:
        before = len(paths.edges)
        items, places = np.flatnonzero(paths.deg_I < 2), np.flatnonzero(paths.deg_P < 2)
        for i, j in _end_pairs(costs, items, places).tolist():
            paths.add(i, j)
            if len(paths.edges) == 2 * m - 1:
                break
        if len(paths.edges) == before:
            return None
    # One path through every node is left: its two ends, an item and a column, close it.
    (i,), (j,) = np.flatnonzero(paths.deg_I < 2), np.flatnonzero(paths.deg_P < 2)
    paths.add(int(i), int(j), closing=True)
    try:
        return Tour.from_edges(m, np.array(paths.edges), places=mp)
    except TourError:
        return None
