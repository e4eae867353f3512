"""Solve a :class:`ReconnectionProblem` exactly on OR-Tools.

1. LP phase (GLOP through model_builder, or one warm HiGHS LP on larger
   problems with spare slots): degree rows, then subtour cuts
   separated on the fractional support — components first, then a
   every violated cut of a Gomory-Hu tree — until none is violated. The bipartite degree
   polytope is integral, so this LP is tight and carries most of the cuts.
   When its bound meets the hint, the hint is optimal and we stop here.
2. Reduced-cost fixing against the hint's cost.
3. MIP phase, one of:
   ``"scip"`` (default) — SCIP branch-and-cut through MathOpt, with a lazy
   subtour row per component of every integer solution it finds;
   ``"highs"`` — HiGHS MIP (1e-9 relative gap) re-solved from scratch after
   each round of component cuts, for machines without SCIP.

Status ``optimal`` means the MIP proved optimality and its solution is one
cycle. On a time-out the hint (the current tour) or the best tour found is
returned as ``feasible`` with the best bound known.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, JRAError, SolverError

from ..options import BACKENDS
from ..status import FEASIBLE, INFEASIBLE, NO_SOLUTION, OPTIMAL, meets, slack  # noqa: F401  (re-exported)
from .cuts import component_cuts, violated_cuts
from .model import ReconnectionProblem
from .result import ExactResult, MIPOutcome


def _lift(chosen: np.ndarray | None, keep: np.ndarray) -> np.ndarray | None:
    """A choice over the surviving edges as a mask over all edges."""
    if chosen is None or len(chosen) == len(keep):
        return chosen
    out = np.zeros(len(keep), bool)
    out[np.flatnonzero(keep)] = chosen
    return out


def _subtours(problem: ReconnectionProblem, x: np.ndarray) -> list[np.ndarray]:
    """Components of the support of ``x`` (edge columns first; slack ignored); empty when it is one piece."""
    return component_cuts(problem.n_nodes, problem.edges, x[:len(problem.edges)], problem.links, problem.mandatory)


@dataclass
class _Solution:
    """One model_builder solve: OR-Tools' status, the point, objective, bound and (optimal LPs) reduced costs."""

    status: object
    x: np.ndarray | None = None
    objective: float | None = None
    bound: float | None = None
    rc: np.ndarray | None = None


class _Model:
    """Degree, fixed and Large-α rows plus subtour cuts, assembled as one sparse matrix.

    Built through OR-Tools' model_builder from scipy sparse data: a Python
    loop per term (pywraplp) took seconds on a 90k-edge instance, this takes
    milliseconds. Each solve hands the current rows to a fresh solver.
    """

    def __init__(self, problem: ReconnectionProblem):
        self.p = problem
        self.cut_rows: list[tuple[np.ndarray, float]] = []
        self._base = problem.base_rows()  # the same every round: built once

    def add_cut(self, S: np.ndarray) -> None:
        self.cut_rows.append(self.p.cut_row(S))

    def nonzeros(self) -> int:
        return self._base[0].nnz + sum(len(cols) for cols, _ in self.cut_rows)

    def solve(self, backend: str, seconds: float, threads: int, integer: bool = False,
              gap: float | None = None) -> _Solution:
        """Solve; returns status, x, objective, bound and (LPs) reduced costs.

        No MIP start: model_builder's HiGHS wrapper crashes on hints
        (OR-Tools 9.15); the hint still serves reduced-cost fixing and the
        early exit when the LP bound meets it.
        """
        from ortools.linear_solver.python import model_builder_helper as mbh

        p = self.p
        E = p.n_columns
        model = mbh.ModelBuilderHelper()
        lo = np.concatenate([p.fixed, np.zeros(E - len(p.edges), bool)]).astype(float)
        A, lower, upper = p.rows(self.cut_rows, base=self._base)
        model.fill_model_from_sparse_data(lo, np.ones(E), p.column_cost(), lower, upper, A)
        if integer:
            for e in range(E):
                model.set_var_integrality(e, True)
        solver = mbh.ModelSolverHelper(backend)
        if not solver.solver_is_supported():
            raise SolverError(f"OR-Tools has no {backend} backend here")
        params = []
        if backend.startswith("highs"):
            params += ["output_flag=false", f"threads={threads}"]
            if gap is not None:
                params.append(f"mip_rel_gap={gap}")
        if params:
            solver.set_solver_specific_parameters("\n".join(params))
        solver.set_time_limit_in_seconds(max(0.01, float(seconds)))
        solver.solve(model)
        status = solver.status()
        out = _Solution(status)
        if status in (mbh.SolveStatus.OPTIMAL, mbh.SolveStatus.FEASIBLE) and solver.has_solution():
            out.x = np.asarray(solver.variable_values(), float)
            out.objective = float(solver.objective_value())
            if integer:
                out.bound = float(solver.best_objective_bound())
            elif status == mbh.SolveStatus.OPTIMAL:
                out.bound = out.objective
                out.rc = np.asarray(solver.reduced_costs(), float)
        return out


