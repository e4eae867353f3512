"""Typed, validated options of every method, and the size thresholds the methods switch on.

``solve(instance, method, **options)`` turns ``options`` into the method's
dataclass with :func:`options_for` *before any stage runs*: an unknown key, a
value of the wrong kind or out of range is an :class:`~jra_jax.errors.InputError`
at once, not after minutes of merge and polishing. Each class extends the
previous one, so a method accepts exactly its own options and those of the
methods it builds on::

    MergeOptions ⊂ ExactOptions ⊂ PaperOptions ⊂ AutoOptions

The CLI's flags are checked against these fields (``tests/test_cli.py``).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from typing import Any, ClassVar

from .errors import InputError

# --- size thresholds: what they count, and why ---------------------------------------------

#: ``auto`` solves the whole instance on the exact layer below this many *items*
#: (n=100: median 0.97 s over the 50 shared experiments, faster than bound-then-certify).
EXACT_BELOW_ITEMS = 150
#: ...unless a time limit below ``EXACT_SECONDS_PER_ITEM2 · n²`` makes the
#: whole-instance MIP unlikely to finish: it improves nothing until it does,
#: while bound → LP-PPR improves the tour within a fraction of a second.
#: Measured (mean deviation from the optimum, 8-10 instances each): n=100 at
#: 0.3 s exact +0.60 % vs certify +0.11 %, at 0.5 s +0.51 % vs +0.005 %, at
#: 1 s +0.008 % vs 0.000 %; n=50 at 0.1 s +0.22 % vs 0.000 %. Without a limit
#: exact proves sooner (n=50: mean 0.12 s vs 0.20 s).
EXACT_SECONDS_PER_ITEM2 = 1.2e-4
#: Below this many items the exact route is taken whatever the limit (n=32:
#: proven in 0.05 s; at a 0.05 s limit certify was +0.09 %).
EXACT_ALWAYS_BELOW_ITEMS = 40
#: Under a time limit ``auto`` runs its settled cells (:data:`jra_jax.lp_ppr.SETTLED_KS`)
#: from this many *items* on (``settled=None``). Mean deviation, shared experiments
#: 1000-1009, without / with them: n=100 at 0.3 s +0.0068 / +0.0161 %, at 1 s
#: +0.0016 / +0.0051 % (the whole instance is a cheap cell there already); n=200 at
#: 0.5 s +0.1512 / +0.0655 %, at 1 s +0.0221 / +0.0080 %.
SETTLED_FROM_ITEMS = 150
#: Below SETTLED_FROM_ITEMS, when less than this many seconds per item are
#: left as LP-PPR starts (``settled=None``), one settled cell at
#: SETTLED_FIRST_K comes *before* the first grid pass: there the grid's
#: 50-item cells take the whole budget and fix what lies inside one cell
#: only, while the unsettled nodes (80-103 of 202 at n=100) are one MIP of
#: 5-200 ms. Mean deviation, alternated per instance in one process, grid
#: first / settled cell first (shared n=100 1000-1019; generated n=50 seeds
#: 1-20; typed n=100 K=5 1000-1019): n=100 at 0.1 s +0.3714 / +0.1460 %
#: (2/20 and 13/20 within 0.05 %), at 0.15 s +0.1490 / +0.0502 %, at 0.2 s
#: +0.0162 / +0.0164 %, at 0.3 s +0.0053 / +0.0114 % (hence the time rule);
#: typed n=100 at 0.1 s +0.0454 / +0.0211 %; n=50 at 0.05 s +0.2079 /
#: +0.2110 %, at 0.1 s +0.0011 / +0.0011 %. Not from 150 items on, where
#: the settled cells follow the first pass: n=300 at 1 s +0.0164 / +0.0202
#: %, n=200 at 0.3 s +0.1574 / +0.1606 %. Capping the cell at 40 % or 60 %
#: of the time left, n=100 at 0.1 s: +0.2287 / +0.2363 % (interrupted, it
#: rarely has a better tour yet).
SETTLED_FIRST_SECONDS_PER_ITEM = 1.5e-3
SETTLED_FIRST_K = 4
#: From this many *items* on, ``auto`` runs JAR-merge on 10 nearest pairs and the
#: large-cell LP-PPR schedule (n=2000: one pass does in 15 s what SLPPR does in 60 s).
LARGE_FROM_ITEMS = 500
#: Under a time limit ``auto`` runs JAR-merge only when asked (``jar_merge=True``), and
#: gives it at most this share of the time left:
#: one reconnection of all of N_clc grows fast with n, and LP-PPR after the bound
#: gains far more per second (n=5000: JAR-merge 0.4365 -> 0.4017 % in 173 s, then
#: LP-PPR's first pass 0.4017 -> 0.0644 % in 44 s; n=10000 at 1200 s: JAR-merge
#: took 955 s, the bound got the last 87 s, and the proven gap was 0.86 %).
JAR_MERGE_SHARE = 0.1
#: Above this many *pairs* (m = n + 1) the symmetric greedy merge looks at each edge's
#: MERGE_NEAR_K nearest edges instead of all (E, E) pairs (n=1000: 19 s for the dense one).
MERGE_NEAR_ABOVE_PAIRS = 500
MERGE_NEAR_K = 24
#: ``auto``'s certify route merges on this many nearest edges at every size:
#: its exact stages make up the weaker start, and the time goes to them (n=300,
#: 1000-1009, at 1 s: mean +0.32/+0.34 % with the dense merge, +0.16/+0.19 %
#: with 16, +0.22 % with 8; n=300 merge 0.22 s -> 0.02 s).
AUTO_MERGE_NEAR_K = 16
#: Above this many *pairs* 2-opt only tries moves adding an edge to one of a node's
#: TWO_OPT_NEAR_K nearest (n=2000: the full (2m)² evaluation per move took 40 s); JAR-merge
#: restricts N_clc's reconnection to the 10 nearest pairs from the same size on.
TWO_OPT_NEAR_ABOVE_PAIRS = 500
TWO_OPT_NEAR_K = 16

#: Rounds of comb separation in the bound, after the subtour LP has converged
#: (:mod:`jra_jax.combs`) ...
COMB_ROUNDS = 20
#: ...from this many items on (``comb_rounds=None``, the default). They close
#: 15-30 % of the subtour LP's gap, which pays where certification dominates:
#: n=1000 seed 1, 71.0 s -> 67.5 s (certification 19.3 s -> 13.2 s). At n=300
#: they did not (1000-1009 in one run: total 81.7 s without, 86.9 s with).
COMBS_FROM_ITEMS = 500
#: ...and only without a time limit or with at least this many seconds per
#: item left when the bound starts: combs pay in certification, and a short
#: budget is better spent on the tour (n=1000 seeds 1-3 at 10 s: mean
#: +0.337 % without them, +0.485 % with them). n=5000 at 600 s has about
#: 400 s left there and keeps them (0.0283 % -> 0.0267 % proven).
COMBS_SECONDS_PER_ITEM = 0.06
#: Rounds of path-cover rows (:mod:`jra_jax.pathcuts`) in the bound: directed
#: path covers with two kinds of pair, path forests of edges with one. In
#: ``auto`` the K = 1 rows follow the combs' time rule (not their size rule):
#: n=300 at 1 s cannot spare the 0.3-0.6 s they add to the bound.
PATH_ROUNDS = 30
#: ...and in ``auto`` only from this many items: below it the MIPs are small
#: enough without them, and their separation costs more than they save (tray
#: n=60 with 3 types, 1000-1009: median 0.76 s without, 1.20 s with; the
#: bound of 1004 0.2 s longer and its certifications 0.84 → 0.23 s without).
PATHS_FROM_ITEMS = 150

#: ``auto`` certifies only when the pairs that survive reduced-cost fixing, at
#: this many seconds each, fit in the time left: certification is an LP over
#: them from scratch, then a MIP built pair by pair, and it improves nothing
#: until it ends (n=5000 at 600 s: 1.07 M pairs, LP 180 s, MIP building 118 s
#: with 219 s left). Otherwise the time goes to more LP-PPR passes
#: (:data:`jra_jax.lp_ppr.EXTRA_SHIFTS`), which shrink the survivors.
CERTIFY_SECONDS_PER_PAIR = 4e-4

#: ``auto`` solves this many LP-PPR cells side by side unless told otherwise,
#: fewer when the process may use fewer cores. Measured on 2 cores, in
#: threads (generated n=1000 seeds 1-3 at 10 s: +0.2158 % with one,
#: +0.0680 % with two; n=2000 seed 1 at 60 s: +0.0288 % -> +0.0091 %).
DEFAULT_WORKERS_AT_MOST = 2
BACKENDS = ("mip", "mip-highs", "cpsat")
LP_SOLVERS = ("HIGHS-WARM", "HIGHS", "CLARABEL")
CANDIDATES = ("lp", "knn")
ROUTES = ("size", "exact", "certify")
PARALLEL = ("threads", "processes")


def default_workers() -> int:
    """``auto``'s default ``workers``: the cores this process may use, at most :data:`DEFAULT_WORKERS_AT_MOST`."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        cores = os.cpu_count() or 1
    return max(1, min(DEFAULT_WORKERS_AT_MOST, cores))


