"""Cheap tour improvement between exact stages: parity-aware 2-opt in JAX.

On the bipartite tour a 2-opt move is valid only when the two removed edges
start at nodes of opposite sides (see :func:`jra_jax.kernels.two_opt_deltas`).
"""

from __future__ import annotations

import numpy as np

from .instance import Instance
from .kernels import two_opt
from .tour import Tour


def interleave(tour: Tour) -> np.ndarray:
    """``q_I[0], q_P[0], q_I[1], q_P[1], ...``: the tour as one position array."""
    return np.stack([tour.q_I, tour.q_P], 1).ravel()


def two_opt_tour(instance: Instance, tour: Tour, max_moves: int = 100_000) -> tuple[Tour, int]:
    """Best-improvement 2-opt to a local optimum; returns the tour and the move count."""
    if instance.m < 3:  # no two movable edges of opposite parity exist
        return tour, 0
    seq, moves = two_opt(instance.costs, interleave(tour), max_moves=max_moves)
    seq = np.asarray(seq)
    return Tour.from_sequences(seq[0::2], seq[1::2]), int(moves)
