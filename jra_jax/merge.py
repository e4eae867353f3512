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

from .errors import InputError, NoTourFound
from .instance import Instance
from .options import MERGE_NEAR_ABOVE_PAIRS, MERGE_NEAR_K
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


#: Under a stop criterion, a size whose merge kernel is not compiled yet is
#: merged by :func:`greedy_merge_numpy` (the same exchanges) while the kernel
#: compiles in the background, up to this many pairs; above, the kernel is
#: waited for (numpy's loop grows with the number of cycles times E). After
#: ``warm_up`` at n=100, first solves of n=97 / 103 / 111 at 0.1 s took
#: 0.557 / 0.475 / 0.693 s, nearly all of it compiling the merge.
NUMPY_MERGE_UP_TO_PAIRS = 1000


#: From this many pairs, with ``threads`` > 1, the merge's assignments that
#: do not wait for each other run side by side (scipy's assignment solver
#: releases the GIL): the two-matching bound's beside the two-way assignment
#: and the greedy merge, and a directed instance's empty assignment beside
#: its carry assignment. Generated n=5000: three assignments of 6.7 s each
#: took 20.2 of the merge's 23.9 s.
PARALLEL_ASSIGN_FROM_PAIRS = 1000


def _side_by_side(threads: int, m: int, fn, *args):
    """``fn(*args)`` in a thread when ``threads`` > 1 and the instance is large, else a call when asked.

    Returns a function giving the result (re-raising what ``fn`` raised)."""
    if threads > 1 and m >= PARALLEL_ASSIGN_FROM_PAIRS:
        from concurrent.futures import ThreadPoolExecutor

        pool = ThreadPoolExecutor(1, thread_name_prefix="jra-assign")
        future = pool.submit(fn, *args)
        pool.shutdown(wait=False)  # the thread ends with its one task
        return future.result
    return lambda: fn(*args)


def initial_tour(instance: Instance, near: int | None = None, stop=None, compile: bool = True,
                 threads: int = 1) -> MergeResult:
    """Two-way assignment followed by greedy cycle merging (paper Algorithm 1).

    Directed instances (typed or asymmetric, K = 2) take
    :func:`directed_initial_tour`; the rest of this docstring is the
    symmetric case.

    ``near`` = K restricts each merge step to pairs of an edge and one of its
    K nearest edges (by item position), with a full-evaluation fallback; by
    default it is used only above :data:`~jra_jax.options.MERGE_NEAR_ABOVE_PAIRS` pairs, where the (E, E)
    evaluation per merge dominates (n=1000: 19 s). ``near=0`` forces the exact greedy.
    ``threads`` > 1 lets independent assignments run side by side
    (:data:`PARALLEL_ASSIGN_FROM_PAIRS`).
    With ``stop`` (a stopping criterion: the solve has a clock) a kernel not
    compiled yet is not waited for: :func:`greedy_merge_numpy` merges
    (:data:`NUMPY_MERGE_UP_TO_PAIRS`), the same tour, and the kernel is
    compiled in the background if ``compile`` (a short solve passes False:
    the tracing would slow it; :func:`prepare` compiles ahead).
    """
    if instance.is_directed:
        return directed_initial_tour(instance, threads)
    m = instance.m
    costs = instance.costs
    matching = _side_by_side(threads, m, linear_sum_assignment, costs)  # for the two-matching bound
    forward, label, name, kernel, args = _merge_inputs(instance, near)
    n_cycles = len(np.unique(label))
    if stop is not None and m <= NUMPY_MERGE_UP_TO_PAIRS:
        from .compiled import compiled, is_compiled

        if is_compiled(name, args, {}):
            ei2, ep2, log, k = compiled(name, kernel(), args, {}).result()(*args)
        else:
            ei2, ep2, log, k = greedy_merge_numpy(*args)
            if compile:
                # Started after the numpy merge: its tracing holds the interpreter,
                # and the numpy loop took 65 ms instead of 5 ms beside it (n=116).
                compiled(name, kernel(), args, {})
    else:
        fn = kernel()  # imports the kernels, which switch JAX to 64-bit floats before any array exists
        import jax.numpy as jnp

        ei2, ep2, log, k = fn(*(jnp.asarray(a) for a in args))
    log = np.asarray(log)[: int(k)]
    n_clc = np.unique(np.concatenate([log[:, [0, 2]].ravel(), log[:, [1, 3]].ravel() + m]))
    tour = Tour.from_edges(m, np.stack([np.asarray(ei2), np.asarray(ep2)], 1))
    rows, cols = matching()
    bound = float(costs[np.arange(m), forward].sum() + costs[rows, cols].sum())
    return MergeResult(tour=tour, n_clc=n_clc.astype(np.int64), n_cycles=n_cycles, lower_bound=bound)


