"""Vectorised JAX kernels: distance matrices and merge-cost evaluation.

Everything here is a pure function of arrays, jitted, and written so that
``jax.vmap`` maps it over a batch of same-size instances. Costs are compared
with tolerances of 1e-9 relative downstream, so the package switches JAX to
64-bit floats when it is imported.
"""

from __future__ import annotations

import os
from functools import partial

import jax

jax.config.update("jax_enable_x64", True)


def _persistent_cache() -> None:
    """Keep compiled kernels on disk between processes (``$JRA_JAX_CACHE``, default ``~/.cache/jra-jax``).

    A one-shot ``jra solve`` otherwise compiles every kernel again: on n=300
    merge and 2-opt took 0.92 s cold against 0.41 s with a warm cache,
    most of a one-second replanning budget. ``JRA_JAX_CACHE=off`` disables it.
    """
    where = os.environ.get("JRA_JAX_CACHE")
    if where is not None and where.strip().lower() in ("", "0", "off", "no", "false"):
        return
    if where is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        where = os.path.join(base, "jra-jax", "jax")
    try:
        os.makedirs(where, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", where)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    except (OSError, AttributeError, ValueError):  # read-only home, an older JAX: compile as before
        pass


_persistent_cache()

import jax.numpy as jnp  # noqa: E402  (x64 must be set before arrays exist)


@jax.jit
def distance_matrix(a: jax.Array, b: jax.Array) -> jax.Array:
    """Euclidean distances between the rows of ``a`` (p, 2) and ``b`` (q, 2)."""
    diff = a[:, None, :] - b[None, :, :]
    return jnp.sqrt(jnp.sum(diff * diff, axis=-1))


@partial(jax.jit, static_argnames="metric")
def metric_matrix(a: jax.Array, b: jax.Array, metric: str) -> jax.Array:
    """Distances under ``metric``: ``"euclidean"``, ``"manhattan"`` (sum of axes) or ``"chebyshev"`` (largest axis)."""
    diff = jnp.abs(a[:, None, :] - b[None, :, :])
    if metric == "manhattan":
        return jnp.sum(diff, axis=-1)
    if metric == "chebyshev":
        return jnp.max(diff, axis=-1)
    return jnp.sqrt(jnp.sum(diff * diff, axis=-1))


#: Distance matrices of a batch: (B, p, 2) x (B, q, 2) -> (B, p, q).
batch_distance_matrix = jax.jit(jax.vmap(distance_matrix))


def merge_deltas(costs: jax.Array, ei: jax.Array, ep: jax.Array,
                 label: jax.Array, movable: jax.Array) -> jax.Array:
    """Cost change of every two-edge exchange that joins two cycles.

    Edge ``a`` is ``(ei[a], ep[a])`` (local item, local placeholder) and lies
    on cycle ``label[a]``. Exchanging edges ``a`` and ``b`` of different cycles
    for ``(ei[a], ep[b])`` and ``(ei[b], ep[a])`` joins the two cycles into one;
    on a bipartite graph it is the only exchange of two edges that keeps every
    edge between an item and a placeholder. Pairs on the same cycle, or with
    an edge that may not move (the fixed start/goal pair), get ``+inf``.
    """
    own = costs[ei, ep]
    cross = costs[ei[:, None], ep[None, :]]
    delta = cross + cross.T - own[:, None] - own[None, :]
    allowed = (label[:, None] != label[None, :]) & movable[:, None] & movable[None, :]
    return jnp.where(allowed, delta, jnp.inf)


def _merge_loop(costs, ei, ep, label, movable, pick):
    """Merge until one cycle is left; ``pick(ei, ep, lab) -> (a, b)`` chooses each exchange."""
    n_slots = ei.shape[0]
    log = jnp.full((n_slots // 2, 4), -1, dtype=ei.dtype)

    def not_done(state):
        _, _, lab, _, k = state
        return jnp.any(lab != lab[0])

    def step(state):
        ei, ep, lab, log, k = state
        a, b = pick(ei, ep, lab)
        log = log.at[k].set(jnp.stack([ei[a], ep[a], ei[b], ep[b]]))
        ep_a, ep_b = ep[a], ep[b]
        ep = ep.at[a].set(ep_b).at[b].set(ep_a)
        lab = jnp.where(lab == lab[b], lab[a], lab)
        return ei, ep, lab, log, k + 1

    ei, ep, _, log, k = jax.lax.while_loop(not_done, step, (ei, ep, label, log, 0))
    return ei, ep, log, k


def first_argmin(D: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(jnp.min(D), jnp.argmin(D))`` (the first minimum's flat index), for XLA on a CPU.

    There argmin's (value, index) reduction is several times slower than two
    plain ones, and each reduction fused with ``D``'s producer recomputes
    ``D``, so ``D`` is materialised once first (the 3-opt's deltas, n=300, 16
    start nodes: 405 → 108 µs per evaluation).
    """
    flat = jax.lax.optimization_barrier(D).ravel()
    low = jnp.min(flat)
    return low, jnp.min(jnp.where(flat == low, jnp.arange(flat.shape[0]), flat.shape[0]))


def _pick_full(costs, movable):
    def pick(ei, ep, lab):
        n_slots = ei.shape[0]
        _, flat = first_argmin(merge_deltas(costs, ei, ep, lab, movable))
        return flat // n_slots, flat % n_slots
    return pick


@jax.jit
def greedy_merge(costs: jax.Array, ei: jax.Array, ep: jax.Array,
                 label: jax.Array, movable: jax.Array):
    """Merge all cycles greedily, cheapest exchange first (paper Algorithm 1).

    Parameters
    ----------
    costs : (m, m) array
        Item-to-placeholder costs.
    ei, ep : (E,) int arrays
        The edges of the disjoint cycles.
    label : (E,) int array
        The cycle each edge lies on.
    movable : (E,) bool array
        False for edges that must stay (the fixed pair).

    Returns
    -------
    ei, ep : (E,) int arrays
        The edges of the single merged cycle.
    log : (E // 2, 4) int array
        Row k holds the local nodes ``(i_a, p_a, i_b, p_b)`` of the two edges
        broken by merge k, or -1 past the last merge; they make up N_clc.
    n_merges : int
        Number of merges done.
    """
    return _merge_loop(costs, ei, ep, label, movable, _pick_full(costs, movable))


def merge_deltas_near(costs: jax.Array, ei: jax.Array, ep: jax.Array, label: jax.Array,
                      movable: jax.Array, near: jax.Array) -> jax.Array:
    """:func:`merge_deltas` for the pairs (a, near[a, j]) only: (E, K) instead of (E, E)."""
    own = costs[ei, ep]
    delta = costs[ei[:, None], ep[near]] + costs[ei[near], ep[:, None]] - own[:, None] - own[near]
    allowed = (label[:, None] != label[near]) & movable[:, None] & movable[near]
    return jnp.where(allowed, delta, jnp.inf)


@jax.jit
def greedy_merge_near(costs: jax.Array, ei: jax.Array, ep: jax.Array, label: jax.Array,
                      movable: jax.Array, near: jax.Array):
    """:func:`greedy_merge` choosing among each edge's K nearest edges (``near``, (E, K)).

    An edge's item never changes in a merge (only placeholders swap), so
    neighbours by item position stay valid throughout. When no neighbour pair
    joins two cycles, the step falls back to the full (E, E) evaluation, so the
    loop always finishes; it differs from the exact greedy only when the
    cheapest exchange joins edges that are not near each other.
    """
    full = _pick_full(costs, movable)
    k = near.shape[1]

    def pick(ei, ep, lab):
        low, flat = first_argmin(merge_deltas_near(costs, ei, ep, lab, movable, near))
        a = flat // k
        b = near[a, flat % k]
        return jax.lax.cond(jnp.isfinite(low), lambda: (a, b), lambda: full(ei, ep, lab))

    return _merge_loop(costs, ei, ep, label, movable, pick)


def _pos_cost(costs: jax.Array, seq: jax.Array, p: jax.Array, q: jax.Array) -> jax.Array:
    """Cost between the nodes at tour positions p and q of opposite parity.

    Even positions of ``seq`` hold items, odd ones placeholders.
    """
    even = p % 2 == 0
    return costs[jnp.where(even, seq[p], seq[q]), jnp.where(even, seq[q], seq[p])]


def two_opt_deltas(costs: jax.Array, seq: jax.Array) -> jax.Array:
    """Cost change of every parity-aware 2-opt move on an interleaved tour.

    ``seq`` is ``q_I[0], q_P[0], q_I[1], q_P[1], ...`` (length L = 2m) and edge
    k joins positions k and k+1. Removing edges a < b and reversing positions
    a+1..b adds edges (a, b) and (a+1, b+1); both stay item-placeholder only
    when a and b differ in parity. Edge 0 is the fixed pair and never moves.
    """
    L = seq.shape[0]
    pos = jnp.arange(L)
    nxt = (pos + 1) % L
    edge = _pos_cost(costs, seq, pos, nxt)
    A, B = pos[:, None], pos[None, :]
    delta = (_pos_cost(costs, seq, A, B) + _pos_cost(costs, seq, nxt[:, None], nxt[None, :])
             - edge[:, None] - edge[None, :])
    ok = (A < B) & ((A + B) % 2 == 1) & (A >= 1)
    return jnp.where(ok, delta, jnp.inf)


@partial(jax.jit, static_argnames="max_moves")
def two_opt(costs: jax.Array, seq: jax.Array, max_moves: int = 100_000, tol: float = 1e-12):
    """Best-improvement parity-aware 2-opt until no move gains more than ``tol``.

    Returns the improved interleaved sequence and the number of moves made.
    """
    L = seq.shape[0]
    pos = jnp.arange(L)

    def cond(state):
        _, k, gain = state
        return (gain < -tol) & (k < max_moves)

    def body(state):
        seq, k, _ = state
        d = two_opt_deltas(costs, seq)
        flat = jnp.argmin(d)
        a, b = flat // L, flat % L
        gain = d[a, b]
        inside = (pos > a) & (pos <= b)
        moved = jnp.where(inside, seq[a + 1 + b - pos], seq)
        seq = jnp.where(gain < -tol, moved, seq)
        return seq, k + 1, gain

    seq, k, _ = jax.lax.while_loop(cond, body, (seq, 0, -jnp.inf))
    return seq, k - 1


def _node_ids(seq: jax.Array, m: int) -> jax.Array:
    """Node id of every tour position: items keep their index, placeholders get m + index."""
    return seq + m * (jnp.arange(seq.shape[0]) % 2)


def two_opt_near_deltas(costs: jax.Array, seq: jax.Array, pos: jax.Array, nbr: jax.Array):
    """Deltas of the 2-opt moves that add an edge between a node and one of its neighbours.

    ``nbr`` (2m, K) lists, per node id, K nearest nodes of the other side;
    ``pos`` (2m,) is the position of every node id in ``seq``. A move (lo, hi)
    adds edges (lo, hi) and (lo+1, hi+1), so the edge (u, v) with u at a and v
    at b comes from (min(a,b), max(a,b)) or from (min(a,b)-1, max(a,b)-1).
    Returns (deltas, lo, hi), each (L, K, 2); invalid moves get ``+inf``.
    Nearly every improving 2-opt move adds such an edge (the neighbour-list
    rule of Lin-Kernighan codes), at O(L K) per step instead of O(L²).
    """
    L = seq.shape[0]
    m = L // 2
    a = jnp.arange(L)
    node = _node_ids(seq, m)
    b = pos[nbr[node]]                                   # (L, K)
    lo0, hi0 = jnp.minimum(a[:, None], b), jnp.maximum(a[:, None], b)
    lo = jnp.stack([lo0, lo0 - 1], -1)
    hi = jnp.stack([hi0, hi0 - 1], -1)
    lo_c, hi_c = jnp.clip(lo, 0, L - 1), jnp.clip(hi, 0, L - 1)
    edge = lambda p, q: _pos_cost(costs, seq, p, q)       # noqa: E731
    delta = (edge(lo_c, hi_c) + edge((lo_c + 1) % L, (hi_c + 1) % L)
             - edge(lo_c, (lo_c + 1) % L) - edge(hi_c, (hi_c + 1) % L))
    ok = (lo >= 1) & (hi > lo + 1)
    return jnp.where(ok, delta, jnp.inf), lo_c, hi_c


@partial(jax.jit, static_argnames="max_moves")
def two_opt_near(costs: jax.Array, seq: jax.Array, nbr: jax.Array, tol: float = 1e-12,
                 max_moves: int = 100_000):
    """:func:`two_opt` over neighbour-list moves only (see :func:`two_opt_near_deltas`).

    Best improvement among the L·K·2 candidate moves per step; stops at a
    local optimum of that neighbourhood. Returns the sequence and move count.
    """
    L = seq.shape[0]
    m = L // 2
    p = jnp.arange(L)

    def positions(seq):
        return jnp.zeros(L, seq.dtype).at[_node_ids(seq, m)].set(p.astype(seq.dtype))

    def cond(state):
        _, _, k, gain = state
        return (gain < -tol) & (k < max_moves)

    def body(state):
        seq, pos, k, _ = state
        d, lo, hi = two_opt_near_deltas(costs, seq, pos, nbr)
        flat = jnp.argmin(d)
        gain = d.ravel()[flat]
        a, b = lo.ravel()[flat], hi.ravel()[flat]
        inside = (p > a) & (p <= b)
        moved = jnp.where(inside, seq[a + 1 + b - p], seq)
        seq = jnp.where(gain < -tol, moved, seq)
        return seq, positions(seq), k + 1, gain

    seq, _, k, _ = jax.lax.while_loop(cond, body, (seq, positions(seq), 0, -jnp.inf))
    return seq, k - 1


def neighbour_lists(costs: jax.Array, k: int) -> jax.Array:
    """(2m, k) node ids: each item's k nearest placeholders (as m + j), each placeholder's k nearest items."""
    m = costs.shape[0]
    k = min(k, m)
    _, rows = jax.lax.top_k(-costs, k)
    _, cols = jax.lax.top_k(-costs.T, k)
    return jnp.concatenate([rows + m, cols])


@jax.jit
def circle_members(centres: jax.Array, points: jax.Array, radius: jax.Array) -> jax.Array:
    """Which of ``points`` (p, 2) lie within ``radius`` of each of ``centres`` (w, 2): (w, p) bool.

    SLPPR's circular filter for every waypoint of a pass at once.
    """
    diff = centres[:, None, :] - points[None, :, :]
    return jnp.sum(diff * diff, axis=-1) <= radius * radius


#: Circle membership for a batch of same-size instances: (B, w, 2) x (B, p, 2) x (B,) -> (B, w, p).
batch_circle_members = jax.jit(jax.vmap(circle_members))


@partial(jax.jit, static_argnames="k")
def nearest_candidates(costs: jax.Array, k: int) -> jax.Array:
    """(m, m) bool: pair (i, j) is among the k cheapest of item i's row or of placeholder j's column.

    The k-nearest candidate rule, jitted (``vmap``-able over a batch of
    same-size instances). The solver itself takes :func:`nearest_pairs`,
    the same sets by numpy's argpartition, which is faster on CPU; this
    kernel is its reference in the tests.
    """
    m = costs.shape[0]
    nbr = neighbour_lists(costs, k)
    rows, cols = nbr[:m] - m, nbr[m:]       # per item: nearest placeholders; per placeholder: nearest items
    mask = jnp.zeros((m, m), bool)
    mask = mask.at[jnp.arange(m)[:, None], rows].set(True)
    return mask.at[cols, jnp.arange(m)[:, None]].set(True)


# --- subtour-LP reduced costs (the bound prices in numpy, block by block: jra_jax.bounds) ---

@jax.jit
def reduced_costs(costs: jax.Array, y_item: jax.Array, y_place: jax.Array,
                  cut_items: jax.Array, cut_places: jax.Array, w: jax.Array) -> jax.Array:
    """rc of every pair (m, m): c_ij − y_i − y_j − Σ_S w_S [exactly one of i, j in S].

    ``cut_items`` (s, m) and ``cut_places`` (s, m) say which nodes each cut
    set holds; [i ∈ S] xor [j ∈ S] = a + b − 2ab, so the cut term is two
    matrix-vector products and one matrix product. The tests' reference:
    the bound itself prices block by block (:func:`jra_jax.bounds._price_blocks`).
    """
    a = cut_items.astype(costs.dtype)
    b = cut_places.astype(costs.dtype)
    cross = (w @ a)[:, None] + (w @ b)[None, :] - 2.0 * (a.T * w) @ b
    return costs - y_item[:, None] - y_place[None, :] - cross


# --- orientation-keeping local search (the numpy form runs in solves: jra_jax.local_search) ---

from .local_search import MAX_RUN, _move_deltas  # noqa: E402


def _apply(I: jax.Array, P: jax.Array, kind: jax.Array, a: jax.Array, b: jax.Array, max_len: int):
    """The sequence after move (kind, a, b) of :func:`_move_deltas`."""
    m = I.shape[0]
    idx = jnp.arange(m)

    def oropt(_):
        run = kind + 1
        inside = (idx >= a) & (idx < a + run)
        # Pairs of the run sort right after pair b, in their order.
        key = jnp.where(inside, b + 0.5 + (idx - a) / (2.0 * m), idx.astype(jnp.float64))
        order = jnp.argsort(key)
        return I[order], P[order]

    def swap_place(_):
        return I, P.at[a].set(P[b]).at[b].set(P[a])

    def swap_item(_):
        return I.at[a].set(I[b]).at[b].set(I[a]), P

    branch = jnp.where(kind < max_len, 0, jnp.where(kind == max_len, 1, 2))
    return jax.lax.switch(branch, (oropt, swap_place, swap_item), None)


@partial(jax.jit, static_argnames=("max_moves", "max_len"))
def oriented_search(L: jax.Array, E: jax.Array, q_I: jax.Array, q_P: jax.Array,
                    max_moves: int = 100_000, max_len: int = MAX_RUN, tol: float = 1e-12):
    """Best-improvement or-opt and same-type swaps to a local optimum.

    ``L`` (m, m) carry costs ``L[i, j]``, ``E`` (m, m) empty costs ``E[j, i]``
    (``inf`` forbids); ``q_I``, ``q_P`` the canonical tour. Returns the new
    sequences and the number of moves applied.
    """
    m = q_I.shape[0]
    scale = jnp.sum(jnp.where(jnp.isfinite(L), L, 0.0)) / m + 1.0

    def best(state):
        I, P, _ = state
        D = _move_deltas(L, E, I, P, max_len, xp=jnp)
        flat = jnp.argmin(D)
        kind, a, b = jnp.unravel_index(flat, D.shape)
        return D[kind, a, b], kind, a, b

    def cond(state):
        I, P, k = state
        delta, *_ = best(state)
        return (delta < -tol * scale) & (k < max_moves)

    def body(state):
        I, P, k = state
        _, kind, a, b = best(state)
        I, P = _apply(I, P, kind, a, b, max_len)
        return I, P, k + 1

    I, P, k = jax.lax.while_loop(cond, body, (q_I, q_P, jnp.int64(0)))
    return I, P, k
