"""Subtour-elimination separation on the reconnection graph.

A cut is a node set S (unified numbering); its row is
``x(δ(S)) + (links crossing S) >= 2``: every proper part of the tour is
entered and left at least once. Links (L_t) always count 1.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components


def incidence(n_nodes: int, edges: np.ndarray, kind: np.ndarray | None = None, kinds: int = 1):
    """(kinds · n_nodes, E) CSR node-edge incidence, the degree rows.

    Row ``k · n_nodes + v`` holds the edges of kind k at node v (with one
    kind, row v holds every edge at v).
    """
    from scipy.sparse import csr_matrix

    E = len(edges)
    cols = np.arange(E)
    offset = 0 if kind is None else np.asarray(kind) * n_nodes
    rows = np.concatenate([edges[:, 0] + offset, edges[:, 1] + offset])
    return csr_matrix((np.ones(2 * E), (rows, np.concatenate([cols, cols]))), shape=(kinds * n_nodes, E))


def slack_block(n_nodes: int, nodes: np.ndarray, coef: np.ndarray):
    """(kinds · n_nodes + 1, O) CSR slack columns of optional ``nodes`` (spare placeholders).

    Column o enters node ``nodes[o]``'s kind-k degree row (row
    ``k · n_nodes + v``, as in :func:`incidence`) with ``coef[k, o]`` (the
    node's degree in that kind), and the last row, which counts the nodes
    left empty, with 1.
    """
    from scipy.sparse import csr_matrix

    K, O = coef.shape
    rows = np.concatenate([(np.arange(K)[:, None] * n_nodes + np.asarray(nodes)[None, :]).ravel(),
                           np.full(O, K * n_nodes)])
    cols = np.concatenate([np.tile(np.arange(O), K), np.arange(O)])
    vals = np.concatenate([np.asarray(coef, float).ravel(), np.ones(O)])
    return csr_matrix((vals, (rows, cols)), shape=(K * n_nodes + 1, O))


def components(n_nodes: int, edges: np.ndarray, weight: np.ndarray, links: np.ndarray,
               eps: float = 1e-6) -> tuple[int, np.ndarray]:
    """Connected components of the support graph (edges with weight > eps, plus links)."""
    on = weight > eps
    a = np.concatenate([edges[on, 0], links[:, 0]]).astype(np.int64)
    b = np.concatenate([edges[on, 1], links[:, 1]]).astype(np.int64)
    # CSR built directly: through coo_matrix the conversion and its checks
    # doubled the time of this call, made once per LP round and cell.
    order = np.argsort(a, kind="stable")
    indptr = np.zeros(n_nodes + 1, np.int32)
    np.cumsum(np.bincount(a, minlength=n_nodes), out=indptr[1:])
    g = csr_matrix((np.ones(len(a)), b[order].astype(np.int32), indptr), shape=(n_nodes, n_nodes))
    return connected_components(g, directed=False)


def component_cuts(n_nodes: int, edges: np.ndarray, weight: np.ndarray,
                   links: np.ndarray, mandatory: np.ndarray | None = None) -> list[np.ndarray]:
    """One cut per component when the support graph is disconnected, else none.

    With ``mandatory`` (spare placeholders) a component of optional nodes
    only is an empty placeholder, not a subtour: it is ignored.
    """
    k, comp = components(n_nodes, edges, weight, links)
    if mandatory is not None:
        keep = np.unique(comp[mandatory])
        if len(keep) <= 1:
            return []
        return [np.flatnonzero(comp == c) for c in keep]
    if k <= 1:
        return []
    return [np.flatnonzero(comp == c) for c in range(k)]


def valid_for(S: np.ndarray, mandatory: np.ndarray | None) -> bool:
    """Whether x(δ(S)) ≥ 2 holds for every tour: S and its complement each hold a node every tour visits."""
    if mandatory is None:
        return True
    inside = np.zeros((1, len(mandatory)), bool)
    inside[0, S] = True
    return bool(valid_rows(inside, mandatory)[0])


def valid_rows(inside: np.ndarray, mandatory: np.ndarray) -> np.ndarray:
    """:func:`valid_for` of each row of ``inside`` ((s, N) bool, row r the set S_r): (s,) bool."""
    return (inside & mandatory).any(1) & (~inside & mandatory).any(1)


def violated_cuts(n_nodes: int, edges: np.ndarray, weight: np.ndarray, links: np.ndarray,
                  eps: float = 1e-6, scale: float = 1e7, mandatory: np.ndarray | None = None) -> list[np.ndarray]:
    """Every cut of a Gomory-Hu tree of the support graph with value below 2 − eps.

    Gusfield's algorithm: n − 1 maximum flows (scipy's Dinic, which needs
    integer capacities, so weights are scaled by ``scale`` and rounded; a set
    found this way gives a valid row whatever the rounding, and only the
    test "violated?" is approximate). The tree holds a minimum s-t cut for
    every pair, so it finds the global minimum cut and many more violated
    sets in one call. Returns node sets (the side not holding node 0 when
    that is smaller), without duplicates; with ``mandatory``, only sets
    :func:`valid_for` it (a minimum cut between two mandatory nodes always is).
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    on = weight > 1e-12
    a = np.concatenate([edges[on, 0], links[:, 0]]).astype(np.int64)
    b = np.concatenate([edges[on, 1], links[:, 1]]).astype(np.int64)
    w = np.concatenate([weight[on], np.ones(len(links))])
    # Shrink edges at 1 (Padberg-Rinaldi): if x_uv = 1 and S splits u from v,
    # S + v is violated too, so some violated set keeps every such pair together.
    one = w >= 1 - 1e-9
    k, comp = connected_components(csr_matrix((np.ones(one.sum()), (a[one], b[one])), shape=(n_nodes, n_nodes)),
                                   directed=False)
    ca, cb = comp[a], comp[b]
    cross = ca != cb
    ca, cb, cap = ca[cross], cb[cross], np.rint(w[cross] * scale).astype(np.int64)
    keep = cap > 0
    ca, cb, cap = ca[keep], cb[keep], cap[keep]
    graph = csr_matrix((np.concatenate([cap, cap]), (np.concatenate([ca, cb]), np.concatenate([cb, ca]))),
                       shape=(k, k))
    limit = (2 - eps) * scale
    found: dict[bytes, np.ndarray] = {}
    for value, side in gusfield(graph):
        if value < limit:
            S = side[comp]
            if S.sum() * 2 > n_nodes:
                S = ~S
            if valid_for(np.flatnonzero(S), mandatory):
                found.setdefault(S.tobytes(), np.flatnonzero(S))
    return list(found.values())


