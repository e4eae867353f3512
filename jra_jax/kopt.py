"""Sequential 3-opt on candidate lists, and an iterated local search around it, in JAX.

The tour is the interleaved node sequence ``s`` of length N = 2m
(``q_I[0], q_P[0], q_I[1], ...``; node ids: items ``0..m-1``, placeholder
column j is ``m + j``), and ``w(u, v)`` is the cost of the arc u → v:
``load[u, v-m]`` from an item, ``empty[u-m, v]`` from a placeholder,
``inf`` between two nodes of one side. One arc function covers the
symmetric case (``load = costs``, ``empty = costs.T``) and the directed,
typed one; a move's cost change is computed from the arcs as they are
traversed afterwards, and a reversed stretch of the tour adds its
reversed-minus-forward cost (prefix sums; zero when costs are symmetric,
``inf`` when a reversed carry arc is forbidden). So every move below is
valid on every instance, and the gains are exact.

The moves are Lin–Kernighan's sequential ones of depth 2 and 3, written as
LKH does: remove t1→t2 (t2 the tour successor of t1), add t2–t3 for t3 among
t2's K candidates, remove t3–t4 (t4 a tour neighbour of t3), then either
close with t4–t1 (2-opt) or add t4–t5 (t5 among t4's candidates), remove
t5–t6 and close with t6–t1. On the alternating tour every added edge
joins the two sides automatically (t3, t5 are on t1's side). With the tour
read backwards as well (t2 the predecessor of t1), a start node t1 has
2 · K · 5 · K moves; a step evaluates them for a block of start nodes at
once (don't-look bits pick the block) and applies the best.

Offsets: ``d(x) = (pos(x) − pos(t2)) mod N``, so d(t2) = 0 and d(t1) = N−1;
the edge with offset k joins offsets k and k+1. A move is three stretches of
offsets ``[a, b]`` (forward or reversed) laid end to end after t1:

====  ===============  ================  ===========================  ===============  =================
type  t4               t6                first stretch                second           third
====  ===============  ================  ===========================  ===============  =================
0     d3 − 1 (2-opt)   —                 [0, d4] reversed             [d3, N−1]        —
1     d3 − 1           d5 + 1, d5 < d4   [d5+1, d4]                   [0, d5] reversed [d3, N−1]
2     d3 − 1           d5 − 1, d5 > d3   [d3, d5−1] reversed          [0, d4]          [d5, N−1]
3     d3 + 1           d5 + 1, d5 < d3   [d5+1, d3]                   [0, d5]          [d4, N−1]
4     d3 + 1           d5 − 1, d5 < d3   [0, d5−1] reversed           [d5, d3] rev.    [d4, N−1]
====  ===============  ================  ===========================  ===============  =================

Type 3 reverses nothing (the or-3opt segment exchange); it is the one that
matters on directed instances, where reversals mostly cost more.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from .compiled import compiled, is_compiled, when_ready
from .errors import InputError
from .instance import Instance
from .kernels import nearest_lists  # (importing kernels switches JAX to 64-bit floats first)
from .moves import interleave
from .tour import Tour

#: Candidates per node: t3 among t2's, t5 among t4's.
K_CANDIDATES = 5
#: Pairs per segment of a double-bridge kick, at most.
KICK_PAIRS = 30
_TYPES = 5


def arc_matrices(instance: Instance) -> tuple[np.ndarray, np.ndarray]:
    """(load, empty) for the arc function ``w``: ``(costs, costs.T)`` when symmetric, else the instance's own.

    On a symmetric instance a tour may be read in either direction, so the
    rest edges get their undirected cost both ways (the instance's ``load``
    forbids carrying the goal item anywhere but to the start).
    """
    if not instance.is_directed:
        c = np.asarray(instance.costs)
        return c, c.T
    return np.asarray(instance.load), np.asarray(instance.empty)


def candidate_lists(load: np.ndarray, empty: np.ndarray, k: int, rank: np.ndarray | None = None) -> jax.Array:
    """(2m, k) node ids: every node's k best nodes of the other side (:func:`~jra_jax.kernels.nearest_lists`).

    ``rank`` (m, m) orders the pairs (item, column), lowest first (default:
    the cheaper of the two arcs between them; LP reduced costs are better).
    """
    if rank is None:
        rank = np.minimum(load, empty.T)
    return jax.device_put(nearest_lists(np.where(np.isfinite(rank), rank, np.inf), k))


def interleaved(tour: Tour) -> np.ndarray:
    """The tour as node ids ``q_I[0], m + q_P[0], q_I[1], ...`` (:func:`~jra_jax.moves.interleave` with ids)."""
    seq = interleave(tour)
    return seq + tour.m * (np.arange(len(seq)) % 2)


def from_interleaved(s: np.ndarray, places: int | None = None) -> Tour:
    """Inverse of :func:`interleaved` (any rotation or direction)."""
    s = np.asarray(s)
    m = len(s) // 2
    return Tour.from_sequences(s[0::2], s[1::2] - m, places)


def _arc(L: jax.Array, E: jax.Array, u: jax.Array, v: jax.Array) -> jax.Array:
    """Cost of the arc u → v (``inf`` within one side)."""
    m = L.shape[0]
    ui, vi = u < m, v < m
    carry = L[jnp.clip(u, 0, m - 1), jnp.clip(v - m, 0, m - 1)]
    empty = E[jnp.clip(u - m, 0, m - 1), jnp.clip(v, 0, m - 1)]
    return jnp.where(ui & ~vi, carry, jnp.where(~ui & vi, empty, jnp.inf))


def _oriented_deltas(L, E, cand, s, pos, flip, fixed, first):
    """Cost change of every move of one reading direction with t1 in ``first``: (A, K, 5, K).

    ``flip`` reads the arc costs backwards (the tour ``s`` is then the real
    tour reversed); ``fixed`` is the position k of the fixed pair's edge
    (k, k+1) in ``s``; ``first`` (A,) are the t1 node ids (``-1``: none).
    Invalid moves are ``inf``.
    """
    N = s.shape[0]
    w = lambda u, v: jnp.where(flip, _arc(L, E, v, u), _arc(L, E, u, v))
    nxt = jnp.roll(s, -1)
    fwd = w(s, nxt)                       # edge at position k: s[k] -> s[k+1]
    rev = w(nxt, s) - fwd                 # what reading it backwards adds
    bad = ~jnp.isfinite(rev)
    P = jnp.concatenate([jnp.zeros(1), jnp.cumsum(jnp.where(bad, 0.0, rev))])
    Q = jnp.concatenate([jnp.zeros(1, jnp.int32), jnp.cumsum(bad.astype(jnp.int32))])

    i = pos[jnp.maximum(first, 0)][:, None, None]   # t1 at position i, t2 at i+1
    base = (i + 1) % N

    def at(d):                            # node at offset d
        return s[(base + d) % N]

    def fwd_at(d):                        # forward arc of the edge at offset d
        return fwd[(base + d) % N]

    def span(x, length, S):              # circular sum of S's increments over [x, x+length)
        end = x + length
        return jnp.where(end <= N, S[jnp.minimum(end, N)] - S[x], S[N] - S[x] + S[jnp.clip(end - N, 0, N)])

    def rev_cost(a, b):                   # reading offsets a..b backwards (b >= a)
        x = (base + a) % N
        ln = jnp.maximum(b - a, 0)
        return jnp.where(span(x, ln, Q) > 0, jnp.inf, span(x, ln, P))

    def not_fixed(d):
        return (base + d) % N != fixed

    t1, t2 = s[i], s[base]                 # (N, 1, 1)
    c12 = fwd_at(N - 1)
    ok1 = not_fixed(N - 1) & (first >= 0)[:, None, None]
    t3 = cand[t2[:, 0, 0]][:, :, None]     # (N, K, 1)
    d3 = (pos[t3] - base) % N
    # t4 before t3 (types 0-2) and after it (types 3-4).
    d4p, d4s = d3 - 1, d3 + 1
    t4p, t4s = at(d4p), at(d4s)
    ok_p = (d3 >= 3) & (d3 <= N - 3) & ok1 & not_fixed(d4p)
    ok_s = (d3 >= 3) & (d3 <= N - 3) & ok1 & not_fixed(d3)
    g0 = w(t1, t4p) + w(t2, t3) - c12 - fwd_at(d4p) + rev_cost(0, d4p)      # (N,K,1)

    def second(t4):                       # t5 among t4's candidates: (N,K,K)
        t5 = cand[t4[:, :, 0]]
        return t5, (pos[t5] - base) % N

    t5p, d5p = second(t4p)
    t5s, d5s = second(t4s)
    # type 1: t5 in [1, d4-1], t6 = d5+1
    t6 = at(d5p + 1)
    g1 = (w(t1, t6) + w(t4p, t5p) + w(t2, t3) - c12 - fwd_at(d5p) - fwd_at(d4p) + rev_cost(0, d5p))
    ok = ok_p & (d5p >= 1) & (d5p <= d4p - 1) & not_fixed(d5p)
    g1 = jnp.where(ok, g1, jnp.inf)
    # type 2: t5 in [d3+2, N-3], t6 = d5-1
    t6 = at(d5p - 1)
    g2 = (w(t1, t6) + w(t3, t2) + w(t4p, t5p) - c12 - fwd_at(d4p) - fwd_at(d5p - 1) + rev_cost(d3, d5p - 1))
    ok = ok_p & (d5p >= d3 + 2) & (d5p <= N - 3) & not_fixed(d5p - 1)
    g2 = jnp.where(ok, g2, jnp.inf)
    # type 3: t5 in [1, d3-2], t6 = d5+1, nothing reversed
    t6 = at(d5s + 1)
    g3 = w(t1, t6) + w(t3, t2) + w(t5s, t4s) - c12 - fwd_at(d3) - fwd_at(d5s)
    ok = ok_s & (d5s >= 1) & (d5s <= d3 - 2) & not_fixed(d5s)
    g3 = jnp.where(ok, g3, jnp.inf)
    # type 4: t5 in [3, d3-2], t6 = d5-1
    t6 = at(d5s - 1)
    g4 = (w(t1, t6) + w(t2, t3) + w(t5s, t4s) - c12 - fwd_at(d3) - fwd_at(d5s - 1)
          + rev_cost(0, d5s - 1) + rev_cost(d5s, d3))
    ok = ok_s & (d5s >= 3) & (d5s <= d3 - 2) & not_fixed(d5s - 1)
    g4 = jnp.where(ok, g4, jnp.inf)
    K = cand.shape[1]
    only_first = jnp.arange(K)[None, None, :] == 0
    g0 = jnp.where(ok_p & only_first, g0, jnp.inf)
    return jnp.stack([jnp.broadcast_to(g0, g1.shape), g1, g2, g3, g4], axis=2)


def _fixed_edge(s: jax.Array, goal: int, start: int) -> jax.Array:
    """Position k whose edge (k, k+1) is the fixed goal–start pair."""
    nxt = jnp.roll(s, -1)
    hit = ((s == goal) & (nxt == start)) | ((s == start) & (nxt == goal))
    return jnp.argmax(hit)


def _positions(s: jax.Array, nodes: int) -> jax.Array:
    return jnp.zeros(nodes, jnp.int32).at[s].set(jnp.arange(s.shape[0], dtype=jnp.int32))


def move_deltas(L: jax.Array, E: jax.Array, cand: jax.Array, s: jax.Array, goal: int, start: int,
                first: jax.Array | None = None) -> jax.Array:
    """Cost change of every move with t1 in ``first`` (default: every node), both reading directions.

    Shape (2, A, K, 5, K) for A = ``len(first)``; ``inf`` where invalid.
    """
    nodes = L.shape[0] + L.shape[1]
    first = s if first is None else first
    both = jnp.stack([s, s[::-1]])
    flips = jnp.array([False, True])

    def one(seq, flip):
        return _oriented_deltas(L, E, cand, seq, _positions(seq, nodes), flip, _fixed_edge(seq, goal, start), first)

    return jax.vmap(one)(both, flips)


def _stretches(kind, d3, d5, N):
    """The three offset stretches (a, b, reversed) of a move of type ``kind`` (see the module table)."""
    d4p, d4s = d3 - 1, d3 + 1
    table = jnp.array([
        [0, d4p, 1, d3, N - 1, 0, N, N - 1, 0],
        [d5 + 1, d4p, 0, 0, d5, 1, d3, N - 1, 0],
        [d3, d5 - 1, 1, 0, d4p, 0, d5, N - 1, 0],
        [d5 + 1, d3, 0, 0, d5, 0, d4s, N - 1, 0],
        [0, d5 - 1, 1, d5, d3, 1, d4s, N - 1, 0],
    ])
    return table[kind].reshape(3, 3)


def apply_move(s: jax.Array, cand: jax.Array, index: jax.Array, goal: int, start: int,
               first: jax.Array | None = None) -> tuple[jax.Array, jax.Array]:
    """The tour after move ``index`` (a flat index into :func:`move_deltas`), canonical again.

    Canonical: the goal at position 0 and the start at position 1, the form
    :func:`from_interleaved` reads (on symmetric instances the tour may come
    out reversed; reading it backwards costs the same). Also returns the
    move's t1..t6 (node ids; t5 = t6 = -1 for a 2-opt move).
    """
    N = s.shape[0]
    K = cand.shape[1]
    first = s if first is None else first
    o, a, k3, kind, k5 = jnp.unravel_index(index, (2, first.shape[0], K, _TYPES, K))
    seq = jnp.where(o == 1, s[::-1], s)
    pos = _positions(seq, cand.shape[0])
    i = pos[first[a]]
    base = (i + 1) % N
    t2 = seq[base]
    t3 = cand[t2, k3]
    d3 = (pos[t3] - base) % N
    t4 = seq[(base + jnp.where(kind <= 2, d3 - 1, d3 + 1)) % N]
    t5 = cand[t4, k5]
    d5 = (pos[t5] - base) % N
    st = _stretches(kind, d3, d5, N)
    a, b, r = st[:, 0], st[:, 1], st[:, 2]
    lengths = jnp.maximum(b - a + 1, 0)
    ends = jnp.cumsum(lengths)
    j = jnp.arange(N)
    which = jnp.sum(j[:, None] >= ends[None, :], axis=1)
    which = jnp.minimum(which, 2)
    off = j - (ends[which] - lengths[which])
    d = jnp.where(r[which] == 1, b[which] - off, a[which] + off)
    new = seq[(base + d) % N]
    new = jnp.where(o == 1, new[::-1], new)
    d6 = jnp.where((kind == 1) | (kind == 3), d5 + 1, d5 - 1)
    ends = jnp.stack([seq[i], t2, t3, t4, jnp.where(kind == 0, -1, t5), jnp.where(kind == 0, -1, seq[(base + d6) % N])])
    return canonical(new, goal, start), ends


def canonical(s: jax.Array, goal: int, start: int) -> jax.Array:
    """Rotate (and, if needed, reverse) ``s`` so that it reads goal, start, ..."""
    N = s.shape[0]
    g = jnp.argmax(s == goal)
    forward = s[(g + 1) % N] == start
    j = jnp.arange(N)
    return jnp.where(forward, s[(g + j) % N], s[(g - j) % N])


def tour_cost(L: jax.Array, E: jax.Array, s: jax.Array) -> jax.Array:
    """Cost of the tour ``s`` read forwards."""
    return jnp.sum(_arc(L, E, s, jnp.roll(s, -1)))


def _cuts_along(key, kick_pairs, m):
    """Four cut pairs x ≤ y ≤ z ≤ u ≤ ``m``: runs of at most ``kick_pairs`` pairs along the tour."""
    k = jax.random.split(key, 4)
    step = lambda sub: jax.random.randint(sub, (), 1, kick_pairs + 1)  # noqa: E731
    x = jax.random.randint(k[0], (), 1, m - 2)
    y = jnp.minimum(x + step(k[1]), m - 2)
    z = jnp.minimum(y + step(k[2]), m - 1)
    u = jnp.minimum(z + step(k[3]), m)
    return x, y, z, u


def _double_bridge(s: jax.Array, key: jax.Array, kick_pairs: int, odd: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Double bridge on three runs of at most ``kick_pairs`` pairs that follow each other on the tour.

    Runs B = pairs ``[x, y)``, C = ``[y, z)``, D = ``[z, u)`` come back in the
    order D C B: four arcs change, a non-sequential move that no 3-opt step
    undoes. With ``odd`` false the cuts fall on empty moves (placeholder →
    item): every carry arc, hence types and direction, is kept. With
    ``odd`` the "pairs" are (placeholder, next item) and the four new arcs
    are carries: the kick reassigns four items (their types may forbid it;
    the caller checks). The fixed pair is never cut. Returns the tour and
    the eight nodes whose arcs changed.
    """
    N = s.shape[0]
    m = N // 2
    t = jnp.where(odd, jnp.roll(s, -1), s)   # odd: starts at the start placeholder, ends at the goal
    x, y, z, u = _cuts_along(key, kick_pairs, m - odd.astype(jnp.int32))
    j = jnp.arange(m)
    lengths = jnp.stack([x, u - z, z - y, y - x, m - u])
    starts = jnp.stack([0, z, y, x, u])
    ends = jnp.cumsum(lengths)
    which = jnp.minimum(jnp.sum(j[:, None] >= ends[None, :], axis=1), 4)
    order = starts[which] + j - (ends[which] - lengths[which])
    new = t.reshape(m, 2)[order].reshape(-1)
    new = jnp.where(odd, jnp.roll(new, 1), new)
    touched = jnp.stack([t[2 * x - 1], t[2 * x], t[2 * y - 1], t[2 * y], t[2 * z - 1], t[2 * z],
                         t[2 * u - 1], t[(2 * u) % N]])
    return new, touched