def _check(cond: bool, message: str) -> None:
    if not cond:
        raise InputError(message)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def parse_alphas(value: Any) -> tuple[float, ...]:
    """Large-α fractions from a float, a sequence, ``"0.015,0.15"``, or None / ``"none"`` (none)."""
    if value is None or (isinstance(value, str) and value.strip().lower() in ("", "none")):
        return ()
    try:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            out = (float(value),)
        elif isinstance(value, str):
            out = tuple(float(a) for a in value.split(",") if a.strip())
        else:
            out = tuple(float(a) for a in value)
    except (TypeError, ValueError):
        raise InputError(f"alpha: {value!r} is not a number or a comma list of numbers") from None
    _check(all(0.0 <= a <= 1.0 for a in out), f"alpha: every value must lie in [0, 1], got {value!r}")
    return out


def parse_schedule(value: Any) -> tuple[tuple[int, int], ...]:
    """LP-PPR passes from ``((k, per_cell), ...)``, ``"4@250,6@600"`` or None / ``"none"``."""
    if value is None or (isinstance(value, str) and value.strip().lower() in ("", "none")):
        return ()
    try:
        if isinstance(value, str):
            value = [part.split("@") for part in value.split(",")]
        out = tuple((int(k), int(c)) for k, c in value)
    except (TypeError, ValueError):
        raise InputError(f"lp_ppr must look like '4@250,6@600' (k@items per cell), got {value!r}") from None
    _check(all(k >= 1 and c >= 1 for k, c in out), f"lp_ppr needs k >= 1 and items per cell >= 1, got {value!r}")
    return out


