"""The problem data: n items, p ≥ n placeholders, a start and a goal, and the arc costs.

Node numbering (the dataset's, used in every edge list this package emits):

====================  =====================================
node id               meaning
====================  =====================================
``0 .. n-1``          items
``n``                 the goal item (the arm's rest position)
``n+1 .. n+p``         placeholders (placeholder ``j`` is node ``n+1+j``)
``n+p+1``             the start placeholder (also the rest position)
====================  =====================================

The pair ``(n, n+p+1)`` is a fixed edge of every tour; with ``p = n`` (no
spare placeholders) this is the paper's numbering. Internally the solver
works with *local* indices: items ``0..n`` (item ``n`` is the goal) and
placeholder *columns* ``0..p`` in which column ``n`` is the start, so that
the fixed pair is ``(n, n)`` whatever p is. Column ``c`` is placeholder
``c`` for ``c < n`` and placeholder ``c - 1`` for ``c > n``
(:attr:`Instance.column_placeholder`). ``m = n + 1`` is the item side's
size, ``mp = p + 1`` the placeholder side's.

Spare placeholders
------------------
With ``p > n`` a tour uses n of the p placeholders (and the start); the
other ``p - n`` stay empty and are not visited. :meth:`Instance.square`
gives the square instance on a chosen set of placeholders, which is how the
heuristic stages see it.

The general model
-----------------
The arm's tour is directed: from the start it moves *empty* to an item,
*carries* it to a placeholder, moves empty to the next item, and so on, and
finally moves empty to the goal; the fixed pair goal→start closes the cycle.

* A **carry arc** item i → placeholder j costs ``load[i, j]`` and exists only
  where i and j have the same type.
* An **empty arc** placeholder j → item i costs ``empty[j, i]`` and is never
  restricted by type.

Costs come from coordinates under a ``metric`` (Euclidean, Manhattan,
Chebyshev) or from explicit ``load_costs`` / ``empty_costs`` matrices, which
override the metric. ``+inf`` (``null`` in JSON) forbids an arc.

The solver sees every instance as ``K`` kinds of item–placeholder pair with
costs :attr:`Instance.arc_costs` of shape ``(K, m, mp)``, all indexed
``[item, placeholder]``, and a degree of ``2 / K`` per node and kind:

* ``K = 1`` (:attr:`Instance.is_directed` false): symmetric and untyped, the
  paper's problem. One undirected edge per pair, every node of degree 2;
  every tour can be run in either direction at the same cost, so the
  orientation is irrelevant.
* ``K = 2``: kind 0 are carry arcs (``load``, type-restricted), kind 1 are
  empty arcs (``empty`` transposed); every node has one arc of each kind.
  An alternating cycle with one carry and one empty arc at every node has
  exactly one orientation in which carry arcs run item → placeholder, so the
  undirected edge list still describes the directed tour.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import cached_property
from typing import Sequence

import numpy as np

from .errors import InputError

METRICS = ("euclidean", "manhattan", "chebyshev")
#: Instances whose :meth:`Instance.cost_scale` lies in this range are solved
#: as given; others on a copy scaled by a power of two
#: (:meth:`Instance.normalising_factor`). The shared dataset (unit square)
#: and coordinates up to 1000 solve unchanged either way.
NORMAL_COST_SCALE = (1.0 / 64.0, 64.0)


def column_placeholders(n: int, p: int) -> np.ndarray:
    """(p + 1,) the user's placeholder index of each local column of an n-item, p-placeholder
    instance: columns below n are placeholders 0..n-1, column n is the start (index ``p``),
    the columns after it the placeholders n..p-1 (see the module docstring)."""
    return np.concatenate([np.arange(n), [p], np.arange(n, p)]).astype(np.int64)


@dataclass(frozen=True, eq=False)
class Instance:
    """One JRA instance.

    Parameters
    ----------
    items : (n, 2) array or None
        Item positions (None only when both cost matrices are given).
    placeholders : (p, 2) array or None
        Placeholder positions, p ≥ n (``p - n`` stay empty); row order
        carries no pairing with ``items``.
    start, goal : (2,) array
        Start placeholder and goal item positions (the origin by default).
    source : str
        Where the instance came from (a path, ``"generated"`` or ``"demo"``).
    experiment : int or None
        The dataset's ``Experiment`` value, if any.
    item_types, placeholder_types : sequence of str or int, keyword-only
        Type of each item and each placeholder (compared as strings); every
        type needs at least as many placeholders as items (exactly as many
        when p = n). None: untyped.
    metric : str, keyword-only
        ``"euclidean"`` (default), ``"manhattan"`` or ``"chebyshev"``
        (XY gantries: both axes move at once).
    load_costs : (n+1, p+1) array, keyword-only
        ``load_costs[i, j]``: carrying item i to placeholder j; row n is the
        goal and column p the start, so ``[n, p]`` is the fixed goal→start
        arc. ``inf`` (or ``None``) forbids an arc; NaN and negative entries are refused.
    empty_costs : (p+1, n+1) array, keyword-only
        ``empty_costs[j, i]``: moving empty from placeholder j to item i; row
        p is the start and column n the goal.
    directed : bool or None, keyword-only
        None (default) picks the undirected formulation exactly when the
        instance is symmetric and untyped; True forces the directed one (the
        same optimum, for comparisons and tests).
    closed : bool, keyword-only
        True (default): the arm returns to the goal at the end. False: an
        open tour, the arm stays at the last placeholder, so the empty move
        from the last placeholder to the goal costs 0 (whatever the metric or
        ``empty_costs`` say).
    """

    items: np.ndarray | None
    placeholders: np.ndarray | None
    start: np.ndarray = field(default_factory=lambda: np.zeros(2))
    goal: np.ndarray = field(default_factory=lambda: np.zeros(2))
    source: str = "memory"
    experiment: int | None = None
    item_types: Sequence | None = field(default=None, kw_only=True)
    placeholder_types: Sequence | None = field(default=None, kw_only=True)
    metric: str = field(default="euclidean", kw_only=True)
    load_costs: np.ndarray | None = field(default=None, kw_only=True)
    empty_costs: np.ndarray | None = field(default=None, kw_only=True)
    directed: bool | None = field(default=None, kw_only=True)
    closed: bool = field(default=True, kw_only=True)

    def __post_init__(self) -> None:
        src = self.source
        if self.metric not in METRICS:
            raise InputError(f"{src}: metric: {self.metric!r} is not one of {', '.join(METRICS)}")
        has_matrices = self.load_costs is not None or self.empty_costs is not None
        if has_matrices and (self.load_costs is None or self.empty_costs is None):
            raise InputError(f"{src}: give both load_costs and empty_costs, or neither")
        if self.items is None or self.placeholders is None:
            if not has_matrices:
                raise InputError(f"{src}: items and placeholders need coordinates unless both cost matrices are given")
            if self.items is not None or self.placeholders is not None:
                raise InputError(f"{src}: give coordinates for both items and placeholders, or for neither")
        else:
            items = _as_points(self.items, "items")
            places = _as_points(self.placeholders, "placeholders")
            if len(places) < len(items):
                raise InputError(f"{src}: {len(items)} items but {len(places)} placeholders; "
                                 "every item needs a placeholder")
            start = _as_points(np.reshape(self.start, (1, 2)), "start")[0]
            goal = _as_points(np.reshape(self.goal, (1, 2)), "goal")[0]
            for name, value in (("items", items), ("placeholders", places), ("start", start), ("goal", goal)):
                value.setflags(write=False)
                object.__setattr__(self, name, value)
        if has_matrices:
            load = _as_float_matrix(self.load_costs, "load_costs", src)  # converted once, checked below
            if self.items is not None:
                n, p = len(self.items), len(self.placeholders)
            else:
                n, p = (d - 1 for d in load.shape)
                if p < n:
                    raise InputError(f"{src}: load_costs: {n} items but {p} placeholders "
                                     f"(shape ({n + 1}, {p + 1})); every item needs a placeholder")
            object.__setattr__(self, "load_costs", _as_cost_matrix(load, "load_costs", (n + 1, p + 1), n, p, src))
            object.__setattr__(self, "empty_costs",
                               _as_cost_matrix(self.empty_costs, "empty_costs", (p + 1, n + 1), n, p, src))
        if self.n == 0:
            raise InputError(f"{src}: the instance has no items (n = 0)")
        for name in ("item_types", "placeholder_types"):
            value = getattr(self, name)
            if value is not None:
                value = tuple(str(t) for t in value)
                count = self.n if name == "item_types" else self.p
                if len(value) != count:
                    raise InputError(f"{src}: {name}: {len(value)} types for {count} "
                                     f"{'items' if name == 'item_types' else 'placeholders'}")
                object.__setattr__(self, name, value)
        if (self.item_types is None) != (self.placeholder_types is None):
            raise InputError(f"{src}: give item_types and placeholder_types together, or neither")
        if not isinstance(self.closed, bool):
            raise InputError(f"{src}: closed: must be true or false, got {self.closed!r}")
        if self.item_types is not None:
            _check_type_counts(self.item_types, self.placeholder_types, src)
        if has_matrices:
            _check_rows(self, src)

    @classmethod
    def from_matrices(cls, load_costs, empty_costs, *, item_types=None, placeholder_types=None,
                      source: str = "memory", experiment: int | None = None,
                      directed: bool | None = None) -> "Instance":
        """An instance from its two cost matrices alone (no coordinates, no plot)."""
        return cls(None, None, source=source, experiment=experiment, item_types=item_types,
                   placeholder_types=placeholder_types, load_costs=load_costs, empty_costs=empty_costs,
                   directed=directed)

    @property
    def n(self) -> int:
        """Number of items, without the goal."""
        if self.items is not None:
            return len(self.items)
        return np.shape(self.load_costs)[0] - 1

    @property
    def p(self) -> int:
        """Number of placeholders, without the start (p ≥ n; ``p - n`` stay empty)."""
        if self.placeholders is not None:
            return len(self.placeholders)
        return np.shape(self.load_costs)[1] - 1

    @property
    def m(self) -> int:
        """Item side size ``n + 1``: the items with the goal."""
        return self.n + 1

    @property
    def mp(self) -> int:
        """Placeholder side size ``p + 1``: the placeholders with the start."""
        return self.p + 1

    @property
    def spares(self) -> int:
        """How many placeholders every tour leaves empty, ``p - n``."""
        return self.p - self.n

    @cached_property
    def column_placeholder(self) -> np.ndarray:
        """(mp,) the user's placeholder index of each local column; the start column n holds ``p``.

        Local columns put the start at n (see the module docstring); with
        p = n this is the identity.
        """
        out = column_placeholders(self.n, self.p)
        out.setflags(write=False)
        return out

    @cached_property
    def user_columns(self) -> np.ndarray:
        """The p placeholder columns other than the start column n (the ones a tour may leave empty)."""
        out = np.flatnonzero(np.arange(self.mp) != self.n)
        out.setflags(write=False)
        return out

    @property
    def has_coordinates(self) -> bool:
        """Whether items and placeholders have positions (plots, circles, grids need them)."""
        return self.items is not None

    @property
    def typed(self) -> bool:
        """Whether types restrict the carry arcs (more than one type present)."""
        return self.item_types is not None and len(set(self.item_types) | set(self.placeholder_types)) > 1

    @cached_property
    def item_xy(self) -> np.ndarray:
        """(m, 2) positions of the item side; row ``n`` is the goal."""
        self._need_coordinates("item positions")
        return np.vstack([self.items, self.goal[None, :]])

    @cached_property
    def place_xy(self) -> np.ndarray:
        """(mp, 2) positions of the placeholder columns; row ``n`` is the start."""
        self._need_coordinates("placeholder positions")
        return np.vstack([self.placeholders, self.start[None, :]])[self.column_placeholder]

    def _need_coordinates(self, what: str) -> None:
        if not self.has_coordinates:
            raise InputError(f"{self.label()}: {what} are needed here, but the instance is given by cost matrices only")

    @cached_property
    def compatible(self) -> np.ndarray:
        """(m, mp) bool: item i may be carried to column j (same type); the rest pair only to each other."""
        n = self.n
        user = self.user_columns
        ok = np.zeros((self.m, self.mp), bool)
        if self.item_types is None:
            ok[:n, user] = True
        else:
            types = np.asarray(self.placeholder_types)[self.column_placeholder[user]]
            ok[:n, user] = np.asarray(self.item_types)[:, None] == types[None, :]
        ok[n, n] = True
        return ok

    @cached_property
    def _local_matrices(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The explicit matrices in local column order: load (m, mp) and empty (mp, m), or None."""
        if self.load_costs is None:
            return None
        order = self.column_placeholder
        return self.load_costs[:, order], self.empty_costs[order, :]

    @cached_property
    def _metric_costs(self) -> np.ndarray:
        """(m, mp) distances between the item side and the placeholder columns under ``metric``."""
        check_dense_fits(max(self.m, self.mp))
        return metric_distances(self.item_xy, self.place_xy, self.metric)

    @cached_property
    def load(self) -> np.ndarray:
        """(m, mp) carry costs ``load[i, j]`` item i → column j, ``inf`` where forbidden.

        Only the arcs a tour can use are finite: compatible item–placeholder
        pairs and the fixed goal→start arc ``[n, n]``.
        """
        base = self._local_matrices[0] if self.load_costs is not None else self._metric_costs
        out = np.where(self.compatible, base, np.inf)
        out.setflags(write=False)
        return out

    @cached_property
    def empty(self) -> np.ndarray:
        """(mp, m) empty-move costs ``empty[j, i]`` column j → item i, ``inf`` where forbidden.

        The start→goal arc ``[n, n]`` is never on a tour (n ≥ 1), so it is forbidden.
        """
        n = self.n
        out = np.array(self._local_matrices[1] if self.load_costs is not None else self._metric_costs.T, float)
        out[n, n] = np.inf
        if not self.closed:
            out[self.user_columns, n] = 0.0  # open tour: nothing to pay for "returning" to the goal
        out.setflags(write=False)
        return out

    @cached_property
    def symmetric(self) -> bool:
        """Untyped, nothing forbidden, and every carry arc costs what its reverse empty move costs."""
        if self.typed:
            return False
        if self.load_costs is None:
            return True  # every metric here is symmetric
        n = self.n
        L, E = self._local_matrices
        user = self.user_columns
        inner = L[:n, user]
        return bool(np.isfinite(inner).all() and np.isfinite(E[:, :n]).all() and np.isfinite(E[user, n]).all()
                    and np.isfinite(L[n, n]) and np.array_equal(inner, E[user, :n].T))

    @property
    def is_directed(self) -> bool:
        """Whether the solver uses the directed (K = 2) formulation; see the module docstring."""
        if self.directed is not None:
            return bool(self.directed)
        return not self.symmetric

    @property
    def kinds(self) -> int:
        """K: 1 for the undirected formulation, 2 for carry and empty arcs."""
        return 2 if self.is_directed else 1

    @cached_property
    def costs(self) -> np.ndarray:
        """(m, mp) symmetric edge costs of the undirected formulation (K = 1).

        ``costs[i, j]`` is the cost of the edge item i – placeholder j in
        either direction. Only defined when the instance is symmetric: a
        directed instance has two costs per pair (:attr:`arc_costs`).
        """
        if not self.symmetric:
            raise InputError(f"{self.label()}: the instance is typed or asymmetric; it has load and empty costs, "
                             "not one cost per edge")
        n = self.n
        user = self.user_columns
        if self.load_costs is None:
            # A read-only view where nothing changes: a copy is 800 MB at n=10000.
            out = self._metric_costs.view() if self.closed else np.array(self._metric_costs)
        else:
            L, E = self._local_matrices
            out = np.array(E.T, float)  # edges at the rest positions are empty moves
            out[:n, user] = L[:n, user]
            out[n, n] = L[n, n]
        if not self.closed:
            # The goal's one non-fixed edge is always the last empty move
            # (placeholder j -> goal): free on an open tour.
            out[n, user] = 0.0
        out.setflags(write=False)
        return out

    @cached_property
    def arc_costs(self) -> np.ndarray:
        """(K, m, mp) pair costs indexed ``[kind, item, column]``; see the module docstring."""
        if not self.is_directed:
            out = self.costs[None]
        else:
            out = np.stack([self.load, self.empty.T])
        out.setflags(write=False)
        return out

    def square(self, columns: Sequence[int]) -> "Instance":
        """The instance on n chosen placeholders only: a square instance, no spares.

        ``columns`` are n distinct local columns other than the start (n).
        Placeholder ``k`` of the result is column ``columns[k]`` here, so a
        tour of the result maps back through :func:`jra_jax.tour.lift`.
        """
        n = self.n
        cols = np.asarray(columns, np.int64)
        if cols.shape != (n,):
            raise InputError(f"{self.label()}: square() needs {n} placeholder columns, got {cols.shape}")
        return self.restrict(cols)

    def restrict(self, columns: Sequence[int]) -> "Instance":
        """The instance on the placeholders of ``columns`` only (at least n distinct columns, not the start).

        Placeholder ``k`` of the result is column ``columns[k]`` here; with n
        columns this is :meth:`square`. A tour of the result maps back
        through :func:`jra_jax.tour.lift`.
        """
        import dataclasses

        n = self.n
        cols = np.asarray(columns, np.int64)
        if cols.ndim != 1 or len(cols) < n or len(set(cols.tolist())) != len(cols) or (cols == n).any() or \
                cols.min(initial=0) < 0 or cols.max(initial=0) >= self.mp:
            raise InputError(f"{self.label()}: restrict() needs at least {n} distinct placeholder columns in "
                             f"0..{self.p} other than the start column {n}")
        full = np.concatenate([cols, [n]])
        changes: dict = {"directed": self.directed}
        if self.placeholder_types is not None:
            changes["placeholder_types"] = tuple(np.asarray(self.placeholder_types)[self.column_placeholder[cols]])
        if self.has_coordinates:
            changes["placeholders"] = np.array(self.place_xy[cols])
        if self.load_costs is not None:
            L, E = self._local_matrices
            changes.update(load_costs=np.array(L[:, full]), empty_costs=np.array(E[full, :]))
        return dataclasses.replace(self, **changes)

    def cost_scale(self) -> float:
        """The size of a typical cost: the coordinates' extent, or the median finite matrix entry.

        The extent is the largest spread of any axis over all points
        (start and goal included); the median is taken over at most
        65,536 entries, evenly strided, of both matrices. 0 when every cost is 0.
        """
        if self.load_costs is None:
            pts = np.vstack([self.items, self.placeholders, self.start[None, :], self.goal[None, :]])
            return float(np.max(np.ptp(pts, axis=0)))
        flat = np.concatenate([self.load_costs.ravel(), self.empty_costs.ravel()])
        sample = flat[::max(1, len(flat) // 65536)]
        sample = sample[np.isfinite(sample)]
        return float(np.median(sample)) if len(sample) else 0.0

    def normalising_factor(self) -> float:
        """A power of two that brings :meth:`cost_scale` near 1, or 1.0 when it lies in :data:`NORMAL_COST_SCALE`.

        :func:`jra_jax.solve.solve` solves a copy scaled by it
        (:meth:`scaled`): the LP and MIP solvers' tolerances and the local
        searches' "improving" test are partly absolute, so costs far from 1
        misbehaved (a uniform n=100 instance in micrometres, coordinates up
        to 1e5, spent 15.6 s in a 2-opt that takes 0.02 s in the unit
        square, cycling on moves whose gain was rounding noise).
        Multiplying by a power of two is exact in floating point, so the
        tour's cost on the original instance is exactly the scaled one's
        divided by the factor.
        """
        scale = self.cost_scale()
        lo, hi = NORMAL_COST_SCALE
        if not np.isfinite(scale) or scale <= 0 or lo <= scale <= hi:
            return 1.0
        return float(2.0 ** -round(np.log2(scale)))

    def scaled(self, factor: float) -> "Instance":
        """The same instance with every cost multiplied by ``factor`` > 0 (coordinates and matrices alike).

        Every metric is homogeneous, so scaled coordinates scale the
        distances; forbidden arcs stay forbidden.
        """
        import dataclasses

        if not (np.isfinite(factor) and factor > 0):
            raise InputError(f"{self.label()}: scaled() needs a positive finite factor, got {factor!r}")
        changes: dict = {"directed": self.directed}
        if self.has_coordinates:
            changes.update(items=self.items * factor, placeholders=self.placeholders * factor,
                           start=self.start * factor, goal=self.goal * factor)
        if self.load_costs is not None:
            changes.update(load_costs=self.load_costs * factor, empty_costs=self.empty_costs * factor)
        return dataclasses.replace(self, **changes)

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


def _as_float_matrix(value: object, name: str, src: str) -> np.ndarray:
    try:
        arr = np.array([[np.inf if v is None else v for v in row] for row in value], dtype=np.float64) \
            if not isinstance(value, np.ndarray) else np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{src}: {name}: not a matrix of numbers (null for a forbidden arc)") from None
    if arr.ndim != 2:
        raise InputError(f"{src}: {name}: expected a matrix, got shape {arr.shape}")
    return arr


def _as_cost_matrix(value: object, name: str, shape: tuple[int, int], n: int, p: int, src: str) -> np.ndarray:
    """A float matrix of ``shape`` with None / +inf for forbidden arcs; NaN and negatives refused."""
    arr = _as_float_matrix(value, name, src)
    if arr.shape != shape:
        raise InputError(f"{src}: {name}: expected shape {shape} for n = {n} items and p = {p} placeholders, "
                         f"got {arr.shape}")
    if np.isnan(arr).any():
        r, c = np.argwhere(np.isnan(arr))[0]
        raise InputError(f"{src}: {name}[{r}][{c}] is NaN; use null (or inf) for a forbidden arc")
    if (arr < 0).any():
        r, c = np.argwhere(arr < 0)[0]
        raise InputError(f"{src}: {name}[{r}][{c}] is {arr[r, c]:g}; costs must be >= 0")
    arr.setflags(write=False)
    return arr


def _check_type_counts(item_types: tuple, place_types: tuple, src: str) -> None:
    from collections import Counter

    ci, cp = Counter(item_types), Counter(place_types)
    square = len(item_types) == len(place_types)
    for t in sorted(set(ci) | set(cp)):
        if ci[t] > cp[t] or (square and ci[t] != cp[t]):
            need = "as many placeholders as items" if square else "at least as many placeholders as items"
            raise InputError(f"{src}: type {t!r}: {ci[t]} items but {cp[t]} placeholders; each type needs {need}")


def _check_rows(instance: Instance, src: str) -> None:
    """Every node must keep at least one allowed arc of each kind it needs."""
    # In the user's layout: placeholder columns 0..p-1, the start at p.
    # With spare placeholders a dead placeholder is only never used.
    n, p = instance.n, instance.p
    types_ok = np.ones((n, p), bool) if instance.item_types is None else \
        np.asarray(instance.item_types)[:, None] == np.asarray(instance.placeholder_types)[None, :]
    L = np.where(types_ok, instance.load_costs[:n, :p], np.inf)
    if not np.isfinite(instance.load_costs[n, p]):
        raise InputError(f"{src}: load_costs[{n}][{p}] (the fixed goal→start arc) must be a number")
    for axis, what in ((1, "row"), (0, "column")):
        if axis == 0 and p > n:
            continue
        dead = ~np.isfinite(L).any(axis=axis)
        if dead.any():
            k = int(np.flatnonzero(dead)[0])
            who = f"item {k}" if axis == 1 else f"placeholder {k}"
            raise InputError(f"{src}: load_costs {what} {k}: {who} has no allowed carry arc "
                             f"(every entry is null or of another type)")
    E = np.array(instance.empty_costs)
    E[p, n] = np.inf
    for axis, what in ((1, "row"), (0, "column")):
        dead = ~np.isfinite(E).any(axis=axis)
        if axis == 1 and p > n:
            dead[:p] = False  # only the start must leave
        if dead.any():
            k = int(np.flatnonzero(dead)[0])
            raise InputError(f"{src}: empty_costs {what} {k}: no allowed empty move "
                             f"{'from' if axis == 1 else 'to'} this node")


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


def metric_distances(a: np.ndarray, b: np.ndarray, metric: str = "euclidean") -> np.ndarray:
    """(p, q) distances between the points ``a`` (p, 2) and ``b`` (q, 2) under ``metric``.

    The values of :func:`jra_jax.kernels.metric_matrix`, in numpy: the same
    bits for Manhattan and Chebyshev, within an ulp for Euclidean (XLA may
    fuse its multiply-add; tested). As fast from n=50 to n=3000 (n=1000:
    13 ms against 15 ms), with no kernel to compile for each new size (28 ms
    of a 0.1 s solve's merge). The JAX kernels stay for batches
    (``batch_distance_matrix``).
    """
    dx = np.abs(a[:, 0, None] - b[None, :, 0])
    dy = np.abs(a[:, 1, None] - b[None, :, 1])
    if metric == "manhattan":
        return dx + dy
    if metric == "chebyshev":
        return np.maximum(dx, dy)
    return np.sqrt(dx * dx + dy * dy)


def generate(n: int, seed: int = 0, *, types: int = 0, metric: str = "euclidean",
             carry_factor: float | None = None, closed: bool = True) -> Instance:
    """A random instance like the dataset's: uniform in the unit square.

    Start and goal are at the origin. The same arguments always give the
    same instance. ``types`` > 0 draws item types uniformly from that many
    and gives the placeholders a seeded permutation of the same multiset;
    ``carry_factor`` makes carry moves that many times the empty move's
    Euclidean length (explicit matrices: a slower loaded arm).
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"generate: n must be a positive integer, got {n!r}")
    rng = np.random.default_rng(seed)
    items = rng.random((n, 2))
    places = rng.random((n, 2))
    kwargs: dict = {"metric": metric}
    name = f"generated(n={n}, seed={seed}"
    if types:
        t = rng.integers(0, int(types), n)
        kwargs.update(item_types=[f"t{v}" for v in t], placeholder_types=[f"t{v}" for v in rng.permutation(t)])
        name += f", types={types}"
    if metric != "euclidean":
        name += f", metric={metric}"
    if not closed:
        kwargs["closed"] = False
        name += ", open"
    inst = Instance(items, places, source=name + ")", **kwargs)
    return inst if carry_factor is None else with_carry_factor(inst, carry_factor)


def with_carry_factor(instance: Instance, factor: float) -> Instance:
    """The instance as explicit matrices with carry moves ``factor`` times its empty moves (a slower loaded arm).

    ``empty_costs`` are the instance's metric distances; ``load_costs`` the
    same distances times ``factor``, except the fixed goal→start arc, which
    keeps its length.
    """
    import dataclasses

    D = np.empty((instance.m, instance.mp))
    D[:, instance.column_placeholder] = instance._metric_costs  # back to the user's column order
    load = D * float(factor)
    load[instance.n, instance.p] = D[instance.n, instance.p]
    src = instance.source[:-1] + f", carry={factor:g})" if instance.source.endswith(")") \
        else f"{instance.source} carry×{factor:g}"
    return dataclasses.replace(instance, source=src, load_costs=load, empty_costs=D.T.copy())


def generate_tray(n: int, rows: int, cols: int, seed: int = 0, *, types: int = 0, closed: bool = True) -> Instance:
    """A tray like the shared ``tray_*`` data: n uniform items, a ``rows`` × ``cols`` grid of slots.

    Slots sit at the cell centres of the unit square, row by row; start and
    goal at the origin. ``types`` > 0 gives the items ``n / types`` of each
    type (n must divide) and the slots ``rows · cols / types`` of each, in a
    seeded order. The same arguments always give the same instance.
    """
    p = int(rows) * int(cols)
    if not isinstance(n, (int, np.integer)) or n < 1 or p < n:
        raise InputError(f"generate_tray: need 1 <= n <= rows * cols, got n={n!r} for {rows}x{cols}")
    rng = np.random.default_rng(seed)
    items = rng.random((n, 2))
    r, c = np.divmod(np.arange(p), int(cols))
    places = np.stack([(c + 0.5) / cols, (r + 0.5) / rows], 1)
    kwargs: dict = {"closed": closed}
    name = f"tray(n={n}, {rows}x{cols}, seed={seed}"
    if types:
        if n % types or p % types:
            raise InputError(f"generate_tray: {types} types must divide n={n} and the {p} slots")
        kwargs.update(item_types=[f"t{v}" for v in rng.permutation(np.repeat(np.arange(types), n // types))],
                      placeholder_types=[f"t{v}" for v in rng.permutation(np.repeat(np.arange(types), p // types))])
        name += f", types={types}"
    if not closed:
        name += ", open"
    return Instance(items, places, source=name + ")", **kwargs)