class _WarmModel:
    """The LP of :class:`_Model` in one highspy instance: cut rows are appended and each solve starts from the last basis.

    The LP phase's model from :data:`WARM_LP_FROM_COLUMNS` columns on.
    """

    def __init__(self, problem: ReconnectionProblem, threads: int):
        import highspy

        from ..highs import new_highs

        self.p = problem
        # Presolve off: it would rebuild the problem every round and lose the basis.
        self.h = new_highs(threads, solver="simplex", presolve="off")
        self._inf = highspy.kHighsInf  # = inf, so base_rows' infinite sides pass as they are
        self._ok = highspy.HighsModelStatus.kOptimal
        self._infeasible = (highspy.HighsModelStatus.kInfeasible, highspy.HighsModelStatus.kUnboundedOrInfeasible)
        E = problem.n_columns
        lo = np.concatenate([problem.fixed, np.zeros(E - len(problem.edges), bool)]).astype(float)
        self.h.addVars(E, lo, np.ones(E))
        self.h.changeColsCost(E, np.arange(E, dtype=np.int32), problem.column_cost().astype(float))
        A, lower, upper = problem.base_rows()
        A = A.tocsr()
        A.sort_indices()
        self.h.addRows(A.shape[0], lower.astype(float), upper.astype(float), A.nnz, A.indptr[:-1].astype(np.int32),
                       A.indices.astype(np.int32), A.data.astype(float))
        self._nnz = A.nnz

    def add_cut(self, S: np.ndarray) -> None:
        cols, rhs = self.p.cut_row(S)
        cols = np.sort(np.asarray(cols, np.int32))
        self.h.addRow(float(rhs), self._inf, len(cols), cols, np.ones(len(cols)))
        self._nnz += len(cols)

    def nonzeros(self) -> int:
        return self._nnz

    def solve(self, backend: str, seconds: float, threads: int) -> _Solution:
        from ortools.linear_solver.python.model_builder_helper import SolveStatus

        from ..highs import run_for

        run_for(self.h, max(0.01, float(seconds)))
        status = self.h.getModelStatus()
        if status in self._infeasible:
            return _Solution(SolveStatus.INFEASIBLE)
        if status != self._ok:
            return _Solution(SolveStatus.NOT_SOLVED)
        sol = self.h.getSolution()
        obj = float(self.h.getInfo().objective_function_value)
        return _Solution(SolveStatus.OPTIMAL, np.asarray(sol.col_value, float), obj, obj,
                         np.asarray(sol.col_dual, float))


def _done(status, chosen, obj, bound, t0, *counts) -> ExactResult:
    return ExactResult(status, chosen, obj, bound, time.perf_counter() - t0, *counts)


