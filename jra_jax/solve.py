"""The solver's entry point: ``solve(instance, method, stop, **options) -> Result``.

A method is a function that takes the instance and a :class:`SolveContext`
and returns the best tour; it records its stages on the context as it goes.
``solve`` validates the options (:mod:`jra_jax.options`) before any stage
runs, times the whole call, validates the tour and builds the
:class:`~jra_jax.result.Result`.

Every method is deterministic: the same instance and options give the same
tour. (There is no ``seed``: no stage makes a random choice.)
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .errors import InputError, NoTourFound, SolverError, TourError
from .instance import Instance
from .local_search import local_search, pair_reversals
from .merge import MergeResult, initial_tour
from .moves import two_opt_tour
from .options import (AUTO_MERGE_NEAR_K, CERTIFY_SECONDS_PER_PAIR, COMB_ROUNDS, COMBS_FROM_ITEMS, COMBS_SECONDS_PER_ITEM,
                      EXACT_ALWAYS_BELOW_ITEMS, EXACT_BELOW_ITEMS, EXACT_SECONDS_PER_ITEM2, JAR_MERGE_SHARE,
                      LARGE_FROM_ITEMS, MERGE_NEAR_ABOVE_PAIRS, PATH_ROUNDS, PATHS_FROM_ITEMS, SETTLED_FIRST_K,
                      SETTLED_FIRST_SECONDS_PER_ITEM, SETTLED_FROM_ITEMS, TWO_OPT_NEAR_ABOVE_PAIRS,
                      AutoOptions, ExactOptions, MergeOptions, PaperOptions, options_for)
from .result import Result, Stage, relative_gap
from .status import FEASIBLE, INFEASIBLE, NO_SOLUTION, OPTIMAL, meets, slack
from .stop import AnyOf, Earlier, MaxRuntime, NoLimit, StoppingCriterion
from .tour import Tour, validate


@dataclass
class SolveContext:
    """What a method may use and record: stop criterion, typed options, stages, bound, status."""

    stop: StoppingCriterion
    options: MergeOptions
    stages: list[Stage] = field(default_factory=list)
    lower_bound: float | None = None
    status: str = FEASIBLE
    stats: dict = field(default_factory=dict)
    #: A comb bound for the reported bound is due before LP-PPR's last pass (:func:`_comb_bound_stage`).
    comb_bound_due: bool = False
    #: The heuristic's tour when LP rounding replaced it (:func:`_lp_rounding_stage`): the settled-first
    #: cell also frees the nodes it leaves unsettled (a rounded tour agrees with the LP by construction).
    unrounded: "Tour | None" = None
    #: Called with each stage as it ends and the seconds since the solve began (``solve(progress=...)``).
    progress: "Callable[[Stage, float], None] | None" = None
    began: float = field(default_factory=time.perf_counter)
    #: A sub-instance's context (:meth:`sub`): how its stage names read among the parent's stages.
    name_prefix: str = ""
    name_suffix: str = ""

    def stage(self, name: str, instance: Instance, tour: Tour, t0: float) -> None:
        """Record that stage ``name`` started at ``t0`` and produced ``tour``."""
        self.record(Stage(name, tour.cost(instance), time.perf_counter() - t0, tour, self.lower_bound))

    def record(self, stage: Stage) -> None:
        """Append ``stage`` and report it to ``progress``."""
        self.stages.append(stage)
        if self.progress is not None:
            self.progress(stage, time.perf_counter() - self.began)

    def sub(self, prefix: str = "", suffix: str = "") -> "SolveContext":
        """A context for a sub-instance (same clock and options) whose stages are reported as this solve's,
        named ``prefix + name + suffix`` as :func:`_lift_stages` records them; the sub-instance's bounds are
        not this instance's."""
        child = SolveContext(stop=self.stop, options=self.options, name_prefix=prefix, name_suffix=suffix)
        if self.progress is not None:
            def forward(st: Stage, _elapsed: float) -> None:
                self.progress(Stage(child.parent_name(st.name), st.cost, st.seconds, None, self.lower_bound),
                              time.perf_counter() - self.began)

            child.progress = forward
        return child

    def parent_name(self, name: str) -> str:
        """Stage ``name`` of this (sub-instance's) context as the parent's stages list it."""
        return self.name_prefix + name + self.name_suffix

    def raise_bound(self, value: float | None, tour: Tour, instance: Instance) -> None:
        """Keep the best lower bound known (never above the tour's cost)."""
        if value is not None:
            value = min(value, tour.cost(instance))
            self.lower_bound = value if self.lower_bound is None else max(self.lower_bound, value)


Method = Callable[[Instance, SolveContext], Tour]


def _merge_stages(instance: Instance, ctx: SolveContext, near: int | None = None,
                  or_opt: bool = False) -> tuple[MergeResult, Tour]:
    """Algorithm 1 (stage "merge", with the two-matching bound), then the local search.

    ``near`` is :func:`~jra_jax.merge.initial_tour`'s (default: by size).
    ``or_opt``: on symmetric instances, or-opt alternates with the 2-opt
    (:data:`SYMMETRIC_OR_OPT_UP_TO_PAIRS`).
    """
    t0 = time.perf_counter()
    # auto's workers (the cores it may use) also run the merge's independent assignments side by side.
    merged = initial_tour(instance, near=near, threads=getattr(ctx.options, "workers", 1), **_merge_clock(ctx))
    ctx.lower_bound = merged.lower_bound
    ctx.stage("merge", instance, merged.tour, t0)
    ctx.stats.update(n_cycles=merged.n_cycles, n_clc=int(len(merged.n_clc)))
    tour = merged.tour
    if ctx.options.two_opt and not ctx.stop():
        t0 = time.perf_counter()
        if instance.is_directed:
            # 2-opt reverses segments, which turns carry arcs into empty
            # moves; or-opt and same-type swaps keep every arc's direction.
            tour, moves = local_search(instance, tour, stop=ctx.stop)
            ctx.stage("or-opt", instance, tour, t0)
            ctx.stats["or_opt_moves"] = moves
        else:
            tour, moves = two_opt_tour(instance, tour, stop=ctx.stop)
            if or_opt and instance.m <= SYMMETRIC_OR_OPT_UP_TO_PAIRS:
                tour, moves, ctx.stats["or_opt_moves"] = _with_or_opt(instance, tour, moves, ctx.stop)
            ctx.stage("2-opt", instance, tour, t0)
            ctx.stats["two_opt_moves"] = moves
    if (ctx.options.three_opt or ctx.options.ils) and not ctx.stop():
        ils = ctx.options.ils
        tour = _three_opt_stage(instance, ctx, tour, "3-opt + kicks" if ils else "3-opt", "three_opt", ils=ils)
    return merged, tour


#: Up to this many pairs, the 2-opt stage of a symmetric instance alternates
#: with or-opt (:func:`~jra_jax.local_search.local_search`, runs of pairs
#: moved without reversal) until neither improves. 2-opt cannot move a pair
#: as a unit: where items sit on placeholders (a tray rearranged among its
#: own slots) it found no move from a merged tour 13 % above LKH-3's, and
#: or-opt then gained 6.6 %.
SYMMETRIC_OR_OPT_UP_TO_PAIRS = 501
#: ...for at most this many or-opt rounds.
SYMMETRIC_OR_OPT_ROUNDS = 8
#: Whether those rounds also reverse blocks of pairs (each pair kept item
#: first; :func:`~jra_jax.local_search.pair_reversals`).
PAIR_REVERSALS = True


def _with_or_opt(instance: Instance, tour: Tour, moves: int, stop) -> tuple[Tour, int, int]:
    """Or-opt, pair-block reversals and 2-opt in turn from a 2-opt optimum.

    Returns the tour, the 2-opt moves and the others' (or-opt and
    :func:`~jra_jax.local_search.pair_reversals`) moves.
    """
    or_moves = 0
    for _ in range(SYMMETRIC_OR_OPT_ROUNDS):
        if stop():
            break
        tour, k = local_search(instance, tour, stop=stop)
        if PAIR_REVERSALS and not stop():
            tour, k2 = pair_reversals(instance, tour, stop=stop)
            k += k2
        or_moves += k
        if k == 0 or stop():
            break
        tour, k = two_opt_tour(instance, tour, stop=stop)
        moves += k
        if k == 0:
            break
    return tour, moves, or_moves


def _merge_method(instance: Instance, ctx: SolveContext) -> Tour:
    return _merge_stages(instance, ctx)[1]


def _exact_method(instance: Instance, ctx: SolveContext) -> Tour:
    return _exact_stage(instance, ctx, _merge_stages(instance, ctx, or_opt=True)[1])


def _exact_stage(instance: Instance, ctx: SolveContext, tour: Tour) -> Tour:
    """The whole instance on the exact layer, warm-started from ``tour``."""
    from .exact.model import expand, reconnection_problem
    from .exact.solver import solve_problem

    opt: ExactOptions = ctx.options  # type: ignore[assignment]
    t0 = time.perf_counter()
    problem = reconnection_problem(instance, tour)
    res = solve_problem(problem, time_limit=ctx.stop.time_limit(), backend=opt.backend, threads=opt.threads)
    if res.chosen is not None:
        candidate = expand(problem, res.chosen, instance.m)
        if candidate.cost(instance) <= tour.cost(instance):
            tour = candidate
    if res.bound is not None:
        ctx.raise_bound(problem.base_cost + res.bound, tour, instance)
    if res.status == OPTIMAL:
        ctx.status = OPTIMAL
    ctx.stage("exact", instance, tour, t0)
    ctx.stats.update(exact_status=res.status, lp_rounds=res.lp_rounds, mip_rounds=res.mip_rounds, cuts=res.cuts)
    return tour


