"""Initial solution: two-way assignment, cycle detection, greedy merging (paper 2.3).

The forward assignment sends every item to a placeholder, the backward one
every placeholder to an item other than the one it just received; the union
gives every node degree two, so it is a set of disjoint alternating cycles.
Greedy merging then joins them, cheapest two-edge exchange first, and records
the touched nodes in N_clc, the break points for JAR-merge (paper 2.4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from .instance import Instance
import jax.numpy as jnp

from .kernels import greedy_merge, greedy_merge_near
from .tour import Tour


@dataclass(frozen=True)
class MergeResult:
    """The merged tour and the node collector.

    Attributes
    ----------
    tour : Tour
        The single cycle after all merges.
    n_clc : ndarray
        N_clc in node numbering (items ``0..n``, placeholders ``n+1..2n+1``),
        sorted and unique.
    n_cycles : int
        Number of cycles the two-way assignment produced.
    lower_bound : float
        Two-matching bound: the tour's edges alternate between two perfect
        matchings, one holding the fixed pair, so no tour costs less than the
        cheapest assignment with the pair forced plus the cheapest one overall.
    """

    tour: Tour
    n_clc: np.ndarray
    n_cycles: int
    lower_bound: float = 0.0


def two_way_assignment(costs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward and backward assignments on an (m, m) cost matrix.

    Returns ``forward`` with ``forward[i]`` the placeholder of item ``i`` and
    ``backward`` with ``backward[j]`` the item placeholder ``j`` leads to. The
    fixed pair (goal ``m-1``, start ``m-1``) is a forward edge; the backward
    assignment may not reuse any forward edge.
    """
    m = costs.shape[0]
    n = m - 1
    forward = np.empty(m, dtype=np.int64)
    forward[n] = n
    if n:
        _, cols = linear_sum_assignment(costs[:n, :n])
        forward[:n] = cols
    back_cost = costs.T.copy()  # back_cost[j, i]: placeholder j to item i
    back_cost[forward, np.arange(m)] = np.inf
    _, backward = linear_sum_assignment(back_cost)
    return forward, backward.astype(np.int64)


def label_cycles(ei: np.ndarray, ep: np.ndarray, m: int) -> np.ndarray:
    """Cycle label of every edge of a 2-regular bipartite edge set."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    graph = coo_matrix((np.ones(len(ei)), (ei, ep + m)), shape=(2 * m, 2 * m))
    _, comp = connected_components(graph, directed=False)
    return comp[ei]


#: Above this many pairs the greedy merge looks at each edge's NEAR_K nearest
#: edges instead of all (E, E) pairs; the paper's sizes (n <= 500) stay exact.
NEAR_ABOVE = 500
NEAR_K = 24


def initial_tour(instance: Instance, near: int | None = None) -> MergeResult:
    """Two-way assignment followed by greedy cycle merging (paper Algorithm 1).

    ``near`` = K restricts each merge step to pairs of an edge and one of its
    K nearest edges (by item position), with a full-evaluation fallback; by
    default it is used only above :data:`NEAR_ABOVE` pairs, where the (E, E)
    evaluation per merge dominates (n=1000: 19 s). ``near=0`` forces the exact greedy.
    """
    m = instance.m
    costs = instance.costs
    forward, backward = two_way_assignment(costs)
    ei = np.concatenate([np.arange(m), backward])
    ep = np.concatenate([forward, np.arange(m)])
    label = label_cycles(ei, ep, m)
    n_cycles = len(np.unique(label))
    movable = np.ones(2 * m, dtype=bool)
    movable[m - 1] = False  # forward edge of the goal: the fixed pair
    if near is None and m > NEAR_ABOVE:
        near = NEAR_K
    if near:
        # Edge slot a has item ei[a]; its neighbours are the slots whose items are nearest.
        from scipy.spatial import cKDTree

        xy = instance.item_xy[ei]
        _, nbr = cKDTree(xy).query(xy, k=min(int(near) + 1, len(ei)))
        ei2, ep2, log, k = greedy_merge_near(costs, ei, ep, label, movable, jnp.asarray(nbr[:, 1:]))
    else:
        ei2, ep2, log, k = greedy_merge(costs, ei, ep, label, movable)
    log = np.asarray(log)[: int(k)]
    n_clc = np.unique(np.concatenate([log[:, [0, 2]].ravel(), log[:, [1, 3]].ravel() + m]))
    tour = Tour.from_edges(m, np.stack([np.asarray(ei2), np.asarray(ep2)], 1))
    rows, cols = linear_sum_assignment(costs)
    bound = float(costs[np.arange(m), forward].sum() + costs[rows, cols].sum())
    return MergeResult(tour=tour, n_clc=n_clc.astype(np.int64), n_cycles=n_cycles, lower_bound=bound)
