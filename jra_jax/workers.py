"""Worker processes pinned to one thread per library, and a pool that outlives a dead worker.

Shared by ``jra batch`` (one instance per worker) and LP-PPR (one grid cell
per worker). Workers are spawned, not forked: JAX and OR-Tools start thread
pools in the parent, and a fresh interpreter reads the pinned environment
before either library starts its own.

:class:`ResilientPool` is what ``jra batch`` uses: each worker runs one job
at a time, and when one dies (killed by the out-of-memory killer, a crash in
a native library) its job comes back as a :class:`WorkerDied` and a fresh
worker takes its place, where ``concurrent.futures`` would break the whole
pool (``BrokenProcessPool``).
"""

from __future__ import annotations

import os
import signal
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator

#: One thread per library in every worker, so ``workers`` processes use ``workers`` cores.
#: XLA's flags are not enough for JAX's own kernels: its CPU client sizes its
#: thread pool from the process's CPU affinity, so each worker is also kept on
#: a core of its own (:func:`pin_to_core`).
PINNED_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"}


def usable_cores() -> list[int]:
    """The CPUs this process may run on (empty where the platform cannot say)."""
    try:
        return sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return []


def pin_to_core(core: int | None) -> None:
    """Keep this process on one CPU, ``None``: leave it as it is.

    Called first thing in a worker, before JAX starts its CPU client. With
    the pinned environment alone, a 3-opt kernel at n=300 still used 1.5-1.6
    cores (CPU time over wall time), and two workers side by side ran it at
    1.66-1.88 ms per kick against 1.15-1.27 ms with one core each.
    """
    if core is None:
        return
    try:
        os.sched_setaffinity(0, {int(core)})
    except (AttributeError, OSError, ValueError):
        pass  # not Linux, or the core went away: run unpinned


def _start(initializer: Callable[..., Any] | None, initargs: tuple, counter=None) -> None:
    os.environ.update(PINNED_ENV)
    if counter is not None:
        with counter.get_lock():
            slot, counter.value = counter.value, counter.value + 1
        cores = usable_cores()
        pin_to_core(cores[slot % len(cores)] if cores else None)
    if initializer is not None:
        initializer(*initargs)


class _PinnedEnv:
    """The spawned interpreter inherits os.environ at start-up: set it around process creation, then restore."""

    def __enter__(self) -> None:
        self.saved = {k: os.environ.get(k) for k in PINNED_ENV}
        os.environ.update(PINNED_ENV)

    def __exit__(self, *exc) -> None:
        for k, v in self.saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def spawn_pool(workers: int, initializer: Callable[..., Any] | None = None,
               initargs: tuple = ()) -> ProcessPoolExecutor:
    """A ``ProcessPoolExecutor`` of ``workers`` spawned, thread-pinned processes.

    ``initializer(*initargs)`` runs once in each worker after the pinning.
    Up to as many workers as there are cores each get a core of their own.
    """
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    counter = ctx.Value("i", 0) if 0 < workers <= len(usable_cores()) else None
    with _PinnedEnv():
        return ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                   initializer=_start, initargs=(initializer, initargs, counter))


@dataclass(frozen=True)
class WorkerDied:
    """The job's worker process ended before answering; ``why`` names the signal or exit code."""

    why: str


def describe_exit(exitcode: int | None) -> str:
    """``"worker died (SIGKILL); out of memory?"`` and the like, from a process's exit code."""
    if exitcode is None:
        return "worker died"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        hint = "; out of memory?" if -exitcode == signal.SIGKILL else ""
        return f"worker died ({name}){hint}"
    return f"worker exited with status {exitcode}"


def set_memory_limit(max_bytes: int | None) -> None:
    """Cap this process's address space, so that running out raises MemoryError here, not on the machine."""
    if not max_bytes:
        return
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = int(max_bytes) if hard == resource.RLIM_INFINITY else min(int(max_bytes), hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))


def _serve(conn, fn: Callable, fixed: tuple, max_bytes: int | None, core: int | None = None) -> None:
    """Worker loop: receive ``(index, item)``, send ``(index, fn(item, *fixed))``; ``None`` ends it."""
    os.environ.update(PINNED_ENV)
    pin_to_core(core)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when to stop
    set_memory_limit(max_bytes)
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        index, item = job
        conn.send((index, fn(item, *fixed)))