def _jar_merge_stage(instance: Instance, ctx: SolveContext, merged: MergeResult, tour: Tour,
                     share: float = 1.0) -> Tour:
    """PPR on N_clc, the nodes the merge touched (paper 2.4), within ``share`` of the time left."""
    from .large_alpha import candidate_edges
    from .ppr import ppr

    opt: PaperOptions = ctx.options  # type: ignore[assignment]
    t0 = time.perf_counter()
    # Above TWO_OPT_NEAR_ABOVE_PAIRS pairs the dense reconnection of N_clc is
    # the slow part (n=1000: 80 s; n=2000: no result in 300 s); on the k
    # nearest it takes 2 s and 8 s, and later stages recover the difference.
    jar_k = opt.jar_k if opt.jar_k is not None else (10 if instance.m > TWO_OPT_NEAR_ABOVE_PAIRS else None)
    cand = candidate_edges(instance, int(jar_k)) if jar_k else None
    left = ctx.stop.time_limit()
    res = ppr(instance, tour, merged.n_clc, time_limit=None if left is None else share * left, backend=opt.backend,
              threads=opt.threads, candidates=cand)
    ctx.stage("JAR-merge", instance, res.tour, t0)
    ctx.stats["jar_merge_status"] = res.status
    return res.tour


def _polish_stages(instance: Instance, ctx: SolveContext, tour: Tour) -> Tour:
    """SLPPR passes (paper 2.5): PPR in circles along the tour."""
    opt: PaperOptions = ctx.options  # type: ignore[assignment]
    rounds = opt.polish_rounds
    if not rounds:  # (auto's default): nothing to import, JAX's circle kernel included
        return tour
    from .polish import PolishMemo, adaptive_radius, slppr_pass

    if not instance.has_coordinates:
        ctx.stats["polish"] = "skipped: SLPPR circles need coordinates"
        return tour
    radius = opt.radius if opt.n_in is None else adaptive_radius(instance.n, float(opt.n_in))
    ctx.stats["radius"] = radius
    memo = PolishMemo(instance.m) if opt.skip_unchanged else None
    for r in range(rounds):
        if ctx.stop():
            break
        t0 = time.perf_counter()
        tour, info = slppr_pass(instance, tour, radius, opt.step, stop=ctx.stop,
                                circle_time_limit=opt.circle_time_limit, backend=opt.backend,
                                threads=opt.threads, memo=memo)
        ctx.stage(f"polish {r + 1}", instance, tour, t0)
        ctx.stats[f"polish_{r + 1}"] = {"circles": info.regions, "improved": info.improved,
                                        "not_proven": info.not_proven, "skipped": info.skipped}
    return tour


def _large_alpha_stages(instance: Instance, ctx: SolveContext, tour: Tour) -> Tour:
    """Large-α (paper 2.6) for each α in turn, on the LP survivors or the k nearest."""
    from .large_alpha import large_alpha

    opt: PaperOptions = ctx.options  # type: ignore[assignment]
    candidates = cuts = None
    if opt.alpha and opt.candidates == "lp" and not ctx.stop() and _exact_layer_ready(ctx):
        candidates, bound = _bound_stage(instance, tour, ctx)
        cuts = bound.cuts
    for alpha in opt.alpha:
        if ctx.stop():
            break
        t0 = time.perf_counter()
        res = large_alpha(instance, tour, alpha, k=opt.k, candidates=candidates, time_limit=ctx.stop.time_limit(),
                          backend=opt.backend, threads=opt.threads, cuts=cuts)
        tour = res.tour
        ctx.stage(f"large α={alpha:g}", instance, tour, t0)
        ctx.stats[f"large_alpha_{alpha:g}_status"] = res.status
    return tour


def _paper_method(instance: Instance, ctx: SolveContext, near: int | None = None, jar_share: float = 1.0) -> Tour:
    """Merge → JAR-merge → SLPPR passes → Large-α, each stage recorded (``near``: the merge's, default by
    size; ``jar_share``: JAR-merge's share of the time left)."""
    opt: PaperOptions = ctx.options  # type: ignore[assignment]
    # Beyond the paper: the local search after the merge (2-opt takes it from
    # about +1.2 % to +0.8 % in well under a second; two_opt=False is the paper).
    merged, tour = _merge_stages(instance, ctx, near=near)
    jar = opt.jar_merge
    if jar is None:  # auto: by size, and only without a time limit (see AutoOptions.jar_merge)
        jar = instance.n >= LARGE_FROM_ITEMS and ctx.stop.time_limit() is None
    if jar and not ctx.stop():
        tour = _jar_merge_stage(instance, ctx, merged, tour, jar_share)
    tour = _polish_stages(instance, ctx, tour)
    return _large_alpha_stages(instance, ctx, tour)


#: Rounds of blossoms from inside the fractional components in the methods'
#: bound (trays; :func:`~jra_jax.bounds.subtour_bound`). Tray n=200 seeds 1-3,
#: whole solves alternated in one process: none 19.4-20.8 / 89.7-96.7 /
#: 68.6-70.5 s, 20 rounds 39.2 / 72.4 / 99.4 s (and 39.6 / 77.4 / 102.4 s in
#: ``bench_general.py --family tray200``), although the bound rose by
#: 0.06-0.08 % and fewer pairs survived: SCIP's tree decides. ``jra bound``
#: and :func:`~jra_jax.bounds.subtour_bound` keep the stronger default.
AUTO_ODD_CUT_ROUNDS = 0
#: Rounds of path-cover rows in the methods' bound (:mod:`jra_jax.pathcuts`);
#: the active ones are rows of the certification MIP. carry200 at 60 s: 7/10
#: certified with them, 4/10 without (median 46.9 s against 60.1 s;
#: history.md, "Path-cover inequalities"). With one kind of pair (path
#: forests) only when the combs' time rule allows (:data:`~jra_jax.options.PATH_ROUNDS`);
#: none below :data:`~jra_jax.options.PATHS_FROM_ITEMS` items.
AUTO_PATH_ROUNDS = PATH_ROUNDS


#: Below SETTLED_FROM_ITEMS items, with less than
#: SETTLED_FIRST_SECONDS_PER_ITEM · n seconds left (the settled cell will
#: come first), the bound gets at most this share of the time left: its
#: later rounds move the LP point little, and the settled cell, which
#: decides these budgets, gets their milliseconds (n=100 at 0.1 s: the bound
#: 25-49 ms, the cell 46-78 ms and short of its 87-253 ms on the misses).
#: Alternated per instance in one process, shared n=100 1000-1019, the
#: uncapped bound → this cap: at 0.1 s +0.2811 → +0.1615 % (a 0.25 cap, two
#: rounds), +0.2757 → +0.2468 / +0.2385 % (0.25 / 0.4, three rounds), +0.2166
#: → +0.1298 % (0.3, three rounds; 40 → 43 of 60 within 0.05 %); at 0.15 s
#: +0.0805 → +0.0605 %. Typed n=100 at 0.1 s the same tours (+0.0211 %),
#: generated n=50 at 0.05 s +0.3016 / +0.3000 %. None: no cap.
SHORT_BOUND_SHARE: float | None = 0.3


#: After the bound, a tour rounded from its LP point (:mod:`jra_jax.rounding`), then 2-opt,
#: replaces the tour when cheaper (:func:`_lp_rounding_stage`). Alternated per instance in one process
#: (2026-12-22, 02:0x UTC, a fast machine), off / on: n=50 seeds 1-20 at 0.05 s +0.1286 → +0.0689 %;
#: n=100 experiments 1000-1019 at 0.1 s +0.0796 → +0.0184 %; n=300 at 1 s +0.0128 → +0.0095 %;
#: generated n=1000 seeds 1-3 at 10 s +0.0060 → +0.0014 %. (With greedy joins of the path ends, an
#: hour earlier on a slow machine: +0.3492 → +0.2108, +0.2698 → +0.1549, +0.0895 → +0.0563 and
#: +0.0270 → +0.0103 %.) Without its 2-opt, n=300 at 1 s: +0.0863 against +0.0627 %.
LP_ROUNDING = True
#: ...up to this many pairs: n=2000 seeds 1-3 at 60 s gave +0.0067 % without and +0.0060 % with
#: it (seed 1 +0.0078 → +0.0081, seed 2 +0.0123 → +0.0097 %), a tie for 0.3-0.5 s of assignment,
#: merge and 2-opt; larger sizes are not measured.
LP_ROUNDING_UP_TO_PAIRS = 1001


def _lp_rounding_stage(instance: Instance, ctx: SolveContext, tour: Tour, bound) -> Tour:
    """LP rounding (:func:`~jra_jax.rounding.lp_rounding`) and 2-opt; the cheaper of it and ``tour``.

    The bound's pairs at 1 are mostly the optimum's, where the merge's
    tour after local search is 0.4-1.5 % above it (n=100). When the LP
    point is itself a tour it is the LP's optimum, and the solve ends
    proven (n=100 experiments 1007 and 1008 at 0.1 s: in 27 ms).
    """
    from .moves import two_opt_tour
    from .rounding import lp_rounding

    if not LP_ROUNDING or instance.m > LP_ROUNDING_UP_TO_PAIRS or ctx.stop():
        return tour
    t0 = time.perf_counter()
    lp = lp_rounding(instance, bound.support, bound.support_x)
    if lp is None:
        return tour
    lp, moves = two_opt_tour(instance, lp, stop=ctx.stop)
    cost = lp.cost(instance)
    ctx.stats["lp_rounding"] = {"cost": cost, "two_opt_moves": moves}
    proven = meets(cost, ctx.lower_bound)
    # Without a limit only a proof is taken: LP-PPR's cells add no pair
    # beyond the priced ones and the tour's own, and from the rounded tour
    # they lost pairs the heuristic's tour had given them (n=300 experiment
    # 1004: the last pass ended 0.04 % above the optimum, and certification
    # took 8.4 s instead of 3.0 s).
    if cost >= tour.cost(instance) or not (proven or ctx.stop.time_limit() is not None):
        return tour
    if proven:
        ctx.status = OPTIMAL
    ctx.unrounded = tour
    ctx.stage("LP rounding", instance, lp, t0)
    return lp


