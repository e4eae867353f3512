"""The JAX kernels of :mod:`jra_jax.kopt`: candidate lists on the device, move deltas, the descent and the kicks.

The moves and the offset table are described in :mod:`jra_jax.kopt`; this
module holds what needs JAX, so that importing :mod:`jra_jax.kopt` (a solve
asking whether the final 3-opt is compiled) does not import it.
"""

from __future__ import annotations

from functools import partial

from . import kernels  # (importing kernels switches JAX to 64-bit floats first)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from .kopt import KICK_PAIRS, _TYPES, descent_key  # noqa: E402
from .nearest import nearest_lists  # noqa: E402


def candidate_lists(load: np.ndarray, empty: np.ndarray, k: int, rank: np.ndarray | None = None) -> jax.Array:
    """(2m, k) node ids: every node's k best nodes of the other side (:func:`~jra_jax.nearest.nearest_lists`).

    ``rank`` (m, m) orders the pairs (item, column), lowest first (default:
    the cheaper of the two arcs between them; LP reduced costs are better).
    """
    if rank is None:
        rank = np.minimum(load, empty.T)
    return jax.device_put(nearest_lists(np.where(np.isfinite(rank), rank, np.inf), k))


def _arc(L: jax.Array, E: jax.Array, u: jax.Array, v: jax.Array) -> jax.Array:
    """Cost of the arc u → v (``inf`` within one side)."""
    m = L.shape[0]
    ui, vi = u < m, v < m
    carry = L[jnp.clip(u, 0, m - 1), jnp.clip(v - m, 0, m - 1)]
    empty = E[jnp.clip(u - m, 0, m - 1), jnp.clip(v, 0, m - 1)]
    return jnp.where(ui & ~vi, carry, jnp.where(~ui & vi, empty, jnp.inf))


