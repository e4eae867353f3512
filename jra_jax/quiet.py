"""Silence native libraries that write straight to file descriptors 1 and 2.

Solvers linked into the process (HiGHS's banner, SCIP's event handler) print
from C, past ``sys.stdout``; ``jra solve`` output and JSON on stdout must
stay clean, so their calls run with the descriptors on /dev/null.
"""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager


@contextmanager
def quiet_fds(*fds: int):
    """Point each of ``fds`` at /dev/null for the duration of the block."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = []
    try:
        for fd in fds:
            saved.append((fd, os.dup(fd)))
    except (OSError, ValueError):  # no such descriptor (embedded interpreters): run loud
        for _, copy in saved:
            os.close(copy)
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            for fd, _ in saved:
                os.dup2(null.fileno(), fd)
            yield
    finally:
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