def gusfield(graph, terminals: np.ndarray | None = None):
    """Gusfield's Gomory-Hu tree of a symmetric integer-capacity CSR graph: yields, for each
    terminal i after the first, the value of a minimum cut between i and its tree parent
    and i's side of that cut ((k,) bool).

    One maximum flow per terminal on OR-Tools' ``SimpleMaxFlow``, built once:
    about 60 µs per flow and cut at 300 nodes, against 315 µs for scipy's
    ``maximum_flow`` (135 µs of it argument checks and the reverse-edge copy
    it makes on every call) plus the residual graph and a breadth-first
    search. The side is the set reachable from i in the residual graph,
    which is the same for every maximum flow, so the tree does not depend on
    the flow code. Every node is a terminal by default. The tree holds a
    minimum cut of every pair of terminals.
    """
    from ortools.graph.python import max_flow

    coo = graph.tocoo()
    keep = coo.data > 0
    k = graph.shape[0]
    flows = max_flow.SimpleMaxFlow()
    if keep.any():
        flows.add_arcs_with_capacity(coo.row[keep].astype(np.int64), coo.col[keep].astype(np.int64),
                                     coo.data[keep].astype(np.int64))
    order = np.arange(k) if terminals is None else np.asarray(terminals, np.int64)
    parent = np.full(k, order[0] if len(order) else 0, np.int64)
    rank = np.full(k, -1, np.int64)
    rank[order] = np.arange(len(order))
    known = flows.num_nodes()  # nodes above the last one with an arc have none
    for i in order[1:]:
        t = int(parent[i])
        side = np.zeros(k, bool)
        if i < known and t < known:
            if flows.solve(int(i), t) != flows.OPTIMAL:
                raise RuntimeError(f"maximum flow {i} -> {t} failed")
            value = flows.optimal_flow()
            side[flows.get_source_side_min_cut()] = True
        else:  # i or t has no arc: {i} alone, or every node with an arc, is a cut of value 0
            value = 0
            side[i] = True
            if i < known:
                side[:known] = True
        later = rank > rank[i]
        parent[later & side & (parent == t)] = i
        yield value, side