def _bound_stage(instance: Instance, tour: Tour, ctx: SolveContext):
    """Subtour LP bound; returns the pairs that survive reduced-cost fixing against ``tour`` and the bound."""
    from .bounds import subtour_bound
    from .exact import preload

    t0 = time.perf_counter()
    preload()  # (done by now in a solve: _exact_layer_ready) the imports count before the limits are set
    left = ctx.stop.time_limit()
    long_enough = left is None or left >= COMBS_SECONDS_PER_ITEM * instance.n
    rounds = ctx.options.comb_rounds
    if rounds is None:
        rounds = COMB_ROUNDS if instance.n >= COMBS_FROM_ITEMS and long_enough else 0
    path_rounds = AUTO_PATH_ROUNDS if instance.n >= PATHS_FROM_ITEMS and (instance.kinds == 2 or long_enough) else 0
    if SHORT_BOUND_SHARE is not None and _settled_first_due(instance, ctx):
        left = SHORT_BOUND_SHARE * left
    bound = subtour_bound(instance, tour, solver=ctx.options.lp_solver, time_limit=left, comb_rounds=rounds,
                          odd_cut_rounds=AUTO_ODD_CUT_ROUNDS, path_rounds=path_rounds)
    upper = tour.cost(instance)
    ctx.raise_bound(bound.value, tour, instance)
    survivors = bound.surviving_edges(instance, upper)
    ctx.record(Stage("bound", upper, time.perf_counter() - t0, bound=ctx.lower_bound))
    ctx.stats.update(bound=bound.value, bound_rounds=bound.rounds, bound_priced=bound.priced,
                     bound_cuts=bound.stats["cuts"], surviving_edges=int(survivors.sum()),
                     comb_rounds=rounds, bound_combs=bound.stats.get("combs", 0),
                     bound_path_rows=bound.stats.get("path_rows", 0))
    return survivors, bound


#: The bound's blossom and path-forest rows are rows of LP-PPR's whole-instance
#: cell on instances with one kind of pair (K = 1), as of certification's MIP.
#: n=300 experiments 1000-1009 without a limit, alternated in one process:
#: median 6.56 → 5.70 s, whole cells 27.6 → 22.3 s in all; tray n=200 seed 1
#: the support's whole cell 18.8 → 9.9 s (seeds 2, 3 unchanged). Not on
#: directed instances: carry-cost n=200 at 60 s, 5/10 certified with the
#: path-cover rows there against 7/10 without, the capped cells ending on
#: dearer tours (history.md, "Whole-instance cells with the bound's rows").
WHOLE_CELL_ROWS = True
#: With spare placeholders, the slots every cheaper tour uses
#: (:meth:`~jra_jax.bounds.LowerBound.required_places`, reduced-cost fixing
#: of the slacks) are not optional in certification's MIP. Tray n=200 seeds
#: 1-3, alternated in one process: 30.1 / 48.3 / 72.6 s against 29.5 / 58.2 /
#: 84.8 s (certification 9.3 / 25.8 / 46.2 s against 15.1 / 38.7 / 59.5 s).
#: Not in LP-PPR's whole cells: the support's took 7.7 / 14.4 / 22.4 s
#: without and 14.5 / 17.2 / 23.6 s with (history.md, "Required slots").
REQUIRED_PLACES = True


def _lp_ppr_stages(instance: Instance, ctx: SolveContext, tour: Tour, bound, proven,
                   passes: list[tuple[int, int, tuple[float, ...]]] | None = None, first: int = 1,
                   enough: Callable[[Tour, Tour], bool] | None = None) -> Tour:
    """LP-PPR passes on the bound's reduced costs (:mod:`jra_jax.lp_ppr`).

    ``passes`` are (k, items per cell, grid shifts); by default ``auto``'s
    schedule with the two usual shifts. Stages are named from ``first``.
    ``enough(before, after)`` true after a pass ends the passes. With the
    default schedule and the ``settled`` option (by default under a time
    limit, from :data:`~jra_jax.options.SETTLED_FROM_ITEMS` items),
    :func:`_settled_stages` follow its first pass (k of
    :data:`~jra_jax.lp_ppr.SETTLED_KS`) and precede its last (the last
    pass's k): generated n=1000 seeds 2-3 at 60 s, +0.0021 / +0.0024 %
    without the second, +0.0000 / +0.0001 % with it. Below that size,
    under a short limit (:data:`~jra_jax.options.SETTLED_FIRST_SECONDS_PER_ITEM`),
    one settled cell comes before the first pass instead. A default
    schedule's last pass that would be one whole-instance cell, with too
    little time for it (:data:`WHOLE_LAST_PASS_SECONDS_PER_ITEM`), runs as
    the pass before it on shifted grids; with settled cells after it and
    little time (:data:`ONE_SHIFT_SECONDS_PER_ITEM`), the first pass runs
    on one grid.
    """
    from .lp_ppr import (CELL_SHARE_OF_LEFT, CELL_TIME_LIMIT, DIRECTED_WHOLE_CELL_SHARE, SETTLED_KS, cell_pool,
                         grid_side, lp_ppr_pass)

    opt: AutoOptions = ctx.options  # type: ignore[assignment]
    settle = settle_first = False
    default = passes is None
    if passes is None:
        passes = [(k, per_cell, (0.0, 0.5)) for k, per_cell in _schedule(instance, opt)]
        settle = opt.settled
        if settle is None:
            # Not with spare placeholders: tray n=200 seeds 1-3 (200 s limit)
            # certified in 45 / 125 / 133 s with them, 44 / 95 / 106 s without.
            settle = ctx.stop.time_limit() is not None and instance.n >= SETTLED_FROM_ITEMS and not instance.spares
            settle_first = _settled_first_due(instance, ctx)
    last = first + len(passes) - 1
    settled_at: dict[int, float] = {}  # k -> the cost of the tour its settled cells left
    offsets: dict[int, set[float]] = {}  # grid side g -> the offsets its passes ran on
    if not passes:
        return tour
    rc = bound.reduced_costs(instance)
    rows = {"blossoms": bound.blossoms, "paths": bound.paths} if WHOLE_CELL_ROWS and not instance.is_directed else {}
    # Cells of one grid share no nodes: with workers > 1 they are solved
    # side by side (jra_jax.lp_ppr._parallel_grid).
    pool = cell_pool(opt.workers, opt.parallel) if opt.workers > 1 else None
    try:
        if settle_first and not proven(tour):
            also = ctx.unrounded
            free = _unsettled(instance, tour, bound, also)
            # ...unless the union is too many for one cell: then the rounded tour's own. Alternated,
            # n=50 seeds 1-20 at 0.05 s +0.0383 → +0.0250 % (34 → 37 of 40 within 0.05 %), n=100
            # experiments 1000-1019 at 0.1 s +0.0383 → +0.0349 % (27 → 31 of 40).
            if free is None and also is not None:
                also = None
                free = _unsettled(instance, tour, bound)
            if SETTLED_FIRST_THREE_OPT and free is None and polishes(instance):
                from .kopt import ready_for

                if ready_for(instance.m, POLISH_K, start=False, directed=instance.is_directed):
                    tour = _three_opt_stage(instance, ctx, tour, "3-opt", "settle_three_opt", k=POLISH_K,
                                            rank=np.min(rc, axis=0))
            tour = _settled_stages(instance, ctx, tour, bound, rc, proven, (SETTLED_FIRST_K,), settled_at, pool,
                                   also=also)
        for r, (k, per_cell, shifts) in enumerate(passes, first):
            if ctx.stop() or proven(tour):
                break
            # (settle is only ever on with the default schedule.)
            if ONE_SHIFT_SECONDS_PER_ITEM is not None and settle and r == first \
                    and _less_left(ctx, ONE_SHIFT_SECONDS_PER_ITEM * instance.n) and _settles(instance, bound):
                shifts = shifts[:1]  # the settled cells that follow get the second grid's time
            if ctx.comb_bound_due and r == last and r > first:
                ctx.comb_bound_due = False
                _comb_bound_stage(instance, ctx, tour)
                if ctx.stop() or proven(tour):
                    break
            if settle and r == last and r > first:
                tour = _settled_stages(instance, ctx, tour, bound, rc, proven, (k,), settled_at, pool)
                if ctx.stop() or proven(tour):
                    break
            if default and r == last and r > first and per_cell >= instance.n \
                    and _less_left(ctx, WHOLE_LAST_PASS_SECONDS_PER_ITEM * instance.n):
                k, per_cell, _ = passes[r - first - 1]
                shifts = SHIFTED_GRID
                ctx.stats["lp_ppr_shifted"] = r
            side = grid_side(instance.n, per_cell)
            # Measured on symmetric instances only (K = 1); directed ones keep their grids.
            if default and RESHIFT_SAME_GRID and instance.has_coordinates and not instance.is_directed and side > 1:
                moved = _fresh_shifts(shifts, offsets.setdefault(side, set()))
                if moved != shifts:
                    shifts = moved
                    ctx.stats.setdefault("lp_ppr_reshifted", []).append(r)
            t0, before = time.perf_counter(), tour
            later_gap = WIDE_GAP if instance.is_directed else WIDE_GAP_SYMMETRIC
            if _far_above_bound(ctx, instance, tour, WIDE_GAP_FIRST if r == first else later_gap):
                k = max(k, WIDE_K)  # the LP is far from the tour: the edges it needs are dearer in reduced cost
                ctx.stats.setdefault("lp_ppr_wide", []).append(r)
            cell_limit, left = CELL_TIME_LIMIT, ctx.stop.time_limit()
            # Measured below LARGE_FROM_ITEMS only (carry-cost n=200, typed n=300); at
            # n=1000 capping the whole-instance cell cost quality (see CELL_SHARE_OF_LEFT).
            if instance.is_directed and instance.n < LARGE_FROM_ITEMS and left is not None \
                    and per_cell >= instance.n:
                cell_limit = min(cell_limit, DIRECTED_WHOLE_CELL_SHARE * left)
            tour, info = lp_ppr_pass(instance, tour, rc, k, per_cell, cuts=bound.cuts, stop=ctx.stop,
                                     backend=opt.backend, threads=opt.threads, pool=pool, shifts=shifts,
                                     cell_share=CELL_SHARE_OF_LEFT, cell_time_limit=cell_limit, **rows)
            ctx.stage(f"LP-PPR {r}", instance, tour, t0)
            ctx.stats[f"lp_ppr_{r}"] = {"k": k, "per_cell": per_cell, "shifts": list(shifts),
                                        "cells": info.regions, "improved": info.improved,
                                        "not_proven": info.not_proven, "redone": info.redone,
                                        "failed": info.failed}
            if enough is not None and enough(before, tour):
                break
            if settle and r == first:
                tour = _settled_stages(instance, ctx, tour, bound, rc, proven, SETTLED_KS, settled_at, pool)
    finally:
        if pool is not None:
            pool.close()
    return tour