def _local(L, E, cand, s, mask, goal, start, active, max_steps, tol):
    """Descent with don't-look bits: t1 among the first ``active`` nodes of ``mask`` at a time.

    An improving move switches its six end nodes on; a block of t1 that
    offers none is switched off. Ends when no node is on.
    """
    nodes = mask.shape[0]

    def cond(st):
        _, mask, k = st
        return jnp.any(mask) & (k < max_steps)

    def body(st):
        seq, mask, k = st
        first = jnp.nonzero(mask, size=active, fill_value=-1)[0]
        D = move_deltas(L, E, cand, seq, goal, start, first)
        flat = jnp.argmin(D)
        better = D.ravel()[flat] < -tol
        new, ends = apply_move(seq, cand, flat, goal, start, first)
        on = mask.at[jnp.where(ends >= 0, ends, nodes)].set(True, mode="drop")
        off = mask.at[jnp.where(first >= 0, first, nodes)].set(False, mode="drop")
        return jnp.where(better, new, seq), jnp.where(better, on, off), k + 1

    return jax.lax.while_loop(cond, body, (s, mask, jnp.int32(0)))


def _scale(L: jax.Array) -> jax.Array:
    fin = jnp.isfinite(L)
    return jnp.sum(jnp.where(fin, L, 0.0)) / jnp.maximum(jnp.sum(fin), 1) + 1e-12


