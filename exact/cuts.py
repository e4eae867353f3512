"""Subtour-elimination separation on the reconnection graph.

A cut is a node set S (unified numbering); its row is
``x(δ(S)) + (links crossing S) >= 2``: every proper part of the tour is
entered and left at least once. Links (L_t) always count 1.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def components(n_nodes: int, edges: np.ndarray, weight: np.ndarray, links: np.ndarray,
               eps: float = 1e-6) -> tuple[int, np.ndarray]:
    """Connected components of the support graph (edges with weight > eps, plus links)."""
    on = weight > eps
    a = np.concatenate([edges[on, 0], links[:, 0]])
    b = np.concatenate([edges[on, 1], links[:, 1]])
    g = coo_matrix((np.ones(len(a)), (a, b)), shape=(n_nodes, n_nodes))
    return connected_components(g, directed=False)


def component_cuts(n_nodes: int, edges: np.ndarray, weight: np.ndarray,
                   links: np.ndarray) -> list[np.ndarray]:
    """One cut per component when the support graph is disconnected, else none."""
    k, comp = components(n_nodes, edges, weight, links)
    if k <= 1:
        return []
    return [np.flatnonzero(comp == c) for c in range(k)]


def min_cut(n_nodes: int, edges: np.ndarray, weight: np.ndarray, links: np.ndarray,
            eps: float = 1e-9) -> tuple[float, np.ndarray]:
    """Global minimum cut of a connected support graph (Stoer-Wagner).

    Returns the cut value and one side of the cut.
    """
    import networkx as nx

    g = nx.Graph()
    g.add_nodes_from(range(n_nodes))
    on = weight > eps
    for (u, v), w in zip(edges[on], weight[on]):
        g.add_edge(int(u), int(v), weight=float(w) + (g[u][v]["weight"] if g.has_edge(u, v) else 0.0))
    for u, v in links:
        u, v = int(u), int(v)
        g.add_edge(u, v, weight=1.0 + (g[u][v]["weight"] if g.has_edge(u, v) else 0.0))
    value, (side, _) = nx.stoer_wagner(g)
    return float(value), np.array(sorted(side), dtype=np.int64)


def cut_coefficients(S: np.ndarray, n_nodes: int, edges: np.ndarray,
                     links: np.ndarray) -> tuple[np.ndarray, int]:
    """Edges crossing S, and the number of links crossing S (constant part of the row)."""
    inside = np.zeros(n_nodes, bool)
    inside[S] = True
    crossing = inside[edges[:, 0]] != inside[edges[:, 1]]
    link_cross = int((inside[links[:, 0]] != inside[links[:, 1]]).sum()) if len(links) else 0
    return np.flatnonzero(crossing), link_cross