@dataclass(frozen=True)
class MergeOptions:
    """``merge``: two-way assignment, greedy cycle merging, then local search.

    two_opt : bool
        Run the local search after the merge (2-opt on symmetric instances,
        or-opt and same-type swaps on directed ones). False: the paper's merge alone.
    three_opt : bool
        Then sequential 3-opt on 5 candidates per node (:mod:`jra_jax.kopt`),
        any instance without spare placeholders. Off by default: n=300 tours
        improve from +0.77 % to +0.59 % above the optimum in about 0.02 s,
        but tracing its kernels costs about 0.5 s per process, and after the
        exact stages of ``auto`` the difference is lost in the noise.
    ils : bool
        Also kick the 3-opt optimum with double bridges until the stop
        criterion says stop (needs a time limit; implies ``three_opt``).
    """

    two_opt: bool = True
    three_opt: bool = False
    ils: bool = False

    def __post_init__(self) -> None:
        for name in ("two_opt", "three_opt", "ils"):
            value = getattr(self, name)
            _check(isinstance(value, bool), f"{name} must be True or False, got {value!r}")


@dataclass(frozen=True)
class ExactOptions(MergeOptions):
    """``exact``: merge, then the whole instance on the exact layer.

    backend : str
        ``"mip"`` (GLOP cuts then SCIP branch-and-cut), ``"mip-highs"`` or ``"cpsat"``.
    threads : int
        Threads of each HiGHS and CP-SAT call. SCIP's branch-and-cut with
        lazy subtour rows always runs one thread (with two, SCIP rejects rows
        added from its callback).
    """

    backend: str = "mip"
    threads: int = 1

    def __post_init__(self) -> None:
        super().__post_init__()
        _check(self.backend in BACKENDS, f"backend: {self.backend!r} is not one of {', '.join(BACKENDS)}")
        _check(_is_int(self.threads) and self.threads >= 1, f"threads must be a whole number >= 1, got {self.threads!r}")