@partial(jax.jit, static_argnames=("goal", "start", "active", "max_steps"))
def local_optimum(L, E, cand, s, mask, goal: int, start: int, active: int = 32, max_steps: int = 100_000,
                  tol: float = 1e-10):
    """:func:`_local` from the nodes ``mask`` switches on (all: a sequential 3-opt local optimum).

    Returns (tour, mask, steps); the mask is all off at a local optimum, so a
    call capped by ``max_steps`` can be continued.
    """
    return _local(L, E, cand, s, mask, goal, start, active, max_steps, tol * _scale(L))


@partial(jax.jit, static_argnames=("goal", "start", "kicks", "kick_pairs", "active", "max_steps"))
def iterated(L, E, cand, s, key, goal: int, start: int, kicks: int, kick_pairs: int = KICK_PAIRS,
             active: int = 16, max_steps: int = 400, tol: float = 1e-10):
    """``kicks`` rounds of (double bridge, local descent), keeping the kicked tour when it is no worse.

    ``s`` should be a local optimum. Returns (tour, its cost, accepted
    kicks that strictly improved, the next key).
    """
    nodes = L.shape[0] + L.shape[1]
    tol = tol * _scale(L)

    def body(_, st):
        best, cost, better, key = st
        key, sub, coin = jax.random.split(key, 3)
        # Half the kicks cut carry arcs (they reassign items, which no
        # reversal-free move does); where types forbid the result, cut empty moves.
        odd, ends_odd = _double_bridge(best, sub, kick_pairs, jnp.bool_(True))
        even, ends_even = _double_bridge(best, sub, kick_pairs, jnp.bool_(False))
        use_odd = jax.random.bernoulli(coin) & jnp.isfinite(tour_cost(L, E, odd))
        kicked = jnp.where(use_odd, odd, even)
        ends = jnp.where(use_odd, ends_odd, ends_even)
        mask = jnp.zeros(nodes, bool).at[ends].set(True)
        cand_seq, _, _ = _local(L, E, cand, kicked, mask, goal, start, active, max_steps, tol)
        c = tour_cost(L, E, cand_seq)
        take = c <= cost
        return (jnp.where(take, cand_seq, best), jnp.where(take, c, cost),
                better + (c < cost - tol).astype(jnp.int32), key)

    state = (s, tour_cost(L, E, s), jnp.int32(0), key)
    return jax.lax.fori_loop(0, kicks, body, state)


