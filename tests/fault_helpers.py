"""Jobs for the fault tests, importable by spawned worker processes (they inherit sys.path)."""

import os
import signal
import time


def square_or_die(x: int) -> int:
    """x², except that job 3 kills its own worker with SIGKILL, as the out-of-memory killer would."""
    if x == 3:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.05)
    return x * x


def allocate(megabytes: int) -> str:
    """Try to allocate this many MB; a worker over its memory limit reports MemoryError instead of dying."""
    try:
        block = bytearray(megabytes * 2**20)
        return f"ok {len(block)}"
    except MemoryError:
        return "MemoryError"


def cores_and_pid(_job: int) -> tuple[tuple[int, ...], int]:
    """The CPUs this worker may run on, and its pid."""
    time.sleep(0.05)
    return tuple(sorted(os.sched_getaffinity(0))), os.getpid()