def _race(p: ReconnectionProblem, cuts: list[np.ndarray], seconds: float, threads: int, settings: dict):
    """SCIP with ``settings`` and with its own cuts flipped, side by side in two threads; the first proof stops the other.

    With optional nodes (spare placeholders) SCIP's cuts are on in both runs
    and the second gets another random seed (:data:`SLOT_RACE_SEED`), as
    above :data:`CUT_RACE_SEED_ABOVE` nodes (:data:`CUT_RACE_SEED`). Up to
    :data:`RACE_PSCOST_UP_TO` nodes the second has SCIP's cuts on and
    branches on pseudo-costs.

    Both runs solve the same problem, so the better tour and the higher
    bound of the two hold together. Settings decide SCIP's time on these
    problems far more than any one of them wins on average: the 15
    whole-instance MIPs over 0.5 s of four n=300 and two carry-cost n=200
    certified runs took 124.7 s one after another with ``auto``'s settings
    and 102.7 s raced against the same with cuts on (two cores).
    """
    import threading

    from ortools.util.python import solve_interrupter

    from .lazy import solve_lazy

    if p.optional is not None and SLOT_RACE_SEED is not None:
        settings = dict(settings, scip_cuts=True)
        other = dict(settings, random_seed=SLOT_RACE_SEED)
    elif p.n_nodes <= RACE_PSCOST_UP_TO:
        other = dict(settings, scip_cuts=True, branching="pscost")
    elif CUT_RACE_SEED_ABOVE is not None and p.n_nodes > CUT_RACE_SEED_ABOVE:
        settings = dict(settings, scip_cuts=True)
        other = dict(settings, random_seed=CUT_RACE_SEED)
    else:
        other = dict(settings, scip_cuts=not settings["scip_cuts"])
    stops = [solve_interrupter.SolveInterrupter(), solve_interrupter.SolveInterrupter()]
    outs: list = [None, None]
    # One clock for both runs: the main thread's run starts after it has
    # started the other's (and waited for the interpreter's lock meanwhile).
    started = time.perf_counter()
    seconds = max(0.0, seconds - RACE_END_SECONDS)

    def run(i: int, kw: dict) -> None:
        try:
            outs[i] = solve_lazy(p, cuts, seconds, threads, interrupter=stops[i], started=started, **kw)
        except Exception as exc:  # noqa: BLE001  (the other run may still answer)
            outs[i] = exc
        if isinstance(outs[i], MIPOutcome) and outs[i].reason == OPTIMAL:
            stops[1 - i].interrupt()

    second = threading.Thread(target=run, args=(1, other), name="jra-scip-race")
    second.start()
    run(0, settings)
    second.join()
    done = [o for o in outs if isinstance(o, MIPOutcome)]
    if not done:
        raise outs[0]
    best = min((o for o in done if o.x is not None), key=lambda o: o.objective, default=done[0])
    bounds = [o.bound for o in done if o.bound is not None]
    reason = OPTIMAL if any(o.reason == OPTIMAL for o in done) else best.reason
    if any(o.reason == INFEASIBLE for o in done):
        reason = INFEASIBLE
    return MIPOutcome(reason, best.x, best.objective, max(bounds) if bounds else None, sum(o.lazy for o in done))


