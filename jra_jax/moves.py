"""Cheap tour improvement between exact stages: parity-aware 2-opt in JAX.

On the bipartite tour a 2-opt move is valid only when the two removed edges
start at nodes of opposite sides (see :func:`jra_jax.kernels.two_opt_deltas`).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .compiled import compiled, when_ready
from .instance import Instance
from .nearest import nearest_lists
from .options import TWO_OPT_NEAR_ABOVE_PAIRS, TWO_OPT_NEAR_K
from .tour import Tour

# JAX is imported where a kernel runs (the near 2-opt, batches): a solve that
# needs none does not pay its 1.2 s import.


def interleave(tour: Tour) -> np.ndarray:
    """``q_I[0], q_P[0], q_I[1], q_P[1], ...``: the tour as one position array."""
    return np.stack([tour.q_I, tour.q_P], 1).ravel()


#: Moves per compiled call when a stop criterion is given: the criterion is
#: checked between calls (one compiled shape, whatever the chunk count).
CHUNK_MOVES = 32
#: A 2-opt move improves when it gains more than this fraction of an average
#: tour edge (about 1e-12 at n=100-300 in the unit square, the absolute
#: threshold it replaces).
TWO_OPT_RTOL = 1e-11


def improving_tol(instance: Instance, tour: Tour) -> float:
    """The gain a move of the local searches on ``tour`` must exceed: TWO_OPT_RTOL of an average tour edge.

    An absolute threshold let rounding noise pass for costs of 1e5 and
    more, and the descent cycled on zero-gain moves (``solve`` also
    rescales such instances; this keeps direct calls safe).
    """
    return TWO_OPT_RTOL * tour.cost(instance) / (2 * instance.m)


def two_opt_tour(instance: Instance, tour: Tour, max_moves: int = 100_000,
                 near: int | None = None, stop: Callable[[], bool] | None = None) -> tuple[Tour, int]:
    """Best-improvement 2-opt to a local optimum; returns the tour and the move count.

    ``near`` = K restricts the moves to those adding an edge between a node
    and one of its K nearest of the other side (the JAX kernel
    :func:`~jra_jax.kernels.two_opt_near`); by default it is used above
    :data:`~jra_jax.options.TWO_OPT_NEAR_ABOVE_PAIRS` pairs. ``near=0``
    forces the full neighbourhood, which :func:`two_opt_full` evaluates in
    numpy. ``stop`` (a stopping criterion) is asked before every move (full
    neighbourhood) or every :data:`CHUNK_MOVES` moves (kernel), so a time
    limit holds inside a long descent.
    """
    if instance.m < 3:  # no two movable edges of opposite parity exist
        return tour, 0
    if near is None and instance.m > TWO_OPT_NEAR_ABOVE_PAIRS:
        near = TWO_OPT_NEAR_K
    costs = instance.costs
    tol = improving_tol(instance, tour)
    if not near:
        seq, total = two_opt_full(costs, interleave(tour), max_moves=max_moves, tol=tol, stop=stop)
        return Tour.from_sequences(seq[0::2], seq[1::2]), total
    from .kernels import two_opt_near  # first: it switches JAX to 64-bit floats

    import jax
    import jax.numpy as jnp

    nbr = jnp.asarray(nearest_lists(costs, int(near)))
    if stop is None:
        seq, total = two_opt_near(costs, interleave(tour), nbr, max_moves=max_moves, tol=tol)
        total = int(total)
    else:
        seq, total, chunk = interleave(tour).astype(np.int64), 0, max(2, min(max_moves, CHUNK_MOVES))
        # Compiled (or loaded from the persistent cache) in a thread: the
        # stop criterion may fire first, and the tour then comes back as it was.
        args = (jax.device_put(np.asarray(costs, np.float64)), jax.device_put(np.asarray(seq, np.int64)), nbr,
                jnp.asarray(tol, jnp.float64))
        kernel = when_ready(compiled("two_opt_near", two_opt_near, args, {"max_moves": chunk}), stop)
        if kernel is None:
            return tour, 0
        while True:
            seq, moves = kernel(args[0], seq, nbr, args[3])
            total += int(moves)
            # The kernel reports one move fewer when it stops at the move cap
            # (its count includes the final, non-improving evaluation), so a
            # full chunk reads chunk - 1: only fewer means a local optimum.
            if int(moves) < chunk - 1 or total >= max_moves or stop():
                break
    seq = np.asarray(seq)
    return Tour.from_sequences(seq[0::2], seq[1::2]), total


def two_opt_full(costs: np.ndarray, seq: np.ndarray, max_moves: int = 100_000, tol: float = 1e-12,
                 stop: Callable[[], bool] | None = None) -> tuple[np.ndarray, int]:
    """:func:`~jra_jax.kernels.two_opt` in numpy: the same moves in the same order, half the work.

    The kernel evaluates all (2m)² position pairs; a valid move joins
    positions of opposite parity, so two (m, m) blocks hold every one. With
    ``M[i, j]`` the cost between the item at position 2i and the placeholder
    at 2j+1, and ``R`` = M with its rows shifted by one (the item after each
    placeholder):

    - a = 2i, b = 2j+1 (1 <= i <= j): Δ = M[i, j] + R[j, i] − M[i, i] − R[j, j];
    - a = 2i+1, b = 2j (i < j): Δ = M[j, i] + R[i, j] − R[i, i] − M[j, j].

    Sums are taken in the kernel's order and ties go to the first move in
    its flat order, so the tours agree move for move (tested). One move took
    about half the kernel's time from n=50 to n=500 (n=300 from merged
    tours: 34-75 ms against 75-113 ms), with nothing to compile.
    """
    costs = np.asarray(costs)
    seq = np.array(seq, dtype=np.int64)
    L, m = len(seq), len(seq) // 2
    i, j = np.arange(m)[:, None], np.arange(m)[None, :]
    even_ok = (i >= 1) & (i <= j)  # a = 2i >= 1: edge 0 is the fixed pair
    odd_ok = i < j
    moves = 0
    while moves < max_moves and not (stop is not None and stop()):
        M = costs[seq[0::2][:, None], seq[1::2][None, :]]
        R = np.roll(M, -1, axis=0)
        own, after = np.diagonal(M), np.diagonal(R)  # edge 2i (item i, place i), edge 2i+1 (place i, next item)
        d_even = np.where(even_ok, (M + R.T) - own[:, None] - after[None, :], np.inf)
        d_odd = np.where(odd_ok, (M.T + R) - after[:, None] - own[None, :], np.inf)
        ie, je = divmod(int(np.argmin(d_even)), m)
        io, jo = divmod(int(np.argmin(d_odd)), m)
        (a, b), (a2, b2) = (2 * ie, 2 * je + 1), (2 * io + 1, 2 * jo)
        gain = d_even[ie, je]
        if d_odd[io, jo] < gain or (d_odd[io, jo] == gain and a2 * L + b2 < a * L + b):
            gain, a, b = d_odd[io, jo], a2, b2
        if not gain < -tol:
            break
        seq[a + 1:b + 1] = seq[a + 1:b + 1][::-1].copy()
        moves += 1
    return seq, moves


def bucket(m: int, smallest: int = 16) -> int:
    """Padded size for ``m`` pairs: the next power of two (at least ``smallest``).

    Batches of mixed sizes then compile one kernel per bucket, not per size.
    """
    return max(int(smallest), 1 << (int(m) - 1).bit_length())


def _padded(instance: Instance, tour: Tour, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Costs (size, size) and interleaved sequence (2·size,) with dummy pairs at the goal item's point.

    Dummy items and placeholders sit where the goal item is, chained between
    the last placeholder and the goal: the tour's cost is unchanged, and the
    triangle inequality makes splitting the chain a non-improving move.
    """
    m = instance.m
    goal = instance.item_xy[m - 1]
    costs = np.empty((size, size))
    costs[:m, :m] = instance.costs
    costs[m:, :m] = np.linalg.norm(instance.place_xy - goal, axis=1)[None, :]
    costs[:m, m:] = np.linalg.norm(instance.item_xy - goal, axis=1)[:, None]
    costs[m:, m:] = 0.0
    dummy = np.repeat(np.arange(m, size), 2)
    return costs, np.concatenate([interleave(tour), dummy])