#: An LP-PPR pass uses at least WIDE_K priced pairs per node while the tour
#: is more than WIDE_GAP above the bound (WIDE_GAP_FIRST for the first pass,
#: which starts from the local search's tour). The known families start the
#: passes within 3 % of it (carry 1.5x n=200 1000-1009 1.15-2.97 %,
#: Chebyshev n=300 1000-1009 0.78-1.56 %, generated typed n=300 0.24 %, open
#: n=300 0.85 %, uniform n=300 0.94 %) and end the first within 0.5 %. Where items sit on placeholders the
#: subtour LP is weaker: n=300 (seed 7 of ``_items_on_places`` in the tests)
#: starts 24 % above it and leaves the first pass 9 % above (14.434 against
#: 13.206); after 30 s, with 4 pairs the passes ended at 13.848410, with 8
#: from the second pass at 13.577058, with 8 throughout at 13.489300 (LKH-3:
#: 13.512 with one run in 5.4 s, 13.429 with five in 24.8 s).
#: After the first pass a symmetric instance (K = 1) widens from
#: WIDE_GAP_SYMMETRIC: items on placeholders n=300 seeds 7 / 8 / 9 at 30 s
#: leave the first pass 1.6-2.0 % above the bound, and with 8 pairs from the
#: second pass end at 13.462570 / 12.834712 / 13.098986 against 13.473091 /
#: 12.918957 / 13.157805 (LKH-3 one run, seeds 7 / 8: 13.512396 /
#: 12.842207). Not on directed instances: carry-cost n=200 1003 at 20 s
#: widened its second and third passes from 1 % and ended at 34.315944
#: against 34.217144 (the other nine never widened).
WIDE_GAP_FIRST = 0.05
WIDE_GAP = 0.03
WIDE_GAP_SYMMETRIC = 0.01
WIDE_K = 8


#: Where the settled cell comes first (SETTLED_FIRST_SECONDS_PER_ITEM) but
#: the tour leaves too many nodes unsettled for it
#: (:data:`~jra_jax.lp_ppr.SETTLED_MAX_SHARE`; the 2-opt tour 1.3-4 % above
#: the optimum), the final 3-opt's descent on the bound's reduced costs runs
#: first, when compiled (3-5 ms at n=50). Mean deviation without / with,
#: alternated per instance in one process, four rounds: generated n=50
#: seeds 1-20 at 0.05 s +0.2341 / +0.1882 % (60 / 62 of 80 within 0.05 %),
#: shared n=100 1000-1019 at 0.1 s +0.1355 / +0.1109 % (51 / 56). Before
#: every settled-first cell instead: +0.1860 % and +0.1160 % (57, 55).
SETTLED_FIRST_THREE_OPT = True


#: The default schedule's last pass is one whole-instance cell where its
#: cells hold n items or more (n=300's 4@300, n=500-1000's 8@1000). With
#: less than this many seconds per item left it is the pass before it
#: again, on grids shifted by SHIFTED_GRID (a quarter cell from the usual
#: 0 and 0.5): at n=1000 under 10 s the whole cell got 0.2-2.5 s and
#: finished in none of 9 runs. Generated n=1000 seeds 1-3 at 10 s,
#: alternated in one process, five rounds: seed 3 +0.0044-0.0108 % with
#: the whole cell, +0.0001 % in three rounds of five and +0.0065 % in two
#: with the shifted grid; seeds 1 and 2 within their run-to-run spread
#: (one outlier each way, +0.0929 / +0.0733 %, from the first pass). n=300
#: at 1 s +0.0195 / +0.0199 % (two rounds of 1000-1019), at 3 s +0.0065 /
#: +0.0056 %. At 60 s the whole cell starts with 5-25 s left and stays.
WHOLE_LAST_PASS_SECONDS_PER_ITEM = 0.005
SHIFTED_GRID = (0.25, 0.75)

#: On a symmetric instance, a default-schedule pass on a grid of as many
#: cells as an earlier pass's (n=1000: 4@250 and 6@600 are both 2 x 2) runs
#: on offsets no earlier pass of that grid ran on (:func:`_fresh_shifts`),
#: so that its borders are not the ones the earlier pass could not cross.
#: n=1000 seed 2 at 60 s ended
#: +0.0006 % above the optimum on a non-sequential 5-exchange in two pieces
#: 0.2 apart, cut by both grids' borders (x = 0.25, y = 0.5), that the
#: settled cells could not make (two of its pairs are at 1 in the LP) and
#: the whole-instance cell had no time for. Alternated per instance in one
#: process (2026-12-22): generated n=1000 at 60 s, seeds 1-3 two rounds
#: +0.0002 → +0.0000 % (seed 2 at 0 in both), seeds 4-9 better on one and
#: equal on five; at 10 s seeds 4-11 better on five and equal on three,
#: seeds 1-3 (three rounds) +0.0009 → +0.0016 % (seed 2 worse); shared n=200
#: at 0.5 s +0.0083 → +0.0089 % (1019 only) and without a limit 25.1 / 25.7 s
#: in all, 20/20 certified in both.
RESHIFT_SAME_GRID = True
#: The grid offsets, in cells, that :func:`_fresh_shifts` chooses from, in order.
GRID_OFFSETS: tuple[tuple[float, float], ...] = ((0.0, 0.5), SHIFTED_GRID, (0.125, 0.625), (0.375, 0.875))


def _fresh_shifts(shifts: tuple[float, ...], used: set[float]) -> tuple[float, ...]:
    """``shifts``, or the first of :data:`GRID_OFFSETS` (as many) none of which is in ``used``; adds them to ``used``.

    Falls back to ``shifts`` when every offset set meets ``used``.
    """
    if used & set(shifts):
        for offsets in GRID_OFFSETS:
            if not used & set(offsets):
                shifts = offsets[:len(shifts)]
                break
    used.update(shifts)
    return shifts


#: With less than this many seconds per item left when the default
#: schedule's first pass starts, and settled cells after it, the pass runs
#: on its unshifted grid only. The second grid's cells mostly catch what
#: crosses the first grid's borders, and the settled cell, which holds every
#: node the LP leaves open wherever it lies, catches that too, with their
#: time. Mean deviation with both grids / one, variants alternated per
#: instance in one process (2026-12-21): shared n=300 1000-1019 at 1 s
#: +0.0188 / +0.0135 % (two rounds; 38 / 40 of 40 within 0.05 %) and
#: +0.0137 / +0.0117 % (three rounds); typed n=300 (3 types) 1000-1009 at
#: 1 s +0.0160 / +0.0012 % (two rounds); shared n=200 1000-1019 at 0.5 s
#: +0.0361 / +0.0294 % (two rounds). Not more: n=300 at 2 s with one grid
#: below 0.01 s per item, +0.0079 / +0.0085 % (a tie); generated n=1000
#: seeds 1-3 at 10 s likewise, +0.0036 / +0.0174 % (three rounds). Only
#: where settled cells can run (:func:`_settles`): carry-cost n=200 at 3 s,
#: whose LP no tour settles on 77-83 % of the nodes, went +0.9336 → +1.1558 %
#: with one grid (two rounds).
ONE_SHIFT_SECONDS_PER_ITEM: float | None = 0.005


def _settled_first_due(instance: Instance, ctx: SolveContext) -> bool:
    """Whether the time left calls for the settled cell before LP-PPR's grid passes (the ``settled``
    option at its default, below :data:`~jra_jax.options.SETTLED_FROM_ITEMS` items, no spare placeholders,
    less than :data:`~jra_jax.options.SETTLED_FIRST_SECONDS_PER_ITEM` · n seconds left). Only ``auto``
    has settled cells: the ``paper`` method's bound (Large-α's candidates) is never due."""
    return (isinstance(ctx.options, AutoOptions) and ctx.options.settled is None and instance.n < SETTLED_FROM_ITEMS
            and not instance.spares and _less_left(ctx, SETTLED_FIRST_SECONDS_PER_ITEM * instance.n))


def _less_left(ctx: SolveContext, seconds: float) -> bool:
    """Whether the solve has a time limit and less than ``seconds`` of it is left."""
    left = ctx.stop.time_limit()
    return left is not None and left < seconds