def _lazy_phase(p: ReconnectionProblem, keep: np.ndarray, cuts: list[np.ndarray], seconds: float, threads: int,
                lp_bound: float | None, hint_obj: float | None, t0: float, lp_rounds: int,
                race: bool = False) -> ExactResult:
    """MIP phase on SCIP with lazy subtour rows (:mod:`jra_jax.exact.lazy`); ``race``: see :func:`_race`."""
    from .lazy import solve_lazy

    # SCIP's own cuts: off on problems up to SCIP_CUTS_ABOVE nodes, where
    # the subtour rows alone keep the LP tight (n=300 certification, ~600
    # nodes: 1.3-1.7x faster without them); on above, where they pay (n=2000
    # LP-PPR cells of ~1,300 nodes: two cells not proven in 30 s without them).
    # With spare slots the gap is in the routing, which SCIP's cuts close:
    # on from SLOT_SCIP_CUTS_ABOVE nodes.
    cuts_above = SCIP_CUTS_ABOVE if p.optional is None else SLOT_SCIP_CUTS_ABOVE
    settings = dict(scip_cuts=p.n_nodes > cuts_above, light=p.n_nodes <= SCIP_LIGHT_UP_TO)
    if race:
        out = _race(p, cuts, seconds, threads, settings)
    else:
        out = solve_lazy(p, cuts, seconds, threads, **settings)
    counts = (lp_rounds, 1, len(cuts) + out.lazy)
    bound = out.bound
    if lp_bound is not None:
        bound = lp_bound if bound is None else max(bound, lp_bound)
    if out.reason == INFEASIBLE:
        return _done(INFEASIBLE, None, None, bound, t0, *counts)
    best, best_obj = (p.hint.copy(), hint_obj) if p.hint is not None else (None, None)
    x = out.x
    if x is not None and not _subtours(p, x.astype(float)) and (best_obj is None or out.objective < best_obj):
        best, best_obj = x, out.objective
    if best is None:
        return _done(NO_SOLUTION, None, None, bound, t0, *counts)
    if out.reason == OPTIMAL:
        bound = best_obj if bound is None else max(bound, min(out.objective, best_obj))
    if meets(best_obj, bound):
        return _done(OPTIMAL, _lift(best, keep), best_obj, min(bound, best_obj), t0, *counts)
    return _done(FEASIBLE, _lift(best, keep), best_obj, bound, t0, *counts)


#: The second run's SCIP seed in a race on a problem with optional nodes
#: (:func:`_race`). There SCIP's own cuts decide: tray n=200's captured
#: certifications took 13.1-14.4 s (seed 2) and 31.3-35.2 s (seed 3) in the
#: run with cuts, whose rival without them never finished (60 s and over 200 s
#: alone). Two runs with cuts, SCIP's default seed and this one, instead:
#: whole certifications 17.5 / 16.0 → 16.6 / 16.3 s and 32.1 / 36.3 →
#: 25.7 / 27.3 s (each run twice). None: the flipped cuts as elsewhere.
SLOT_RACE_SEED = 1
#: On problems with optional nodes (spare slots) SCIP's own cuts are on above
#: this many nodes, in a single run as in a race (:func:`_race`). Tray n=200
#: (442 nodes) with one worker, seeds 1 / 2 / 3 end to end, cuts off / on:
#: 24.5 / 21.1 s, 76.2 / 31.1 s (certification 64.0 / 18.0 s), 300 s unproven /
#: 59.6 s. Not on small ones: tray n=60 (134 nodes) with one worker, ten
#: instances twice, median 0.39 / 0.64 s, max 2.1 / 5.2 s.
SLOT_SCIP_CUTS_ABOVE = 250