def _oriented_deltas(L, E, cand, s, pos, flip: bool, fixed, first, directed: bool):
    """Cost change of every move of one reading direction with t1 in ``first``: (A, K, 5, K).

    ``flip`` (static) reads the arc costs backwards (the tour ``s`` is then
    the real tour reversed); ``fixed`` is the position k of the fixed pair's
    edge (k, k+1) in ``s``; ``first`` (A,) are the t1 node ids (``-1``:
    none). Without ``directed`` (static) reading a stretch backwards costs
    nothing, as on a symmetric instance, and its prefix sums are skipped.
    Invalid moves are ``inf``.

    Written for XLA on a CPU, where a step's time is its gathers and ops,
    not its arithmetic: the tour is read from ``s`` twice over (offsets
    without ``%``), and ``flip`` is static, so an arc is two gathers, not four.
    """
    N = s.shape[0]
    w = (lambda u, v: _arc(L, E, v, u)) if flip else (lambda u, v: _arc(L, E, u, v))
    s2 = jnp.concatenate([s, s])
    fwd = w(s, s2[1:N + 1])              # edge at position k: s[k] -> s[k+1]
    fwd2 = jnp.concatenate([fwd, fwd])

    i = pos[jnp.maximum(first, 0)][:, None, None]   # t1 at position i, t2 at i+1
    base = jnp.where(i + 1 >= N, i + 1 - N, i + 1)

    def off(x):                           # offset of node x from t2, in [0, N)
        d = pos[x] - base
        return jnp.where(d < 0, d + N, d)

    def at(d):                            # node at offset d (clipped: invalid offsets are masked later)
        return s2[base + jnp.clip(d, 0, N - 1)]

    def fwd_at(d):                        # forward arc of the edge at offset d
        return fwd2[base + jnp.clip(d, 0, N - 1)]

    if directed:
        rev = w(s2[1:N + 1], s) - fwd     # what reading an edge backwards adds
        bad = ~jnp.isfinite(rev)
        P = jnp.concatenate([jnp.zeros(1), jnp.cumsum(jnp.where(bad, 0.0, rev))])
        Q = jnp.concatenate([jnp.zeros(1, jnp.int32), jnp.cumsum(bad.astype(jnp.int32))])
        P2, Q2 = jnp.concatenate([P, P[N] + P[1:]]), jnp.concatenate([Q, Q[N] + Q[1:]])

        def rev_cost(a, b):               # reading offsets a..b backwards (b >= a)
            x = base + jnp.clip(a, 0, N - 1)
            end = x + jnp.clip(b - a, 0, N)
            return jnp.where(Q2[end] > Q2[x], jnp.inf, P2[end] - P2[x])
    else:
        def rev_cost(a, b):
            return 0.0

    fixed_at = fixed - base
    fixed_at = jnp.where(fixed_at < 0, fixed_at + N, fixed_at)

    def not_fixed(d):
        return d != fixed_at

    t1, t2 = s[i], s2[base]                # (N, 1, 1)
    c12 = fwd_at(N - 1)
    ok1 = not_fixed(N - 1) & (first >= 0)[:, None, None]
    t3 = cand[t2[:, 0, 0]][:, :, None]     # (N, K, 1)
    d3 = off(t3)
    # t4 before t3 (types 0-2) and after it (types 3-4).
    d4p, d4s = d3 - 1, d3 + 1
    t4p, t4s = at(d4p), at(d4s)
    ok3 = (d3 >= 3) & (d3 <= N - 3) & ok1
    ok_p = ok3 & not_fixed(d4p)
    ok_s = ok3 & not_fixed(d3)
    c23, c32 = w(t2, t3), w(t3, t2)
    f4p, f3 = fwd_at(d4p), fwd_at(d3)
    g0 = w(t1, t4p) + c23 - c12 - f4p + rev_cost(0, d4p)      # (N,K,1)

    def second(t4):                       # t5 among t4's candidates: (N,K,K)
        t5 = cand[t4[:, :, 0]]
        return t5, off(t5)

    t5p, d5p = second(t4p)
    t5s, d5s = second(t4s)
    c45 = w(t4p, t5p)
    c54 = w(t5s, t4s)
    # type 1: t5 in [1, d4-1], t6 = d5+1
    g1 = w(t1, at(d5p + 1)) + c45 + c23 - c12 - fwd_at(d5p) - f4p + rev_cost(0, d5p)
    g1 = jnp.where(ok_p & (d5p >= 1) & (d5p <= d4p - 1) & not_fixed(d5p), g1, jnp.inf)
    # type 2: t5 in [d3+2, N-3], t6 = d5-1
    g2 = w(t1, at(d5p - 1)) + c32 + c45 - c12 - f4p - fwd_at(d5p - 1) + rev_cost(d3, d5p - 1)
    g2 = jnp.where(ok_p & (d5p >= d3 + 2) & (d5p <= N - 3) & not_fixed(d5p - 1), g2, jnp.inf)
    # type 3: t5 in [1, d3-2], t6 = d5+1, nothing reversed
    g3 = w(t1, at(d5s + 1)) + c32 + c54 - c12 - f3 - fwd_at(d5s)
    g3 = jnp.where(ok_s & (d5s >= 1) & (d5s <= d3 - 2) & not_fixed(d5s), g3, jnp.inf)
    # type 4: t5 in [3, d3-2], t6 = d5-1
    g4 = (w(t1, at(d5s - 1)) + c23 + c54 - c12 - f3 - fwd_at(d5s - 1)
          + rev_cost(0, d5s - 1) + rev_cost(d5s, d3))
    g4 = jnp.where(ok_s & (d5s >= 3) & (d5s <= d3 - 2) & not_fixed(d5s - 1), g4, jnp.inf)
    K = cand.shape[1]
    only_first = jnp.arange(K)[None, None, :] == 0
    g0 = jnp.where(ok_p & only_first, g0, jnp.inf)
    return jnp.stack([jnp.broadcast_to(g0, g1.shape), g1, g2, g3, g4], axis=2)


def _fixed_edge(s: jax.Array, pos: jax.Array, goal: int, start: int) -> jax.Array:
    """Position k whose edge (k, k+1) is the fixed goal–start pair (``pos``: the positions in ``s``)."""
    N = s.shape[0]
    g, st = pos[goal], pos[start]
    return jnp.where((g + 1) % N == st, g, st)