def _settles(instance: Instance, bound) -> bool:
    """Whether settled cells can run on the bound's LP point: at most
    :data:`~jra_jax.lp_ppr.SETTLED_MAX_SHARE` of the nodes are ones no tour settles."""
    from .lp_ppr import SETTLED_MAX_SHARE, never_settled

    never = never_settled(instance, bound.support, bound.support_x)
    return len(never) <= SETTLED_MAX_SHARE * (instance.m + instance.mp)


def _unsettled(instance: Instance, tour: Tour, bound, also: Tour | None = None) -> np.ndarray | None:
    """The nodes ``tour`` (or ``also``) leaves unsettled in the bound's LP point, or None when they are more than a
    settled cell takes (:data:`~jra_jax.lp_ppr.SETTLED_MAX_SHARE` of all: the whole instance in all but name)."""
    from .lp_ppr import SETTLED_MAX_SHARE, unsettled_nodes

    free = unsettled_nodes(instance, tour, bound.support, bound.support_x)
    if also is not None:
        free = np.union1d(free, unsettled_nodes(instance, also, bound.support, bound.support_x))
    return None if len(free) > SETTLED_MAX_SHARE * (instance.m + instance.mp) else free


def _far_above_bound(ctx: SolveContext, instance: Instance, tour: Tour, share: float) -> bool:
    """Whether ``tour`` costs more than ``share`` of itself above the best bound known."""
    cost = tour.cost(instance)
    return ctx.lower_bound is not None and cost - ctx.lower_bound > share * cost


#: A later k of one call of :func:`_settled_stages` (SETTLED_KS's 4 after
#: its 3) runs only with at least this many seconds per unsettled node left.
#: Generated n=2000 at 60 s: its one cell of 900-1,250 nodes took 12-30 s of
#: the time left (seed 2: all of it, unproven), and without it seeds 1-3
#: went +0.0051 → −0.0004 % (one round alternated, against `auto`'s 240 s
#: tours; 0.024-0.051 s per node were left). The later k made no difference
#: where this skips it: shared n=300 at 1 s +0.0084 / +0.0089 % (two rounds,
#: 1000-1019), generated n=1000 seeds 1-3 at 10 s and 60 s identical. Long
#: runs (n=2000 at 600 s: 0.4 s per node) keep it, unmeasured without it.
SETTLED_LATER_SECONDS_PER_NODE = 0.1


def _settled_stages(instance: Instance, ctx: SolveContext, tour: Tour, bound, rc: np.ndarray, proven,
                    ks: tuple[int, ...], done: dict[int, float], pool=None, also: Tour | None = None) -> Tour:
    """One cell of every node the LP has not settled, at each k of ``ks`` in turn (k priced pairs per node).

    A node is settled when both its tour edges are at 1 in the bound's LP
    point (:func:`~jra_jax.lp_ppr.unsettled_nodes`): edges between settled
    nodes stay, and the rest of the instance is one cell, however far apart
    its pieces lie. The tour's remaining differences from the optimum after
    the first pass are mostly one piece spanning the instance (n=300, 1 s:
    158 nodes over 0.99 × 0.97 of the box on experiment 1002), which no
    grid cell holds; the whole instance is a MIP of 0.6-5 s there, the
    unsettled part one of 0.2-2.3 s.

    Above :data:`~jra_jax.lp_ppr.SETTLED_SPLIT_ABOVE` unsettled nodes, with
    less than :data:`~jra_jax.lp_ppr.SETTLED_SPLIT_SECONDS_PER_NODE` per node
    left or more than :data:`~jra_jax.lp_ppr.SETTLED_ONE_CELL_MAX` of them, the cell is split into the unsettled nodes' connected pieces
    (:func:`~jra_jax.lp_ppr.unsettled_pieces`), solved in ``pool`` two at a
    time. ``done`` maps each k to the cost its cells left; a k whose cells
    left this very tour is not solved again (and ``done`` is updated). A k
    after the first of ``ks`` waits for :data:`SETTLED_LATER_SECONDS_PER_NODE`.

    ``also``, a second tour, frees the nodes it leaves unsettled too: the
    settled-first cell gets the heuristic's tour when LP rounding replaced
    it, since a rounded tour settles most nodes by construction. n=100
    experiments 1000-1019 at 0.1 s, two rounds, in one process (LP rounding
    with greedy joins, its first version): +0.2452 %
    (9/40 within 0.05 %) without it, +0.1972 % (16/40) with it, +0.2745 %
    (18/40) without rounding. Not after LP-PPR's first pass (n ≥ 150),
    where n=300 at 1 s gave +0.0528 % with it and +0.0346 % without.
    """
    from .lp_ppr import (SETTLED_ONE_CELL_MAX, SETTLED_PIECE_CAP, SETTLED_SPLIT_ABOVE,
                         SETTLED_SPLIT_SECONDS_PER_NODE, SETTLED_SPLIT_SHARE, lp_ppr_cells, priced_neighbours,
                         unsettled_pieces, with_tour)
    from .ppr import ppr

    opt: AutoOptions = ctx.options  # type: ignore[assignment]
    for i, k in enumerate(ks):
        if ctx.stop() or proven(tour):
            break
        if done.get(k) == tour.cost(instance):
            continue
        t0 = time.perf_counter()
        free = _unsettled(instance, tour, bound, also)
        if free is None or len(free) == 0:
            break
        left = ctx.stop.time_limit()
        if i > 0 and left is not None and left < SETTLED_LATER_SECONDS_PER_NODE * len(free):
            ctx.stats["lp_settled_skipped"] = int(k)
            break
        short = left is not None and left < SETTLED_SPLIT_SECONDS_PER_NODE * len(free)
        if len(free) > SETTLED_SPLIT_ABOVE and (short or len(free) > SETTLED_ONE_CELL_MAX):
            cells, where = unsettled_pieces(instance, tour, bound.support, bound.support_x, free, SETTLED_PIECE_CAP)
            tour, info = lp_ppr_cells(instance, tour, rc, k, cells, where, cuts=bound.cuts, stop=ctx.stop,
                                      backend=opt.backend, threads=opt.threads, pool=pool,
                                      cell_share=SETTLED_SPLIT_SHARE)
            stat = {"cells": info.regions, "improved": info.improved}
        else:
            res = ppr(instance, tour, free, candidates=with_tour(priced_neighbours(rc, k), tour), cuts=bound.cuts,
                      time_limit=left, backend=opt.backend, threads=opt.threads, race=opt.workers > 1)
            tour = res.tour
            stat = {"status": res.status, "improved": bool(res.improved)}
        done[k] = tour.cost(instance)
        ctx.stage(f"LP-settled k={k}", instance, tour, t0)
        ctx.stats.setdefault("lp_settled", []).append({"k": k, "free": int(len(free)), **stat})
    return tour


def _schedule(instance: Instance, opt: AutoOptions) -> tuple[tuple[int, int], ...]:
    """``auto``'s LP-PPR schedule: the option, else the one for the instance's size."""
    from .lp_ppr import SCHEDULE, SCHEDULE_MID

    if opt.lp_ppr is not None:
        return tuple(opt.lp_ppr)
    return SCHEDULE if instance.n >= LARGE_FROM_ITEMS else SCHEDULE_MID


def _certify_stage(instance: Instance, ctx: SolveContext, tour: Tour, survivors, bound) -> Tour:
    """The whole instance on the pairs that survive reduced-cost fixing: optimal there is optimal."""
    from .ppr import ppr

    opt: AutoOptions = ctx.options  # type: ignore[assignment]
    t0 = time.perf_counter()
    # Slots every cheaper tour uses are not optional in the MIP (REQUIRED_PLACES).
    required = bound.required_places(instance, tour.cost(instance)) if REQUIRED_PLACES else None
    ctx.stats["required_places"] = 0 if required is None else int(len(required))
    res = ppr(instance, tour, np.arange(instance.m + instance.mp), candidates=survivors, cuts=bound.cuts,
              blossoms=bound.blossoms, paths=bound.paths,
              time_limit=ctx.stop.time_limit(), backend=opt.backend, threads=opt.threads,
              race=opt.workers > 1, required=required)
    tour = res.tour
    ctx.stats["certify_status"] = res.status
    ctx.raise_bound(res.lower_bound, tour, instance)
    if res.status == OPTIMAL:
        ctx.status, ctx.lower_bound = OPTIMAL, tour.cost(instance)
    ctx.stage("certify", instance, tour, t0)
    return tour


def _auto_method(instance: Instance, ctx: SolveContext) -> Tour:
    """Heuristic, bound, LP-PPR, then certification (or ``exact`` on small instances).

    The route is ``options.route``: by default ``exact`` below
    :data:`~jra_jax.options.EXACT_BELOW_ITEMS` items (the whole instance on
    the exact layer proves n=100 in about a second) and ``certify`` from
    there. ``certify`` runs the ``paper`` heuristic with ``auto``'s defaults
    (merge, local search, JAR-merge from :data:`~jra_jax.options.LARGE_FROM_ITEMS`
    items), the subtour LP bound, LP-PPR passes on its reduced costs, and
    certification on the surviving pairs: every tour cheaper than the current
    one uses only those, so ``optimal`` there is optimal for the instance.
    """
    opt: AutoOptions = ctx.options  # type: ignore[assignment]
    route = opt.route if opt.route != "size" else _size_route(instance, ctx.stop.time_limit())
    ctx.stats["route"] = route
    if route == "exact":
        return _exact_route(instance, ctx)
    # JAR-merge gets a share of the time only: the later stages use it better (see JAR_MERGE_SHARE).
    tour = _paper_method(instance, ctx, near=auto_merge_near(instance), jar_share=JAR_MERGE_SHARE)
    if ctx.stop() or not _exact_layer_ready(ctx):
        return tour
    survivors, bound = _bound_stage(instance, tour, ctx)
    tour = _lp_rounding_stage(instance, ctx, tour, bound)
    if FAR_OR_OPT and _far_above_bound(ctx, instance, tour, WIDE_GAP_FIRST) and not instance.is_directed \
            and not instance.spares and instance.m <= SYMMETRIC_OR_OPT_UP_TO_PAIRS and not ctx.stop():
        # Survivors against the dearer tour are a superset of those against the new one: still valid.
        t0 = time.perf_counter()
        tour, _, ctx.stats["or_opt_moves"] = _with_or_opt(instance, tour, 0, ctx.stop)
        ctx.stage("or-opt", instance, tour, t0)
        ctx.comb_bound_due = bool(FAR_COMB_SECONDS) and not ctx.stats.get("comb_rounds")
    return _prove(instance, ctx, tour, bound, survivors)