def _merge_inputs(instance: Instance, near: int | None):
    """The forward assignment, cycle labels, and the merge kernel's name, a function returning it, and its arguments."""
    m = instance.m
    forward, backward = two_way_assignment(instance.costs)
    ei = np.concatenate([np.arange(m), backward])
    ep = np.concatenate([forward, np.arange(m)])
    label = label_cycles(ei, ep, m)
    movable = np.ones(2 * m, dtype=bool)
    movable[m - 1] = False  # forward edge of the goal: the fixed pair
    if near is None and m > MERGE_NEAR_ABOVE_PAIRS:
        near = MERGE_NEAR_K
    args = (np.asarray(instance.costs, np.float64), ei, ep, label, movable)
    if near:
        args += (np.asarray(near_slots(instance, ei, ep, int(near)), np.int64),)
    name = "greedy_merge_near" if near else "greedy_merge"

    def kernel():  # the jitted function, imported (with JAX) only when it runs or compiles
        from . import kernels

        return getattr(kernels, name)

    return forward, label, name, kernel, args


def prepare(instance: Instance, near: int | None = None):
    """Start compiling the merge kernel that :func:`initial_tour` under a clock uses for ``instance``'s size.

    Returns its future, or None where a clocked merge calls the kernel
    directly (directed instances, more than :data:`NUMPY_MERGE_UP_TO_PAIRS` pairs).
    """
    from .compiled import compiled

    if instance.is_directed or instance.m > NUMPY_MERGE_UP_TO_PAIRS:
        return None
    *_, name, kernel, args = _merge_inputs(instance, near)
    return compiled(name, kernel(), args, {})


