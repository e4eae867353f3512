"""Solve a :class:`ReconnectionProblem` exactly on OR-Tools (HiGHS through pywraplp).

Branch-and-cut done as a cutting-plane loop, because pywraplp has no lazy
constraint callback:

1. LP phase (GLOP, which keeps its basis between solves): degree rows, then
   subtour cuts separated on the fractional support — components first, then
   a Stoer-Wagner minimum cut — until none is violated. The bipartite degree
   polytope is integral, so this LP is tight and carries most of the cuts.
2. MIP phase (HiGHS MIP with a 1e-9 relative gap): all cuts so far; an
   integer solution that is not one cycle gets one cut per component, and
   the MIP is solved again.

Status ``optimal`` means the final MIP proved optimality and its solution is
one cycle. On a time-out the hint (the current tour) or the last feasible
solution is returned as ``feasible`` with the best bound known.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ..errors import SolverError
from .cuts import component_cuts, cut_coefficients, min_cut
from .model import ReconnectionProblem

OPTIMAL, FEASIBLE, INFEASIBLE, NO_SOLUTION = "optimal", "feasible", "infeasible", "no_solution"


@dataclass(frozen=True)
class ExactResult:
    """Outcome of an exact solve.

    ``objective`` and ``bound`` are in the sub-problem's terms (chosen edges
    only); add ``problem.base_cost`` for the full tour.
    """

    status: str
    chosen: np.ndarray | None
    objective: float | None
    bound: float | None
    seconds: float
    lp_rounds: int = 0
    mip_rounds: int = 0
    cuts: int = 0


def _lift(chosen: np.ndarray | None, keep: np.ndarray) -> np.ndarray | None:
    """A choice over the surviving edges as a mask over all edges."""
    if chosen is None or len(chosen) == len(keep):
        return chosen
    out = np.zeros(len(keep), bool)
    out[np.flatnonzero(keep)] = chosen
    return out


def _subtours(problem: ReconnectionProblem, x: np.ndarray) -> list[np.ndarray]:
    """Components of the support of ``x``; empty when it is one connected piece."""
    return component_cuts(problem.n_nodes, problem.edges, x, problem.links)


class _Model:
    """Degree, fixed, Large-α rows and cuts on one pywraplp solver."""

    def __init__(self, problem: ReconnectionProblem, backend: str, integer: bool, threads: int):
        from ortools.linear_solver import pywraplp

        self.pywraplp = pywraplp
        s = pywraplp.Solver.CreateSolver(backend)
        if s is None:
            raise SolverError(f"OR-Tools has no {backend} backend here")
        s.SetNumThreads(threads)
        s.SuppressOutput()
        if backend.startswith("HIGHS"):
            s.SetSolverSpecificParametersAsString("output_flag=false\nlog_to_console=false\n")
        self.s, self.p = s, problem
        E = len(problem.edges)
        self.x = [s.IntVar(0, 1, "") if integer else s.NumVar(0, 1, "") for _ in range(E)]
        for e in np.flatnonzero(problem.fixed):
            self.x[e].SetLb(1)
        inc: list[list[int]] = [[] for _ in range(problem.n_nodes)]
        for e, (u, v) in enumerate(problem.edges):
            inc[u].append(e)
            inc[v].append(e)
        for v in range(problem.n_nodes):
            need = int(problem.degree[v])
            s.Add(sum(self.x[e] for e in inc[v]) == need)
        if problem.min_kept > 0:
            s.Add(sum(self.x[e] for e in np.flatnonzero(problem.tour_edge)) >= problem.min_kept)
        obj = s.Objective()
        for e, c in enumerate(problem.cost):
            obj.SetCoefficient(self.x[e], float(c))
        obj.SetMinimization()

    def add_cut(self, S: np.ndarray) -> None:
        cross, k = cut_coefficients(S, self.p.n_nodes, self.p.edges, self.p.links)
        self.s.Add(sum(self.x[e] for e in cross) >= 2 - k)

    def solve(self, seconds: float, gap: float | None = None) -> tuple[int, np.ndarray | None]:
        pw = self.pywraplp
        self.s.SetTimeLimit(max(1, int(seconds * 1000)))
        params = pw.MPSolverParameters()
        if gap is not None:
            params.SetDoubleParam(pw.MPSolverParameters.RELATIVE_MIP_GAP, gap)
        status = self.s.Solve(params)
        if status in (pw.Solver.OPTIMAL, pw.Solver.FEASIBLE):
            return status, np.array([v.solution_value() for v in self.x])
        return status, None


def solve_reconnection(problem: ReconnectionProblem, time_limit: float | None = None,
                       threads: int = 1, mip_backend: str = "HIGHS", lp_backend: str = "GLOP",
                       max_cuts_per_round: int = 50) -> ExactResult:
    """Solve ``problem`` to proven optimality within ``time_limit`` seconds."""
    t0 = time.perf_counter()
    deadline = t0 + (time_limit if time_limit is not None else 1e9)
    left = lambda: deadline - time.perf_counter()  # noqa: E731
    p = problem
    if len(p.edges) == 0:
        return ExactResult(INFEASIBLE, None, None, None, time.perf_counter() - t0)
    hint_obj = float(p.cost[p.hint].sum()) if p.hint is not None else None
    cuts: list[np.ndarray] = []
    # LP phase: cuts on fractional points.
    lp = _Model(p, lp_backend, integer=False, threads=threads)
    lp_rounds, lp_bound, lp_optimal = 0, None, False
    while left() > 0:
        status, x = lp.solve(left())
        lp_rounds += 1
        if status == lp.pywraplp.Solver.INFEASIBLE:
            return ExactResult(INFEASIBLE, None, None, None, time.perf_counter() - t0, lp_rounds)
        # Only an optimal LP gives a bound and valid reduced costs; a primal
        # point cut short by the time limit gives neither.
        lp_optimal = status == lp.pywraplp.Solver.OPTIMAL
        if not lp_optimal:
            break
        lp_bound = lp.s.Objective().Value()
        new = _subtours(p, x)
        if not new:
            value, side = min_cut(p.n_nodes, p.edges, x, p.links)
            if value < 2 - 1e-6:
                new = [side]
        if not new:
            break
        for S in new[:max_cuts_per_round]:
            lp.add_cut(S)
            cuts.append(S)
    # Reduced-cost fixing: with the LP bound L and the hint's cost U, an edge
    # whose reduced cost exceeds U - L is in no solution cheaper than the hint.
    keep = np.ones(len(p.edges), bool)
    if hint_obj is not None and lp_optimal:
        rc = np.array([v.reduced_cost() for v in lp.x])
        slack = hint_obj - lp_bound + 1e-7 * max(1.0, abs(hint_obj))
        keep = (rc <= slack) | p.hint | p.fixed
        p = replace(p, edges=p.edges[keep], cost=p.cost[keep], fixed=p.fixed[keep],
                    tour_edge=p.tour_edge[keep], hint=p.hint[keep])
    # MIP phase.
    mip = _Model(p, mip_backend, integer=True, threads=threads)
    for S in cuts:
        mip.add_cut(S)
    mip_rounds, bound, best, best_obj = 0, lp_bound, None, None
    if p.hint is not None:
        best, best_obj = p.hint.copy(), hint_obj
    while left() > 0:
        status, x = mip.solve(left(), gap=1e-9)
        mip_rounds += 1
        pw = mip.pywraplp
        if x is None:
            if status == pw.Solver.INFEASIBLE:
                return ExactResult(INFEASIBLE, None, None, bound, time.perf_counter() - t0, lp_rounds, mip_rounds, len(cuts))
            break
        x = x > 0.5
        proven = status == pw.Solver.OPTIMAL
        mip_bound = mip.s.Objective().BestBound() if not proven else mip.s.Objective().Value()
        bound = mip_bound if bound is None else max(bound, mip_bound)
        parts = _subtours(p, x.astype(float))
        if not parts:
            obj = float(p.cost[x].sum())
            if best_obj is None or obj < best_obj:
                best, best_obj = x, obj
            if proven:
                return ExactResult(OPTIMAL, _lift(best, keep), best_obj, min(bound, best_obj),
                                   time.perf_counter() - t0, lp_rounds, mip_rounds, len(cuts))
            break
        for S in parts:
            mip.add_cut(S)
            cuts.append(S)
    seconds = time.perf_counter() - t0
    best = _lift(best, keep)
    if best is None:
        return ExactResult(NO_SOLUTION, None, None, bound, seconds, lp_rounds, mip_rounds, len(cuts))
    if bound is not None and best_obj <= bound + 1e-9 * max(1.0, abs(bound)):
        return ExactResult(OPTIMAL, best, best_obj, bound, seconds, lp_rounds, mip_rounds, len(cuts))
    return ExactResult(FEASIBLE, best, best_obj, bound, seconds, lp_rounds, mip_rounds, len(cuts))