def cut_coefficients(S: np.ndarray, n_nodes: int, edges: np.ndarray,
                     links: np.ndarray) -> tuple[np.ndarray, int]:
    """Edges crossing S, and the number of links crossing S (constant part of the row)."""
    inside = np.zeros(n_nodes, bool)
    inside[S] = True
    crossing = inside[edges[:, 0]] != inside[edges[:, 1]]
    link_cross = int((inside[links[:, 0]] != inside[links[:, 1]]).sum()) if len(links) else 0
    return np.flatnonzero(crossing), link_cross


def slot_blossoms(n_nodes: int, edges: np.ndarray, x: np.ndarray, optional: np.ndarray, slack: np.ndarray,
                  eps: float = 1e-6, inner: bool = True) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Violated blossoms with slot use: rows ``x(E(H)) + x(F) + Σ_{v ∈ H optional} s_v ≤ |H| + (|F| − 1)/2``.

    Every node v has ``x(δ(v)) = 2``, times ``y_v = 1 − s_v`` when
    ``optional[v]``; ``slack`` are the s_v of the optional nodes in node
    order. For a handle H and an odd set of teeth F ⊆ δ(H), half the degree
    sum of H, 2 x(E(H)) + x(δ(H)), bounds x(E(H)) + x(F) − x(F)/2, and an
    integer point rounds the half down. With the degree rows the violation is
    ``(1 − Σ_{e∈F} (1 − x_e) − x(δ(H) \\ F)) / 2``, so with F the edges at more
    than ½ leaving H a violated row is an odd cut of weight min(x_e, 1 − x_e)
    below 1 (Padberg and Rao). Edges at 1 weigh nothing: each component of the
    fractional support is such a cut when it is odd; with ``inner``, lighter
    cuts inside a component come from a Gomory–Hu tree on its terminals.
    Without slack (every node mandatory) and with bipartite edges none is
    violated: the degree polytope is integral.

    Returns (H (n_nodes,) bool, F edge indices, rhs) per violated row.
    """
    a, b = edges[:, 0], edges[:, 1]
    frac = (x > eps) & (x < 1 - eps)
    if not frac.any():
        return []
    k, comp = connected_components(csr_matrix((np.ones(int(frac.sum())), (a[frac], b[frac])),
                                              shape=(n_nodes, n_nodes)), directed=False)
    heavy = x > 0.5
    odd = (np.bincount(a[heavy], minlength=n_nodes) + np.bincount(b[heavy], minlength=n_nodes)) % 2 == 1
    s = np.zeros(n_nodes)
    s[np.flatnonzero(optional)] = slack
    out, seen = [], set()

    def row(H: np.ndarray) -> bool:
        key = H.tobytes()
        if key in seen:
            return False
        seen.add(key)
        F = np.flatnonzero(heavy & (H[a] != H[b]))
        if len(F) % 2 == 0:
            return False
        rhs = float(H.sum()) + (len(F) - 1) / 2
        if x[H[a] & H[b]].sum() + x[F].sum() + s[H].sum() > rhs + eps:
            out.append((H, F, rhs))
            return True
        return False

    for c in np.flatnonzero(np.bincount(comp, minlength=k) >= 3):
        H = comp == c
        if not row(H) and inner:
            for side in _odd_cuts(H, a, b, x, frac, odd, eps):
                row(side)
    return out


def _odd_cuts(H: np.ndarray, a: np.ndarray, b: np.ndarray, x: np.ndarray, frac: np.ndarray, odd: np.ndarray,
              eps: float, scale: float = 1e7) -> list[np.ndarray]:
    """Parts of the fractional component ``H`` with an odd number of ``odd`` nodes and a cut below 1:
    cuts of a Gomory–Hu tree on the weights min(x_e, 1 − x_e) with the odd nodes as terminals (the
    minimum odd cut is among them)."""
    nodes = np.flatnonzero(H)
    terminals = np.flatnonzero(odd[nodes])
    if len(terminals) < 2:
        return []
    local = np.full(len(H), -1, np.int64)
    local[nodes] = np.arange(len(nodes))
    e = frac & H[a] & H[b]
    u, v = local[a[e]], local[b[e]]
    cap = np.rint(np.minimum(x[e], 1 - x[e]) * scale).astype(np.int64)
    k = len(nodes)
    graph = csr_matrix((np.concatenate([cap, cap]), (np.concatenate([u, v]), np.concatenate([v, u]))), shape=(k, k))
    out = []
    for value, side in gusfield(graph, terminals):
        if value < (1 - eps) * scale and odd[nodes[side]].sum() % 2 == 1 and 2 <= side.sum() < k:
            S = np.zeros(len(H), bool)
            S[nodes[side]] = True
            out.append(S)
    return out