@dataclass(frozen=True)
class PaperOptions(ExactOptions):
    """``paper``: merge → JAR-merge → SLPPR passes → bound → Large-α.

    jar_merge : bool
        PPR on N_clc after the merge.
    jar_k : int or None
        JAR-merge on each node's ``jar_k`` nearest pairs; None: all pairs up to
        :data:`TWO_OPT_NEAR_ABOVE_PAIRS` pairs, 10 above.
    radius, n_in : float
        SLPPR circle radius r_r, or ``n_in`` items per circle (paper eq. 7; overrides radius).
    step : int
        n_stp, pairs between waypoints.
    polish_rounds : int
        SLPPR passes.
    alpha : tuple of float
        Large-α fractions, run in turn (``()`` skips Large-α).
    k : int
        Candidate neighbours for Large-α with ``candidates="knn"``.
    candidates : str
        ``"lp"``: Large-α on the pairs surviving reduced-cost fixing; ``"knn"``: k nearest.
    circle_time_limit : float or None
        Seconds per SLPPR circle.
    skip_unchanged : bool
        Later passes skip circles nothing has touched since.
    lp_solver : str
        LP of the bound: ``"HIGHS-WARM"``, ``"HIGHS"`` or ``"CLARABEL"``.
    comb_rounds : int or None
        Rounds of comb separation in the bound (0: the subtour LP alone);
        None: :data:`COMB_ROUNDS` from :data:`COMBS_FROM_ITEMS` items on when
        the time limit allows (:data:`COMBS_SECONDS_PER_ITEM`), else 0.
    """

    jar_merge: bool = True
    jar_k: int | None = None
    radius: float = 0.2
    n_in: float | None = None
    step: int = 3
    polish_rounds: int = 2
    alpha: tuple[float, ...] = (0.15,)
    k: int = 10
    candidates: str = "lp"
    circle_time_limit: float | None = 10.0
    skip_unchanged: bool = True
    lp_solver: str = "HIGHS-WARM"
    comb_rounds: int | None = None
    #: Whether ``jar_merge=None`` (decide by size) is allowed; ``auto`` allows it.
    _jar_merge_by_size: ClassVar[bool] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "alpha", parse_alphas(self.alpha))
        _check(isinstance(self.jar_merge, bool) or (self.jar_merge is None and self._jar_merge_by_size),
               f"jar_merge must be True or False, got {self.jar_merge!r}")
        _check(self.jar_k is None or (_is_int(self.jar_k) and self.jar_k >= 1),
               f"jar_k must be None or a whole number >= 1, got {self.jar_k!r}")
        _check(isinstance(self.radius, (int, float)) and self.radius > 0, f"radius must be positive, got {self.radius!r}")
        _check(self.n_in is None or (isinstance(self.n_in, (int, float)) and self.n_in > 0),
               f"n_in must be positive, got {self.n_in!r}")
        _check(_is_int(self.step) and self.step >= 1, f"step must be a whole number >= 1, got {self.step!r}")
        _check(_is_int(self.polish_rounds) and self.polish_rounds >= 0,
               f"polish_rounds must be a whole number >= 0, got {self.polish_rounds!r}")
        _check(_is_int(self.k) and self.k >= 1, f"k must be a whole number >= 1, got {self.k!r}")
        _check(self.candidates in CANDIDATES, f"candidates must be 'lp' or 'knn', got {self.candidates!r}")
        _check(self.circle_time_limit is None or self.circle_time_limit > 0,
               f"circle_time_limit must be positive or None, got {self.circle_time_limit!r}")
        _check(self.lp_solver in LP_SOLVERS, f"lp_solver: {self.lp_solver!r} is not one of {', '.join(LP_SOLVERS)}")
        _check(self.comb_rounds is None or (_is_int(self.comb_rounds) and self.comb_rounds >= 0),
               f"comb_rounds must be None or a whole number >= 0, got {self.comb_rounds!r}")


