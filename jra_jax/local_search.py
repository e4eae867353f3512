"""Orientation-keeping local search in JAX: or-opt and same-type swaps on the pair sequence.

A tour is the sequence of pairs ``(q_I[k], q_P[k])``: item ``q_I[k]`` is
carried to ``q_P[k]`` (cost ``L[q_I[k], q_P[k]]``), then the arm moves empty
to ``q_I[k+1]`` (cost ``E[q_P[k], q_I[k+1]]``). Pair 0 is the fixed
goal/start pair. Three move families keep every arc's direction, so they are
valid on directed, typed and asymmetric instances alike (2-opt is not: it
reverses a segment and turns its carry arcs into empty moves):

* **or-opt**: move a run of 1..``max_len`` pairs to between two other pairs.
  Only empty moves change, so the assignment and the types are untouched;
  cost change ``E[P[s-1], I[e+1]] + E[P[t], I[s]] + E[P[e], I[t+1]]`` minus
  the three empty moves removed.
* **placeholder swap**: pairs a and b exchange placeholders (their items must
  fit both, so only placeholders of one type trade places: other swaps cost
  ``inf`` through ``L``). Two carry arcs and two empty moves change.
* **item swap**: pairs a and b exchange items; the same carry arcs change,
  and the two empty moves *into* the items.

Every candidate move of a step is evaluated at once as (m, m) matrices built
from two gathers of the cost matrices, and the best is applied (best
improvement): in numpy for a solve (:func:`oriented_search_numpy`, no
compilation per size and no JAX import), or inside one ``lax.while_loop``
(:func:`jra_jax.kernels.oriented_search`, the same moves, for ``jit``/``vmap`` callers).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .instance import Instance
from .moves import improving_tol
from .tour import Tour

#: Or-opt run lengths tried, in pairs.
MAX_RUN = 3


def _move_deltas(L, E, I, P, max_len: int, xp=np):
    """Cost change of every move: (max_len + 2, m, m), or-opt runs first, then the two swaps.

    Or-opt entry ``[l-1, s, t]`` moves the run of l pairs starting at s to
    after pair t; swap entries ``[a, b]`` exchange the placeholders (or
    items) of pairs a and b. Invalid moves are ``+inf``. ``xp`` is the array
    module: ``numpy`` for :func:`oriented_search_numpy`, ``jax.numpy`` inside
    :func:`jra_jax.kernels.oriented_search`.
    """
    m = I.shape[0]
    M = E[P[:, None], I[None, :]]          # M[t, s] = E[P[t], I[s]]
    M2 = xp.roll(M, -1, axis=1)           # M2[e, t] = E[P[e], I[t+1]]
    d = xp.diagonal(M2)                   # empty move after pair k
    idx = xp.arange(m)
    out = []
    s, t = idx[:, None], idx[None, :]
    for run in range(1, max_len + 1):
        e = xp.minimum(idx + run - 1, m - 1)   # last pair of the run starting at s (clipped; masked below)
        before = (idx - 1) % m
        delta = (M2[before, e] - d[before] - d[e])[:, None] + M.T + M2[e, :] - d[None, :]
        valid = (s >= 1) & (s + run - 1 <= m - 1) & ((t < s - 1) | (t > s + run - 1))
        out.append(xp.where(valid, delta, xp.inf))
    LP = L[I[:, None], P[None, :]]         # LP[a, b] = L[I[a], P[b]]
    c = xp.diagonal(LP)
    carry = LP + LP.T - c[:, None] - c[None, :]
    both = (idx[:, None] >= 1) & (idx[None, :] >= 1) & (idx[:, None] < idx[None, :])
    place = carry + M2 + M2.T - d[:, None] - d[None, :]
    Mp = xp.roll(M, 1, axis=0)            # Mp[a, b] = E[P[a-1], I[b]]
    dp = xp.roll(d, 1)                    # empty move into pair k
    item = carry + Mp + Mp.T - dp[:, None] - dp[None, :]
    out += [xp.where(both, place, xp.inf), xp.where(both, item, xp.inf)]
    return xp.stack(out)


def oriented_search_numpy(L: np.ndarray, E: np.ndarray, q_I: np.ndarray, q_P: np.ndarray,
                          max_moves: int = 100_000, max_len: int = MAX_RUN, tol: float = 1e-12,
                          stop: Callable[[], bool] | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """:func:`jra_jax.kernels.oriented_search` in numpy: the same moves in the same order, with nothing to compile.

    The kernel evaluates the best move twice per step (in its loop's
    condition and body); here once. From merged tours of generated
    instances (`/tmp/s/np_oropt_t.py`, kernel compiled before): typed n=300
    58 ms against 66 ms, carry-cost n=200 101 / 143 ms, typed n=1000 1.47 /
    1.54 s. A kernel compiled per size made a 0.2 s solve of a new size take
    1.5-1.6 s. ``stop`` is asked before every move.
    """
    L, E = np.asarray(L), np.asarray(E)
    I, P = np.array(q_I, dtype=np.int64), np.array(q_P, dtype=np.int64)
    m = len(I)
    scale = np.sum(np.where(np.isfinite(L), L, 0.0)) / m + 1.0
    idx = np.arange(m)
    moves = 0
    while moves < max_moves and not (stop is not None and stop()):
        D = _move_deltas(L, E, I, P, max_len, xp=np)
        kind, a, b = np.unravel_index(int(np.argmin(D)), D.shape)
        if not D[kind, a, b] < -tol * scale:
            break
        if kind < max_len:  # the run of kind + 1 pairs from a goes right after pair b
            inside = (idx >= a) & (idx < a + kind + 1)
            order = np.argsort(np.where(inside, b + 0.5 + (idx - a) / (2.0 * m), idx.astype(np.float64)), kind="stable")
            I, P = I[order], P[order]
        elif kind == max_len:
            P[a], P[b] = P[b], P[a]
        else:
            I[a], I[b] = I[b], I[a]
        moves += 1
    return I, P, moves


def local_search(instance: Instance, tour: Tour, max_moves: int = 100_000,
                 max_len: int = MAX_RUN, stop: Callable[[], bool] | None = None,
                 chunk: int = 32) -> tuple[Tour, int]:
    """:func:`oriented_search_numpy` on ``instance``; returns the improved tour and the move count.

    Works on every instance (it never reverses a segment); on symmetric
    instances 2-opt (:func:`jra_jax.moves.two_opt_tour`) adds the reversals.
    ``stop`` is asked every ``chunk`` moves, so a time limit holds inside a
    long descent (the search itself asks before every move; ``chunk`` only
    groups the calls).
    """
    if instance.m < 3:
        return tour, 0
    I, P, total = tour.q_I, tour.q_P, 0
    step = max_moves if stop is None else min(max_moves, chunk)
    while True:
        I, P, k = oriented_search_numpy(instance.load, instance.empty, I, P, max_moves=step, max_len=max_len, stop=stop)
        total += k
        if k < step or total >= max_moves or (stop is not None and stop()):
            break
    return Tour.from_sequences(I, P), total


def pair_reversal_deltas(E: np.ndarray, I: np.ndarray, P: np.ndarray) -> np.ndarray:
    """(m, m) cost change of reversing the order of pairs a..b (1 ≤ a < b), each pair kept item first.

    Carry arcs stay; inside the block the empty move from pair k to k+1
    becomes the one from k+1 to k, and the block's two ends join new
    neighbours: ``E[P[a-1], I[b]] + E[P[a], I[b+1]] − E[P[a-1], I[a]] −
    E[P[b], I[b+1]]`` plus the block's reversed-minus-forward empty moves
    (prefix sums). Where items sit on their placeholders this is 2-opt on
    the points, which the alternating sequence's own 2-opt cannot do (it
    re-pairs the items of the stretch it reverses). Invalid moves (pair 0,
    forbidden arcs) are ``inf``.
    """
    m = len(I)
    k = np.arange(m)
    M = E[P[:, None], I[None, :]]                      # M[t, s] = E[P[t], I[s]]
    nxt, prev = (k + 1) % m, (k - 1) % m
    fwd, rev = M[k, nxt], M[nxt, k]                    # pair k to k+1, and back
    d = np.where(np.isfinite(rev) & np.isfinite(fwd), rev - fwd, 0.0)
    S = np.concatenate([[0.0], np.cumsum(d)])          # S[j] = sum of d[k] over k < j
    a, b = k[:, None], k[None, :]
    with np.errstate(invalid="ignore"):
        delta = M[prev] + M[:, nxt] - fwd[prev][:, None] - fwd[None, :] + (S[None, :m] - S[:m, None])
    valid = (a >= 1) & (b > a) & np.isfinite(delta)
    if not np.isfinite(rev).all():
        bad = np.concatenate([[0], np.cumsum(~np.isfinite(rev))])  # a forbidden reversed move inside the block
        valid &= (bad[None, :m] - bad[:m, None]) == 0
    return np.where(valid, delta, np.inf)


def pair_reversal_search(E: np.ndarray, q_I: np.ndarray, q_P: np.ndarray, max_moves: int = 100_000,
                         tol: float = 1e-12, stop: Callable[[], bool] | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """Best-improvement :func:`pair_reversal_deltas` moves until none gains more than ``tol``; returns (q_I, q_P, moves).

    ``stop`` is asked before every move.
    """
    E = np.asarray(E)
    I, P = np.array(q_I, dtype=np.int64), np.array(q_P, dtype=np.int64)
    m = len(I)
    moves = 0
    while moves < max_moves and m >= 3 and not (stop is not None and stop()):
        D = pair_reversal_deltas(E, I, P)
        a, b = divmod(int(np.argmin(D)), m)
        if not D[a, b] < -tol:
            break
        I[a:b + 1], P[a:b + 1] = I[a:b + 1][::-1].copy(), P[a:b + 1][::-1].copy()
        moves += 1
    return I, P, moves


def pair_reversals(instance: Instance, tour: Tour, stop: Callable[[], bool] | None = None) -> tuple[Tour, int]:
    """:func:`pair_reversal_search` on ``instance`` with the 2-opt's threshold
    (:func:`~jra_jax.moves.improving_tol`); returns the improved tour and the move count."""
    if instance.m < 3:
        return tour, 0
    I, P, moves = pair_reversal_search(instance.empty, tour.q_I, tour.q_P, tol=improving_tol(instance, tour),
                                       stop=stop)
    return Tour.from_sequences(I, P), moves