#: Where or-opt runs after the bound (the 2-opt tour far above it, see
#: FAR_OR_OPT) and the bound had no combs (below 500 items), combs raise the
#: reported bound before LP-PPR's last pass, for at most FAR_COMB_SECONDS and
#: FAR_COMB_SHARE of the time left. Their duals stay out of LP-PPR: in its
#: reduced costs they made the tours worse (history.md). Before the last
#: pass, not the first: the first passes' cells get shares of the time left
#: (at 10 s, with the combs first, one tour of four ended 1.05 % dearer).
FAR_COMB_SECONDS = 10.0
FAR_COMB_SHARE = 0.3


def _comb_bound_stage(instance: Instance, ctx: SolveContext, tour: Tour) -> None:
    """A second subtour LP with comb rounds for the reported bound only (``ctx.lower_bound``)."""
    from .bounds import subtour_bound

    t0 = time.perf_counter()
    left = ctx.stop.time_limit()
    seconds = FAR_COMB_SECONDS if left is None else min(FAR_COMB_SECONDS, FAR_COMB_SHARE * left)
    strong = subtour_bound(instance, tour, solver=ctx.options.lp_solver, time_limit=left, comb_rounds=COMB_ROUNDS,
                           odd_cut_rounds=0, path_rounds=0, extra_seconds=seconds)
    ctx.raise_bound(strong.value, tour, instance)
    ctx.stage("bound + combs", instance, tour, t0)
    ctx.stats.update(comb_bound=strong.value, comb_bound_combs=strong.stats.get("combs", 0))


#: On a symmetric instance whose 2-opt tour is more than WIDE_GAP_FIRST above
#: the bound, or-opt alternates with the 2-opt before LP-PPR (as in the
#: ``exact`` method's local search). The uniform and dataset families start
#: within 3 % of the bound and never see it (or-opt there cost more than it
#: gave: n=300 at 1 s +0.0292 → +0.0517 %); items sitting on placeholders
#: start 24 % above it, where 2-opt cannot move a pair as a unit.
FAR_OR_OPT = True


#: ``auto``'s exact route gives the whole-instance MIP this many times
#: :data:`~jra_jax.options.EXACT_SECONDS_PER_ITEM2` · n² seconds (at least
#: :data:`EXACT_SLICE_MIN_SECONDS`); unproven by then, and with time left, the
#: bound, LP-PPR and certification follow from its best tour. Uniform
#: instances are proven well inside the slice (n=100 1000-1039: median 0.69 s,
#: the slowest 3.5 s; the slice is 9.6 s), so it only changes the outcome of
#: MIPs that stall: where items sit on placeholders (a tray rearranged among
#: its own slots) the MIP's bound stays at the root LP and a generated n=120
#: kept a 10.8 % gap after 60 s.
EXACT_SLICE_PER_ITEM2 = 8.0
EXACT_SLICE_MIN_SECONDS = 2.0


def _exact_route(instance: Instance, ctx: SolveContext) -> Tour:
    """The ``exact`` method within its slice (:data:`EXACT_SLICE_PER_ITEM2`), then the certify route's proof if unproven."""
    stop = ctx.stop
    n = instance.n
    slice_ = max(EXACT_SLICE_MIN_SECONDS, EXACT_SLICE_PER_ITEM2 * EXACT_SECONDS_PER_ITEM2 * n * n)
    left = stop.time_limit()
    if left is not None and left <= slice_:
        return _exact_method(instance, ctx)
    ctx.stop = AnyOf((stop, MaxRuntime(slice_)))  # a MaxRuntime's clock starts when it is made
    try:
        tour = _exact_method(instance, ctx)
    finally:
        ctx.stop = stop
    if ctx.status == OPTIMAL or stop() or not _exact_layer_ready(ctx):
        return tour
    ctx.stats["exact_slice"] = f"not proven in {slice_:.1f} s; bound, LP-PPR and certification followed"
    survivors, bound = _bound_stage(instance, tour, ctx)
    return _prove(instance, ctx, _lp_rounding_stage(instance, ctx, tour, bound), bound, survivors)


def auto_merge_near(instance: Instance) -> int | None:
    """The merge neighbourhood of ``auto``'s certify route (AUTO_MERGE_NEAR_K nearest edges; None: the merge's default)."""
    return AUTO_MERGE_NEAR_K if instance.m <= MERGE_NEAR_ABOVE_PAIRS else None


def _exact_layer_ready(ctx: SolveContext) -> bool:
    """Import the exact layer in a thread, waiting until ``ctx.stop``; whether it is done.

    The imports take 0.15-0.2 s: run in place, they ran past short limits
    (the first 0.1 s n=100 solve of a process ended after 0.26 s). Started
    at the beginning of the solve instead, they competed with the merge's
    kernel loading for the interpreter and made it slower still (0.40 s).
    Under a limit that fires first, the bound is skipped.
    """
    from .compiled import finished
    from .exact import preload_in_background

    if finished(preload_in_background(), ctx.stop, poll=0.002):
        return True
    ctx.stats["bound_skipped"] = "the solvers were still being imported at the limit"
    return False


def _size_route(instance: Instance, time_limit: float | None) -> str:
    """``exact`` for small instances, unless the time limit is too short for the MIP to finish; else ``certify``."""
    n = instance.n
    if n >= EXACT_BELOW_ITEMS:
        return "certify"
    if n < EXACT_ALWAYS_BELOW_ITEMS or time_limit is None or time_limit >= EXACT_SECONDS_PER_ITEM2 * n * n:
        return "exact"
    return "certify"


def _prove(instance: Instance, ctx: SolveContext, tour: Tour, bound, survivors=None, lp_ppr: bool = True,
           certify: bool = True) -> Tour:
    """After the bound: LP-PPR passes on its reduced costs while not proven, then certification.

    ``survivors`` are the pairs reduced-cost fixing keeps against ``tour``
    (recomputed after LP-PPR, or when None); ``certify=False``
    stops before certification.
    """
    def surviving(t: Tour):
        out = bound.surviving_edges(instance, t.cost(instance))
        ctx.stats["surviving_edges"] = int(out.sum())
        return out

    proven = lambda t: meets(t.cost(instance), ctx.lower_bound)  # noqa: E731
    if lp_ppr and not proven(tour) and not ctx.stop():
        stop, reserve = ctx.stop, _polish_reserve(instance, ctx)
        if reserve:
            ctx.stop = Earlier(stop, reserve)
        try:
            tour = _lp_ppr_stages(instance, ctx, tour, bound, proven)
            survivors = surviving(tour)  # a cheaper tour lowers U − L, and fewer pairs survive
            if certify and not proven(tour) and not ctx.stop():
                tour, survivors = _until_certifiable(instance, ctx, tour, bound, survivors, proven, surviving)
        finally:
            ctx.stop = stop
        if reserve and not proven(tour) and not ctx.stop():
            before = tour.cost(instance)
            # A pair's cheapest reduced cost over its kinds ranks its candidates (POLISH_RC_RANK).
            rank = np.min(bound.reduced_costs(instance), axis=0) if POLISH_RC_RANK else None
            tour = _three_opt_stage(instance, ctx, tour, "final 3-opt", "polish_three_opt", k=POLISH_K, rank=rank)
            if tour.cost(instance) < before:
                survivors = surviving(tour)
    if proven(tour):
        ctx.status = OPTIMAL
        return tour
    if not certify or ctx.stop():
        return tour
    survivors = survivors if survivors is not None else surviving(tour)
    if not _certifiable(ctx, survivors):
        return tour
    return _certify_stage(instance, ctx, tour, survivors, bound)


#: Under a time limit, LP-PPR stops POLISH_SECONDS plus this many seconds per
#: pair early (at most POLISH_SHARE of the time left), and 3-opt on the 5
#: cost-nearest candidates (:mod:`jra_jax.kopt`) polishes its tour: LP-PPR's
#: cells see each node's rc-cheapest pairs only, and a few improving moves
#: use others (n=300 at 1 s: 6 of 1000-1009 improved, in 12-16 ms). Mean
#: deviation without / with, in one run each: n=50 seeds 1-10 at 0.05 s
#: +0.5516 / +0.4750 %, n=100 1000-1009 at 0.1 s +0.3931 / +0.3406 %, n=300
#: at 1 s +0.0269 / +0.0243 %, n=1000 seeds 1-3 at 10 s +0.0091 / +0.0073 %.
#: Adding the 2 cost-nearest pairs to LP-PPR's candidates instead gained the
#: same at n=300 (+0.0240 %) and nothing on top of the 3-opt (+0.0243 %).
POLISH_SECONDS = 0.004
POLISH_SECONDS_PER_PAIR = 6e-5
POLISH_SHARE = 0.2
POLISH_K = 5
#: The final 3-opt's candidates are each node's 5 pairs cheapest in the
#: bound's reduced costs (as LKH ranks by α-nearness), not in cost. Mean
#: deviation cost / rc, variants alternated per instance in one process:
#: n=50 seeds 1-10 at 0.05 s, three rounds, +0.5345 / +0.3802 %; n=100
#: 1000-1009 at 0.1 s, three rounds, +0.4165 / +0.3757 %; n=300 at 1 s, two
#: rounds, +0.0510 / +0.0450 %; n=1000 seeds 1-3 at 10 s, two rounds,
#: +0.0042, +0.0099 / +0.0076, +0.0071 % (a tie).
POLISH_RC_RANK = True
#: ...up to this many pairs (3-opt's arc matrices are dense).
POLISH_UP_TO_PAIRS = 2501