def _unpadded(seq: np.ndarray, m: int) -> Tour | None:
    """Drop the dummy nodes; None if a run of them joins two nodes of one side (odd run)."""
    real = seq < m
    if real.all():
        return Tour.from_sequences(seq[0::2], seq[1::2])
    order = np.flatnonzero(real)
    # Consecutive real nodes (cyclically) must differ in parity: an even gap of dummies.
    gaps = np.diff(np.append(order, order[0] + len(seq)))
    if np.any(gaps % 2 == 0):
        return None
    kept = seq[order]
    side = order % 2
    if side[0] != 0:  # start the cycle on an item
        kept, side = np.roll(kept, -1), np.roll(side, -1)
    return Tour.from_sequences(kept[0::2], kept[1::2])


def two_opt_batch(instances: list[Instance], tours: list[Tour], max_moves: int = 100_000) -> list[tuple[Tour, int]]:
    """:func:`two_opt_tour` (full neighbourhood) for many instances in one vmapped call per bucket.

    Instances are padded to :func:`bucket` sizes with cost-neutral dummy pairs,
    so a batch of mixed sizes compiles once per power of two. Each result is
    the tour with the dummies removed (never worse than its 2-opt on the
    padded instance; should a move ever split the dummy chain oddly, that
    instance is redone on its own).
    """
    from .kernels import two_opt  # first: it switches JAX to 64-bit floats

    import jax
    import jax.numpy as jnp

    if len(instances) != len(tours):
        raise ValueError(f"{len(instances)} instances but {len(tours)} tours")
    out: list[tuple[Tour, int] | None] = [None] * len(instances)
    by_size: dict[int, list[int]] = {}
    for k, inst in enumerate(instances):
        by_size.setdefault(bucket(inst.m), []).append(k)
    run = jax.vmap(lambda c, s: two_opt(c, s, max_moves=max_moves))
    # The padding needs coordinates and the plain closed Euclidean-like case
    # (its dummies rely on the triangle inequality): the rest go one by one.
    plain = {k for k, inst in enumerate(instances)
             if inst.has_coordinates and inst.load_costs is None and inst.closed and not inst.is_directed}
    for k in set(range(len(instances))) - plain:
        out[k] = two_opt_tour(instances[k], tours[k], near=0) if not instances[k].is_directed else (tours[k], 0)
    by_size = {size: [k for k in ks if k in plain] for size, ks in by_size.items()}
    for size, ks in by_size.items():
        if not ks:
            continue
        padded = [_padded(instances[k], tours[k], size) for k in ks]
        seqs, moves = run(jnp.asarray(np.stack([c for c, _ in padded])), jnp.asarray(np.stack([s for _, s in padded])))
        seqs, moves = np.asarray(seqs), np.asarray(moves)
        for j, k in enumerate(ks):
            tour = _unpadded(seqs[j], instances[k].m)
            out[k] = (tour, int(moves[j])) if tour is not None else two_opt_tour(instances[k], tours[k], near=0)
    return out  # type: ignore[return-value]