#: Up to this many nodes a race's second run has SCIP's cuts on and branches
#: on pseudo-costs (:func:`jra_jax.exact.lazy.solve_lazy`'s ``branching``)
#: instead of only flipping the cuts. Captured cells of n=300 1 s solves
#: (the settled cells, 94-313 free nodes, 22 problems, each setting twice):
#: the sum of the faster of two runs 9.70 s with the cuts flipped, 8.02 s
#: with this partner; n=100's settled-first cells 2.21 → 2.11 s (median 42
#: → 35 ms). On the 602-node whole instances of n=300 (LP-PPR's whole cell,
#: certification) pseudo-costs alone were slower (44.2 s against 24.4 s
#: with cuts, ten problems), and the race there stays as it was; inference
#: branching with cuts as the partner there gave certified n=300 runs
#: (1000-1019, alternated) medians 5.73 / 5.23 s as now and 5.99 / 4.72 s
#: with it, the same means: not kept. Nor pseudo-costs with cuts in the
#: single runs of 100-400 nodes (grid cells two at a time): n=300 at 1 s
#: +0.0311 → +0.0289 %, at 3 s +0.0012 % both, n=100 at 0.1 s +0.1964 →
#: +0.2051 %, n=1000 at 10 s +0.0027 → +0.0026 %.
RACE_PSCOST_UP_TO = 400
#: Above this many nodes both runs of a race keep SCIP's cuts and the second
#: gets the random seed CUT_RACE_SEED (None: the cuts flipped, as below).
#: There the run without cuts never won: in the 6 races of 2,002-4,002
#: nodes that ended (generated n=1000 seeds 1-3, n=2000 seed 3) it ended
#: each with the lower bound, 101.579872 against 101.587185 after 810 s at
#: n=2000 (a seventh was stopped unfinished after 2,070 s).
#: SCIP's time on one problem is heavy-tailed in its seed: certification of
#: generated n=1000 without a limit, the race as it was / with the seeds
#: (alternated, 2026-12-21): seed 1 24.1 / 11.9 s (the second seed won),
#: seed 2 381 / 405 s (the first won both), seed 3 more than 2,070 s
#: unfinished / 240 s (the second won); solves 63.8 / 51.2, 441.8 / 460.7 s.
CUT_RACE_SEED_ABOVE: int | None = 2000
CUT_RACE_SEED = 1
#: Seconds a race keeps in hand beyond a single run's margins: each of its
#: two runs returned 5-7 ms after its limit (building the models, the
#: callbacks and the wind-down wait for the interpreter's lock the other
#: run's thread holds). Captured settled cells of n=100 at a 60 ms limit:
#: raced 8-20 ms late, one run at most 6.8 ms.
RACE_END_SECONDS = 0.006

MIP_BACKENDS = ("scip", "highs")
#: Whether an integral LP point with no subtour ends the solve as optimal,
#: with no MIP (:func:`solve_reconnection`). n=100's first-pass cells from
#: the 2-opt tours of 1000-1002: 135 / 114 / 97 → 97 / 94 / 80 ms, the same
#: tours; n=100 at 0.1 s +0.6698 → +0.3861 %. Off only to compare.
INTEGRAL_LP_EXIT = True
#: Seconds per column and per row nonzero to build the MIP (a MathOpt proto
#: from arrays, the hint, the model). n=5000 certification, 1.07 M columns
#: and about 9.4 M nonzeros: 14.1 s with the other core busy (through the
#: modelling API it had been 118 s); n=2000, 96 k columns: 0.59 s.
MIP_BUILD_SECONDS_PER_PAIR = 5e-6
MIP_BUILD_SECONDS_PER_NONZERO = 1e-6


#: Seconds SCIP takes on a small problem whatever its limit: a 65-node cell
#: took 7-8 ms with limits from 1 ms to 1 s (start, root, wind-down). With
#: less time left the MIP is not started: 0.05 s n=50 solves ran over by
#: 7-28 ms when their last cells started with 0-5 ms.
MIP_MIN_SECONDS = 0.01
#: A race (:func:`_race`) only with this many seconds left for the MIP: two
#: runs on a 102-node problem took 20-24 ms together against 7-8 ms for one
#: (each builds its model under the GIL), and a 0.05 s n=50 solve that raced
#: its last cell ended after 0.07 s. With the time, racing pays even there:
#: n=50 seeds 1-10 at 0.1 s +0.0030 % raced, +0.2215 % with one run.
RACE_MIN_SECONDS = 0.03


def mip_build_seconds(pairs: int, nonzeros: float) -> float:
    """Expected seconds to build a MIP of ``pairs`` columns and ``nonzeros`` row entries."""
    return MIP_BUILD_SECONDS_PER_PAIR * pairs + MIP_BUILD_SECONDS_PER_NONZERO * nonzeros


