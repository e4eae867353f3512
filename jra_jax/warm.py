"""Warm-up: compile and load, ahead of time, what solves of one kind of instance take.

A process's first solve pays for JIT compilation and the solvers' imports,
and under a short limit it runs over (a fresh process solving n=100 at
0.1 s: 0.13 s); and solves under 2 s never compile the merge's or the final
3-opt's kernel themselves, since the tracing would slow them (up to 0.32 s at
0.1 s; see :data:`jra_jax.solve.COMPILE_FROM_SECONDS`): they merge in numpy
and skip the 3-opt. A robot that replans
under a fixed budget calls :func:`warm_up` once with a representative
instance; later solves of that size and kind hold the budget from the first
one and end with the 3-opt.
"""

from __future__ import annotations

import time

from .errors import InputError
from .instance import Instance
from .stop import MaxRuntime

#: The warm-up's time-limited solves get at least this many seconds, so that
#: they reach the bound and LP-PPR (the route short budgets take) even when
#: the budget is shorter than the first solve's loading.
WARM_UP_MIN_SECONDS = 1.0


def warm_up(instance: Instance, seconds: float = 1.0, **options) -> float:
    """Solve ``instance`` as later solves will, so that they find everything compiled and loaded.

    Parameters
    ----------
    instance : Instance
        A representative instance: the kernels are compiled for its size and
        kind (types, cost matrices, spare placeholders).
    seconds : float
        The budget of the solves to come.
    **options
        ``auto`` options, as the later solves will pass them.

    Returns
    -------
    float
        The warm-up's wall seconds.

    Notes
    -----
    Runs ``merge`` (its kernels without a clock), a time-limited ``auto``
    solve through the bound and LP-PPR (the solvers' imports, the exact
    layer), compiles the merge kernel of ``auto`` under a clock
    (:func:`~jra_jax.merge.prepare`) and the final 3-opt's kernel for the
    size (:func:`~jra_jax.kopt.prepare`), waits for every kernel compiling in
    the background, and solves once more under ``seconds``.
    """
    from . import merge
    from .compiled import wait_all
    from .kopt import prepare
    from .solve import POLISH_K, auto_merge_near, polishes, solve

    try:
        ok = float(seconds) > 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InputError(f"warm_up: seconds must be positive, got {seconds!r}")
    t0 = time.perf_counter()
    solve(instance, "merge")
    solve(instance, stop=MaxRuntime(max(float(seconds), WARM_UP_MIN_SECONDS)), **{"route": "certify", **options})
    merge.prepare(instance, near=auto_merge_near(instance))
    if polishes(instance) and instance.m >= 4:  # (3-opt leaves smaller tours alone)
        prepare(instance.m, POLISH_K, instance.is_directed)
    wait_all()
    solve(instance, stop=MaxRuntime(float(seconds)), **options)
    wait_all()
    return time.perf_counter() - t0