@dataclass(frozen=True)
class AutoOptions(PaperOptions):
    """``auto``: heuristic, bound, LP-PPR, certification; the paper options apply to its heuristic.

    route : str
        ``"size"`` (default): ``"exact"`` below :data:`EXACT_BELOW_ITEMS`
        items, ``"certify"`` from there on, and also below it when the time
        limit is shorter than the exact layer is expected to need
        (:data:`EXACT_SECONDS_PER_ITEM2`). ``"exact"``: the ``exact`` method.
        ``"certify"``: heuristic → bound → LP-PPR → certification on the
        pairs that survive reduced-cost fixing.
    lp_ppr : tuple of (k, items per cell), or None
        LP-PPR passes; None picks the schedule by size (:mod:`jra_jax.lp_ppr`).
    workers : int or None
        LP-PPR cells solved side by side (1: one after another). None
        (default): :func:`default_workers`, the cores this process may use,
        at most two. ``jra batch`` with several workers runs one instance
        per core, and gives each solve one.
    parallel : str
        How ``workers`` > 1 run: ``"threads"`` (default), or ``"processes"``.
        SCIP, GLOP and HiGHS release the GIL while they solve, so threads
        share the cells' solver time with no start-up; spawned processes
        cost about 1.5 s to start and copy each cell's problem, but a crash
        in a native library there loses one cell, not the solve. Generated
        n=1000 seeds 1-3 at 10 s: mean +0.2158 % with one worker, +0.0680 %
        with two threads, +0.0695 % with two processes (docs/history.md).
    settled : bool or None
        After the first LP-PPR pass, cells of the nodes the bound's LP has not
        settled (:data:`jra_jax.lp_ppr.SETTLED_KS`). None (default): under a
        time limit, from :data:`SETTLED_FROM_ITEMS` items on, without spare
        placeholders (tray n=200 seeds 1-3: certified in 45 / 125 / 133 s
        with them, 44 / 95 / 106 s without); below that, one such cell
        before the first pass when the time left is short
        (:data:`SETTLED_FIRST_SECONDS_PER_ITEM`). False: none at all.
    jar_merge : bool or None
        None: from :data:`LARGE_FROM_ITEMS` items on, without a time limit
        (under one, LP-PPR's first pass gains more in the same time: n=1000
        at 10 s, JAR-merge took 0.9 s and improved none of six tours).
    polish_rounds, alpha, n_in
        As in :class:`PaperOptions`, with ``auto``'s defaults: no SLPPR pass, no
        Large-α (certification covers it), 38 items per circle when a pass is asked for.
    """

    route: str = "size"
    lp_ppr: Any = None
    workers: int | None = None
    parallel: str = "threads"
    settled: bool | None = None
    jar_merge: bool | None = None
    polish_rounds: int = 0
    alpha: tuple[float, ...] = ()
    n_in: float | None = 38.0
    _jar_merge_by_size: ClassVar[bool] = True

    def __post_init__(self) -> None:
        super().__post_init__()
        _check(self.route in ROUTES, f"route: {self.route!r} is not one of {', '.join(ROUTES)}")
        if self.lp_ppr is not None:
            object.__setattr__(self, "lp_ppr", parse_schedule(self.lp_ppr))
        if self.workers is None:
            object.__setattr__(self, "workers", default_workers())
        _check(_is_int(self.workers) and self.workers >= 1, f"workers must be a whole number >= 1, got {self.workers!r}")
        _check(self.parallel in PARALLEL, f"parallel: {self.parallel!r} is not one of {', '.join(PARALLEL)}")
        _check(self.settled is None or isinstance(self.settled, bool),
               f"settled must be True, False or None, got {self.settled!r}")


OPTIONS: dict[str, type[MergeOptions]] = {"merge": MergeOptions, "exact": ExactOptions,
                                          "paper": PaperOptions, "auto": AutoOptions}


def options_for(method: str, options: dict[str, Any]) -> MergeOptions:
    """The validated options object of ``method``; unknown keys raise, naming the valid ones."""
    cls = OPTIONS[method]
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(options) - names)
    if unknown:
        raise InputError(f"unknown option(s) for method {method!r}: {', '.join(unknown)} "
                         f"(valid: {', '.join(sorted(names))})")
    if method == "auto" and "radius" in options and "n_in" not in options:
        options = {**options, "n_in": None}  # an explicit radius wins over auto's n_in default
    return cls(**options)


def field_names(method: str) -> set[str]:
    """Names of the options ``method`` accepts."""
    return {f.name for f in dataclasses.fields(OPTIONS[method])}

