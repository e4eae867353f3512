"""Cheap tour improvement between exact stages: parity-aware 2-opt in JAX.

On the bipartite tour a 2-opt move is valid only when the two removed edges
start at nodes of opposite sides (see :func:`jra_jax.kernels.two_opt_deltas`).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .instance import Instance
from .kernels import neighbour_lists, two_opt, two_opt_near
from .tour import Tour


def interleave(tour: Tour) -> np.ndarray:
    """``q_I[0], q_P[0], q_I[1], q_P[1], ...``: the tour as one position array."""
    return np.stack([tour.q_I, tour.q_P], 1).ravel()


#: Above this many pairs 2-opt looks only at moves that add an edge to one of
#: a node's NEAR_K nearest (n=2000: the full (2m)² evaluation per move took 40 s).
NEAR_ABOVE = 500
NEAR_K = 16


def two_opt_tour(instance: Instance, tour: Tour, max_moves: int = 100_000,
                 near: int | None = None) -> tuple[Tour, int]:
    """Best-improvement 2-opt to a local optimum; returns the tour and the move count.

    ``near`` = K restricts the moves to those adding an edge between a node
    and one of its K nearest of the other side; by default it is used above
    :data:`NEAR_ABOVE` pairs. ``near=0`` forces the full neighbourhood.
    """
    if instance.m < 3:  # no two movable edges of opposite parity exist
        return tour, 0
    if near is None and instance.m > NEAR_ABOVE:
        near = NEAR_K
    costs = instance.costs
    if near:
        nbr = neighbour_lists(jnp.asarray(costs), int(near))
        seq, moves = two_opt_near(costs, interleave(tour), nbr, max_moves=max_moves)
    else:
        seq, moves = two_opt(costs, interleave(tour), max_moves=max_moves)
    seq = np.asarray(seq)
    return Tour.from_sequences(seq[0::2], seq[1::2]), int(moves)