#: Above this many nodes the SCIP phase keeps SCIP's general-purpose cuts on.
SCIP_CUTS_ABOVE = 1000
#: Up to this many nodes SCIP runs without presolve and primal heuristics
#: (the problems come with a hint, and their subtour LP is tight): on
#: LP-PPR's small cells most of SCIP's time was set-up. n=300 experiments
#: 1000-1009, one run each: at a 1 s limit mean +0.1117 % → +0.0920 % with
#: the limit at 400 nodes (light cells, default SCIP on the 602-node whole
#: instance); certified `auto` medians over two runs: never light
#: 6.56-7.37 s, 400 nodes 6.49-6.72 s, 700 nodes 5.71-5.94 s (mean 7.92 →
#: 7.21 s), with 1009 slower (9.0 → 14.8 s) and 1004 faster (14.8 → 8.2 s).
SCIP_LIGHT_UP_TO = 700


#: From this many columns, on problems with optional nodes (spare slots), the
#: LP phase keeps one warm HiGHS LP (:class:`_WarmModel`) instead of handing
#: the rows to a fresh GLOP every round. Tray n=200 seed 2's certification
#: (2,245 pairs, 31 rounds): LP phase 3.4-4.7 → 0.5-0.8 s; seeds 1-3
#: alternated in one process 19.4 / 25.6 / 55.0 → 15.3 / 25.1 / 55.6 s.
#: Not without optional nodes: generated n=1000 seed 1, three solves each
#: way, 47.0-50.9 s cold against 59.0-66.2 s warm, its whole-instance cell
#: 10.5-11.9 → 29.9-31.2 s (the LP's other optimal vertex and duals give
#: SCIP another problem; certification 20.4-23.5 → 11.2-14.3 s); n=300
#: 1000-1009 mean 6.52 → 6.19 s, at 1 s +0.0221 → +0.0163 % (noise-sized).
WARM_LP_FROM_COLUMNS = 1000
#: False: the warm LP phase on every problem from that size (to compare).
WARM_LP_NEEDS_SLOTS = True


@dataclass
class _LPPhase:
    """What the cutting-plane phase leaves: the bound, reduced costs, the cuts, and whether it ended infeasible."""

    bound: float | None = None
    rc: np.ndarray | None = None
    rounds: int = 0
    infeasible: bool = False
    nonzeros: int = 0
    #: The last optimal LP point (every column, slacks included).
    x: np.ndarray | None = None


def _lp_phase(p: ReconnectionProblem, cuts: list[np.ndarray], left, threads: int, lp_backend: str,
              max_cuts_per_round: int, enough: float | None = None) -> _LPPhase:
    """Degree rows plus subtour cuts on fractional points until none is violated (``cuts`` grows in place).

    With ``enough`` (the hint's cost) the rounds also end once the bound
    meets it: every round's LP is a relaxation, so nothing is cheaper. On
    an instance whose costs are all 0 the rounds otherwise went on cutting
    subtours off zero-cost points until the limit (n=120: 10 s).
    """
    from ortools.linear_solver.python.model_builder_helper import SolveStatus

    warm = (p.optional is not None or not WARM_LP_NEEDS_SLOTS) and p.n_columns >= WARM_LP_FROM_COLUMNS
    lp = _WarmModel(p, threads) if warm else _Model(p)
    for S in cuts:
        lp.add_cut(S)
    out = _LPPhase()
    while left() > 0:
        sol = lp.solve(lp_backend, left(), threads)
        out.rounds += 1
        if sol.status == SolveStatus.INFEASIBLE:
            out.infeasible = True
            return out
        # Only an optimal LP gives a bound and valid reduced costs; a primal
        # point cut short by the time limit gives neither.
        if sol.bound is None:
            out.rc = None
            return out
        E = len(p.edges)
        out.x = sol.x
        x, out.bound, out.rc = sol.x[:E], sol.bound, None if sol.rc is None else sol.rc[:E]
        new = _subtours(p, x) or violated_cuts(p.n_nodes, p.edges, x, p.links, mandatory=p.mandatory)
        out.nonzeros = lp.nonzeros()
        if not new or (enough is not None and meets(enough, out.bound)):
            return out
        for S in new[:max_cuts_per_round]:
            lp.add_cut(S)
            cuts.append(S)
    return out


