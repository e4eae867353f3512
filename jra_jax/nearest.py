"""k-nearest candidate sets in numpy: each node's k cheapest pairs or neighbours.

``argpartition`` block by block, about 18 times faster than ``lax.top_k``
on CPU (:func:`jra_jax.kernels.neighbour_lists` and
:func:`~jra_jax.kernels.nearest_candidates` are the jitted forms, and the
tests' reference). A module of its own so that stages which only need
candidate sets do not import JAX.
"""

from __future__ import annotations

import numpy as np


def nearest_pairs(costs, k: int):
    """(K, m, mp) bool: pair (i, j) is among the k cheapest of item i's row or of column j, per kind of
    ``costs`` (K, m, mp) or (m, mp); the rule of :func:`~jra_jax.kernels.nearest_candidates`.

    Forbidden pairs (``inf``) never qualify, even where a row has fewer than
    k allowed ones. Computed with numpy's ``argpartition`` block by block
    (:func:`k_smallest`) rather than the jitted kernel: ``lax.top_k`` on CPU
    took 10.0 s for one 5001 × 5001 matrix, argpartition 0.56 s, with the
    same result.
    """
    costs = np.asarray(costs)
    if costs.ndim == 2:
        costs = costs[None]
    K, m, mp = costs.shape
    mask = np.zeros((K, m, mp), bool)
    for kind, c in enumerate(costs):
        rows = k_smallest(c, min(int(k), mp), ordered=False)
        mask[kind, np.arange(m)[:, None], rows] = True
        cols = k_smallest(c.T, min(int(k), m), ordered=False)
        mask[kind, cols, np.arange(mp)[:, None]] = True
    return mask & np.isfinite(costs)


def nearest_lists(costs, k: int):
    """numpy (2m, k) node ids, as :func:`~jra_jax.kernels.neighbour_lists` (items first, each list cheapest first).

    The form the local searches take outside ``jit``; argpartition is about
    18 times faster than ``lax.top_k`` on CPU at this size (see
    :func:`nearest_pairs`). Ties may be broken differently.
    """
    costs = np.asarray(costs)
    m = costs.shape[0]
    k = min(int(k), m)
    return np.concatenate([k_smallest(costs, k) + m, k_smallest(costs.T, k)])


#: k_smallest works on row blocks of about this many entries.
_BLOCK = 1 << 22


def k_smallest(a, k: int, ordered: bool = True):
    """(r, min(k, c)) int64: the column indices of the k smallest entries of each row of ``a`` (r, c),
    cheapest first when ``ordered``; ``inf`` entries come last. Row blocks bound the scratch memory.
    """
    r, c = a.shape
    k = min(int(k), c)
    out = np.empty((r, k), np.int64)
    step = max(1, _BLOCK // max(1, c))
    for r0 in range(0, r, step):
        blk = np.ascontiguousarray(a[r0:r0 + step])
        idx = np.argpartition(blk, k - 1, axis=1)[:, :k] if k < c else np.broadcast_to(np.arange(c), blk.shape)
        if ordered:
            idx = np.take_along_axis(idx, np.argsort(np.take_along_axis(blk, idx, 1), axis=1, kind="stable"), 1)
        out[r0:r0 + step] = idx
    return out