def _positions(s: jax.Array, nodes: int) -> jax.Array:
    return jnp.zeros(nodes, jnp.int32).at[s].set(jnp.arange(s.shape[0], dtype=jnp.int32))


def move_deltas(L: jax.Array, E: jax.Array, cand: jax.Array, s: jax.Array, goal: int, start: int,
                first: jax.Array | None = None, directed: bool = True) -> jax.Array:
    """Cost change of every move with t1 in ``first`` (default: every node), both reading directions.

    Shape (2, A, K, 5, K) for A = ``len(first)``; ``inf`` where invalid.
    ``directed=False`` is for arc matrices with ``E == L.T`` (a symmetric
    instance, :func:`~jra_jax.kopt.arc_matrices`), where reversing a stretch
    changes no cost; the result is then the same, computed with fewer ops.
    """
    nodes = L.shape[0] + L.shape[1]
    first = s if first is None else first
    out = []
    for flip, seq in ((False, s), (True, s[::-1])):
        pos = _positions(seq, nodes)
        out.append(_oriented_deltas(L, E, cand, seq, pos, flip, _fixed_edge(seq, pos, goal, start), first, directed))
    return jnp.stack(out)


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


def _local(L, E, cand, s, mask, goal, start, active, max_steps, tol, directed):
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
        D = move_deltas(L, E, cand, seq, goal, start, first, directed)
        low, flat = kernels.first_argmin(D)
        better = low < -tol
        new, ends = apply_move(seq, cand, flat, goal, start, first)
        on = mask.at[jnp.where(ends >= 0, ends, nodes)].set(True, mode="drop")
        off = mask.at[jnp.where(first >= 0, first, nodes)].set(False, mode="drop")
        return jnp.where(better, new, seq), jnp.where(better, on, off), k + 1

    return jax.lax.while_loop(cond, body, (s, mask, jnp.int32(0)))


def _scale(L: jax.Array) -> jax.Array:
    fin = jnp.isfinite(L)
    return jnp.sum(jnp.where(fin, L, 0.0)) / jnp.maximum(jnp.sum(fin), 1) + 1e-12


@partial(jax.jit, static_argnames=("goal", "start", "active", "max_steps", "directed"))
def local_optimum(L, E, cand, s, mask, goal: int, start: int, active: int = 32, max_steps: int = 100_000,
                  tol: float = 1e-10, directed: bool = True):
    """:func:`_local` from the nodes ``mask`` switches on (all: a sequential 3-opt local optimum).

    Returns (tour, mask, steps); the mask is all off at a local optimum, so a
    call capped by ``max_steps`` can be continued. ``directed=False`` needs
    ``E == L.T`` (see :func:`move_deltas`).
    """
    return _local(L, E, cand, s, mask, goal, start, active, max_steps, tol * _scale(L), directed)


@partial(jax.jit, static_argnames=("goal", "start", "kicks", "kick_pairs", "active", "max_steps", "directed"))
def iterated(L, E, cand, s, key, goal: int, start: int, kicks: int, kick_pairs: int = KICK_PAIRS,
             active: int = 16, max_steps: int = 400, tol: float = 1e-10, directed: bool = True):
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
        cand_seq, _, _ = _local(L, E, cand, kicked, mask, goal, start, active, max_steps, tol, directed)
        c = tour_cost(L, E, cand_seq)
        take = c <= cost
        return (jnp.where(take, cand_seq, best), jnp.where(take, c, cost),
                better + (c < cost - tol).astype(jnp.int32), key)

    state = (s, tour_cost(L, E, s), jnp.int32(0), key)
    return jax.lax.fori_loop(0, kicks, body, state)


def descent_shapes(m: int, k: int, directed: bool = False) -> tuple[tuple, dict]:
    """:func:`jra_jax.kopt.descent_key`'s shapes as ``jax.ShapeDtypeStruct`` (what compiling needs)."""
    shapes, static = descent_key(m, k, directed)
    return tuple(jax.ShapeDtypeStruct(a.shape, a.dtype) for a in shapes), static
