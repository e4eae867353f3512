"""Large-α (paper 2.6): the whole instance on the exact layer, near the current tour.

The Large-α row Σ_{(i,j) ∈ L_s} x_ij ≥ ⌈2m(1-α)⌉ (paper eq. 5) keeps all but
a fraction α of the current tour's edges: it is local branching (Fischetti &
Lodi 2003) around the tour, so the search covers every exchange of up to
2mα edges at once. New edges are restricted to a candidate set, the k
nearest of the other side seen from either end plus the tour's own edges,
which keeps the model small; the result is optimal *within that
neighbourhood*, not for the instance.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .instance import Instance
from .nearest import nearest_pairs
from .ppr import PPRResult, ppr
from .tour import Tour


def candidate_edges(instance: Instance, k: int) -> np.ndarray:
    """(K, m, m) bool: the k-nearest candidate set per kind (see :func:`jra_jax.nearest.nearest_pairs`).

    "Nearest" is by cost, not by position, so it holds for instances given
    by matrices and for asymmetric costs.
    """
    if k < 1:
        raise InputError(f"k (candidate neighbours) must be at least 1, got {k}")
    return nearest_pairs(instance.arc_costs, int(k))


def large_alpha(instance: Instance, tour: Tour, alpha: float | None, *, k: int = 10,
                candidates: np.ndarray | None = None, time_limit: float | None = None,
                backend: str = "mip", threads: int = 1, cuts: np.ndarray | None = None) -> PPRResult:
    """Improve ``tour`` by the best tour sharing at least ⌈2m(1-α)⌉ of its edges.

    Parameters
    ----------
    alpha : float or None
        Fraction of the tour's 2m edges that may change (the paper: 0.015,
        0.05, 0.15); ``None`` drops the row (the whole candidate graph).
    k : int
        Candidate neighbours per node when ``candidates`` is not given;
        ``k >= m`` allows every edge.
    candidates : (K, m, m) bool array, optional
        An explicit candidate set, e.g. the pairs that survive reduced-cost
        fixing (:meth:`jra_jax.bounds.LowerBound.surviving_edges`); with it
        the neighbourhood holds every tour cheaper than ``tour``.
    cuts : (s, 2m) bool array, optional
        Subtour sets from the LP bound, to seed the exact layer's LP.
    time_limit : float, optional
        Seconds for the exact layer; on a time-out the best tour found (never
        worse than ``tour``) comes back with status ``feasible``.
    """
    m = instance.m
    if candidates is None and k < m:
        candidates = candidate_edges(instance, k)
    return ppr(instance, tour, np.arange(2 * m), time_limit=time_limit, alpha=alpha,
               candidates=candidates, backend=backend, threads=threads, cuts=cuts)