class ResilientPool:
    """``workers`` spawned, pinned processes running ``fn(item, *fixed)``; a dead worker is replaced.

    ``fn`` must be a picklable top-level function that handles its own
    exceptions (a raised exception ends the worker and counts as its death).
    ``max_bytes`` caps each worker's address space (see :func:`set_memory_limit`).
    Each worker is kept on a core no other live worker holds (:func:`pin_to_core`);
    with more workers than cores, the ones beyond are not pinned.
    """

    def __init__(self, workers: int, fn: Callable, fixed: tuple = (), max_bytes: int | None = None):
        import multiprocessing as mp

        self.ctx = mp.get_context("spawn")
        self.fn, self.fixed, self.max_bytes = fn, fixed, max_bytes
        self.size = int(workers)
        self.procs: list = []

    def _free_core(self) -> int | None:
        """A core no live worker is pinned to (a dead worker's goes to its replacement), or None."""
        held = {s["core"] for s in self.procs}
        return next((c for c in usable_cores() if c not in held), None)

    def _spawn(self):
        parent, child = self.ctx.Pipe()
        core = self._free_core()
        with _PinnedEnv():
            proc = self.ctx.Process(target=_serve, args=(child, self.fn, self.fixed, self.max_bytes, core),
                                    daemon=True)
            proc.start()
        child.close()
        slot = {"proc": proc, "conn": parent, "job": None, "served": False, "core": core}
        self.procs.append(slot)
        return slot

    def imap_unordered(self, items: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        """Yield ``(item, result)`` as jobs finish; ``result`` is a :class:`WorkerDied` for a dead worker's job."""
        for _, item, result in self._jobs(items):
            yield item, result

    def map(self, items: Iterable[Any]) -> list[Any]:
        """Every job's result in the order of ``items`` (a :class:`WorkerDied` for a dead worker's job)."""
        out: dict[int, Any] = {}
        for index, _, result in self._jobs(items):
            out[index] = result
        return [out[i] for i in range(len(out))]

    def _jobs(self, items: Iterable[Any]) -> Iterator[tuple[int, Any, Any]]:
        """``(index, item, result)`` as jobs finish.

        A job is handed to a worker only when the hand-over succeeds; one that
        could not be handed over (the worker had just died) goes to its
        replacement, so only a job a worker was running is reported dead.
        """
        from collections import deque
        from multiprocessing.connection import wait

        from .errors import SolverError

        todo = deque(enumerate(items))
        by_index = dict(todo)
        stillborn = 0

        def assign(slot) -> bool:
            slot["job"] = None
            if not todo:
                return True
            job = todo.popleft()
            try:
                slot["conn"].send(job)
            except (BrokenPipeError, EOFError, OSError):
                todo.appendleft(job)
                return False
            slot["job"] = job
            return True

        def replace(slot) -> None:
            nonlocal stillborn
            self.procs.remove(slot)
            slot["conn"].close()
            slot["proc"].join(timeout=5)
            if not slot["served"]:
                stillborn += 1
                if stillborn > 3 * self.size:
                    raise SolverError(f"worker processes keep dying before finishing a job "
                                      f"({describe_exit(slot['proc'].exitcode)}); is --max-memory too low?")
            while todo:
                fresh = self._spawn()
                if assign(fresh):
                    return
                self.procs.remove(fresh)
                fresh["proc"].join(timeout=5)

        # Workers left idle by an earlier call are reused; only the shortfall is spawned.
        for _ in range(min(self.size, len(todo)) - len(self.procs)):
            self._spawn()
        for slot in list(self.procs):
            if not assign(slot):
                replace(slot)
        while True:
            busy = [s for s in self.procs if s["job"] is not None]
            if not busy:
                return
            ready = wait([s["conn"] for s in busy] + [s["proc"].sentinel for s in busy])
            for slot in busy:
                if slot["conn"] in ready or slot["proc"].sentinel in ready:
                    try:
                        answered = slot["conn"].poll()
                        index, result = slot["conn"].recv() if answered else (None, None)
                    except (EOFError, OSError):
                        answered = False
                    if answered:
                        slot["served"] = True
                        if not assign(slot):
                            replace(slot)
                        yield index, by_index[index], result
                        continue
                    slot["proc"].join(timeout=2)  # its pipe closed: let it finish dying
                    if not slot["proc"].is_alive():
                        index, item = slot["job"]
                        why = describe_exit(slot["proc"].exitcode)
                        slot["served"] = True  # it died on a job, not at start-up
                        replace(slot)
                        yield index, item, WorkerDied(why)

    def close(self, kill: bool = False) -> None:
        """Stop every worker: politely, or with SIGTERM when ``kill`` (an interrupted batch)."""
        for slot in self.procs:
            try:
                if kill:
                    slot["proc"].terminate()
                else:
                    slot["conn"].send(None)
            except (OSError, ValueError):
                pass
        for slot in self.procs:
            slot["proc"].join(timeout=5)
            if slot["proc"].is_alive():
                slot["proc"].kill()
                slot["proc"].join()
        self.procs = []
