"""A JRA solution: the alternating Hamiltonian cycle as q_I, q_P (paper eq. 1).

Item ``q_I[k]`` is joined to placeholders ``q_P[k-1]`` and ``q_P[k]`` (indices
mod m). Tours are kept in one canonical orientation: ``q_I[0]`` is the goal
and ``q_P[0]`` the start, so the fixed pair is the edge ``(q_I[0], q_P[0])``
and the arm's visiting order reads start, ``q_I[1]``, ``q_P[1]``, ...,
``q_I[n]``, ``q_P[n]``, goal: item ``q_I[k]`` is put into placeholder
``q_P[k]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import TourError
from .instance import Instance, column_placeholders


@dataclass(frozen=True, eq=False)
class Tour:
    """An alternating tour in local indices (``0..n`` on each side).

    Build one with :meth:`from_edges` (CyclePath in the paper) or
    :meth:`from_sequences`; both check and canonicalise.
    """

    q_I: np.ndarray
    q_P: np.ndarray

    @property
    def m(self) -> int:
        return len(self.q_I)

    @property
    def n(self) -> int:
        return len(self.q_I) - 1

    @classmethod
    def from_sequences(cls, q_I: np.ndarray, q_P: np.ndarray, places: int | None = None) -> "Tour":
        """Make a tour from q_I, q_P in any rotation or direction.

        ``places`` is the number of placeholder columns ``mp`` (default m:
        no spare placeholders); q_P uses m distinct ones of them.
        """
        q_I = np.asarray(q_I, dtype=np.int64)
        q_P = np.asarray(q_P, dtype=np.int64)
        m = len(q_I)
        if q_I.shape != (m,) or q_P.shape != (m,):
            raise TourError(f"q_I and q_P must be two sequences of one length, got {q_I.shape} and {q_P.shape}")
        _check_permutation(q_I, m, "q_I")
        _check_columns(q_P, m if places is None else places, "q_P")
        n = m - 1
        k = int(np.flatnonzero(q_I == n)[0])
        if q_P[k] == n:  # goal -> start as written: rotate so both lead
            q_I, q_P = np.roll(q_I, -k), np.roll(q_P, -k)
        elif q_P[k - 1] == n:  # the cycle runs the other way: reverse it
            rev_I = q_I[::-1]
            rev_P = np.roll(q_P[::-1], -1)
            j = int(np.flatnonzero(rev_I == n)[0])
            q_I, q_P = np.roll(rev_I, -j), np.roll(rev_P, -j)
        else:
            raise TourError("the tour does not contain the fixed start/goal pair")
        q_I.setflags(write=False)
        q_P.setflags(write=False)
        return cls(q_I, q_P)

    @classmethod
    def from_edges(cls, m: int, edges: np.ndarray, places: int | None = None) -> "Tour":
        """CyclePath: order an edge set of one alternating cycle (paper eq. 4).

        ``edges`` is a (2m, 2) array of local ``(item, placeholder column)``
        pairs; ``places`` is the number of columns (default m). Raises
        :class:`TourError` unless the edges form exactly one Hamiltonian
        cycle through the fixed pair (spare columns have no edge).
        """
        mp = m if places is None else places
        edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        if len(edges) != 2 * m:
            raise TourError(f"a tour on m={m} pairs has {2 * m} edges, got {len(edges)}")
        if edges.min(initial=0) < 0 or edges[:, 0].max(initial=0) >= m or edges[:, 1].max(initial=0) >= mp:
            raise TourError(f"edge endpoints must lie in 0..{m - 1} (items) and 0..{mp - 1} (placeholders)")
        adj_I = _two_neighbours(edges[:, 0], edges[:, 1], m, "item")
        adj_P = _two_neighbours(edges[:, 1], edges[:, 0], mp, "placeholder", unused_ok=mp > m)
        n = m - 1
        if n not in adj_I[n]:
            raise TourError("the edges do not contain the fixed start/goal pair")
        q_I = np.empty(m, dtype=np.int64)
        q_P = np.empty(m, dtype=np.int64)
        item, place = n, n
        for k in range(m):
            q_I[k], q_P[k] = item, place
            nxt = adj_P[place]
            item = nxt[1] if nxt[0] == item else nxt[0]
            if item == n and k < m - 1:
                raise TourError(f"the edges form a subtour of {k + 1} pairs, not one cycle of {m}")
            nxt = adj_I[item]
            place = nxt[1] if nxt[0] == place else nxt[0]
        return cls.from_sequences(q_I, q_P, mp)

    def edges(self) -> np.ndarray:
        """(2m, 2) local ``(item, placeholder)`` pairs, the fixed pair first."""
        nxt_I = np.roll(self.q_I, -1)
        return np.concatenate([np.stack([self.q_I, self.q_P], 1),
                               np.stack([nxt_I, self.q_P], 1)])

    def _nodes(self, columns: np.ndarray, p: int | None) -> np.ndarray:
        return self.m + column_placeholders(self.n, self.n if p is None else p)[np.asarray(columns, np.int64)]

    def global_edges(self, p: int | None = None) -> np.ndarray:
        """(2m, 2) ``[item, placeholder]`` pairs in the dataset's node numbering.

        ``p`` is the instance's number of placeholders (default n); with
        spare placeholders the start is node ``n+p+1``.
        """
        e = self.edges().copy()
        e[:, 1] = self._nodes(e[:, 1], p)
        return e

    def sequence(self, p: int | None = None) -> np.ndarray:
        """The visiting order in node numbering: start, item, placeholder, ..., goal."""
        inner = np.stack([self.q_I[1:], self._nodes(self.q_P[1:], p)], 1).ravel()
        return np.concatenate([self._nodes([self.n], p), inner, [self.n]])

    def spare_columns(self, places: int) -> np.ndarray:
        """The placeholder columns (of ``places``) this tour leaves empty, sorted."""
        used = np.zeros(places, bool)
        used[self.q_P] = True
        return np.flatnonzero(~used)

    def kind_edges(self, kinds: int) -> np.ndarray:
        """(2m, 3) ``(kind, item, placeholder)`` rows: :meth:`edges` with the kind of each.

        With ``kinds == 2`` the first m edges (item ``q_I[k]`` carried to
        ``q_P[k]``) are carry arcs, kind 0, and the next m (``q_P[k]`` to
        ``q_I[k+1]``) empty moves, kind 1; with one kind all are kind 0.
        """
        e = self.edges()
        kind = np.zeros(2 * self.m, np.int64)
        if kinds == 2:
            kind[self.m:] = 1
        return np.concatenate([kind[:, None], e], 1)

    def cost(self, instance: Instance) -> float:
        """Total cost of the tour on ``instance``: carry arcs plus empty moves."""
        ke = self.kind_edges(instance.kinds)
        return float(instance.arc_costs[ke[:, 0], ke[:, 1], ke[:, 2]].sum())


def validate(tour: Tour, instance: Instance) -> None:
    """Raise :class:`TourError` unless ``tour`` is a valid tour of ``instance``.

    Checks the size, that both sides are permutations, and that the fixed pair
    is an edge; the result leaves the solver only after this check.
    """
    if tour.m != instance.m:
        raise TourError(f"tour has {tour.m} pairs, instance needs {instance.m}")
    _check_permutation(tour.q_I, tour.m, "q_I")
    _check_columns(tour.q_P, instance.mp, "q_P")
    n = instance.n
    if not (tour.q_I[0] == n and tour.q_P[0] == n):
        raise TourError("tour is not canonical: it must start with the fixed goal/start pair")
    ke = tour.kind_edges(instance.kinds)
    bad = ~np.isfinite(instance.arc_costs[ke[:, 0], ke[:, 1], ke[:, 2]])
    if bad.any():
        k, i, p = ke[np.flatnonzero(bad)[0]]
        what = "carries item" if k == 0 else "moves empty between item"
        raise TourError(f"the tour {what} {i} and placeholder {p}, a forbidden arc "
                        f"({'types differ' if k == 0 and i < n and p < n and instance.typed else 'no such arc'})")


def tour_from_global_edges(instance: Instance, edges) -> Tour:
    """A tour from ``[item, placeholder]`` pairs in node numbering (e.g. an optimal file)."""
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2).copy()
    m, n, p = instance.m, instance.n, instance.p
    if e.size and (e[:, 0].min() < 0 or e[:, 0].max() >= m):
        raise TourError(f"item ids must lie in 0..{m - 1}")
    if e.size and ((e[:, 1] < m) | (e[:, 1] > m + p)).any():
        raise TourError(f"placeholder ids must lie in {m}..{m + p}")
    j = e[:, 1] - m  # the user's placeholder, p for the start
    e[:, 1] = np.where(j < n, j, np.where(j == p, n, j + 1))
    return Tour.from_edges(m, e, instance.mp)


def lift(tour: Tour, columns: np.ndarray, places: int) -> Tour:
    """A tour of ``instance.restrict(columns)`` (or ``square``) as a tour of ``instance`` (``places`` = its mp)."""
    n = tour.n
    columns = np.asarray(columns, np.int64)
    full = np.concatenate([columns[:n], [n], columns[n:]])  # the sub-instance's local column order
    return Tour.from_sequences(tour.q_I, full[tour.q_P], places)


def used_columns(tour: Tour) -> np.ndarray:
    """The n placeholder columns a tour fills, in tour order (the argument of :meth:`Instance.square`)."""
    return np.asarray(tour.q_P[1:], np.int64)


def _check_permutation(q: np.ndarray, m: int, name: str) -> None:
    if len(q) != m or not np.array_equal(np.sort(q), np.arange(m)):
        raise TourError(f"{name} is not a permutation of 0..{m - 1}")


def _check_columns(q: np.ndarray, places: int, name: str) -> None:
    """q holds distinct columns in 0..places-1 (a permutation when there are no spares)."""
    if places == len(q):
        return _check_permutation(q, places, name)
    if q.min(initial=0) < 0 or q.max(initial=0) >= places or len(np.unique(q)) != len(q):
        raise TourError(f"{name} must hold {len(q)} distinct placeholder columns of 0..{places - 1}")


def _two_neighbours(a: np.ndarray, b: np.ndarray, m: int, side: str, unused_ok: bool = False) -> np.ndarray:
    """(m, 2) the two neighbours of every node of one side; unused nodes (spares) get -1 when allowed."""
    counts = np.bincount(a, minlength=m)
    bad = (counts != 2) & ~(unused_ok & (counts == 0))
    if bad.any():
        v = int(np.flatnonzero(bad)[0])
        raise TourError(f"{side} {v} has {counts[v]} tour edges, needs exactly 2")
    order = np.argsort(a, kind="stable")
    nb = -np.ones((m, 2), np.int64)
    used = np.flatnonzero(counts == 2)
    nb[used] = b[order].reshape(len(used), 2)
    if (nb[used, 0] == nb[used, 1]).any():
        v = int(used[np.flatnonzero(nb[used, 0] == nb[used, 1])[0]])
        raise TourError(f"{side} {v} uses the same edge twice")
    return nb