def greedy_merge_numpy(costs: np.ndarray, ei: np.ndarray, ep: np.ndarray, label: np.ndarray,
                       movable: np.ndarray, near: np.ndarray | None = None):
    """:func:`~jra_jax.kernels.greedy_merge` (or ``_near`` with ``near``) in numpy: the same exchanges.

    Each step takes the first cheapest exchange in the same flat order as the
    kernels, so the merged cycle and the log are theirs. For a solve whose
    clock runs while the kernel compiles.
    """
    costs = np.asarray(costs)
    ei, ep, lab = np.array(ei), np.array(ep), np.array(label)
    movable = np.asarray(movable)
    E = len(ei)
    log = np.full((E // 2, 4), -1, dtype=ei.dtype)
    k = 0

    def full(own):
        cross = costs[ei[:, None], ep[None, :]]
        delta = cross + cross.T - own[:, None] - own[None, :]
        allowed = (lab[:, None] != lab[None, :]) & movable[:, None] & movable[None, :]
        flat = int(np.argmin(np.where(allowed, delta, np.inf)))
        return flat // E, flat % E

    while (lab != lab[0]).any():
        own = costs[ei, ep]
        if near is None:
            a, b = full(own)
        else:
            d = costs[ei[:, None], ep[near]] + costs[ei[near], ep[:, None]] - own[:, None] - own[near]
            d = np.where((lab[:, None] != lab[near]) & movable[:, None] & movable[near], d, np.inf)
            a, j = divmod(int(np.argmin(d)), near.shape[1])
            a, b = (a, int(near[a, j])) if np.isfinite(d[a, j]) else full(own)
        log[k] = (ei[a], ep[a], ei[b], ep[b])
        ep[a], ep[b] = ep[b], ep[a]
        lab = np.where(lab == lab[b], lab[a], lab)
        k += 1
    return ei, ep, log, k


def near_slots(instance: Instance, ei: np.ndarray, ep: np.ndarray, k: int) -> np.ndarray:
    """(E, k) for each edge slot a, other slots nearby: by item position, or by cost without coordinates.

    With coordinates the neighbours are the slots whose items lie nearest to
    slot a's item. Given by matrices only, they are the slots of the items
    cheapest to reach from slot a's placeholder (no geometry, no symmetry used).
    """
    E = len(ei)
    k = min(k, E - 1)
    if instance.has_coordinates:
        from scipy.spatial import cKDTree

        xy = instance.item_xy[ei]
        _, nbr = cKDTree(xy).query(xy, k=k + 1)
        return nbr[:, 1:]
    slots_of = np.argsort(ei, kind="stable").reshape(-1, 2)  # every item holds two slots
    per = max(1, (k + 1) // 2 + 1)
    near_items = np.argsort(instance.costs[:, ep], axis=0)[:per].T  # (E, per) cheapest items of each slot's placeholder
    cand = slots_of[near_items].reshape(E, -1)
    out = np.empty((E, k), np.int64)
    for a in range(E):
        row = cand[a][cand[a] != a]
        row = np.concatenate([row, np.setdiff1d(np.arange(E), np.append(row, a))[: max(0, k - len(row))]])
        out[a] = row[:k]
    return out


#: Stand-in for forbidden arcs in the assignments: scipy refuses rows of inf only.
_BIG = 1e15


def assign(cost: np.ndarray, what: str) -> np.ndarray:
    """``linear_sum_assignment`` with forbidden (inf) entries, or InputError when no assignment avoids them."""
    finite = np.isfinite(cost)
    rows, cols = linear_sum_assignment(np.where(finite, cost, _BIG))
    if not finite[rows, cols].all():
        raise InputError(f"no {what} avoids the forbidden arcs (types or null costs): the instance has no tour")
    out = np.empty(len(rows), np.int64)
    out[rows] = cols
    return out


def directed_initial_tour(instance: Instance, threads: int = 1) -> MergeResult:
    """Algorithm 1 on directed instances: carry and empty assignments, then greedy patching.

    The carry assignment (``load`` on compatible pairs, the fixed pair
    forced) fixes which placeholder each item goes to; the empty assignment
    (``empty``) then sends every placeholder to the next item. Their union is
    a set of directed cycles, a permutation σ on the items: item i is carried
    to ``forward[i]``, then the arm moves to item σ(i). Two moves join two
    cycles, each by swapping σ(a) and σ(b) of items a, b on different cycles:

    * exchanging the heads of their empty arcs (always type-safe), cost
      change ``E[f(a), σ(b)] + E[f(b), σ(a)] − E[f(a), σ(a)] − E[f(b), σ(b)]``;
    * exchanging their placeholders (only for items of one type),
      ``L[a, f(b)] + L[b, f(a)] − L[a, f(a)] − L[b, f(b)]``.

    Segment reversal, the third option of the symmetric merge, would turn
    carry arcs into empty ones and is not used. Each step takes the cheapest
    joining move over all pairs (the paper's greedy). The bound is the sum of
    the two assignments: every tour is one carry and one empty assignment.
    """
    m, n = instance.m, instance.n
    L, E = instance.load, instance.empty  # L[i, j] item→placeholder, E[j, i] placeholder→item
    empty_assignment = _side_by_side(threads, m, assign, E, "empty-move assignment")
    forward = assign(L, "assignment of items to placeholders of their type")
    if forward[n] != n:  # the fixed pair is the goal's only finite carry arc
        raise InputError("bug: the carry assignment does not hold the fixed goal→start pair")
    backward = empty_assignment()  # backward[j]: item after placeholder j
    bound = float(L[np.arange(m), forward].sum() + E[np.arange(m), backward].sum())
    sigma = backward[forward]
    label = _cycle_labels(sigma)
    n_cycles = int(label.max()) + 1
    touched: list[np.ndarray] = []
    same = instance.compatible[:, forward]  # same[a, b]: item a may take b's placeholder
    movable = np.ones(m, bool)
    movable[n] = False  # the goal's carry arc is the fixed pair
    # Placeholder swaps keep to one type, so `same` (and where carry swaps are
    # allowed) never changes. A step changes σ, and f on a carry swap, at a
    # and b only: the (m, m) change matrices are updated in their rows and
    # columns a, b, the same values as recomputed whole (n=200 carry-cost:
    # 0.17-0.23 s → see docs/history.md).
    carry_ok = same & same.T & movable[:, None] & movable[None, :]
    idx = np.arange(m)
    own_e, own_l = E[forward, sigma], L[idx, forward]
    d_empty = E[forward[:, None], sigma[None, :]] + E[forward[None, :], sigma[:, None]] \
        - own_e[:, None] - own_e[None, :]
    d_carry = np.where(carry_ok, L[idx[:, None], forward[None, :]] + L[idx[None, :], forward[:, None]]
                       - own_l[:, None] - own_l[None, :], np.inf)
    delta = np.where(label[:, None] == label[None, :], np.inf, np.minimum(d_empty, d_carry))
    for _ in range(n_cycles - 1):
        a, b = np.unravel_index(int(np.argmin(delta)), delta.shape)
        if not np.isfinite(delta[a, b]):
            raise NoTourFound("no exchange joins the cycles without a forbidden arc: the instance may have no tour")
        touched.append(np.array([a, b, sigma[a], sigma[b], m + forward[a], m + forward[b]]))
        if d_carry[a, b] < d_empty[a, b]:
            forward[a], forward[b] = forward[b], forward[a]
        sigma[a], sigma[b] = sigma[b], sigma[a]
        joined = label == label[b]
        delta[np.ix_(joined, label == label[a])] = np.inf  # the two cycles are one now
        delta[np.ix_(label == label[a], joined)] = np.inf
        label[joined] = label[a]
        for x in (a, b):
            own_e[x], own_l[x] = E[forward[x], sigma[x]], L[x, forward[x]]
        for x in (a, b):
            # Row x and column x, each summed in the order of the whole-matrix expression.
            d_empty[x, :] = E[forward[x], sigma] + E[forward, sigma[x]] - own_e[x] - own_e
            d_empty[:, x] = E[forward, sigma[x]] + E[forward[x], sigma] - own_e - own_e[x]
            d_carry[x, :] = np.where(carry_ok[x, :], L[x, forward] + L[idx, forward[x]] - own_l[x] - own_l, np.inf)
            d_carry[:, x] = np.where(carry_ok[:, x], L[idx, forward[x]] + L[x, forward] - own_l - own_l[x], np.inf)
        for x in (a, b):
            other = label != label[x]
            delta[x, :] = np.where(other, np.minimum(d_empty[x, :], d_carry[x, :]), np.inf)
            delta[:, x] = np.where(other, np.minimum(d_empty[:, x], d_carry[:, x]), np.inf)
    q_I = np.empty(m, np.int64)
    q_I[0] = n
    for k in range(1, m):
        q_I[k] = sigma[q_I[k - 1]]
    tour = Tour.from_sequences(q_I, forward[q_I])
    n_clc = np.unique(np.concatenate(touched)) if touched else np.zeros(0, np.int64)
    return MergeResult(tour=tour, n_clc=n_clc.astype(np.int64), n_cycles=n_cycles, lower_bound=bound)


def _cycle_labels(sigma: np.ndarray) -> np.ndarray:
    """Cycle index of every element of the permutation ``sigma``."""
    label = -np.ones(len(sigma), np.int64)
    c = 0
    for v in range(len(sigma)):
        if label[v] >= 0:
            continue
        while label[v] < 0:
            label[v] = c
            v = sigma[v]
        c += 1
    return label