#: Kernels are compiled in the background only by a solve with at least this
#: many seconds (the final 3-opt's from the second solve of a size, the
#: merge's at once): their tracing shares the interpreter with the solve. A
#: fresh process solving n=100 at 0.1 s: the solve that started the 3-opt's
#: took 0.324 s, the two after it 0.134 and 0.176 s; after ``warm_up`` at
#: n=100, new sizes (97, 103, 111, 89) at 0.1 s spent 45-62 ms in a numpy
#: merge of 3-4 ms and 35-59 ms in a numpy 2-opt of 2 ms beside the merge
#: kernel's compilation, and ended before the bound. Shorter solves use the
#: kernels once :func:`~jra_jax.warm.warm_up` (or ``prepare``) compiled them.
COMPILE_FROM_SECONDS = 2.0


def _merge_clock(ctx: SolveContext) -> dict:
    """``stop`` and ``compile`` for :func:`~jra_jax.merge.initial_tour`: with a clock a merge kernel still
    compiling is not waited for (merge.NUMPY_MERGE_UP_TO_PAIRS), and only solves of
    :data:`COMPILE_FROM_SECONDS` or more (or without a limit) start compiling one."""
    left = ctx.stop.time_limit()
    return {"stop": ctx.stop if left is not None else None, "compile": left is None or left >= COMPILE_FROM_SECONDS}


def polishes(instance: Instance) -> bool:
    """Whether the final 3-opt applies to ``instance``: no spare placeholders, at most :data:`POLISH_UP_TO_PAIRS` pairs."""
    return not instance.spares and instance.m <= POLISH_UP_TO_PAIRS


def _polish_reserve(instance: Instance, ctx: SolveContext) -> float:
    """Seconds kept from LP-PPR for the final 3-opt: 0 without a limit, with spare placeholders, or while
    the kernel is not compiled for this size (:func:`~jra_jax.kopt.ready_for` compiles it in the background
    from the second solve of a size, given :data:`COMPILE_FROM_SECONDS`)."""
    from .kopt import ready_for

    left = ctx.stop.time_limit()
    if left is None or not polishes(instance) \
            or not ready_for(instance.m, POLISH_K, start=left >= COMPILE_FROM_SECONDS, directed=instance.is_directed):
        return 0.0
    return min(POLISH_SECONDS + POLISH_SECONDS_PER_PAIR * instance.m, POLISH_SHARE * left)


def _three_opt_stage(instance: Instance, ctx: SolveContext, tour: Tour, name: str, stat: str, **kwargs) -> Tour:
    """Stage ``name``: :func:`~jra_jax.kopt.three_opt` (``kwargs``) until ``ctx.stop``; its counts in ``stats[stat]``."""
    from .kopt import three_opt

    t0 = time.perf_counter()
    tour, info = three_opt(instance, tour, stop=ctx.stop, **kwargs)
    ctx.stage(name, instance, tour, t0)
    ctx.stats[stat] = info
    return tour


def _certifiable(ctx: SolveContext, survivors: np.ndarray) -> bool:
    """Whether certification on ``survivors`` can end in the time left (:data:`~jra_jax.options.CERTIFY_SECONDS_PER_PAIR`)."""
    left = ctx.stop.time_limit()
    return left is None or CERTIFY_SECONDS_PER_PAIR * float(survivors.sum()) <= left


def _until_certifiable(instance: Instance, ctx: SolveContext, tour: Tour, bound, survivors, proven, surviving):
    """More LP-PPR passes, grid borders moved each time, while too many pairs survive to certify in the time left.

    Stops when certification fits, when a pass improves nothing, or at the
    end of :data:`~jra_jax.lp_ppr.EXTRA_SHIFTS`. Returns the tour and the
    pairs that survive against it.
    """
    from .lp_ppr import EXTRA_SHIFTS

    schedule = _schedule(instance, ctx.options)  # type: ignore[arg-type]
    if not schedule or _certifiable(ctx, survivors):
        return tour, survivors
    k, per_cell = schedule[-1]
    latest = [survivors]

    def enough(before: Tour, after: Tour) -> bool:
        latest[0] = surviving(after)
        return after.cost(instance) >= before.cost(instance) or _certifiable(ctx, latest[0])

    tour = _lp_ppr_stages(instance, ctx, tour, bound, proven, [(k, per_cell, s) for s in EXTRA_SHIFTS],
                          first=len(schedule) + 1, enough=enough)
    return tour, latest[0]


def _from_scratch(instance: Instance, ctx: SolveContext) -> Tour | None:
    """The whole instance on the exact layer with no starting tour (when the merge finds none).

    Returns the tour, or None with ``ctx.status`` ``infeasible`` (proven:
    no tour avoids the forbidden arcs) or ``no_solution`` (out of time).
    """
    from .exact.model import expand, reconnection_problem
    from .exact.solver import solve_problem

    # ``merge`` has no exact-layer options: it falls back to ExactOptions' defaults here.
    backend = getattr(ctx.options, "backend", ExactOptions.backend)
    threads = getattr(ctx.options, "threads", ExactOptions.threads)
    t0 = time.perf_counter()
    problem = reconnection_problem(instance)
    res = solve_problem(problem, time_limit=ctx.stop.time_limit(), backend=backend, threads=threads)
    ctx.stats.update(exact_status=res.status)
    if res.chosen is None:
        ctx.status = INFEASIBLE if res.status == INFEASIBLE else NO_SOLUTION
        ctx.record(Stage("exact", float("inf"), time.perf_counter() - t0))
        return None
    tour = expand(problem, res.chosen, instance.m)
    ctx.stage("exact", instance, tour, t0)
    ctx.lower_bound = None
    if res.bound is not None:
        ctx.raise_bound(problem.base_cost + res.bound, tour, instance)
    ctx.status = OPTIMAL if res.status == OPTIMAL else FEASIBLE
    return tour


#: With spare placeholders, at most this many rounds of (square solve, spare swaps).
SPARE_ROUNDS = 8
#: The method run on the square sub-instances when the whole instance is solved
#: exactly afterwards: a proof on a sub-instance holds for its placeholders only.
#: tray n=60, p=72, K=3 (1000-1003), before the support stage: auto inside
#: 0.96/4.02/2.61/1.86 s, merge 0.72/3.49/0.94/0.94 s, paper 0.83/3.33/0.92/0.91 s;
#: with it (1000-1009): paper median 0.48 s (max 2.2), auto median 0.95 s (max 7.3).
SPARE_INNER = {"exact": "merge", "auto": "paper"}


def _with_spares(instance: Instance, ctx: SolveContext, method: str, support: bool = True,
                 certify: bool = True) -> Tour:
    """Spare placeholders (:mod:`jra_jax.spares`): which n placeholders, then the order on them.

    ``merge``, ``paper`` and ``exact`` run :func:`_spare_rounds` from the
    carry matching's placeholders; ``exact`` then solves the whole instance
    on the exact layer, every placeholder optional, warm-started from the
    best tour. ``auto`` solves the subtour LP over all placeholders first
    and, with ``support``, solves the instance restricted to the placeholders
    the LP uses (``s_v < 1``; tray n=100, 10x12 slots: 104 of 120, its
    optimum is the instance's) the same way; then it certifies the whole
    instance on the pairs that survive reduced-cost fixing. Only that last
    step (or ``exact``'s) sees every tour: a bound on a sub-instance holds
    for its placeholders only, so none is passed on.
    """
    from .spares import choose_columns, columns_from_lp, first_tour, matching_bound

    t0 = time.perf_counter()
    ctx.lower_bound = matching_bound(instance)
    if method != "auto":
        best = _spare_rounds(instance, ctx, method, choose_columns(instance), None)
        if method == "exact" and not ctx.stop():
            best = _exact_stage(instance, ctx, best)
        return best
    best = first_tour(instance, **_merge_clock(ctx))
    ctx.stage("merge (all placeholders)", instance, best, t0)
    _, bound = _bound_stage(instance, best, ctx)
    if ctx.stop():
        return best
    keep = instance.user_columns[bound.spare_value < 1 - 1e-6] if bound.spare_value is not None else None
    supported = support and keep is not None and len(keep) < instance.p
    if supported:
        best = _support_stage(instance, ctx, best, keep)
    else:
        # The LP's placeholders are a far better first guess than the carry
        # matching's (tray n=200: 7 % cheaper tours).
        columns = columns_from_lp(instance, bound.spare_value) if bound.spare_value is not None \
            else choose_columns(instance)
        best = _spare_rounds(instance, ctx, "auto", columns, best)
    if ctx.stop():
        return best
    ctx.raise_bound(bound.value, best, instance)
    survivors = None
    if supported:  # for the rule below; without a support stage _prove prices them itself
        survivors = bound.surviving_edges(instance, best.cost(instance))
        ctx.stats["surviving_edges"] = int(survivors.sum())
    # LP-PPR cells make every free placeholder optional: they move items to
    # empty slots, which square rounds cannot (tray n=200: 17.43 -> 16.98).
    # Below EXACT_BELOW_ITEMS certification alone is quicker (tray n=40:
    # median 0.25 s without them, 0.80 s with). After the support stage's
    # own passes, the whole instance's found little that certification
    # would not (tray n=200 seeds 1-3, certified in 37.4 / 113.9 / 114.1 s
    # with them, 22.6 / 107.6 / 75.5 s without), so they run only when
    # certification does not fit in the time left.
    # ...unless the tour is still far above the bound (WIDE_GAP): items sitting
    # in the slots of a tray of n=100, 10x12 slots, left the support stage
    # 10.7 % above it, and certification alone kept that gap for 29 s; with
    # LP-PPR first it was certified in 11.9 s.
    lp_ppr = _far_above_bound(ctx, instance, best, WIDE_GAP) or (
        instance.n >= EXACT_BELOW_ITEMS and not (survivors is not None and _certifiable(ctx, survivors)))
    return _prove(instance, ctx, best, bound, survivors=survivors, lp_ppr=lp_ppr, certify=certify)


