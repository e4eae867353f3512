"""The problem data: n items, n placeholders, a start and a goal in the plane.

Node numbering (the dataset's, used in every edge list this package emits):

====================  =====================================
node id               meaning
====================  =====================================
``0 .. n-1``          items
``n``                 the goal item (the arm's rest position)
``n+1 .. 2n``         placeholders (placeholder ``j`` is node ``n+1+j``)
``2n+1``              the start placeholder (also the rest position)
====================  =====================================

The pair ``(n, 2n+1)`` is a fixed edge of every tour. Internally the solver
works with *local* indices ``0..n`` on each side, so that item ``n`` is the
goal and placeholder ``n`` is the start; ``m = n + 1`` is the side size.
"""

from __future__ import annotations

import os

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .errors import InputError


@dataclass(frozen=True, eq=False)
class Instance:
    """One JRA instance.

    Parameters
    ----------
    items : (n, 2) array
        Item positions.
    placeholders : (n, 2) array
        Placeholder positions; row order carries no pairing with ``items``.
    start, goal : (2,) array
        Start placeholder and goal item positions (the origin by default).
    source : str
        Where the instance came from (a path, ``"generated"`` or ``"demo"``).
    experiment : int or None
        The dataset's ``Experiment`` value, if any.
    """

    items: np.ndarray
    placeholders: np.ndarray
    start: np.ndarray = field(default_factory=lambda: np.zeros(2))
    goal: np.ndarray = field(default_factory=lambda: np.zeros(2))
    source: str = "memory"
    experiment: int | None = None

    def __post_init__(self) -> None:
        items = _as_points(self.items, "items")
        places = _as_points(self.placeholders, "placeholders")
        if len(items) != len(places):
            raise InputError(
                f"{self.source}: {len(items)} items but {len(places)} placeholders; "
                "a JRA instance needs as many of each"
            )
        if len(items) == 0:
            raise InputError(f"{self.source}: the instance has no items (n = 0)")
        start = _as_points(np.reshape(self.start, (1, 2)), "start")[0]
        goal = _as_points(np.reshape(self.goal, (1, 2)), "goal")[0]
        for name, value in (("items", items), ("placeholders", places),
                            ("start", start), ("goal", goal)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def n(self) -> int:
        """Number of items (and of placeholders), without start and goal."""
        return len(self.items)

    @property
    def m(self) -> int:
        """Side size ``n + 1``: items with the goal, placeholders with the start."""
        return len(self.items) + 1

    @cached_property
    def item_xy(self) -> np.ndarray:
        """(m, 2) positions of the item side; row ``n`` is the goal."""
        return np.vstack([self.items, self.goal[None, :]])

    @cached_property
    def place_xy(self) -> np.ndarray:
        """(m, 2) positions of the placeholder side; row ``n`` is the start."""
        return np.vstack([self.placeholders, self.start[None, :]])

    @cached_property
    def costs(self) -> np.ndarray:
        """(m, m) Euclidean costs, ``costs[i, j]`` from item i to placeholder j."""
        from .kernels import distance_matrix

        check_dense_fits(self.m)
        return np.asarray(distance_matrix(self.item_xy, self.place_xy))

    def label(self) -> str:
        """A short human name: the source and the experiment."""
        if self.experiment is None:
            return self.source
        return f"{self.source} experiment {self.experiment}"


def _as_points(value: object, name: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: coordinates are not numbers ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"{name}: expected an (n, 2) array of points, got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise InputError(f"{name}: row {row}, {'xy'[col]} is {arr[row, col]}, not a finite number")
    return arr


#: Bytes per pair the dense stages hold at once: the cost matrix, the kernel's
#: (m, m, 2) difference array, reduced costs and masks, with headroom.
DENSE_BYTES_PER_PAIR = 48


def physical_memory() -> int | None:
    """Bytes of RAM on this machine, or None where the OS does not say."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return None


def check_dense_fits(m: int, memory: int | None = None) -> None:
    """Refuse, before allocating, a dense (m, m) stage that would not fit in RAM."""
    memory = physical_memory() if memory is None else memory
    need = DENSE_BYTES_PER_PAIR * m * m
    if memory is not None and need > 0.8 * memory:
        raise InputError(f"n={m - 1} needs about {need / 2**30:.1f} GiB for dense cost matrices, more than 80% "
                         f"of this machine's {memory / 2**30:.1f} GiB; split the instance or use a larger machine")


def generate(n: int, seed: int = 0) -> Instance:
    """A random instance like the dataset's: uniform in the unit square.

    Start and goal are at the origin. The same ``(n, seed)`` always gives the
    same instance.
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"generate: n must be a positive integer, got {n!r}")
    rng = np.random.default_rng(seed)
    items = rng.random((n, 2))
    places = rng.random((n, 2))
    return Instance(items, places, source=f"generated(n={n}, seed={seed})")
