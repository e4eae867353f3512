"""The solver's entry point: ``solve(instance, method, stop, seed) -> Result``.

A method is a function that takes the instance and a :class:`SolveContext`
and returns the best tour; it records its stages on the context as it goes.
``solve`` times the whole call, validates the tour and builds the
:class:`~jra_jax.result.Result`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .errors import InputError, NoTourFound, SolverError, TourError
from .instance import Instance
from .merge import MergeResult, initial_tour
from .local_search import local_search
from .moves import two_opt_tour
from .result import Result, Stage
from .status import FEASIBLE, INFEASIBLE, NO_SOLUTION, OPTIMAL, meets
from .stop import NoLimit, StoppingCriterion
from .tour import Tour, validate


@dataclass
class SolveContext:
    """What a method may use and record: stop criterion, seed, options, stages."""

    stop: StoppingCriterion
    seed: int
    options: dict
    stages: list[Stage] = field(default_factory=list)
    lower_bound: float | None = None
    status: str = FEASIBLE
    stats: dict = field(default_factory=dict)

    def stage(self, name: str, instance: Instance, tour: Tour, t0: float) -> None:
        """Record that stage ``name`` started at ``t0`` and produced ``tour``."""
        self.stages.append(Stage(name, tour.cost(instance), time.perf_counter() - t0, tour))


Method = Callable[[Instance, SolveContext], Tour]


def _merge_stages(instance: Instance, ctx: SolveContext, two_opt: bool) -> tuple[MergeResult, Tour]:
    """Algorithm 1 (stage "merge", with the two-matching bound), then optionally 2-opt."""
    t0 = time.perf_counter()
    merged = initial_tour(instance)
    ctx.stage("merge", instance, merged.tour, t0)
    ctx.stats.update(n_cycles=merged.n_cycles, n_clc=int(len(merged.n_clc)))
    ctx.lower_bound = merged.lower_bound
    tour = merged.tour
    if two_opt and not ctx.stop():
        t0 = time.perf_counter()
        if instance.is_directed:
            # 2-opt reverses segments, which turns carry arcs into empty
            # moves; or-opt and same-type swaps keep every arc's direction.
            tour, moves = local_search(instance, tour)
            ctx.stage("or-opt", instance, tour, t0)
            ctx.stats["or_opt_moves"] = moves
        else:
            tour, moves = two_opt_tour(instance, tour)
            ctx.stage("2-opt", instance, tour, t0)
            ctx.stats["two_opt_moves"] = moves
    return merged, tour


def _merge_method(instance: Instance, ctx: SolveContext) -> Tour:
    return _merge_stages(instance, ctx, ctx.options.get("two_opt", True))[1]


def _exact_method(instance: Instance, ctx: SolveContext) -> Tour:
    from .exact.model import expand, reconnection_problem
    from .exact.solver import OPTIMAL, solve_problem

    tour = _merge_method(instance, ctx)
    t0 = time.perf_counter()
    problem = reconnection_problem(instance, tour)
    res = solve_problem(problem, time_limit=ctx.stop.time_limit(),
                        backend=ctx.options.get("backend", "mip"), threads=int(ctx.options.get("threads", 1)))
    if res.chosen is not None:
        candidate = expand(problem, res.chosen, instance.m)
        if candidate.cost(instance) <= tour.cost(instance):
            tour = candidate
    if res.bound is not None:
        ctx.lower_bound = max(ctx.lower_bound, min(problem.base_cost + res.bound, tour.cost(instance)))
    if res.status == OPTIMAL:
        ctx.status = OPTIMAL
    ctx.stage("exact", instance, tour, t0)
    ctx.stats.update(exact_status=res.status, lp_rounds=res.lp_rounds, mip_rounds=res.mip_rounds, cuts=res.cuts)
    return tour


PAPER_DEFAULTS = {"two_opt": True, "jar_merge": True, "jar_k": None, "radius": 0.2, "n_in": None, "step": 3, "polish_rounds": 2, "alpha": (0.15,), "k": 10,
                  "candidates": "lp", "circle_time_limit": 10.0, "skip_unchanged": True, "backend": "mip", "threads": 1,
                  "lp_solver": "HIGHS-WARM"}


def _alphas(value) -> tuple[float, ...]:
    if value is None:
        return ()
    if isinstance(value, (int, float)):
        return (float(value),)
    if isinstance(value, str):
        return tuple(float(a) for a in value.split(",") if a.strip())
    return tuple(float(a) for a in value)


def _paper_method(instance: Instance, ctx: SolveContext) -> Tour:
    """Merge → JAR-merge → SLPPR passes → Large-α, each stage recorded."""
    from .large_alpha import candidate_edges, large_alpha
    from .moves import NEAR_ABOVE
    from .polish import PolishMemo, adaptive_radius, slppr_pass
    from .ppr import ppr

    opt = {**PAPER_DEFAULTS, **ctx.options}
    unknown = set(ctx.options) - set(PAPER_DEFAULTS)
    if unknown:
        raise InputError(f"unknown option(s) for method 'paper': {', '.join(sorted(unknown))}")
    backend, threads = opt["backend"], int(opt["threads"])
    # Beyond the paper: the JAX 2-opt takes merge from about +1.2 % to +0.8 %
    # in well under a second, and JAR-merge then starts closer.
    merged, tour = _merge_stages(instance, ctx, opt["two_opt"])
    if opt["jar_merge"] and not ctx.stop():
        t0 = time.perf_counter()
        # Above NEAR_ABOVE pairs the dense reconnection of N_clc is the slow
        # part (n=1000: 80 s; n=2000: no result in 300 s); on the k nearest
        # it takes 2 s and 8 s, and later stages recover the difference.
        jar_k = opt["jar_k"] if opt["jar_k"] is not None else (10 if instance.m > NEAR_ABOVE else None)
        cand = candidate_edges(instance, int(jar_k)) if jar_k else None
        res = ppr(instance, tour, merged.n_clc, time_limit=ctx.stop.time_limit(), backend=backend, threads=threads,
                  candidates=cand)
        tour = res.tour
        ctx.stage("JAR-merge", instance, tour, t0)
        ctx.stats["jar_merge_status"] = res.status
    radius = opt["radius"] if opt["n_in"] is None else adaptive_radius(instance.n, float(opt["n_in"]))
    ctx.stats["radius"] = radius
    memo = PolishMemo(instance.m) if opt["skip_unchanged"] else None
    rounds = int(opt["polish_rounds"])
    if rounds and not instance.has_coordinates:
        ctx.stats["polish"] = "skipped: SLPPR circles need coordinates"
        rounds = 0
    for r in range(rounds):
        if ctx.stop():
            break
        t0 = time.perf_counter()
        tour, info = slppr_pass(instance, tour, radius, int(opt["step"]), stop=ctx.stop,
                                circle_time_limit=opt["circle_time_limit"], backend=backend, threads=threads,
                                memo=memo)
        ctx.stage(f"polish {r + 1}", instance, tour, t0)
        ctx.stats[f"polish_{r + 1}"] = {"circles": info.circles, "improved": info.improved,
                                        "not_proven": info.not_proven, "skipped": info.skipped}
    alphas = _alphas(opt["alpha"])
    candidates = cuts = None
    if opt["candidates"] not in ("lp", "knn"):
        raise InputError(f"candidates must be 'lp' or 'knn', got {opt['candidates']!r}")
    if alphas and opt["candidates"] == "lp" and not ctx.stop():
        candidates, bound = _bound_stage(instance, tour, ctx, opt["lp_solver"])
        cuts = bound.cuts
    for alpha in alphas:
        if ctx.stop():
            break
        t0 = time.perf_counter()
        res = large_alpha(instance, tour, alpha, k=int(opt["k"]), candidates=candidates, time_limit=ctx.stop.time_limit(),
                          backend=backend, threads=threads, cuts=cuts)
        tour = res.tour
        ctx.stage(f"large α={alpha:g}", instance, tour, t0)
        ctx.stats[f"large_alpha_{alpha:g}_status"] = res.status
    return tour


def _bound_stage(instance: Instance, tour: Tour, ctx: SolveContext, lp_solver: str):
    """Subtour LP bound; returns the pairs that survive reduced-cost fixing against ``tour`` and the bound."""
    from .bounds import subtour_bound

    t0 = time.perf_counter()
    bound = subtour_bound(instance, tour, solver=lp_solver, time_limit=ctx.stop.time_limit())
    upper = tour.cost(instance)
    ctx.lower_bound = max(ctx.lower_bound or -np.inf, min(bound.value, upper))
    survivors = bound.surviving_edges(instance, upper)
    ctx.stages.append(Stage("bound", upper, time.perf_counter() - t0))
    ctx.stats.update(bound=bound.value, bound_rounds=bound.rounds, bound_priced=bound.priced,
                     bound_cuts=bound.stats["cuts"], surviving_edges=int(survivors.sum()))
    return survivors, bound


def _schedule(value) -> tuple[tuple[int, int], ...]:
    """LP-PPR passes from ``((k, per_cell), ...)``, ``"4@250,6@600"`` or ``None``/``"none"``."""
    if value is None or (isinstance(value, str) and value.strip().lower() in ("", "none")):
        return ()
    try:
        if isinstance(value, str):
            value = [part.split("@") for part in value.split(",")]
        out = tuple((int(k), int(c)) for k, c in value)
    except (TypeError, ValueError):
        raise InputError(f"lp_ppr must look like '4@250,6@600' (k@items per cell), got {value!r}") from None
    if any(k < 1 or c < 1 for k, c in out):
        raise InputError(f"lp_ppr needs k >= 1 and items per cell >= 1, got {value!r}")
    return out


#: From this many items on, ``auto`` runs JAR-merge (on 10 nearest pairs) and
#: the large-cell LP-PPR schedule (n=2000: one pass does in 15 s what SLPPR does in 60 s).
LARGE_FROM = 500


def _auto_method(instance: Instance, ctx: SolveContext) -> Tour:
    """Heuristic, bound, LP-PPR, then certification.

    The heuristic is merge, 2-opt and (from :data:`LARGE_FROM` items
    on) JAR-merge. The subtour LP bound follows; its reduced costs drive the
    LP-PPR passes (:mod:`jra_jax.lp_ppr`, :data:`~jra_jax.lp_ppr.SCHEDULE_MID`
    below that size, :data:`~jra_jax.lp_ppr.SCHEDULE` from it). Certification then solves the whole instance on
    the pairs that survive reduced-cost fixing: every tour cheaper than the
    current one uses only those, so ``optimal`` there is optimal for the
    instance.
    """
    from .lp_ppr import SCHEDULE, SCHEDULE_MID, lp_ppr_pass
    from .ppr import ppr
    from .workers import spawn_pool

    # n_in = 38 (when polish_rounds is asked for) gives r_r = 0.2 at n = 300,
    # the paper's setting, and keeps circles at that size on larger instances.
    small = instance.n < 150
    if small and not set(ctx.options) - {"backend", "threads", "two_opt"}:
        # The whole instance on the exact layer from the 2-opt tour proves
        # n=100 in about a second (median 0.97 s over the 50 shared
        # experiments), faster than the bound-then-certify route.
        return _exact_method(instance, ctx)
    large = instance.n >= LARGE_FROM
    # From 150 items on, LP-PPR replaces SLPPR; below 500 it replaces
    # JAR-merge too (n=300: median 7.9 s certified, against 13.4 s with
    # JAR-merge and one SLPPR pass), above it JAR-merge on 10 nearest pairs
    # is cheap and gives LP-PPR a better start.
    opt = {"polish_rounds": 0, "jar_merge": large, "alpha": None,
           "n_in": None if "radius" in ctx.options else 38, "lp_ppr": SCHEDULE if large else SCHEDULE_MID}
    opt.update(ctx.options)
    schedule = _schedule(opt.pop("lp_ppr"))
    workers = opt.pop("workers", 1)
    if not isinstance(workers, (int, np.integer)) or isinstance(workers, bool) or workers < 1:
        raise InputError(f"workers must be a whole number >= 1, got {workers!r}")
    backend, threads = opt.get("backend", "mip"), int(opt.get("threads", 1))
    ctx.options = opt
    tour = _paper_method(instance, ctx)
    if ctx.stop():
        return tour
    survivors, bound = _bound_stage(instance, tour, ctx, opt.get("lp_solver", "HIGHS-WARM"))
    proven = lambda: meets(tour.cost(instance), ctx.lower_bound)  # noqa: E731
    if schedule and not proven() and not ctx.stop():
        rc = bound.reduced_costs(instance)
        # Cells of one grid share no nodes: with workers > 1 they are solved
        # side by side (jra_jax.lp_ppr._parallel_grid).
        pool = spawn_pool(workers) if workers > 1 else None
        try:
            for r, (k, per_cell) in enumerate(schedule):
                if ctx.stop() or proven():
                    break
                t0 = time.perf_counter()
                tour, info = lp_ppr_pass(instance, tour, rc, k, per_cell, cuts=bound.cuts, stop=ctx.stop,
                                         backend=backend, threads=threads, pool=pool)
                ctx.stage(f"LP-PPR {r + 1}", instance, tour, t0)
                ctx.stats[f"lp_ppr_{r + 1}"] = {"k": k, "per_cell": per_cell, "cells": info.cells,
                                               "improved": info.improved, "not_proven": info.not_proven,
                                               "redone": info.redone}
        finally:
            if pool is not None:
                pool.shutdown(wait=True, cancel_futures=True)
        # A cheaper tour lowers U − L, and fewer pairs survive.
        survivors = bound.surviving_edges(instance, tour.cost(instance))
        ctx.stats["surviving_edges"] = int(survivors.sum())
    if proven():
        ctx.status = OPTIMAL
        return tour
    if ctx.stop():
        return tour
    t0 = time.perf_counter()
    res = ppr(instance, tour, np.arange(2 * instance.m), candidates=survivors, cuts=bound.cuts,
              time_limit=ctx.stop.time_limit(), backend=backend, threads=threads)
    tour = res.tour
    ctx.stage("certify", instance, tour, t0)
    ctx.stats["certify_status"] = res.status
    if res.lower_bound is not None:
        ctx.lower_bound = max(ctx.lower_bound, res.lower_bound)
    if res.status == OPTIMAL:
        ctx.status, ctx.lower_bound = OPTIMAL, tour.cost(instance)
    return tour


def _from_scratch(instance: Instance, ctx: SolveContext) -> Tour | None:
    """The whole instance on the exact layer with no starting tour (when the merge finds none).

    Returns the tour, or None with ``ctx.status`` ``infeasible`` (proven:
    no tour avoids the forbidden arcs) or ``no_solution`` (out of time).
    """
    from .exact.model import expand, reconnection_problem
    from .exact.solver import solve_problem

    t0 = time.perf_counter()
    problem = reconnection_problem(instance)
    res = solve_problem(problem, time_limit=ctx.stop.time_limit(), backend=ctx.options.get("backend", "mip"),
                        threads=int(ctx.options.get("threads", 1)))
    ctx.stats.update(exact_status=res.status)
    if res.chosen is None:
        ctx.status = INFEASIBLE if res.status == INFEASIBLE else NO_SOLUTION
        ctx.stages.append(Stage("exact", float("inf"), time.perf_counter() - t0))
        return None
    tour = expand(problem, res.chosen, instance.m)
    ctx.stage("exact", instance, tour, t0)
    if res.bound is not None:
        ctx.lower_bound = min(problem.base_cost + res.bound, tour.cost(instance))
    ctx.status = OPTIMAL if res.status == OPTIMAL else FEASIBLE
    return tour


METHODS: dict[str, Method] = {"merge": _merge_method, "exact": _exact_method, "paper": _paper_method, "auto": _auto_method}


def solve(instance: Instance, method: str = "auto", stop: StoppingCriterion | None = None,
          seed: int = 0, **options) -> Result:
    """Solve one JRA instance.

    Parameters
    ----------
    instance : Instance
        The problem data.
    method : str
        ``"auto"`` (default): see below. ``"merge"``: two-way assignment, greedy cycle merging (paper
        Algorithm 1), then parity-aware 2-opt (``two_opt=False`` skips it).
        ``"exact"``: merge, then the whole instance on the exact layer
        (:mod:`jra_jax.exact`) warm-started from it; status ``optimal`` when
        proven within the stop criterion's time.
        ``"paper"``: the paper's pipeline — merge, JAR-merge, SLPPR polishing
        passes, Large-α — with options ``two_opt`` (2-opt between merge and
        JAR-merge, default True; False is the paper as published),
        ``jar_merge`` (True), ``radius`` (r_r, default 0.2) or
        ``n_in`` (adaptive radius, eq. 7), ``step`` (n_stp, 3),
        ``polish_rounds`` (2), ``alpha`` (a float or a sequence run in turn,
        default 0.15), ``k`` (candidate neighbours for Large-α, 10),
        ``candidates`` (``"lp"``: Large-α on the pairs that survive LP
        reduced-cost fixing, default; ``"knn"``: the k nearest),
        ``circle_time_limit`` (10 s), ``skip_unchanged`` (later passes skip
        circles nothing has touched, True), ``backend``, ``threads``, ``lp_solver``.
        ``"auto"``: merge, 2-opt, JAR-merge from 500 items on (any
        ``paper`` option applies), then the subtour LP bound, LP-PPR passes on the
        pairs the LP prices cheapest (option ``lp_ppr``: ``"4@250,6@600"``
        for k@items per cell, or ``None``; see :mod:`jra_jax.lp_ppr`;
        ``workers`` > 1 solves the cells of each grid in that many processes), and
        certification on the surviving pairs; status ``optimal`` when proven
        within the time limit. Below 150 pairs (and without paper options)
        it runs ``exact``, which is faster there.
    stop : StoppingCriterion, optional
        When to give up and return the best tour so far (default: no limit).
    seed : int
        Seed for any randomised choice; equal seeds give equal results.
    **options
        Method options (see each method).

    Returns
    -------
    Result
        The validated best tour, its cost, bound, status and stages.
    """
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    stop = stop if stop is not None else NoLimit()
    ctx = SolveContext(stop=stop, seed=int(seed), options=options)
    t0 = time.perf_counter()
    stop.start()
    try:
        try:
            tour = METHODS[method](instance, ctx)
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
    if ctx.lower_bound is not None and ctx.lower_bound > cost * (1 + 1e-9) + 1e-12:
        raise TourError(f"bug: lower bound {ctx.lower_bound} exceeds the tour's cost {cost}")
    return Result(instance=instance, method=method, tour=tour, cost=cost, seconds=seconds,
                  stages=tuple(ctx.stages), lower_bound=ctx.lower_bound, status=ctx.status,
                  stats=dict(ctx.stats))
