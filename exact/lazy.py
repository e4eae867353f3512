"""Branch-and-cut with lazy subtour constraints: SCIP through OR-Tools MathOpt.

The MIP phase of :func:`jra_jax.exact.solver.solve_reconnection`. SCIP calls
back on every integer solution it finds; one that is not a single tour gets a
subtour row per component, added lazily, and the search goes on in the same
tree. Compared with re-solving a HiGHS MIP from scratch after every cut
(the ``"highs"`` MIP backend) this proved an n=300 certification problem
(3,835 pairs) in 15 s instead of 278 s; figures in ``docs/history.md``.
"""

from __future__ import annotations

import datetime
import time

import numpy as np

from ..quiet import quiet_fds
from ..status import FEASIBLE, INFEASIBLE, NO_SOLUTION, OPTIMAL
from .cuts import component_cuts, cut_coefficients
from .model import ReconnectionProblem
from .result import MIPOutcome


def solve_lazy(problem: ReconnectionProblem, cuts: list[np.ndarray], seconds: float, threads: int = 1,
               gap: float = 1e-9, scip_cuts: bool = True) -> MIPOutcome:
    """Solve ``problem`` with ``cuts`` as rows and further subtour rows added lazily.

    ``scip_cuts=False`` turns SCIP's own cutting planes off. ``threads`` is
    accepted for symmetry with the other backends and ignored: SCIP runs one
    thread here (see below). Returns a :class:`~jra_jax.exact.result.MIPOutcome`.
    """
    from ortools.math_opt.python import mathopt

    t0 = time.perf_counter()
    p = problem
    E = len(p.edges)
    model = mathopt.Model(name="jra-reconnection")
    # Edge columns, then the slack of each optional node (spare placeholders).
    x = [model.add_binary_variable() for _ in range(p.n_columns)]
    for e in np.flatnonzero(p.fixed):
        x[e].lower_bound = 1.0
    deg, rhs = p.degree_rows()
    for r in range(deg.shape[0]):
        at_r = deg.indices[deg.indptr[r]:deg.indptr[r + 1]]
        coef = deg.data[deg.indptr[r]:deg.indptr[r + 1]]  # 1, or a slack's degree
        model.add_linear_constraint(mathopt.fast_sum(float(c) * x[e] for e, c in zip(at_r, coef)) == int(rhs[r]))
    if p.min_kept > 0:
        model.add_linear_constraint(mathopt.fast_sum(x[e] for e in np.flatnonzero(p.tour_edge)) >= p.min_kept)
    for cols, rhs in p.packings:
        model.add_linear_constraint(mathopt.fast_sum(x[c] for c in cols) <= rhs)

    def subtour_row(S: np.ndarray):
        cross, k = cut_coefficients(S, p.n_nodes, p.edges, p.links)
        return mathopt.fast_sum(x[e] for e in cross) >= 2 - k

    for S in cuts:
        model.add_linear_constraint(subtour_row(S))
    model.minimize(mathopt.fast_sum(float(c) * x[e] for e, c in enumerate(p.cost)))
    lazy = [0]

    def callback(data: "mathopt.CallbackData") -> "mathopt.CallbackResult":
        result = mathopt.CallbackResult()
        if data.event == mathopt.Event.MIP_SOLUTION and data.solution is not None:
            value = np.fromiter((data.solution[v] for v in x[:E]), float, E)
            for S in component_cuts(p.n_nodes, p.edges, value, p.links, p.mandatory):
                result.add_lazy_constraint(subtour_row(S))
                lazy[0] += 1
        return result

    # scip_cuts=False: SCIP's general-purpose cuts (Gomory, MIR, ...) off.
    # On two n=300 certification problems that took 12.0 s and 6.2 s instead
    # of 21.0 s and 8.2 s; see SCIP_CUTS_ABOVE in solver.py for larger ones.
    # One SCIP thread whatever ``threads`` says: with two, SCIP rejects the
    # constraints a callback adds (error -8, "invalid call"; OR-Tools 9.15),
    # and every exact solve failed. ``threads`` still reaches HiGHS and CP-SAT.
    del threads
    params = mathopt.SolveParameters(threads=1, relative_gap_tolerance=gap, absolute_gap_tolerance=0.0,
                                     # Building the model took part of the budget (~50 µs per pair).
                                     time_limit=datetime.timedelta(
                                         seconds=max(0.01, float(seconds) - (time.perf_counter() - t0))),
                                     cuts=None if scip_cuts else mathopt.Emphasis.OFF)
    model_params = None
    if p.hint is not None:
        full = p.column_hint()
        hint = mathopt.SolutionHint(variable_values={v: float(h) for v, h in zip(x, full)})
        model_params = mathopt.ModelSolveParameters(solution_hints=[hint])
    registration = mathopt.CallbackRegistration(events={mathopt.Event.MIP_SOLUTION}, add_lazy_constraints=True)
    # SCIP's event handler prints a harmless error line when the solve ends (OR-Tools 9.15).
    with quiet_fds(1, 2):
        res = mathopt.solve(model, mathopt.SolverType.GSCIP, params=params, model_params=model_params,
                            callback_reg=registration, cb=callback)
    T = mathopt.TerminationReason
    reason = res.termination.reason
    bound = res.termination.objective_bounds.dual_bound
    chosen = objective = None
    if res.has_primal_feasible_solution():
        values = res.variable_values()
        chosen = np.array([values[v] > 0.5 for v in x[:E]], bool)
        objective = float(p.cost[chosen].sum())
    if reason == T.OPTIMAL:
        status = OPTIMAL
    elif reason == T.INFEASIBLE:
        status = INFEASIBLE
    else:
        status = FEASIBLE if chosen is not None else NO_SOLUTION
    return MIPOutcome(status, chosen, objective, float(bound) if np.isfinite(bound) else None, lazy[0])