def _highs_rounds(p: ReconnectionProblem, keep: np.ndarray, cuts: list[np.ndarray], left, threads: int,
                  lp_bound: float | None, hint_obj: float | None, t0: float, lp_rounds: int) -> ExactResult:
    """MIP phase on HiGHS, re-solved from scratch after each round of component cuts."""
    from ortools.linear_solver.python.model_builder_helper import SolveStatus

    mip = _Model(p)
    for S in cuts:
        mip.add_cut(S)
    bound, best, best_obj = lp_bound, None, None
    if p.hint is not None:
        best, best_obj = p.hint.copy(), hint_obj
    rounds = 0
    counts = lambda: (lp_rounds, rounds, len(cuts))  # noqa: E731
    while left() > 0:
        out = mip.solve("highs", left(), threads, integer=True, gap=1e-9)
        rounds += 1
        if out.x is None:
            if out.status == SolveStatus.INFEASIBLE:
                return _done(INFEASIBLE, None, None, bound, t0, *counts())
            break
        x = out.x[:len(p.edges)] > 0.5
        proven = out.status == SolveStatus.OPTIMAL
        mip_bound = out.objective if proven else out.bound
        if mip_bound is not None and np.isfinite(mip_bound):
            bound = mip_bound if bound is None else max(bound, mip_bound)
        parts = _subtours(p, x.astype(float))
        if not parts:
            obj = float(p.cost[x].sum())
            if best_obj is None or obj < best_obj:
                best, best_obj = x, obj
            if proven:
                return _done(OPTIMAL, _lift(best, keep), best_obj, min(bound, best_obj), t0, *counts())
            break
        for S in parts:
            mip.add_cut(S)
            cuts.append(S)
    best = _lift(best, keep)
    if best is None:
        return _done(NO_SOLUTION, None, None, bound, t0, *counts())
    return _done(OPTIMAL if meets(best_obj, bound) else FEASIBLE, best, best_obj, bound, t0, *counts())


