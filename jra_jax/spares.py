"""Spare placeholders (p > n): which n placeholders a tour fills.

Every heuristic stage of the package works on square instances. With spare
placeholders the solver therefore alternates between two questions:

1. *which* placeholders: a rectangular assignment of the items to the
   placeholders (the carry matching) picks the first n
   (:func:`choose_columns`); afterwards :func:`spare_swaps` replaces a used
   placeholder by an empty one wherever that makes the tour cheaper, with
   every (tour position, spare) move evaluated at once in JAX;
2. *in what order*, with the chosen placeholders fixed: any method on
   :meth:`~jra_jax.instance.Instance.square`.

:func:`jra_jax.solve.solve` repeats the two while the swaps pay, then
certifies on the whole instance, where the exact layer treats every
placeholder as optional (:mod:`jra_jax.exact.model`): only that step sees
every tour, so only it gives a bound.
"""

from __future__ import annotations

from functools import lru_cache, partial

import numpy as np

from .instance import Instance
from .merge import assign
from .stop import NoLimit, StoppingCriterion
from .tour import Tour


def _carry_match(instance: Instance, columns: np.ndarray) -> np.ndarray:
    """``columns`` reordered so that ``out[i]`` receives item i: the cheapest carry matching onto them."""
    carry = instance.arc_costs[0, :instance.n][:, columns]
    return columns[assign(carry, "assignment of items to placeholders of their type")]


def choose_columns(instance: Instance) -> np.ndarray:
    """n placeholder columns for a first tour: the cheapest carry matching of the items onto all placeholders.

    Returns the columns in item order (``columns[i]`` receives item i), a
    valid argument of :meth:`~jra_jax.instance.Instance.square`. Types are
    respected (every type has enough placeholders, checked when the
    instance was built); an InputError says when forbidden arcs leave no
    assignment.
    """
    return _carry_match(instance, instance.user_columns)


def matching_bound(instance: Instance) -> float:
    """A bound for every tour with any n of the p placeholders: two independent assignments.

    A tour's carry arcs match the items to n distinct placeholders (plus the
    fixed goal→start arc), and its empty arcs match every item, the goal
    included, to distinct placeholder columns; the cheapest such matchings,
    each over all placeholders, cost no more than the tour.
    """
    n, K = instance.n, instance.kinds
    A = instance.arc_costs
    carry = A[0, np.arange(n), choose_columns(instance)].sum()
    empty = np.array(A[K - 1])  # empty arcs [item, column] (K = 1: the same edges)
    empty[n, n] = np.inf  # the fixed pair is a carry arc, never an empty one
    heads = assign(empty, "empty-move assignment")
    return float(carry + A[0, n, n] + empty[np.arange(instance.m), heads].sum())


def swap_gains(carry, empty, before, after, used, spare, xp=np):
    """Best (position, spare) exchange: the placeholder at tour position k (between items
    ``before[k]`` and ``after[k]``) replaced by spare column ``spare[s]``.

    Returns the flat index of the best move in the (n, S) table and its
    cost change (negative: the tour gets cheaper). ``xp`` is the array
    module: numpy in :func:`spare_swaps`, ``jax.numpy`` in :func:`swap_gains_kernel`.
    """
    now = carry[before, used] + empty[after, used]
    new = carry[before][:, spare] + empty[after][:, spare]
    delta = new - now[:, None]
    k = xp.argmin(delta)
    return k, delta.ravel()[k]


def swap_gains_kernel(carry, empty, before, after, used, spare):
    """:func:`swap_gains` jitted, for ``jit``/``vmap`` callers (the same move; tested).

    Solves use the numpy form: the kernel compiled for every (n, S) shape,
    and a 0.2 s tray solve of a new size took 0.33-0.72 s.
    """
    return _swap_kernel()(carry, empty, before, after, used, spare)


@lru_cache(maxsize=1)
def _swap_kernel():
    from . import kernels  # noqa: F401  (64-bit floats first)

    import jax
    import jax.numpy as jnp

    return jax.jit(partial(swap_gains, xp=jnp))


def spare_swaps(instance: Instance, tour: Tour, stop: StoppingCriterion | None = None,
                max_moves: int | None = None) -> tuple[Tour, int]:
    """Replace used placeholders by spare ones while that lowers the cost (best move first).

    Keeps the visiting order of the items; a spare may take the place of a
    used placeholder of its own type only (other carry arcs are forbidden,
    so their gain is never negative). Returns the tour and the number of
    moves made. Every move's gain is checked against the recomputed cost.
    """
    stop = stop if stop is not None else NoLimit()
    n, K, mp = instance.n, instance.kinds, instance.mp
    if mp == instance.m:
        return tour, 0
    A = instance.arc_costs  # forbidden arcs are inf: their gains are inf, never chosen
    carry, empty = np.asarray(A[0]), np.asarray(A[K - 1])
    q_I = np.asarray(tour.q_I)
    q_P = np.array(tour.q_P)
    before = q_I[1:]
    after = np.roll(q_I, -1)[1:]
    spare = tour.spare_columns(mp)
    cost = tour.cost(instance)
    moves = 0
    limit = max_moves if max_moves is not None else 4 * n
    while moves < limit and not stop():
        k, gain = swap_gains(carry, empty, before, after, q_P[1:], spare)
        gain = float(gain)
        if gain >= -1e-12 * max(1.0, abs(cost)):
            break
        pos, s = divmod(int(k), len(spare))
        q_P[1 + pos], spare[s] = spare[s], q_P[1 + pos]
        candidate = Tour.from_sequences(q_I, q_P, mp)
        new_cost = candidate.cost(instance)
        if not new_cost < cost:  # a gain of rounding noise only
            break
        tour, cost = candidate, new_cost
        moves += 1
    return tour, moves


def first_tour(instance: Instance, stop: StoppingCriterion | None = None, compile: bool = True) -> Tour:
    """A tour without search: the merge on the placeholders of :func:`choose_columns`, then spare swaps.

    ``stop`` and ``compile`` go to :func:`~jra_jax.merge.initial_tour`: under
    a clock a merge kernel not compiled for the size is not waited for.
    """
    from .merge import initial_tour
    from .tour import lift

    columns = choose_columns(instance)
    tour = lift(initial_tour(instance.square(columns), stop=stop, compile=compile).tour, columns, instance.mp)
    return spare_swaps(instance, tour)[0]


def columns_from_lp(instance: Instance, spare_value: np.ndarray) -> np.ndarray:
    """n placeholder columns the subtour LP uses most: per type, the ones with the smallest slack s_v.

    ``spare_value`` is the LP's s_v for each column of :attr:`~jra_jax.instance.Instance.user_columns`
    (1: the LP leaves v empty). On trays the LP is nearly integral while
    the carry matching of :func:`choose_columns` ignores the empty moves;
    tray n=200, 12x20 slots: 7 % above the bound from the carry matching.
    Returns the columns in item order, matched to the items by the carry
    costs (a valid argument of :meth:`~jra_jax.instance.Instance.square`).
    """
    n = instance.n
    cols = instance.user_columns
    if instance.item_types is None:
        keep = cols[np.argsort(spare_value, kind="stable")[:n]]
    else:
        ptypes = np.asarray(instance.placeholder_types)[instance.column_placeholder[cols]]
        itypes = np.asarray(instance.item_types)
        keep = []
        for t in np.unique(itypes):
            of_t = np.flatnonzero(ptypes == t)
            keep.append(cols[of_t[np.argsort(spare_value[of_t], kind="stable")[:int((itypes == t).sum())]]])
        keep = np.concatenate(keep)
    return _carry_match(instance, keep)
