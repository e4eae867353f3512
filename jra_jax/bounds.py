"""Lower bounds: the subtour-elimination LP (highspy, or cvxpy), priced over every edge.

The LP (x on item-placeholder pairs, the fixed pair at 1)::

    min  Σ c_e x_e
    s.t. x(δ(v)) = 2           for every node v          (duals y_v, free)
         x(δ(S)) ≥ 2           for separated node sets S (duals w_S ≥ 0)
         0 ≤ x_e ≤ 1

is solved on a sparse candidate set L_c (k nearest of the other side plus
the current tour). Its duals give, for *every* pair, the reduced cost
rc_e = c_e − y_i − y_p − Σ_S w_S [e ∈ δ(S)] (dense node terms plus a sparse
term for pairs inside a cut; :func:`jra_jax.kernels.reduced_costs` is the dense JAX form), and
the Lagrangian value

    L(y, w) = 2 Σ_v y_v + 2 Σ_S w_S + rc_fixed + Σ_{e ≠ fixed} min(0, rc_e)

is a lower bound on every tour for *any* y and any w ≥ 0: each tour is
feasible for the LP over all edges and x_e ≤ 1. So the bound stays valid
whatever the solver's tolerance, and before pricing has finished; pricing
(adding the negative rc_e and re-solving) only makes it tighter. Reduced-cost
fixing follows from the same inequality: a tour of cost ≤ U contains no edge
with rc_e > U − L. Each LP round prices block by block over the items
(:func:`_price_blocks`): L and the new pairs come out of cache-sized pieces,
and no dense rc array is built until the final duals are asked for.

Spare placeholders (p > n) give every placeholder v a slack column s_v ∈ [0, 1]
(``1 - y_v`` in the spare-placeholder model: v stays empty), with
x(δ(v)) + 2 s_v = 2 and Σ_v s_v = p − n (dual μ); subtour rows are kept for
sets with an item or the start on both sides only. The Lagrangian gains
(p − n) μ + Σ_v min(0, rc_{s_v}), the slacks' part, so it stays a bound
for any duals. On its own this LP is weak: it spreads every item over
several half-used placeholders (tray n=200, p=240: 7 % below the optimum).
The warm LP therefore also separates x_e ≤ y_v, i.e. x_e + s_v ≤ 1 for a
pair e at placeholder v (an edge only at a used placeholder), whose duals
λ_e ≤ 0 enter rc_e, rc_{s_v} and the constant Σ λ_e; and, with K = 1,
blossoms with slot use

    x(E(H)) + x(F) ≤ Σ_{v ∈ H} y_v + (|F| − 1)/2,  F ⊆ δ(H), |F| odd,

valid for every tour (its visited part of H is 2-regular: if all of F is
on the tour, an even x(δ(H')) exceeds |F|). With p = n they are implied (the
bipartite degree polytope is integral); with slack the LP averages two
slot configurations and violates them. A violated row is an odd cut of
weight min(x_e, 1 − x_e) below 1 (:func:`jra_jax.exact.cuts.slot_blossoms`):
handles are the components of the fractional support and, for the first
``odd_cut_rounds`` rounds (:data:`ODD_CUT_ROUNDS` by default, none in
``auto``), the odd cuts of a Gomory–Hu tree inside them;
each row's dual enters rc of the pairs inside H (dense, like a cut's
both-ends term), of F, of the slacks in H, and the constant. Tray n=200
seed 1: 16.907 → 16.939 with components, 16.948 with the inner cuts (the
optimum 16.977).

Directed instances (K = 2 kinds, see :mod:`jra_jax.instance`) give every
pair a carry column and an empty column and every node one degree row per
kind with right-hand side 1 (duals y_v^carry, y_v^empty); the subtour rows
are unchanged, since with one arc of each kind at every node the undirected
cut x(δ(S)) ≥ 2 is the directed cut x(δ⁺(S)) ≥ 1. The Lagrangian becomes
Σ_k (2/K) Σ_v y_v^k + 2 Σ_S w_S + rc_fixed + Σ min(0, rc), summed over both
kinds; with K = 1 it is the formula above. Forbidden arcs cost ``inf`` and
never enter the LP or the sum. The settled LP also gets path-cover rows
Σ a_e x_e ≤ 1 over the pairs inside small node sets (:mod:`jra_jax.pathcuts`,
``path_rounds``): directed path covers of the arcs with K = 2, path forests
of the edges with K = 1 (with or without spare placeholders); each row's
multiplier λ ≤ 0 enters rc of its pairs as −a_e λ and the constant as λ,
like a comb's.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.sparse import csr_matrix

from .errors import InputError, SolverError
from .exact.cuts import component_cuts, incidence, slack_block, slot_blossoms, violated_cuts
from .highs import new_highs, run_for
from .instance import Instance
from .nearest import nearest_pairs
from .options import COMB_ROUNDS, LP_SOLVERS, PATH_ROUNDS
from .quiet import quiet_fds
from .status import slack
from .tour import Tour

#: Comb rounds stop when one raises the LP by less than this share of what the earlier ones did,
#: or once they have run as long as the subtour LP before them (at least COMB_MIN_SECONDS).
COMB_MIN_GAIN = 0.1
COMB_MIN_SECONDS = 1.0
#: The least time path-cover rows get in :func:`subtour_bound` (their rounds: options.PATH_ROUNDS).
PATH_MIN_SECONDS = 5.0

# One thread: the machine has two cores and batch runs use both.
_SOLVER_OPTIONS = {"HIGHS": {"threads": 1, "output_flag": False}, "CLARABEL": {"max_threads": 1}}


@dataclass(frozen=True)
class LowerBound:
    """A certified lower bound and the LP data that proves it.

    Attributes
    ----------
    value : float
        L(y, w) over all pairs: no tour is cheaper.
    lp_value : float
        The LP optimum on the final candidate set (equals ``value`` up to
        tolerance once pricing has converged).
    y_item, y_place : (K, m) and (K, mp) arrays
        Degree duals, one row per kind.
    cuts : (s, m + mp) bool array
        Subtour cut sets S in node numbering; ``w`` (s,) their duals.
    combs : tuple or None
        The comb rows (:mod:`jra_jax.combs`): ``(sets (q, N) bool, row (q,)
        int, rhs (R,), λ (R,))``, each row's handle and teeth as node sets.
    paths : tuple or None
        The path-cover rows Σ a_e x_e ≤ 1 (:mod:`jra_jax.pathcuts`) with a
        nonzero multiplier: ``(pairs (q, 3), row (q,), a (q,), λ (R,))``.
    candidates : (K, m, mp) bool array
        The final LP column set L_c, per kind.
    support, support_x : (q, 3) int and (q,) float arrays
        The (kind, item, placeholder) pairs with x > 0 at the last LP solve, and their x.
    spare_rc : (p,) array or None
        With spare placeholders: the reduced cost of each slack column s_v
        (v in :attr:`~jra_jax.instance.Instance.user_columns`' order) under
        the duals of ``value``; see :meth:`required_places`.
    rounds, priced : int
        LP solves, and pairs added by pricing.
    seconds : float
    solver : str
    """

    value: float
    lp_value: float
    y_item: np.ndarray
    y_place: np.ndarray
    cuts: np.ndarray
    w: np.ndarray
    candidates: np.ndarray
    rounds: int
    priced: int
    seconds: float
    solver: str
    stats: dict = field(default_factory=dict)
    mu: float = 0.0
    logic_pairs: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int64))
    logic_duals: np.ndarray = field(default_factory=lambda: np.zeros(0))
    spare_value: np.ndarray | None = None
    blossoms: tuple | None = None
    combs: tuple | None = None
    support: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int64))
    support_x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    paths: tuple | None = None
    spare_rc: np.ndarray | None = None

    def reduced_costs(self, instance: Instance) -> np.ndarray:
        """(K, m, mp) reduced costs of every (kind, item, placeholder) under this bound's duals."""
        rc = _priced(instance.arc_costs, self.y_item, self.y_place, self.cuts, self.w)
        return _with_paths(_with_combs(_with_blossoms(_with_logic(rc, self.logic_pairs, self.logic_duals),
                                                      self.blossoms), self.combs), self.paths)

    def surviving_edges(self, instance: Instance, upper: float, tol: float = 1e-9) -> np.ndarray:
        """(K, m, m) bool: pairs that can lie on a tour of cost ≤ ``upper`` (reduced-cost fixing)."""
        rc = self.reduced_costs(instance)
        return rc <= (upper - self.value) + slack(upper, tol)

    def required_places(self, instance: Instance, upper: float, tol: float = 1e-9) -> np.ndarray:
        """Placeholder columns that every tour cheaper than ``upper`` uses (reduced-cost fixing of the slacks).

        A tour that leaves placeholder v empty has s_v = 1, and the
        Lagrangian's terms for the other columns are never negative, so it
        costs at least ``value`` + max(0, rc_{s_v}): with rc_{s_v} > U − L
        no tour cheaper than U leaves v empty. Empty without spare placeholders.
        """
        if self.spare_rc is None:
            return np.zeros(0, np.int64)
        spare = _spare_columns(instance)
        return spare[self.spare_rc > (upper - self.value) + slack(upper, tol)]


def _priced(costs: np.ndarray, yi: np.ndarray, yp: np.ndarray, S: np.ndarray, w: np.ndarray) -> np.ndarray:
    """:func:`jra_jax.kernels.reduced_costs` for every kind, without its (m, s) @ (s, m) product.

    ``costs`` (K, m, m), ``yi`` and ``yp`` (K, m). [i ∈ S] xor [j ∈ S] =
    a + b − 2ab. The a + b part is two dense vectors (the dual weight of the
    cuts holding each node). The ab part is non-zero only on pairs with both
    ends in one cut of w_S > 0: a sparse product, as most cut sets hold a
    handful of nodes (n=2000: median 6 of 4,002). The dense product was most
    of the bound's time at n=5000. The cut term is the same for every kind.
    """
    m, mp = costs.shape[1], costs.shape[2]
    a, b, both = _node_terms(yi, yp, S, w, m, mp)
    rc = costs - a[:, :, None] - b[:, None, :]
    if both is not None:
        rc[:, both.row, both.col] += 2.0 * both.data
    return rc


def _node_terms(yi: np.ndarray, yp: np.ndarray, S: np.ndarray, w: np.ndarray, m: int, mp: int):
    """The cut term of :func:`_priced` split as there: (K, m) item and (K, mp) column weights
    (degree duals plus the duals of the cuts holding the node), and the sparse both-ends
    sum Σ w_S [i, j ∈ S] (COO, or None without a cut of w_S > 0)."""
    pos = w > 0
    Sp, wp = S[pos], w[pos]
    if not len(wp):
        return yi, yp, None
    held = wp @ Sp
    return yi + held[:m], yp + held[m:], _both_ends(Sp, wp, m, mp)


#: Up to this many multiply-adds (sets × m × mp), :func:`_both_ends` takes a
#: dense product: below it scipy.sparse's per-call checks cost more than the
#: arithmetic (n=50: 22 % of the bound's time went to them).
BOTH_ENDS_DENSE_UP_TO = 1 << 20


class _Pairs(NamedTuple):
    """Sparse (m, mp) entries: ``row``, ``col``, ``data`` (the attributes of a COO matrix)."""

    row: np.ndarray
    col: np.ndarray
    data: np.ndarray


def _both_ends(sets: np.ndarray, weight: np.ndarray, m: int, mp: int):
    """Sparse (m, mp) Σ_r weight_r [i ∈ set_r][j ∈ set_r]: the pairs with both ends in a node set (COO)."""
    if len(weight) * m * mp <= BOTH_ENDS_DENSE_UP_TO:
        dense = (sets[:, :m].T * weight) @ sets[:, m:m + mp].astype(float)
        row, col = np.nonzero(dense)
        return _Pairs(row, col, dense[row, col])
    k, v = np.nonzero(sets)
    item = v < m
    A = csr_matrix((weight[k[item]], (k[item], v[item])), shape=(len(weight), m))
    B = csr_matrix((np.ones(int((~item).sum())), (k[~item], v[~item] - m)), shape=(len(weight), mp))
    return (A.T @ B).tocoo()


def _with_logic(rc: np.ndarray, pairs: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """rc − λ_e on the pairs with a row x_e + s_v ≤ 1 (λ ≤ 0, so rc only grows)."""
    if len(pairs):
        rc = rc.copy()
        np.subtract.at(rc, (pairs[:, 0], pairs[:, 1], pairs[:, 2]), lam)
    return rc


def _with_blossoms(rc: np.ndarray, blossoms: tuple | None) -> np.ndarray:
    """rc − λ_r on the pairs of each blossom row r: both ends in its handle H_r, or in its teeth F_r (λ ≤ 0)."""
    if blossoms is None or len(blossoms[3]) == 0:
        return rc
    H, F, _, lam = blossoms
    rc = rc.copy()
    both = _both_ends(H, lam, rc.shape[1], rc.shape[2])
    rc[0, both.row, both.col] -= both.data
    for r, pairs in enumerate(F):
        np.subtract.at(rc, (pairs[:, 0], pairs[:, 1], pairs[:, 2]), lam[r])
    return rc


def _with_combs(rc: np.ndarray, combs: tuple | None) -> np.ndarray:
    """rc − λ_r · (how many of comb r's sets hold both ends), every kind (λ ≤ 0)."""
    if combs is None or len(combs[3]) == 0:
        return rc
    sets, row, _, lam = combs
    both = _both_ends(sets, lam[row], rc.shape[1], rc.shape[2])
    rc = rc.copy()
    rc[:, both.row, both.col] -= both.data
    return rc


def _with_paths(rc: np.ndarray, paths: tuple | None) -> np.ndarray:
    """rc − λ_r a_e on the pairs of each path-cover row r (λ ≤ 0), kind by kind."""
    if paths is None or len(paths[3]) == 0:
        return rc
    pairs, row, a, lam = paths
    rc = rc.copy()
    np.subtract.at(rc, (pairs[:, 0], pairs[:, 1], pairs[:, 2]), lam[row] * a)
    return rc


def _lagrangian(rc: np.ndarray, y_item, y_place, w, fixed: tuple[int, int, int], mu: float = 0.0,
                spare: np.ndarray | None = None, unused: int = 0, logic: tuple | None = None,
                blossoms: tuple | None = None, combs: tuple | None = None, paths: tuple | None = None) -> float:
    """L(y, w, μ, λ); ``spare`` are the placeholder columns with a slack, ``unused`` = p − n,
    ``logic`` the (pairs, λ) of the rows x_e + s_v ≤ 1 (``rc`` already holds their −λ_e)."""
    K = rc.shape[0]
    finite = np.isfinite(rc)
    neg = np.where(finite, np.minimum(rc, 0.0), 0.0)
    value, scale = _closed_form(K, y_item, y_place, w, float(neg.sum()), float(rc[fixed]), combs, paths)
    if spare is not None and len(spare):
        rc_s = _slack_rc(y_item.shape[1], y_place, mu, spare, logic, blossoms)
        if logic is not None and len(logic[0]):
            value += logic[1].sum()
        if blossoms is not None and len(blossoms[3]):
            value += float(blossoms[3] @ blossoms[2])
        value += unused * mu + np.minimum(0.0, rc_s).sum()
    return float(value - 1e-12 * scale)


def _slack_rc(m: int, y_place: np.ndarray, mu: float, spare: np.ndarray, logic: tuple | None,
              blossoms: tuple | None) -> np.ndarray:
    """rc of the slack columns s_v of the ``spare`` placeholder columns: −(2/K) Σ_k y_v^k − μ, minus the
    duals of the rows x_e + s_v ≤ 1 at v and of the blossoms whose handle holds v."""
    K = y_place.shape[0]
    rc_s = -(2.0 / K) * y_place[:, spare].sum(0) - mu
    if logic is not None and len(logic[0]):
        at = np.zeros(y_place.shape[1])
        np.add.at(at, logic[0][:, 2], logic[1])
        rc_s = rc_s - at[spare]
    if blossoms is not None and len(blossoms[3]):
        H, _, _, lam = blossoms
        rc_s = rc_s - lam @ H[:, m + spare]
    return rc_s


def _closed_form(K: int, y_item, y_place, w, neg_sum: float, rc_fixed: float, combs: tuple | None,
                 paths: tuple | None = None):
    """L(y, w, λ) without the spare slacks' part, from Σ_e min(0, rc_e) over all pairs and the fixed
    pair's rc, and the magnitude its round-off margin is taken of: (value, scale)."""
    value = (2.0 / K) * (y_item.sum() + y_place.sum()) + 2 * w.sum() + neg_sum - min(rc_fixed, 0.0) + rc_fixed
    # Round-off: the sum runs over ~m² terms, and an integral LP puts the
    # exact value on the optimum, so without a margin float noise (1e-15)
    # can lift it just above. 1e-12 of the terms' magnitude covers it.
    scale = 2 * (np.abs(y_item).sum() + np.abs(y_place).sum() + w.sum()) - neg_sum + abs(rc_fixed)
    if combs is not None and len(combs[3]):
        value += float(combs[3] @ combs[2])
        scale += float(np.abs(combs[3]) @ combs[2])
    if paths is not None and len(paths[3]):  # every path-cover row has right side 1
        value += float(paths[3].sum())
        scale += float(np.abs(paths[3]).sum())
    return value, scale


#: Pricing walks the (K, m, mp) pairs in blocks of about this many entries, so
#: that each block's passes stay in cache and no dense reduced-cost array is
#: built (n=10000: 800 MB per array, and ten passes over them per round).
PRICE_BLOCK = 1 << 20


def _price_blocks(costs: np.ndarray, yi: np.ndarray, yp: np.ndarray, S: np.ndarray, w: np.ndarray,
                  combs: tuple | None, cand_mask: np.ndarray, threshold: float,
                  fixed: tuple[int, int, int], paths: tuple | None = None) -> tuple[float, np.ndarray]:
    """:func:`_lagrangian` of :func:`_priced` (with combs) and the pairs below ``threshold`` outside
    ``cand_mask``, block by block over the items.

    Without spare placeholders the reduced cost is a dense part (costs minus
    node terms) plus sparse corrections on the pairs with both ends in one
    cut (+2 w_S) or comb set (−λ), and on the pairs of a path-cover row
    (−λ a, one kind): all are applied per block, so the
    result equals the dense path's (a test checks it). Returns
    (L(y, w, λ), (q, 3) new pairs).
    """
    K, m, mp = costs.shape
    a, b, both = _node_terms(yi, yp, S, w, m, mp)
    b = b[:, None, :]
    parts = [] if both is None else [(both.row, both.col, 2.0 * both.data)]
    if combs is not None and len(combs[3]):
        sets, row, _, lam = combs
        both = _both_ends(sets, lam[row], m, mp)
        parts.append((both.row, both.col, -both.data))
    if parts:
        r = np.concatenate([p[0] for p in parts]).astype(np.int64)
        c = np.concatenate([p[1] for p in parts]).astype(np.int64)
        d = np.concatenate([p[2] for p in parts])
        order = np.argsort(r, kind="stable")
        r, c, d = r[order], c[order], d[order]
    else:
        r = c = np.zeros(0, np.int64)
        d = np.zeros(0)
    if paths is not None and len(paths[3]):
        order = np.argsort(paths[0][:, 1], kind="stable")
        pk, pi, pc = paths[0][order].T
        pd = -(paths[3][paths[1]] * paths[2])[order]
    else:
        pk = pi = pc = np.zeros(0, np.int64)
        pd = np.zeros(0)
    step = max(1, PRICE_BLOCK // max(1, K * mp))
    neg_sum = 0.0
    new = []
    k, fi, fp = fixed
    rc_fixed = np.nan
    for r0 in range(0, m, step):
        r1 = min(m, r0 + step)
        blk = costs[:, r0:r1, :] - a[:, r0:r1, None]
        blk -= b
        lo, hi = np.searchsorted(r, [r0, r1])
        if hi > lo:
            np.add.at(blk, (slice(None), r[lo:hi] - r0, c[lo:hi]), d[lo:hi])
        lo, hi = np.searchsorted(pi, [r0, r1])
        if hi > lo:
            np.add.at(blk, (pk[lo:hi], pi[lo:hi] - r0, pc[lo:hi]), pd[lo:hi])
        # costs are >= 0 or +inf and the duals finite: min(rc, 0) is 0 on forbidden arcs.
        neg_sum += float(np.minimum(blk, 0.0).sum())
        if r0 <= fi < r1:
            rc_fixed = float(blk[k, fi - r0, fp])
        hit = blk < threshold
        hit &= ~cand_mask[:, r0:r1, :]
        if hit.any():
            q = np.argwhere(hit)
            q[:, 1] += r0
            new.append(q)
    value, scale = _closed_form(K, yi, yp, w, neg_sum, rc_fixed, combs, paths)
    pairs = np.concatenate(new) if new else np.zeros((0, 3), np.int64)
    if K > 1 and len(pairs):  # kind-major, as np.argwhere over the whole array
        pairs = pairs[np.argsort((pairs[:, 0] * m + pairs[:, 1]) * mp + pairs[:, 2], kind="stable")]
    return float(value - 1e-12 * scale), pairs


_BANNER_DONE = False


def _silence_highs_banner() -> None:
    """HiGHS prints a copyright banner to fd 1 on its first construction in a
    process (cvxpy builds one before applying options); take it on /dev/null
    so ``jra solve`` output and JSON on stdout stay clean."""
    global _BANNER_DONE
    if _BANNER_DONE:
        return
    _BANNER_DONE = True
    try:
        import highspy
    except ImportError:
        return
    with quiet_fds(1):
        highspy.Highs()


def _crossing(S: np.ndarray, pairs: np.ndarray, m: int) -> np.ndarray:
    """(s, E) bool: column e (kind, item, placeholder) crosses cut set S_k (exactly one end inside)."""
    return S[:, pairs[:, 1]] != S[:, pairs[:, 2] + m]


def _degree_block(pairs: np.ndarray, m: int, K: int, mp: int | None = None):
    """(K·N, E) degree rows of (kind, item, placeholder) columns, N = m + mp: row k·N + v is node v's kind-k row."""
    N = m + (m if mp is None else mp)
    return incidence(N, np.stack([pairs[:, 1], pairs[:, 2] + m], 1), pairs[:, 0], K)


def _slack_block(instance: Instance) -> csr_matrix:
    """(K·N + 1, p) the slack columns of the spare placeholders: 2/K in each kind's row, 1 in the count row."""
    m, K = instance.m, instance.kinds
    spare = _spare_columns(instance)
    return slack_block(m + instance.mp, m + spare, np.full((K, len(spare)), 2.0 / K))


#: Rounds of the bound's blossom separation that search inside the fractional
#: components too (:func:`jra_jax.exact.cuts.slot_blossoms`), by default; later
#: ones take whole components only. Tray n=200 seeds 1-3 from the first tour:
#: 0 → 16.938571 / 17.594180 / 16.651026 in 0.85 / 0.54 / 0.27 s, 20 →
#: 16.948153 / 17.608634 / 16.657824 in 1.80 / 1.36 / 0.84 s, 40 → +0.0003-0.0012
#: more in 1.3-1.7x the time. ``auto`` asks for none (``AUTO_ODD_CUT_ROUNDS``
#: in :mod:`jra_jax.solve`): its certification did not get faster.
ODD_CUT_ROUNDS = 20


def _spare_columns(instance: Instance) -> np.ndarray:
    """Placeholder columns that may stay empty: all but the start, when p > n; else none."""
    return instance.user_columns if instance.spares else np.zeros(0, np.int64)


class _CvxpyLP:
    """The LP as a cvxpy problem, rebuilt and solved cold every round.

    It reads like the model in the module docstring; ``HIGHS`` and
    ``CLARABEL`` run it. Each rebuild starts the solver from scratch, which
    dominates at n ≥ 1000 (see :class:`_WarmLP`).
    """

    def __init__(self, instance: Instance, solver: str):
        self.instance, self.solver = instance, solver
        self.cand = np.zeros((0, 3), np.int64)
        self.cuts: list[np.ndarray] = []

    def add_pairs(self, pairs: np.ndarray) -> None:
        self.cand = np.concatenate([self.cand, pairs])

    def add_cuts(self, cuts: list[np.ndarray]) -> None:
        self.cuts += cuts

    def solve(self, time_limit: float | None = None):
        """Returns x, y_item (K, m), y_place (K, mp), w, the objective and μ on the current pairs and cuts."""
        import cvxpy as cp

        instance, cand, cuts, solver = self.instance, self.cand, self.cuts, self.solver
        m, mp, K = instance.m, instance.mp, instance.kinds
        N = m + mp
        E = len(cand)
        c = instance.arc_costs[cand[:, 0], cand[:, 1], cand[:, 2]]
        A_deg = _degree_block(cand, m, K, mp)
        x = cp.Variable(E, name="x")
        fixed = np.flatnonzero((cand[:, 0] == 0) & (cand[:, 1] == m - 1) & (cand[:, 2] == m - 1))
        count = None
        if instance.spares:
            # s_v: placeholder v stays empty (spare placeholders, module docstring).
            B = _slack_block(instance)
            s_v = cp.Variable(B.shape[1], name="s")
            degree = A_deg @ x + B[:K * N] @ s_v == 2 / K
            count = cp.sum(s_v) == instance.spares
            cons = [degree, count, s_v >= 0, s_v <= 1, x >= 0, x <= 1, x[fixed] == 1]
        else:
            degree = A_deg @ x == 2 / K
            cons = [degree, x >= 0, x <= 1, x[fixed] == 1]
        subtour = None
        if cuts:
            A_cut = csr_matrix(_crossing(np.stack(cuts), cand, m).astype(float))
            subtour = A_cut @ x >= 2
            cons.append(subtour)
        prob = cp.Problem(cp.Minimize(c @ x), cons)
        if solver == "HIGHS":
            _silence_highs_banner()
        try:
            prob.solve(solver=solver, **_SOLVER_OPTIONS.get(solver, {}))
        except cp.SolverError as exc:
            raise SolverError(f"LP solver {solver} failed: {exc}") from None
        if prob.status not in ("optimal", "optimal_inaccurate"):
            raise SolverError(f"LP solver {solver} returned status {prob.status}")
        # cvxpy reports equality duals with the opposite sign to y in
        # c - A^T y (checked for HiGHS and Clarabel alike).
        y = -np.asarray(degree.dual_value, float).reshape(K, N)
        w = np.maximum(np.asarray(subtour.dual_value, float), 0.0) if subtour is not None else np.zeros(0)
        mu = -float(np.asarray(count.dual_value).ravel()[0]) if count is not None else 0.0
        return np.asarray(x.value, float), y[:, :m], y[:, m:], w, float(prob.value), mu


class _WarmLP:
    """The same LP held in one highspy model: priced pairs become new columns
    and separated cuts new rows, so every round's dual simplex starts from the
    previous optimal basis instead of from scratch.

    n=1000 (generated, seed 1): 0.8 s of LP time over 18 rounds, against
    15.8 s for the cold cvxpy rebuilds of the same rounds; same bound.
    """

    def __init__(self, instance: Instance, odd_cut_rounds: int = 0):
        import highspy

        self.instance = instance
        m = self.m = instance.m
        self.mp = instance.mp
        K = self.K = instance.kinds
        N = self.N = m + self.mp
        self.cand = np.zeros((0, 3), np.int64)
        self.cuts: list[np.ndarray] = []
        self._inf = highspy.kHighsInf
        # Presolve off: the first solve is a 2-matching LP presolve cannot
        # shrink, and every later one is warm. Subtour bound from merge tours,
        # experiments 1000-1009 interleaved four times: n=100 44.4 -> 38.6 ms,
        # n=300 172.5 -> 155.1 ms; generated n=1000 1.36-1.55 -> 1.09-1.17 s;
        # tray n=200 and typed n=300 within noise.
        self.h = new_highs(1, solver="simplex", presolve="off")
        self._ok = highspy.HighsModelStatus.kOptimal
        self._time_limit = highspy.HighsModelStatus.kTimeLimit
        # Rows: K·N degree rows, with spare placeholders one count row, then cuts.
        self.count = 1 if instance.spares else 0
        rhs = np.concatenate([np.full(K * N, 2.0 / K), np.full(self.count, float(instance.spares))])
        self.h.addRows(len(rhs), rhs, rhs, 0, np.zeros(len(rhs), np.int32), np.zeros(0, np.int32), np.zeros(0))
        self.n_rows = len(rhs)
        self.cut_rows: list[int] = []
        self.logic_rows: list[int] = []
        self.logic_cand: list[int] = []  # index into cand of each x_e + s_v <= 1 row
        self.blossom_rows: list[int] = []
        self.blossom_H: list[np.ndarray] = []  # (N,) bool handle of each blossom row
        self.blossom_F: list[np.ndarray] = []  # (|F|, 3) its teeth pairs
        self.blossom_rhs: list[float] = []
        self.blossom_duals = np.zeros(0)
        self.odd_cut_rounds, self.odd_cut_limit = 0, int(odd_cut_rounds)
        self.comb_rows: list[int] = []
        self.comb_list: list = []  # jra_jax.combs.Comb of each comb row
        self.comb_duals = np.zeros(0)
        self.path_rows: list[int] = []
        self.path_pairs: list[np.ndarray] = []  # (q, 3) pairs of each path-cover row
        self.path_coef: list[np.ndarray] = []
        self.path_duals = np.zeros(0)
        self.path_seen: set = set()
        self.slack_of = -np.ones(self.mp, np.int64)
        spare = _spare_columns(instance)
        self.slack_of[spare] = np.arange(len(spare))
        # Columns: the spare slacks first, then the priced pairs.
        self.n_slack = 0
        if self.count:
            B = _slack_block(instance).tocsc()
            B.sort_indices()
            O = self.n_slack = B.shape[1]
            self.h.addCols(O, np.zeros(O), np.zeros(O), np.ones(O), B.nnz,
                           B.indptr[:-1].astype(np.int32), B.indices.astype(np.int32), B.data)

    def add_pairs(self, pairs: np.ndarray) -> None:
        if len(pairs) == 0:
            return
        m, E = self.m, len(pairs)
        D = _degree_block(pairs, m, self.K, self.mp).tocoo()
        rows, cols = [D.row], [D.col]
        if self.cuts:  # cut rows sit among the x_e + s_v <= 1 rows
            j, e = np.nonzero(_crossing(np.stack(self.cuts), pairs, m))
            rows.append(np.asarray(self.cut_rows, np.int64)[j])
            cols.append(e)
        if self.blossom_H:  # a new pair with both ends in a handle joins that blossom row
            H = np.stack(self.blossom_H)
            j, e = np.nonzero(H[:, pairs[:, 1]] & H[:, pairs[:, 2] + m])
            rows.append(np.asarray(self.blossom_rows, np.int64)[j])
            cols.append(e)
        vals = [np.ones(sum(len(r) for r in rows))]
        for r, comb in zip(self.comb_rows, self.comb_list):  # a new pair joins each comb set holding both ends
            coef = comb.inside(pairs[:, 1], pairs[:, 2] + m)
            e = np.flatnonzero(coef)
            rows.append(np.full(len(e), r))
            cols.append(e)
            vals.append(coef[e].astype(float))
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        A = csr_matrix((np.concatenate(vals), (rows, cols)), shape=(self.n_rows, E)).tocsc()
        A.sort_indices()
        lower = ((pairs[:, 0] == 0) & (pairs[:, 1] == m - 1) & (pairs[:, 2] == m - 1)).astype(float)  # fixed pair
        cost = self.instance.arc_costs[pairs[:, 0], pairs[:, 1], pairs[:, 2]]
        self.h.addCols(E, cost, lower, np.ones(E), A.nnz,
                       A.indptr[:-1].astype(np.int32), A.indices.astype(np.int32), A.data)
        self.cand = np.concatenate([self.cand, pairs])

    def add_cuts(self, cuts: list[np.ndarray]) -> None:
        if not cuts:
            return
        k = len(cuts)
        A = csr_matrix(_crossing(np.stack(cuts), self.cand, self.m).astype(float))
        if self.n_slack:
            from scipy.sparse import hstack

            A = hstack([csr_matrix((k, self.n_slack)), A]).tocsr()
        self.h.addRows(k, np.full(k, 2.0), np.full(k, self._inf), A.nnz,
                       A.indptr[:-1].astype(np.int32), A.indices.astype(np.int32), A.data)
        self.cuts += cuts
        self.cut_rows += list(range(self.n_rows, self.n_rows + k))
        self.n_rows += k

    def add_logic(self, idx: np.ndarray) -> None:
        """Rows x_e + s_v <= 1 for the candidate pairs ``idx`` (indices into ``cand``) at spare-eligible columns."""
        if len(idx) == 0:
            return
        k = len(idx)
        slack_col = self.slack_of[self.cand[idx, 2]]
        starts = np.arange(0, 2 * k, 2, dtype=np.int32)
        index = np.stack([slack_col, self.n_slack + idx], 1).ravel().astype(np.int32)
        self.h.addRows(k, np.full(k, -self._inf), np.ones(k), 2 * k, starts, index, np.ones(2 * k))
        self.logic_rows += list(range(self.n_rows, self.n_rows + k))
        self.logic_cand += list(np.asarray(idx, np.int64))
        self.n_rows += k

    def add_blossoms(self, found: list[tuple[np.ndarray, np.ndarray, float]]) -> None:
        """Rows x(E(H)) + x(F) + Σ_{v ∈ H optional} s_v <= |H| + (|F| - 1)/2 (``found``: handle, teeth as cand
        indices, right side)."""
        m = self.m
        for H, F, rhs in found:
            inside = np.flatnonzero(H[self.cand[:, 1]] & H[self.cand[:, 2] + m])
            opt = self.slack_of[np.flatnonzero(H[m:])]
            opt = opt[opt >= 0]
            idx = np.concatenate([opt, self.n_slack + inside, self.n_slack + F]).astype(np.int32)
            self.h.addRows(1, np.array([-self._inf]), np.array([rhs]), len(idx), np.zeros(1, np.int32), idx,
                           np.ones(len(idx)))
            self.blossom_rows.append(self.n_rows)
            self.blossom_H.append(H)
            self.blossom_F.append(self.cand[F])
            self.blossom_rhs.append(rhs)
            self.n_rows += 1

    def add_combs(self, combs: list) -> None:
        """Rows x(E(H)) + Σ_j x(E(T_j)) <= |H| + Σ_j (|T_j| − 1) − (t + 1)/2 (:class:`jra_jax.combs.Comb`)."""
        m = self.m
        for comb in combs:
            coef = comb.inside(self.cand[:, 1], self.cand[:, 2] + m).astype(float)
            idx = np.flatnonzero(coef)
            self.h.addRows(1, np.array([-self._inf]), np.array([comb.rhs]), len(idx), np.zeros(1, np.int32),
                           (self.n_slack + idx).astype(np.int32), coef[idx])
            self.comb_rows.append(self.n_rows)
            self.comb_list.append(comb)
            self.n_rows += 1

    def add_paths(self, cuts: list) -> None:
        """Rows Σ a_e x_e ≤ 1 (:class:`jra_jax.pathcuts.PathCut`, columns indexing ``cand``)."""
        for cut in cuts:
            idx = (self.n_slack + cut.columns).astype(np.int32)
            self.h.addRows(1, np.array([-self._inf]), np.array([1.0]), len(idx), np.zeros(1, np.int32), idx,
                           np.asarray(cut.coef, float))
            self.path_rows.append(self.n_rows)
            self.path_pairs.append(self.cand[cut.columns])
            self.path_coef.append(np.asarray(cut.coef, float))
            self.n_rows += 1

    def violated_paths(self, x: np.ndarray, deadline: float | None = None) -> list:
        """Violated path-cover rows of the LP point (:func:`jra_jax.pathcuts.separate`).

        With K = 1 the rows are over path forests of edges instead of directed path covers.
        """
        from .pathcuts import arcs, separate

        tail, head = arcs(self.cand, self.m)
        fixed = np.flatnonzero((self.cand == [0, self.m - 1, self.m - 1]).all(1))
        return separate(self.N, tail, head, x, int(fixed[0]) if len(fixed) else None, seen=self.path_seen,
                        deadline=deadline, undirected=self.K == 1, required=self.m)

    def paths(self) -> tuple | None:
        """(pairs (q, 3), row (q,), a (q,), λ (R,)) of the path-cover rows with λ < 0 at the last solve.

        A row with λ = 0 adds nothing to the reduced costs or the bound; left
        out, the exact layer gets only the rows that hold the bound up.
        """
        active = np.flatnonzero(self.path_duals < 0)
        if not len(active):
            return None
        row = np.repeat(np.arange(len(active)), [len(self.path_coef[r]) for r in active])
        return (np.concatenate([self.path_pairs[r] for r in active]), row,
                np.concatenate([self.path_coef[r] for r in active]), self.path_duals[active])

    def violated_combs(self, x: np.ndarray, seen: set, limit: int = 50, deadline: float | None = None) -> list:
        """Violated combs of the LP point (:func:`jra_jax.combs.separate`); none with spare placeholders."""
        from .combs import separate

        if self.count:
            return []
        on = x > 1e-9
        return separate(self.N, self.cand[on, 1], self.cand[on, 2] + self.m, x[on], self.cuts, seen=seen,
                        max_combs=limit, deadline=deadline)

    def combs(self) -> tuple | None:
        """(sets (q, N), row of each set (q,), rhs (R,), λ (R,)) of the comb rows at the last solve."""
        if not self.comb_list:
            return None
        sets = [c.sets() for c in self.comb_list]
        row = np.repeat(np.arange(len(sets)), [len(S) for S in sets])
        return (np.concatenate(sets), row, np.array([c.rhs for c in self.comb_list]), self.comb_duals)

    def violated_blossoms(self, x: np.ndarray, s: np.ndarray, eps: float = 1e-6) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """Blossoms with slot use violated by the LP point (:func:`jra_jax.exact.cuts.slot_blossoms`), as
        (handle, teeth, right side); the Gomory–Hu search inside components for the first ``odd_cut_rounds``
        calls only."""
        if not self.n_slack or self.K != 1:
            return []
        m, N = self.m, self.N
        optional = np.zeros(N, bool)
        optional[m + np.flatnonzero(self.slack_of >= 0)] = True
        slack = s[self.slack_of[self.slack_of >= 0]]
        seen = {h.tobytes() for h in self.blossom_H}
        found = slot_blossoms(N, np.stack([self.cand[:, 1], self.cand[:, 2] + m], 1), x, optional, slack, eps,
                              inner=self.odd_cut_rounds < self.odd_cut_limit)
        self.odd_cut_rounds += 1
        return [row for row in found if row[0].tobytes() not in seen]

    def blossoms(self) -> tuple:
        """(H (R, N) bool, teeth pairs per row, rhs (R,), λ (R,)) of the blossom rows at the last solve."""
        H = np.stack(self.blossom_H) if self.blossom_H else np.zeros((0, self.N), bool)
        return H, list(self.blossom_F), np.asarray(self.blossom_rhs, float), self.blossom_duals

    def violated_logic(self, x: np.ndarray, s: np.ndarray, eps: float = 1e-6, limit: int = 5000) -> np.ndarray:
        """Candidate pairs at spare-eligible columns with x_e > y_v = 1 - s_v, most violated first."""
        if not self.n_slack:
            return np.zeros(0, np.int64)
        sc = self.slack_of[self.cand[:, 2]]
        over = np.where(sc >= 0, x + s[np.maximum(sc, 0)] - 1.0, -1.0)
        if self.logic_cand:
            over[np.asarray(self.logic_cand)] = -1.0
        idx = np.flatnonzero(over > eps)
        return idx[np.argsort(-over[idx])][:limit]

    def solve(self, time_limit: float | None = None):
        run_for(self.h, time_limit)
        status = self.h.getModelStatus()
        # Stopped by the clock, the duals are still duals: L(y, w) holds for any.
        if status not in (self._ok, self._time_limit):
            raise SolverError(f"LP solver HIGHS-WARM returned status {self.h.modelStatusToString(status)}")
        sol = self.h.getSolution()
        y = np.asarray(sol.row_dual, float)  # HiGHS: reduced cost = c - A^T y
        m, K, N, c = self.m, self.K, self.N, self.count
        deg = y[:K * N].reshape(K, N)
        mu = float(y[K * N]) if c else 0.0
        col = np.asarray(sol.col_value, float)
        self.slack_value = col[:self.n_slack]
        # A <= row's dual is <= 0 and a >= row's >= 0 in any valid bound: clip round-off.
        self.logic_duals = np.minimum(y[np.asarray(self.logic_rows, np.int64)], 0.0)
        self.blossom_duals = np.minimum(y[np.asarray(self.blossom_rows, np.int64)], 0.0)
        self.comb_duals = np.minimum(y[np.asarray(self.comb_rows, np.int64)], 0.0)
        self.path_duals = np.minimum(y[np.asarray(self.path_rows, np.int64)], 0.0)
        return (col[self.n_slack:], deg[:, :m], deg[:, m:], np.maximum(y[np.asarray(self.cut_rows, np.int64)], 0.0),
                float(self.h.getInfo().objective_function_value), mu)

    def logic(self) -> tuple[np.ndarray, np.ndarray]:
        """(pairs, λ) of the x_e + s_v <= 1 rows at the last solve."""
        return self.cand[np.asarray(self.logic_cand, np.int64)].reshape(-1, 3), self.logic_duals


def initial_columns(instance: Instance, tour: Tour | None, k: int) -> np.ndarray:
    """(K, m, mp) bool: each node's k cheapest allowed pairs of the other side per kind, plus the tour's edges."""
    mask = nearest_pairs(instance.arc_costs, k)
    if tour is None and instance.spares:  # a tour makes the LP feasible
        from .spares import first_tour

        tour = first_tour(instance)
    elif tour is None:
        from .merge import initial_tour

        tour = initial_tour(instance).tour
    te = tour.kind_edges(instance.kinds)
    mask[te[:, 0], te[:, 1], te[:, 2]] = True
    return mask


def subtour_bound(instance: Instance, tour: Tour | None = None, *, k: int = 8, solver: str = "HIGHS-WARM",
                  max_rounds: int = 200, time_limit: float | None = None, max_cuts_per_round: int = 1600,
                  tol: float = 1e-9, comb_rounds: int = COMB_ROUNDS,
                  odd_cut_rounds: int = ODD_CUT_ROUNDS, path_rounds: int = PATH_ROUNDS,
                  extra_seconds: float | None = None) -> LowerBound:
    """Lower bound from the subtour LP with cut separation and pricing.

    Parameters
    ----------
    instance : Instance
    tour : Tour, optional
        Its edges join the initial candidate set (keeps the LP feasible).
    k : int
        Nearest neighbours of the other side per node in the initial set.
    solver : str
        ``"HIGHS-WARM"`` (default): HiGHS dual simplex through highspy, the
        model kept between rounds so each re-solve starts from the last
        basis. ``"HIGHS"`` or ``"CLARABEL"``: the cvxpy model, solved cold
        each round (the same bound; 5x slower at n=1000).
    max_rounds : int
        Cap on LP solves (separation plus pricing).
    time_limit : float, optional
        Stop separating/pricing after this many seconds; the bound returned
        is still valid, just weaker.
    max_cuts_per_round : int
        Subtour rows added per round, in the order they are found. Rounds below
        n=2000 rarely find more than 100; at n=5000 a cap of 100 took 43
        rounds and 51.9 s, 1600 took 30 rounds and 42.1 s (same bound).
    comb_rounds : int
        Once subtours and pricing have converged, up to this many rounds of
        comb inequalities (:mod:`jra_jax.combs`; warm LP only, none with spare
        placeholders); 0 for the subtour LP alone. They stop early once a
        round gains less than :data:`COMB_MIN_GAIN` of the rounds before it,
        or once they have taken as long as the subtour LP before them.
    path_rounds : int
        Warm LP only: once subtours and pricing have converged, up to this
        many rounds of path-cover rows (:mod:`jra_jax.pathcuts`: directed
        path covers with K = 2, path forests of edges with K = 1), in the
        same rounds as the combs; 0 for none. The same stopping rules as the
        combs' apply to both together, with at least :data:`PATH_MIN_SECONDS`
        for them on directed instances.
    odd_cut_rounds : int
        With spare placeholders (warm LP only), the rounds of blossom
        separation that also search inside the fractional components
        (:func:`jra_jax.exact.cuts.slot_blossoms`); later rounds, and every
        round with 0, take whole components only.
    extra_seconds : float, optional
        The comb and path rounds then run until they find nothing or have
        taken this long, in place of the two stopping rules above. Where
        the subtour LP is weak a round that gains little is often followed
        by ones that gain much: items on placeholders n=300 seed 7, 1.217 %
        below the tour after the 4 rounds the rules allow, 0.651 % after
        19 rounds (6.2 s).
    """
    if solver not in LP_SOLVERS:
        raise InputError(f"unknown LP solver {solver!r}; choose one of {', '.join(LP_SOLVERS)}")
    t0 = time.perf_counter()
    m, N = instance.m, instance.m + instance.mp
    spare = _spare_columns(instance)
    costs = instance.arc_costs
    cand_mask = initial_columns(instance, tour, k)
    cand_mask[0, m - 1, m - 1] = True
    warm = solver == "HIGHS-WARM"
    lp = _WarmLP(instance, odd_cut_rounds) if warm else _CvxpyLP(instance, solver)
    lp.add_pairs(np.argwhere(cand_mask))
    combs_done = paths_done = 0
    # Path-cover rounds are the bound's main work on a directed instance: they get longer than combs.
    extra_min_seconds = PATH_MIN_SECONDS if path_rounds and instance.kinds == 2 else COMB_MIN_SECONDS
    rounds = priced = 0
    comb_seen: set = set()
    comb_start = comb_settled = -np.inf
    comb_t0 = t0
    best = -np.inf
    best_duals = None
    lp_value = np.nan
    fast = warm and not instance.spares  # no slot rows: the blockwise pricing applies
    fixed = (0, m - 1, m - 1)
    while rounds < max_rounds:
        left = None if time_limit is None else max(0.0, time_limit - (time.perf_counter() - t0))
        x, yi, yp, w, lp_value, mu = lp.solve(left)
        rounds += 1
        S = np.stack(lp.cuts) if lp.cuts else np.zeros((0, N), bool)
        logic = lp.logic() if warm else (np.zeros((0, 3), np.int64), np.zeros(0))
        blossoms = lp.blossoms() if warm else None
        comb_rows = lp.combs() if warm else None
        path_rows = lp.paths() if warm else None
        threshold = -slack(lp_value, tol)
        if fast:
            value, neg = _price_blocks(costs, yi, yp, S, w, comb_rows, cand_mask, threshold, fixed, path_rows)
        else:
            rc = _with_paths(_with_combs(_with_blossoms(_with_logic(_priced(costs, yi, yp, S, w), *logic), blossoms),
                                         comb_rows), path_rows)
            value = _lagrangian(rc, yi, yp, w, fixed, mu, spare, instance.spares, logic, blossoms, comb_rows,
                                path_rows)
            neg = np.argwhere((rc < threshold) & ~cand_mask)
        if value > best:
            best, best_duals = value, (yi, yp, S, w, mu, logic, blossoms, comb_rows, path_rows)
            spare_value = lp.slack_value if warm else None
        if time_limit is not None and time.perf_counter() - t0 > time_limit:
            break
        # Price and separate in the same round: a cut found on an incomplete
        # edge set is still a valid row, and one LP solve serves both.
        new = _separate(m, lp.cand, x, mp=instance.mp, spares=bool(instance.spares))
        # The slot rows (x_e ≤ y_v, blossoms) live in the warm LP only; blossoms
        # once subtours and x_e ≤ y_v are in: they are cut on the settled support.
        tight = lp.violated_logic(x, lp.slack_value) if warm else []
        odd = lp.violated_blossoms(x, lp.slack_value) if warm and not new and not len(tight) else []
        separated = bool(new) or bool(len(tight)) or bool(odd)
        settled = not len(neg) and not separated
        # Combs last, on the settled LP: their separation costs more than an LP
        # round. Stop when a round gains less than COMB_MIN_GAIN of what the
        # combs gained before it: later rounds gain less and less (n=1000:
        # 0.0022, 0.0015, 0.0003, then 1e-5-1e-4 per round).
        extra_done = combs_done + paths_done
        if extra_seconds is not None:
            if settled and extra_done and time.perf_counter() - comb_t0 > extra_seconds:
                break
        elif settled and extra_done >= 2 and lp_value - comb_settled < COMB_MIN_GAIN * (comb_settled - comb_start):
            break
        # ...and when they have taken as long as the subtour LP did before them
        # (n=5000: 77 s of subtour LP, then 169 s for six comb rounds).
        elif settled and extra_done and time.perf_counter() - comb_t0 > max(extra_min_seconds, comb_t0 - t0):
            break
        deadline = None if time_limit is None else t0 + time_limit
        # Path-cover rows with the combs, in the same rounds: on directed
        # instances they see the orientation the combs' undirected sums cannot.
        found = lp.violated_combs(x, comb_seen, deadline=deadline) \
            if warm and settled and combs_done < comb_rounds else []
        paths = lp.violated_paths(x, deadline) if warm and settled and paths_done < path_rounds else []
        if settled and not found and not paths:
            break
        if settled:
            if not extra_done:
                comb_start, comb_t0 = lp_value, time.perf_counter()
            comb_settled = lp_value
        if found:
            combs_done += 1
            lp.add_combs(found)
        if paths:
            paths_done += 1
            lp.add_paths(paths)
        if warm:
            lp.add_logic(tight)
            lp.add_blossoms(odd)
        priced += len(neg)
        cand_mask[neg[:, 0], neg[:, 1], neg[:, 2]] = True
        # Cuts first: the new columns then get their entries in the new rows too.
        lp.add_cuts(new[:max_cuts_per_round])
        lp.add_pairs(neg)
    yi, yp, S, w, mu, logic, blossoms, comb_rows, path_rows = best_duals
    on = np.flatnonzero(x > 1e-9)  # x is over the columns of its solve: lp.cand may have grown since
    return LowerBound(value=best, lp_value=lp_value, y_item=yi, y_place=yp, cuts=S, w=w,
                      candidates=cand_mask, rounds=rounds, priced=priced,
                      seconds=time.perf_counter() - t0, solver=solver,
                      stats={"cuts": len(lp.cuts), "edges": int(cand_mask.sum()), "logic_rows": len(logic[0]),
                             "combs": len(lp.comb_list) if warm else 0, "comb_rounds": combs_done,
                             "path_rows": len(lp.path_rows) if warm else 0, "path_rounds": paths_done},
                      mu=mu, logic_pairs=logic[0], logic_duals=logic[1],
                      spare_value=spare_value if instance.spares else None, blossoms=blossoms, combs=comb_rows,
                      support=lp.cand[on], support_x=x[on], paths=path_rows,
                      spare_rc=_slack_rc(m, yp, mu, spare, logic, blossoms) if instance.spares else None)


def _separate(m: int, cand: np.ndarray, x: np.ndarray, eps: float = 1e-6, mp: int | None = None,
              spares: bool = False) -> list[np.ndarray]:
    """Violated subtour cuts as (m + mp,) bool node sets: components, then nearly-integral pieces, then a Gomory-Hu tree.

    With spare placeholders only sets with an item or the start on both
    sides are valid: a set of placeholders alone may be left empty.
    """
    from .exact.cuts import valid_for

    mp = m if mp is None else mp
    N = m + mp
    edges = np.stack([cand[:, 1], cand[:, 2] + m], 1)
    no_links = np.zeros((0, 2), np.int64)
    mandatory = None
    if spares:
        mandatory = np.zeros(N, bool)
        mandatory[:m] = True
        mandatory[m + m - 1] = True  # the start column n
    found = component_cuts(N, edges, x, no_links, mandatory)
    if not found:
        # Pieces held together by edges at (almost) 1 whose boundary carries
        # less than 2: many violated cuts from one cheap labelling.
        from .exact.cuts import components

        k, comp = components(N, edges, np.where(x > 1 - eps, x, 0.0), no_links)
        if k > 1:
            inside = comp[edges[:, 0]] == comp[edges[:, 1]]
            boundary = np.bincount(comp[edges[:, 0]], weights=x * ~inside, minlength=k) + \
                np.bincount(comp[edges[:, 1]], weights=x * ~inside, minlength=k)
            found = [np.flatnonzero(comp == c) for c in np.flatnonzero(boundary < 2 - eps)
                     if 1 < (comp == c).sum() < N - 1 and valid_for(np.flatnonzero(comp == c), mandatory)]
    if not found:
        found = violated_cuts(N, edges, x, no_links, eps=eps, mandatory=mandatory)
    out = []
    for nodes in found:
        S = np.zeros(N, bool)
        S[nodes] = True
        if S.sum() > N // 2:  # the smaller side gives the sparser row
            S = ~S
        out.append(S)
    return out