#: Kicks per compiled call of :func:`iterated`, and descent steps per call of
#: :func:`local_optimum`; the stop criterion is asked between calls
#: (n=300: about 20 ms and 5 ms per call).
KICKS_PER_CALL = 16
STEPS_PER_CALL = 64


def _descent(m: int, k: int) -> tuple[tuple, dict]:
    """The shapes and static arguments of :func:`local_optimum` for tours of m pairs and k candidates:
    arc matrices (m, m) float64, candidates (2m, min(k, m)) (as :func:`candidate_lists` gives them) and the
    tour (2m,) int64, don't-look bits (2m,) bool."""
    k = min(int(k), m)
    shapes = (jax.ShapeDtypeStruct((m, m), jnp.float64), jax.ShapeDtypeStruct((m, m), jnp.float64),
              jax.ShapeDtypeStruct((2 * m, k), jnp.int64), jax.ShapeDtypeStruct((2 * m,), jnp.int64),
              jax.ShapeDtypeStruct((2 * m,), jnp.bool_))
    return shapes, {"goal": m - 1, "start": 2 * m - 1, "max_steps": STEPS_PER_CALL}


def prepare(m: int, k: int = K_CANDIDATES):
    """Start compiling :func:`three_opt`'s descent for tours of m pairs and k candidates, in the background;
    returns the future (``prepare(m).result()`` waits for it)."""
    return compiled("local", local_optimum, *_descent(m, k))


