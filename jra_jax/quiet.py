"""Silence native libraries that write straight to file descriptors 1 and 2.

Solvers linked into the process (HiGHS's banner, SCIP's event handler) print
from C, past ``sys.stdout``; ``jra solve`` output and JSON on stdout must
stay clean, so their calls run with the descriptors on /dev/null.

Cells solved in threads enter and leave these blocks concurrently, so the
redirection is counted per descriptor: the first block in saves and
redirects it, the last one out restores it. Without the count two
interleaved blocks restored each other's /dev/null, and the process lost
its stdout for good.
"""

from __future__ import annotations

import os
import sys
import threading
from contextlib import contextmanager

_LOCK = threading.Lock()
_SAVED: dict[int, list[int]] = {}  # fd -> [saved copy, blocks inside]


def _enter(fd: int) -> bool:
    with _LOCK:
        if fd in _SAVED:
            _SAVED[fd][1] += 1
            return True
        try:
            copy = os.dup(fd)
        except (OSError, ValueError):  # no such descriptor (embedded interpreters): run loud
            return False
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
        _SAVED[fd] = [copy, 1]
        return True


def _leave(fd: int) -> None:
    with _LOCK:
        _SAVED[fd][1] -= 1
        if _SAVED[fd][1] == 0:
            copy = _SAVED.pop(fd)[0]
            os.dup2(copy, fd)
            os.close(copy)


@contextmanager
def quiet_fds(*fds: int):
    """Point each of ``fds`` at /dev/null for the duration of the block (safe across threads)."""
    sys.stdout.flush()
    sys.stderr.flush()
    entered = []
    try:
        for fd in fds:
            if _enter(fd):
                entered.append(fd)
        yield
    finally:
        for fd in reversed(entered):
            _leave(fd)
