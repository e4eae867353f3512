"""Kernels compiled in a background thread, so that a solve can give up at its deadline instead of waiting.

Tracing and compiling a kernel takes 0.5-1 s with a warm persistent cache
and 2-3.5 s without (kopt's descent); even loading a cached 2-opt kernel
took 0.07-0.1 s at n=100, past a 0.2 s limit. :func:`compiled` starts the
compilation for given argument shapes once per process (one worker
thread), :func:`when_ready` waits for it while a stop criterion allows.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from concurrent.futures import TimeoutError as FutureTimeout

#: Compiled kernels kept per process (a batch over many sizes would otherwise
#: keep every size's executables); the oldest finished ones go first.
MAX_COMPILED = 24
_COMPILED: dict = {}
_COMPILER: ThreadPoolExecutor | None = None
_LOCK = threading.Lock()


def key(name: str, args: tuple, static: dict) -> tuple:
    """The cache key of ``name`` for the shapes and dtypes of ``args`` and the ``static`` arguments."""
    return name, tuple((tuple(a.shape), str(a.dtype)) for a in args), tuple(sorted(static.items()))


def compiled(name: str, fn, args: tuple, static: dict) -> Future:
    """A future of the jitted ``fn`` lowered and compiled for ``args`` (arrays or shape structs) and
    ``static``, one per key, built in the compiler thread."""
    global _COMPILER
    k = key(name, args, static)
    with _LOCK:
        fut = _COMPILED.get(k)
        if fut is None:
            if _COMPILER is None:
                _COMPILER = ThreadPoolExecutor(max_workers=1, thread_name_prefix="jra-compile")
            fut = _COMPILER.submit(lambda: fn.lower(*args, **static).compile())
            _COMPILED[k] = fut
            for old in [c for c, f in _COMPILED.items() if f.done()][:max(0, len(_COMPILED) - MAX_COMPILED)]:
                del _COMPILED[old]  # dicts keep insertion order: these are the oldest
    return fut


def is_compiled(name: str, args: tuple, static: dict) -> bool:
    """Whether :func:`compiled` has finished, without error, for this key."""
    with _LOCK:
        fut = _COMPILED.get(key(name, args, static))
    return fut is not None and fut.done() and fut.exception() is None


def wait_all() -> None:
    """Wait for every compilation started so far (errors are raised by :func:`when_ready`, not here)."""
    with _LOCK:
        pending = list(_COMPILED.values())
    for fut in pending:
        try:
            fut.result()
        except Exception:  # noqa: BLE001 - the solve that asked for the kernel reports it
            pass


def finished(fut: Future, stop: Callable[[], bool] | None, poll: float = 0.005) -> bool:
    """Wait for ``fut`` while ``stop`` allows (no ``stop``: wait); whether it finished.

    Asks ``stop`` every ``poll`` seconds; an exception of ``fut`` is raised here.
    """
    while True:
        try:
            fut.result(timeout=poll if stop is not None else None)
            return True
        except FutureTimeout:
            if stop():
                return False


def when_ready(fut: Future, stop: Callable[[], bool] | None):
    """The compiled kernel, or None if ``stop`` fires first (no ``stop``: wait)."""
    return fut.result() if finished(fut, stop) else None
