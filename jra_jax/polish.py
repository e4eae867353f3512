"""SLPPR polishing (paper 2.5): PPR in circles centred on waypoints along the tour.

One pass takes waypoints every ``step`` pairs along the current tour (the
item at positions 0, step, 2·step, … of q_I), puts a circle of radius r_r
around each, and runs PPR with V_S = every item and placeholder inside,
accepting a reconnection only when it is cheaper. Circle membership for all
waypoints of a pass is one JAX call (:func:`jra_jax.kernels.circle_members`).
Waypoints are fixed at the start of a pass; the tour they act on is the
current one, so each circle sees every earlier improvement.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import jax.numpy as jnp
import numpy as np

from .errors import InputError
from .instance import Instance
from .kernels import circle_members
from .ppr import RegionTally, reconnect_regions
from .stop import NoLimit, StoppingCriterion
from .tour import Tour


def adaptive_radius(n: int, n_in: float, area: float = 1.0) -> float:
    """Paper eq. 7: r_r = sqrt(n_in · S / (π n)), for about ``n_in`` items per circle."""
    if n < 1 or not n_in > 0 or not area > 0:
        raise InputError(f"adaptive radius needs n >= 1, n_in > 0 and area > 0 (got {n}, {n_in}, {area})")
    return math.sqrt(n_in * area / (math.pi * n))


def waypoints(tour: Tour, step: int) -> np.ndarray:
    """Centre items of one pass: q_I[0], q_I[step], q_I[2·step], … (item ids)."""
    if step < 1:
        raise InputError(f"step must be a positive number of pairs, got {step}")
    return tour.q_I[::step]


def circles(instance: Instance, centres: np.ndarray, radius: float) -> list[np.ndarray]:
    """V_S of each circle in node numbering (items ``0..n``, placeholders ``m..2m-1``)."""
    points = np.concatenate([instance.item_xy, instance.place_xy])
    inside = np.asarray(circle_members(jnp.asarray(centres), jnp.asarray(points), float(radius)))
    return [np.flatnonzero(row) for row in inside]


@dataclass
class PolishMemo:
    """What earlier passes saw, so a later pass can skip circles that cannot change.

    A circle is skipped when its centre item was a centre before and no node
    inside it has had a tour edge changed since that circle was solved. The
    sub-problem could still differ through how its kept paths join far away,
    so this is a heuristic (LKH's "don't look bits" in spirit); pass
    ``memo=None`` to solve every circle.
    """

    m: int
    clock: int = 0
    solved_at: dict = field(default_factory=dict)
    changed_at: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.changed_at is None:
            self.changed_at = np.full(2 * self.m, -1, np.int64)

    def touch(self, old: Tour, new: Tour) -> None:
        """Stamp the nodes whose tour edges differ between ``old`` and ``new``."""
        m = self.m
        a = old.edges() @ np.array([m, 1])
        b = new.edges() @ np.array([m, 1])
        moved = np.setxor1d(a, b)
        self.clock += 1
        self.changed_at[moved // m] = self.clock
        self.changed_at[moved % m + m] = self.clock


@dataclass(frozen=True)
class PolishPass:
    """What one pass did: cost after it, seconds, circles solved, improved, not proven, skipped."""

    cost: float
    seconds: float
    regions: int
    improved: int
    not_proven: int
    skipped: int = 0


def slppr_pass(instance: Instance, tour: Tour, radius: float, step: int = 3, *,
               stop: StoppingCriterion | None = None, circle_time_limit: float | None = 10.0,
               backend: str = "mip", threads: int = 1, memo: PolishMemo | None = None,
               progress: Callable[[int, int, float], None] | None = None) -> tuple[Tour, PolishPass]:
    """One SLPPR pass along ``tour``; returns the polished tour and its statistics.

    Parameters
    ----------
    radius : float
        r_r, in the instance's length unit (the paper: 0.2 in the unit square).
    step : int
        n_stp, pairs between waypoints (the paper: 3).
    stop : StoppingCriterion, optional
        Checked before every circle; the pass ends early when it fires.
    circle_time_limit : float, optional
        Seconds per sub-problem (also capped by ``stop``).
    memo : PolishMemo, optional
        Shared between passes: skip circles nothing has touched since they
        were solved (see :class:`PolishMemo`).
    progress : callable, optional
        Called as ``progress(done, total, cost)`` after each circle.
    """
    if not radius > 0:
        raise InputError(f"radius must be positive, got {radius!r}")
    stop = stop if stop is not None else NoLimit()
    t0 = time.perf_counter()
    centres = waypoints(tour, step)
    members = circles(instance, instance.item_xy[centres], radius)
    tally = RegionTally()

    def skip(k: int, free: np.ndarray) -> bool:
        centre = int(centres[k])
        return memo is not None and centre in memo.solved_at and memo.changed_at[free].max() <= memo.solved_at[centre]

    def after(k: int, old: Tour, res) -> None:
        if memo is not None:
            if res.improved:
                memo.touch(old, res.tour)
            memo.solved_at[int(centres[k])] = memo.clock
        if progress is not None:
            progress(k + 1, len(members), res.tour.cost(instance))

    tour = reconnect_regions(instance, tour, members, tally, stop=stop, region_time_limit=circle_time_limit,
                             skip=skip, after=after, backend=backend, threads=threads)
    return tour, PolishPass(tour.cost(instance), time.perf_counter() - t0, tally.regions, tally.improved,
                            tally.not_proven, tally.skipped)
