"""Worker processes pinned to one thread per library.

Shared by ``jra batch`` (one instance per worker) and LP-PPR (one grid cell
per worker). Workers are spawned, not forked: JAX and OR-Tools start thread
pools in the parent, and a fresh interpreter reads the pinned environment
before either library starts its own.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Callable

#: One thread per library in every worker, so ``workers`` processes use ``workers`` cores.
PINNED_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"}


def _start(initializer: Callable[..., Any] | None, initargs: tuple) -> None:
    os.environ.update(PINNED_ENV)
    if initializer is not None:
        initializer(*initargs)


def spawn_pool(workers: int, initializer: Callable[..., Any] | None = None,
               initargs: tuple = ()) -> ProcessPoolExecutor:
    """A ``ProcessPoolExecutor`` of ``workers`` spawned, thread-pinned processes.

    ``initializer(*initargs)`` runs once in each worker after the pinning.
    """
    import multiprocessing as mp

    # The spawned interpreter inherits os.environ at start-up, before the
    # initializer runs: set it around the pool's creation, then restore it.
    saved = {k: os.environ.get(k) for k in PINNED_ENV}
    os.environ.update(PINNED_ENV)
    try:
        return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                   initializer=_start, initargs=(initializer, initargs))
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