_ASKED: dict[tuple[int, int], int] = {}
_ASKED_LOCK = threading.Lock()


def ready_for(m: int, k: int = K_CANDIDATES, start: bool = True) -> bool:
    """Whether the descent is compiled for (m, k); if not, and ``start``, :func:`prepare` it from the second
    time a solve asks for this size (a loop replanning one task, a batch). A one-shot solve never compiles it:
    the compilation (0.5-3.5 s of a core) would slow the solve more than the 3-opt gains. ``start=False``
    only counts the request."""
    if compiled_for(m, k):
        return True
    with _ASKED_LOCK:
        _ASKED[(m, k)] = asked = _ASKED.get((m, k), 0) + 1
    if asked >= 2 and start:
        prepare(m, k)
    return False


def prepare_if_asked(m: int, k: int = K_CANDIDATES) -> None:
    """Compile the descent for (m, k) and wait for it, if a solve asked for it and it is not compiled yet.

    For callers between solves (a batch worker), where the wait slows no
    solve: the next instance of the size then ends with the final 3-opt,
    which solves under 2 s never compile themselves (:func:`ready_for`).
    """
    with _ASKED_LOCK:
        asked = _ASKED.get((m, k), 0)
    if asked and not compiled_for(m, k):
        prepare(m, k).result()


