"""Stopping criteria: small objects asked "stop now?" between steps of a method.

They compose with ``|`` (stop when either says so). A criterion is started
once per solve, so one object can be reused for many solves.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from .errors import InputError


class StoppingCriterion:
    """Base class; subclasses implement :meth:`__call__` and may use :meth:`start`."""

    def start(self) -> None:
        """Called once when a solve begins."""

    def __call__(self) -> bool:
        raise NotImplementedError

    def remaining(self) -> float:
        """Seconds left before this criterion fires (``inf`` if it has no clock)."""
        return float("inf")

    def time_limit(self, cap: float | None = None) -> float | None:
        """:meth:`remaining`, at most ``cap``, as a solver time limit: ``None`` when neither bounds it."""
        left = min(self.remaining(), float("inf") if cap is None else float(cap))
        return None if left == float("inf") else left

    def __or__(self, other: "StoppingCriterion") -> "StoppingCriterion":
        return AnyOf((self, other))


@dataclass
class MaxRuntime(StoppingCriterion):
    """Stop once ``seconds`` of wall time have passed since :meth:`start`."""

    seconds: float

    def __post_init__(self) -> None:
        if not self.seconds >= 0:
            raise InputError(f"time limit must be a non-negative number of seconds, got {self.seconds!r}")
        self._t0 = time.perf_counter()

    def start(self) -> None:
        self._t0 = time.perf_counter()

    def remaining(self) -> float:
        return max(0.0, self.seconds - (time.perf_counter() - self._t0))

    def __call__(self) -> bool:
        return self.remaining() <= 0.0


@dataclass
class Earlier(StoppingCriterion):
    """Fires ``seconds`` before ``inner`` runs out of time (or when it fires): time kept for a later stage.

    It is never started itself: it reads a criterion that already is.
    """

    inner: StoppingCriterion
    seconds: float

    def remaining(self) -> float:
        return max(0.0, self.inner.remaining() - self.seconds)

    def __call__(self) -> bool:
        return self.inner() or self.remaining() <= 0.0


@dataclass
class NoLimit(StoppingCriterion):
    """Never stops: methods run to their natural end."""

    def __call__(self) -> bool:
        return False


@dataclass
class AnyOf(StoppingCriterion):
    """Stop as soon as any of ``criteria`` says so."""

    criteria: tuple[StoppingCriterion, ...]

    def start(self) -> None:
        for c in self.criteria:
            c.start()

    def remaining(self) -> float:
        return min(c.remaining() for c in self.criteria)

    def __call__(self) -> bool:
        return any(c() for c in self.criteria)


@dataclass
class Flag(StoppingCriterion):
    """Stops once :meth:`set` has been called, e.g. from a signal handler (``jra solve``'s Ctrl-C).

    Methods check it between stages, circles, cells and LP rounds, and
    return their best tour with status ``feasible``; a solver call already
    running finishes first (or at its own time limit).
    """

    raised: bool = False

    def set(self) -> None:
        self.raised = True

    def __call__(self) -> bool:
        return self.raised
