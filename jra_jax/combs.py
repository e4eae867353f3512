"""Comb inequalities for the subtour LP: separated on shrunk support graphs, lifted to node sets.

A comb is a handle H and an odd number t ≥ 3 of pairwise disjoint teeth
T_1 … T_t, each meeting both H and its complement. Every tour crosses the
handle and the teeth often enough that

    x(δ(H)) + Σ_j x(δ(T_j)) ≥ 3t + 1,

which with x(δ(v)) = 2 at every node is the "inside" form the LP holds:

    x(E(H)) + Σ_j x(E(T_j)) ≤ |H| + Σ_j (|T_j| − 1) − (t + 1)/2.

On the complete bipartite graph, combs whose teeth are single edges
(blossoms) are implied: the bipartite degree polytope is integral, so an
LP point never violates one. The combs that cut are those with larger
teeth. They are found the classical way (Padberg–Rao on a shrunk graph):

1. *Shrink* node sets that are tight in the LP point (x(δ(S)) = 2) to single
   nodes. Two shrinkings are tried per call: contracting edges at weight 1,
   level after level (parallel edges add up, so new ones appear), and the
   LP's own tight cut sets up to a size, smallest first, kept laminar.
   The shrunk graph is no longer bipartite, and odd structures show.
2. *Blossoms on the shrunk graph.* An edge (A, B) of weight w > ½ is a tooth
   candidate; a handle H' whose cut holds an odd number of them violates the
   blossom by 1 − Σ min(w, 1 − w) over its cut. The minimum such "T-odd"
   cuts come from a Gomory–Hu tree (:func:`jra_jax.exact.cuts.gusfield`).
3. *Lift*: the handle is the union of H''s node sets, tooth (A, B) becomes
   A ∪ B. Teeth must be disjoint (a matching on the shrunk graph) and odd in
   number, at least three. The violation is recomputed on the original
   point, so a shrinking that was not exactly tight only costs a miss.

Measured on the final subtour LP (pricing done, no combs), the bound's gap
to the optimum: n=300 experiment 1000 0.0379 % → 0.0315 %; generated
n=1000 seed 1 0.0227 % → 0.0158 %.

Every instance's tour is a Hamiltonian cycle on the undirected pairs, so a
comb over the pair sums z_e = Σ_k x_{k,e} is valid for directed and typed
instances too. With spare placeholders it is not (an unvisited slot may
leave a tooth on one side), and none are separated there.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components

from .exact.cuts import gusfield

#: Maximum-flow capacities are integers: weights scaled by this.
SCALE = 10**7
#: Tight LP cut sets up to these sizes are shrunk, one shrinking per size.
TIGHT_SET_SIZES = (4, 8, 16, 32, 64, 128, 256, None)
#: Edge-contraction levels tried (each contracts the weight-1 edges of the last).
LEVELS = 5


@dataclass(frozen=True)
class Comb:
    """A handle and its teeth, as (N,) bool node sets in the LP's numbering (items, then columns)."""

    handle: np.ndarray
    teeth: tuple[np.ndarray, ...]

    @property
    def rhs(self) -> float:
        """Right side of the inside form: |H| + Σ (|T_j| − 1) − (t + 1)/2."""
        t = len(self.teeth)
        return float(self.handle.sum() + sum(int(T.sum()) - 1 for T in self.teeth) - (t + 1) / 2)

    def sets(self) -> np.ndarray:
        """(t + 1, N) bool: the handle, then the teeth."""
        return np.stack((self.handle,) + self.teeth)

    def inside(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Coefficient of each edge (a, b) in the inside form: how many of the sets hold both ends."""
        S = self.sets()
        return (S[:, a] & S[:, b]).sum(0)

    def violation(self, a: np.ndarray, b: np.ndarray, z: np.ndarray) -> float:
        """3t + 1 − x(δ(H)) − Σ x(δ(T_j)) at the point z on edges (a, b): > 0 when the point violates it."""
        S = self.sets()
        return float(3 * len(self.teeth) + 1 - (z * (S[:, a] != S[:, b]).sum(0)).sum())

    def key(self) -> bytes:
        return self.handle.tobytes() + b"|" + b"".join(sorted(T.tobytes() for T in self.teeth))


def separate(n_nodes: int, a: np.ndarray, b: np.ndarray, z: np.ndarray, tight_sets=(),
             eps: float = 1e-6, max_combs: int = 50, seen: set | None = None,
             deadline: float | None = None) -> list[Comb]:
    """Violated combs of the point ``z`` on undirected edges (a, b), most violated first.

    ``tight_sets`` are candidate node sets to shrink (e.g. the LP's cut
    rows); only those tight at ``z`` are used. ``seen`` holds the
    :meth:`Comb.key` of combs already in the LP, and is extended. At
    ``deadline`` (a ``time.perf_counter()`` value) the search stops and
    returns what it has found.
    """
    late = (lambda: False) if deadline is None else (lambda: time.perf_counter() > deadline)  # noqa: E731
    a, b, z = _simple(n_nodes, np.asarray(a), np.asarray(b), np.asarray(z, float), eps)
    seen = set() if seen is None else seen
    found: list[tuple[float, Comb]] = []
    labellings: dict[bytes, np.ndarray] = {}
    for label in _shrinkings(n_nodes, a, b, z, tight_sets, eps):
        labellings.setdefault(label.tobytes(), label)
    for label in labellings.values():
        if late():
            break
        for comb in _lifted_blossoms(label, a, b, z, eps, late):
            key = comb.key()
            if key in seen:
                continue
            viol = comb.violation(a, b, z)
            if viol > eps:
                seen.add(key)
                found.append((viol, comb))
    found.sort(key=lambda vc: -vc[0])
    return [c for _, c in found[:max_combs]]


def _simple(n: int, a, b, z, eps):
    """Parallel edges summed, zero edges dropped, each edge once with a < b."""
    on = z > eps
    return _contract(np.arange(n), a[on].astype(np.int64), b[on].astype(np.int64), z[on])


def _contract(label: np.ndarray, a, b, w):
    """Edges between the classes of ``label`` (compacted to 0..k−1), parallel ones summed."""
    k = int(label.max()) + 1
    la, lb = label[a], label[b]
    cross = la != lb
    lo, hi = np.minimum(la[cross], lb[cross]), np.maximum(la[cross], lb[cross])
    code, inv = np.unique(lo * k + hi, return_inverse=True)
    return code // k, code % k, np.bincount(inv, weights=w[cross])


def _shrinkings(n: int, a, b, z, tight_sets, eps):
    """Labellings (n,) int of the nodes into shrunk classes, compacted to 0..k−1."""
    label = np.arange(n)
    for _ in range(LEVELS):
        A, B, W = _contract(label, a, b, z)
        one = W >= 1 - eps
        if not one.any():
            break
        k = int(label.max()) + 1
        _, comp = connected_components(coo_matrix((np.ones(int(one.sum())), (A[one], B[one])), shape=(k, k)),
                                       directed=False)
        label = comp[label]
        yield label
    tight = []
    for S in tight_sets:
        S = np.asarray(S, bool)
        if 1 < S.sum() < n - 1 and abs(z[S[a] != S[b]].sum() - 2.0) < eps:
            tight.append(S if S.sum() * 2 <= n else ~S)
    tight.sort(key=lambda S: int(S.sum()))
    for size in TIGHT_SET_SIZES:
        label = np.arange(n)
        for S in tight:
            if size is not None and S.sum() > size:
                break
            classes = np.unique(label[S])
            members = np.isin(label, classes)
            if len(classes) > 1 and members.sum() == S.sum():  # a union of whole classes: stays laminar
                label[members] = classes[0]
        _, label = np.unique(label, return_inverse=True)
        yield label


def _lifted_blossoms(label: np.ndarray, a, b, z, eps, late=lambda: False):
    """Blossoms of the shrunk graph (minimum T-odd cuts of a Gomory–Hu tree), lifted to combs."""
    A, B, W = _contract(label, a, b, z)
    k = int(label.max()) + 1
    if k < 6 or len(W) == 0:
        return
    W = np.minimum(W, 1.0)
    tooth = W > 0.5
    odd = np.bincount(np.concatenate([A[tooth], B[tooth]]), minlength=k) % 2 == 1
    if odd.sum() < 2:
        return
    cap = np.rint(np.minimum(W, 1.0 - W) * SCALE).astype(np.int64)
    graph = csr_matrix((np.concatenate([cap, cap]), (np.concatenate([A, B]), np.concatenate([B, A]))), shape=(k, k))
    # A minimum T-odd cut separates two odd nodes: a cut tree on them alone holds it (Padberg–Rao).
    for value, side in gusfield(graph, np.flatnonzero(odd)):
        if late():
            return
        if value >= (1 - eps) * SCALE or odd[side].sum() % 2 == 0:
            continue
        F = np.flatnonzero(tooth & (side[A] != side[B]))
        ends = np.concatenate([A[F], B[F]])
        if len(F) < 3 or len(np.unique(ends)) != len(ends):  # teeth must be disjoint and at least three
            continue
        H = side[label]
        if H.sum() * 2 > len(label):  # the complement is a handle of the same comb
            H = ~H
        yield Comb(H, tuple(np.isin(label, (A[f], B[f])) for f in F))