def _lift_stages(ctx: SolveContext, sub_ctx: SolveContext, columns: np.ndarray, places: int) -> None:
    """Record a sub-instance's stages as stages of the instance (tours lifted; the sub's bounds dropped).

    Not reported to ``progress`` again: :meth:`SolveContext.sub` reported them as they ended.
    """
    from .tour import lift

    for st in sub_ctx.stages:
        lifted = lift(st.tour, columns, places) if st.tour is not None else None
        ctx.stages.append(Stage(sub_ctx.parent_name(st.name), st.cost, st.seconds, lifted, ctx.lower_bound))


def _support_stage(instance: Instance, ctx: SolveContext, best: Tour, keep: np.ndarray) -> Tour:
    """``auto`` on the placeholders ``keep`` only (the LP's support); the better of its tour and ``best``."""
    from .tour import lift

    sub = instance.restrict(keep)
    sub_ctx = ctx.sub(prefix="support: ")
    try:
        # Small: the sub-instance's optimum is usually the instance's, and
        # proving it first is quick; large: no proof on the sub-instance
        # (only the whole instance's counts), LP-PPR on the whole does the rest.
        small = instance.n < EXACT_BELOW_ITEMS
        if sub.spares == 0:
            sub_tour = (_auto_method if small else _paper_method)(sub, sub_ctx)
        else:
            sub_tour = _with_spares(sub, sub_ctx, "auto", support=False, certify=small)
    except NoTourFound:
        return best
    _lift_stages(ctx, sub_ctx, keep, instance.mp)
    ctx.stats["support"] = {"placeholders": int(len(keep)), "status": sub_ctx.status, **sub_ctx.stats}
    tour = lift(sub_tour, keep, instance.mp)
    return tour if tour.cost(instance) < best.cost(instance) else best


def _spare_rounds(instance: Instance, ctx: SolveContext, method: str, columns: np.ndarray,
                  best: Tour | None) -> Tour:
    """Rounds of (``method`` on ``instance.square(columns)``, spare swaps) while they pay.

    Round r lifts the square tour back and swaps used placeholders for
    spare ones where that is cheaper; the next round solves the square
    instance on the placeholders now used. A round that changes nothing
    ends the loop.
    """
    from .spares import spare_swaps
    from .tour import lift, used_columns

    for r in range(1, SPARE_ROUNDS + 1):
        suffix = "" if r == 1 else f" [{r}]"
        sub_ctx = ctx.sub(suffix=suffix)
        try:
            sub_tour = METHODS[SPARE_INNER.get(method, method)](instance.square(columns), sub_ctx)
        except NoTourFound:
            if best is None:
                raise
            break
        _lift_stages(ctx, sub_ctx, columns, instance.mp)
        ctx.stats["square"] = sub_ctx.stats
        tour = lift(sub_tour, columns, instance.mp)
        t0 = time.perf_counter()
        tour, moves = spare_swaps(instance, tour, stop=ctx.stop)
        ctx.stage("spare swaps" + suffix, instance, tour, t0)
        ctx.stats["spare_rounds"], ctx.stats["spare_swaps"] = r, ctx.stats.get("spare_swaps", 0) + moves
        improved = best is None or tour.cost(instance) < best.cost(instance) - slack(best.cost(instance))
        if improved:
            best = tour
        if moves == 0 or not improved or ctx.stop():
            break
        columns = used_columns(best)
    return best


METHODS: dict[str, Method] = {"merge": _merge_method, "exact": _exact_method, "paper": _paper_method, "auto": _auto_method}


def solve(instance: Instance, method: str = "auto", stop: StoppingCriterion | None = None, *,
          progress: Callable[[Stage, float], None] | None = None, **options) -> Result:
    """Solve one JRA instance.

    Parameters
    ----------
    instance : Instance
        The problem data.
    method : str
        ``"auto"`` (default): heuristic, subtour-LP bound, LP-PPR and
        certification, or ``exact`` below 150 items; status ``optimal`` when
        proven within the stop criterion's time.
        ``"merge"``: two-way assignment, greedy cycle merging (paper
        Algorithm 1), then local search (2-opt, or or-opt and same-type
        swaps on directed instances).
        ``"exact"``: merge, then the whole instance on the exact layer
        (:mod:`jra_jax.exact`) warm-started from it.
        ``"paper"``: the paper's pipeline — merge, JAR-merge, SLPPR polishing
        passes, Large-α.
    stop : StoppingCriterion, optional
        When to give up and return the best tour so far (default: no limit).
    progress : callable, optional
        Called as ``progress(stage, elapsed)`` each time a stage ends: the
        :class:`~jra_jax.result.Stage` (name, cost after it, its seconds,
        the best lower bound known) and the seconds since the solve began.
        For progress on long runs (``jra solve --progress`` prints one line
        per stage with :func:`progress_line`); an exception it raises ends
        the solve.
    **options
        Method options, validated before any stage runs: the fields of
        :class:`~jra_jax.options.MergeOptions`, ``ExactOptions``,
        ``PaperOptions`` or ``AutoOptions`` (:mod:`jra_jax.options`). An
        unknown key or a bad value raises :class:`~jra_jax.errors.InputError`.

    Returns
    -------
    Result
        The validated best tour, its cost, bound, status and stages.
    """
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    if progress is not None and not callable(progress):
        raise InputError(f"progress must be a callable (stage, elapsed), got {type(progress).__name__}")
    factor = instance.normalising_factor()
    if factor != 1.0:
        # Costs far from 1 are solved on an exactly scaled copy (the solvers' tolerances are partly absolute).
        if "radius" in options and isinstance(options["radius"], (int, float)):
            options = {**options, "radius": options["radius"] * factor}  # SLPPR's radius is in coordinate units
        inner = None if progress is None else (
            lambda st, elapsed: progress(_unscaled_stage(st, 1.0 / factor), elapsed))
        return _unscaled(solve(instance.scaled(factor), method, stop, progress=inner, **options), instance, factor)
    ctx = SolveContext(stop=stop if stop is not None else NoLimit(), options=options_for(method, options),
                       progress=progress)
    if ctx.options.ils and ctx.stop.time_limit() is None:
        raise InputError("ils kicks until the time limit: give a stop criterion with one (MaxRuntime, --time-limit)")
    t0 = time.perf_counter()
    ctx.stop.start()
    try:
        try:
            tour = METHODS[method](instance, ctx) if instance.spares == 0 else _with_spares(instance, ctx, method)
        except NoTourFound as exc:
            ctx.stats["merge"] = f"failed: {exc}"
            tour = _from_scratch(instance, ctx)
    except SolverError as exc:
        # A solver failed mid-way (numerical trouble, a crash inside OR-Tools
        # or cvxpy): report it and return the best tour of the stages so far.
        done = [st for st in ctx.stages if st.tour is not None]
        if not done:
            raise
        tour = min(done, key=lambda st: st.cost).tour
        ctx.status = FEASIBLE
        ctx.stats["error"] = str(exc)
    seconds = time.perf_counter() - t0
    if tour is None:  # proven infeasible, or nothing found in time
        return Result(instance=instance, method=method, tour=None, cost=float("inf"), seconds=seconds,
                      stages=tuple(ctx.stages), lower_bound=None, status=ctx.status, stats=dict(ctx.stats))
    validate(tour, instance)
    cost = tour.cost(instance)
    if ctx.lower_bound is not None and ctx.lower_bound > cost + slack(cost):
        raise TourError(f"bug: lower bound {ctx.lower_bound} exceeds the tour's cost {cost}")
    return Result(instance=instance, method=method, tour=tour, cost=cost, seconds=seconds,
                  stages=tuple(ctx.stages), lower_bound=ctx.lower_bound, status=ctx.status,
                  stats=dict(ctx.stats))


def _unscaled_stage(st: Stage, inv: float) -> Stage:
    return dataclasses.replace(st, cost=st.cost * inv, bound=None if st.bound is None else st.bound * inv)


def _unscaled(res: Result, instance: Instance, factor: float) -> Result:
    """``res``, a solve of ``instance.scaled(factor)``, stated for ``instance``: costs and bounds divided by ``factor``."""
    inv = 1.0 / factor
    back = lambda v: None if v is None else v * inv  # noqa: E731
    stages = tuple(_unscaled_stage(st, inv) for st in res.stages)
    stats = {**res.stats, "cost_factor": factor}
    for key in ("bound", "radius"):
        if isinstance(stats.get(key), (int, float)):
            stats[key] = stats[key] * inv
    cost = res.tour.cost(instance) if res.tour is not None else res.cost
    return dataclasses.replace(res, instance=instance, cost=cost, stages=stages, lower_bound=back(res.lower_bound),
                               stats=stats)


def progress_line(stage: Stage, elapsed: float) -> str:
    """One line for a stage that ended, as ``jra solve --progress`` prints it: time, stage, cost, bound, gap."""
    line = f"[{elapsed:8.2f} s] {stage.name:<28s} cost {stage.cost:.6f}"
    if stage.bound is not None and stage.bound > -float("inf"):
        line += f"  bound {stage.bound:.6f}  gap {100 * relative_gap(stage.cost, stage.bound):.4f} %"
    return line