def compiled_for(m: int, k: int = K_CANDIDATES) -> bool:
    """Whether :func:`three_opt`'s descent is compiled, in this process, for tours of m pairs and k candidates."""
    return is_compiled("local", *_descent(m, k))


def three_opt(instance: Instance, tour: Tour, stop: Callable[[], bool] | None = None, ils: bool = False,
              k: int = K_CANDIDATES, seed: int = 0, rank: np.ndarray | None = None) -> tuple[Tour, dict]:
    """Sequential 3-opt to a local optimum, then (``ils``) double-bridge kicks until ``stop``.

    Works on every square instance (symmetric, typed, directed, open).
    ``rank`` (m, m) orders each node's candidates (default: arc cost).
    Returns the tour (never worse than ``tour``) and counts: ``moves``
    (descent steps, improving or not), ``kicks``, ``improved`` (kicks that
    gave a cheaper tour), and ``compiling`` (True when ``stop`` fired while
    the kernels were still being compiled: the tour is then returned as it came).
    """
    if ils and stop is None:
        raise InputError("ils kicks until the stop criterion fires: give one")
    info = {"moves": 0, "kicks": 0, "improved": 0, "compiling": False}
    if instance.m < 4 or instance.mp != instance.m:
        return tour, info
    L, E = arc_matrices(instance)
    cand = candidate_lists(L, E, k, rank)
    # device_put and numpy, not jnp.asarray / jnp.ones: a jnp op on a new shape
    # compiles a small kernel of its own (tens of ms per size).
    Lj, Ej = jax.device_put(np.asarray(L, np.float64)), jax.device_put(np.asarray(E, np.float64))
    goal, start = instance.n, instance.m + instance.n
    s, mask = np.asarray(interleaved(tour), np.int64), np.ones(2 * instance.m, bool)
    key = jax.random.PRNGKey(seed) if ils else None
    descend = prepare(instance.m, int(cand.shape[1]))  # the argument types of _descent
    kick = compiled("kicks", iterated, (Lj, Ej, cand, s, key),
                     {"goal": goal, "start": start, "kicks": KICKS_PER_CALL}) if ils else None
    descend = when_ready(descend, stop)
    if descend is None:
        info["compiling"] = True
        return tour, info
    while True:
        s, mask, steps = descend(Lj, Ej, cand, s, mask)
        info["moves"] += int(steps)
        if not np.asarray(mask).any() or (stop is not None and stop()):
            break
    if ils:  # (ils comes with a stop criterion, checked above)
        pending = kick
        kick = None if stop() else when_ready(pending, stop)
        info["compiling"] = not pending.done()
    while kick is not None and not stop():
        s, _, better, key = kick(Lj, Ej, cand, s, key)
        info["kicks"] += KICKS_PER_CALL
        info["improved"] += int(better)
    out = from_interleaved(np.asarray(s))
    return (out, info) if out.cost(instance) <= tour.cost(instance) else (tour, info)
