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
from typing import NamedTuple

import numpy as np

from .compiled import compiled, is_compiled, when_ready
from .errors import InputError
from .instance import Instance
from .moves import interleave
from .tour import Tour

# The kernels live in jra_jax.kopt_kernels (JAX): this module is what a solve
# imports to ask whether the final 3-opt is compiled, and it must not import JAX.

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


def interleaved(tour: Tour) -> np.ndarray:
    """The tour as node ids ``q_I[0], m + q_P[0], q_I[1], ...`` (:func:`~jra_jax.moves.interleave` with ids)."""
    seq = interleave(tour)
    return seq + tour.m * (np.arange(len(seq)) % 2)


def from_interleaved(s: np.ndarray, places: int | None = None) -> Tour:
    """Inverse of :func:`interleaved` (any rotation or direction)."""
    s = np.asarray(s)
    m = len(s) // 2
    return Tour.from_sequences(s[0::2], s[1::2] - m, places)


#: Kicks per compiled call of :func:`iterated`, and descent steps per call of
#: :func:`local_optimum`; the stop criterion is asked between calls
#: (n=300: about 20 ms and 5 ms per call).
KICKS_PER_CALL = 16
STEPS_PER_CALL = 64


class _Shape(NamedTuple):
    """An argument's shape and dtype: what :func:`jra_jax.compiled.key` reads, without JAX."""

    shape: tuple
    dtype: np.dtype


def descent_key(m: int, k: int, directed: bool = False) -> tuple[tuple, dict]:
    """The shapes and static arguments of :func:`~jra_jax.kopt_kernels.local_optimum` for tours of m pairs
    and k candidates: arc matrices (m, m) float64, candidates (2m, min(k, m)) (as
    :func:`~jra_jax.kopt_kernels.candidate_lists` gives them) and the tour (2m,) int64, don't-look bits
    (2m,) bool. ``directed``: for directed instances (``Instance.is_directed``), whose reversed stretches
    change the cost; a symmetric instance's kernel skips that part."""
    k = min(int(k), m)
    f, i, b = np.dtype(np.float64), np.dtype(np.int64), np.dtype(np.bool_)
    shapes = (_Shape((m, m), f), _Shape((m, m), f), _Shape((2 * m, k), i), _Shape((2 * m,), i), _Shape((2 * m,), b))
    return shapes, {"goal": m - 1, "start": 2 * m - 1, "max_steps": STEPS_PER_CALL, "directed": bool(directed)}


def prepare(m: int, k: int = K_CANDIDATES, directed: bool = False):
    """Start compiling :func:`three_opt`'s descent for tours of m pairs and k candidates (of a directed
    instance, or a symmetric one), in the background; returns the future (``prepare(m).result()`` waits
    for it)."""
    from .kopt_kernels import descent_shapes, local_optimum

    return compiled("local", local_optimum, *descent_shapes(m, k, directed))


_ASKED: dict[tuple[int, int, bool], int] = {}
_ASKED_LOCK = threading.Lock()


def ready_for(m: int, k: int = K_CANDIDATES, start: bool = True, directed: bool = False) -> bool:
    """Whether the descent is compiled for (m, k); if not, and ``start``, :func:`prepare` it from the second
    time a solve asks for this size (a loop replanning one task, a batch). A one-shot solve never compiles it:
    the compilation (0.5-3.5 s of a core) would slow the solve more than the 3-opt gains. ``start=False``
    only counts the request."""
    if compiled_for(m, k, directed):
        return True
    key = (m, k, bool(directed))
    with _ASKED_LOCK:
        _ASKED[key] = asked = _ASKED.get(key, 0) + 1
    if asked >= 2 and start:
        prepare(m, k, directed)
    return False


def prepare_if_asked(m: int, k: int = K_CANDIDATES, directed: bool = False) -> None:
    """Compile the descent for (m, k) and wait for it, if a solve asked for it and it is not compiled yet.

    For callers between solves (a batch worker), where the wait slows no
    solve: the next instance of the size then ends with the final 3-opt,
    which solves under 2 s never compile themselves (:func:`ready_for`).
    """
    with _ASKED_LOCK:
        asked = _ASKED.get((m, k, bool(directed)), 0)
    if asked and not compiled_for(m, k, directed):
        prepare(m, k, directed).result()


def compiled_for(m: int, k: int = K_CANDIDATES, directed: bool = False) -> bool:
    """Whether :func:`three_opt`'s descent is compiled, in this process, for tours of m pairs and k candidates
    (of a directed instance, or a symmetric one)."""
    return is_compiled("local", *descent_key(m, k, directed))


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
    from .kopt_kernels import candidate_lists, iterated  # first: JAX in 64-bit floats

    import jax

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
    directed = instance.is_directed
    descend = prepare(instance.m, int(cand.shape[1]), directed)  # the argument types of descent_key
    kick = compiled("kicks", iterated, (Lj, Ej, cand, s, key),
                     {"goal": goal, "start": start, "kicks": KICKS_PER_CALL, "directed": directed}) if ils else None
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


def __getattr__(name: str):
    """The kernels (:mod:`jra_jax.kopt_kernels`) by their old names here, imported on first use."""
    if name.startswith("__"):  # the import machinery asks for __path__ & co.: no reason to load JAX
        raise AttributeError(f"module 'jra_jax.kopt' has no attribute {name!r}")
    from . import kopt_kernels

    try:
        return getattr(kopt_kernels, name)
    except AttributeError:
        raise AttributeError(f"module 'jra_jax.kopt' has no attribute {name!r}") from None