def solve_reconnection(problem: ReconnectionProblem, time_limit: float | None = None,
                       threads: int = 1, mip_backend: str = "scip", lp_backend: str = "glop",
                       max_cuts_per_round: int = 50, cuts: list[np.ndarray] | None = None,
                       race: bool = False) -> ExactResult:
    """Solve ``problem`` to proven optimality within ``time_limit`` seconds.

    Parameters
    ----------
    problem : ReconnectionProblem
    time_limit : float, optional
    threads : int
        Threads for every solver call (pin to the cores you mean to use).
    mip_backend : str
        ``"scip"``: branch-and-cut with lazy subtour rows (MathOpt GSCIP);
        ``"highs"``: HiGHS MIP re-solved after each round of cuts.
    lp_backend : str
        LP solver of the cutting-plane phase (model_builder name, ``"glop"``).
    cuts : list of node sets, optional
        Subtour cuts known already (for example from :mod:`jra_jax.bounds`),
        in the problem's unified node numbering; they start the LP.
    race : bool
        SCIP backend: two runs with SCIP's own cuts on and off, side by side
        in two threads (:func:`_race`); for a lone large problem on two cores.
    """
    if mip_backend not in MIP_BACKENDS:
        raise InputError(f"unknown MIP backend {mip_backend!r}; choose one of {', '.join(MIP_BACKENDS)}")
    t0 = time.perf_counter()
    deadline = t0 + (time_limit if time_limit is not None else 1e9)
    left = lambda: deadline - time.perf_counter()  # noqa: E731
    p = problem
    if len(p.edges) == 0:
        return _done(INFEASIBLE, None, None, None, t0)
    hint_obj = float(p.cost[p.hint].sum()) if p.hint is not None else None
    cuts = [np.asarray(S, np.int64) for S in (cuts or [])]
    lp = _lp_phase(p, cuts, left, threads, lp_backend, max_cuts_per_round, enough=hint_obj)
    counts = (lp.rounds, 0, len(cuts))
    if lp.infeasible:
        return _done(INFEASIBLE, None, None, None, t0, *counts)
    # The hint already meets the LP bound: nothing cheaper exists (the usual
    # outcome when polishing a good tour).
    if hint_obj is not None and meets(hint_obj, lp.bound):
        return _done(OPTIMAL, p.hint.copy(), hint_obj, min(lp.bound, hint_obj), t0, *counts)
    # An integral LP point with no subtour is a tour, and the LP's optimum:
    # no MIP needed (SCIP's set-up alone is 7-8 ms on a small cell).
    if INTEGRAL_LP_EXIT and lp.x is not None and lp.rc is not None:
        whole = np.abs(lp.x - np.rint(lp.x)) <= 1e-9
        chosen = lp.x[:len(p.edges)] > 0.5
        if whole.all() and not _subtours(p, chosen.astype(float)):
            obj = float(p.cost[chosen].sum())
            return _done(OPTIMAL, chosen, obj, min(lp.bound, obj), t0, *counts)
    # Reduced-cost fixing: with the LP bound L and the hint's cost U, an edge
    # whose reduced cost exceeds U - L is in no solution cheaper than the hint.
    keep = np.ones(len(p.edges), bool)
    if hint_obj is not None and lp.rc is not None:
        keep = (lp.rc <= hint_obj - lp.bound + slack(hint_obj, 1e-7)) | p.hint | p.fixed
        p = p.restrict(keep)
    # Building the MIP is Python work that no solver time limit can
    # interrupt: without time for it, stop with the hint.
    # SCIP's set-up and wind-down (MIP_MIN_SECONDS) do not shrink with its limit either.
    if left() <= MIP_MIN_SECONDS + mip_build_seconds(len(p.edges), lp.nonzeros * len(p.edges) / max(1, len(keep))):
        if p.hint is None:
            return _done(NO_SOLUTION, None, None, lp.bound, t0, *counts)
        status = OPTIMAL if meets(hint_obj, lp.bound) else FEASIBLE
        return _done(status, _lift(p.hint.copy(), keep), hint_obj, lp.bound, t0, *counts)
    if mip_backend == "scip":
        race = race and left() >= RACE_MIN_SECONDS
        return _lazy_phase(p, keep, cuts, left(), threads, lp.bound, hint_obj, t0, lp.rounds, race=race)
    return _highs_rounds(p, keep, cuts, left, threads, lp.bound, hint_obj, t0, lp.rounds)


def solve_problem(problem: ReconnectionProblem, time_limit: float | None = None,
                  backend: str = "mip", threads: int = 1, cuts: list[np.ndarray] | None = None,
                  race: bool = False) -> ExactResult:
    """Solve ``problem`` on the chosen backend (``race``: see :func:`solve_reconnection`).

    ``"mip"`` is the LP cutting-plane phase then SCIP branch-and-cut with lazy
    subtour rows (the default); ``"mip-highs"`` the same LP phase then HiGHS
    MIP rounds; ``"cpsat"`` is CP-SAT ``AddCircuit`` (:mod:`jra_jax.exact.cpsat`),
    competitive only on small sub-problems. ``cuts`` (node sets) seed the
    LP of the MIP backends; CP-SAT ignores them.
    """
    if backend not in BACKENDS:
        raise InputError(f"unknown exact backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    try:
        if backend == "cpsat":
            from .cpsat import solve_reconnection_cpsat

            return solve_reconnection_cpsat(problem, time_limit=time_limit, workers=threads)
        return solve_reconnection(problem, time_limit=time_limit, threads=threads,
                                  mip_backend="scip" if backend == "mip" else "highs", cuts=cuts, race=race)
    except JRAError:
        raise
    except Exception as exc:  # OR-Tools raises plain RuntimeError/ValueError on solver trouble
        raise SolverError(f"exact backend {backend} failed: {type(exc).__name__}: {exc}") from exc
