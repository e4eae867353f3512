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
from .cuts import component_cuts
from .model import ReconnectionProblem
from .result import MIPOutcome


#: Seconds per column SCIP takes to return once its time limit has come:
#: limits of 0.05-1 s ran over by 0.02-0.04 s on 1,931-3,410 columns and by
#: 0.08-0.15 s on 9,733 (a whole-instance cell of a 10 s n=1000 solve, which
#: ended the solve 0.12-0.22 s late).
SCIP_END_SECONDS_PER_COLUMN = 1e-5
#: Seconds a SCIP solve takes beyond its own clock whatever its size (start,
#: root set-up, wind-down): on 102-node problems (n=50, the whole instance),
#: limits of 1-5 ms took 8-12 ms, 10 ms took 14-17 ms, 20 ms 24-27 ms.
SCIP_START_SECONDS = 0.005
#: The least limit SCIP is given; whether a MIP starts at all is decided
#: before (:data:`jra_jax.exact.solver.MIP_MIN_SECONDS`).
SCIP_MIN_LIMIT = 0.001
#: SCIP's branching priority of the slack columns s_v (spare placeholders; the
#: edge columns keep 0): slot use first. The tray gap is the slot choice, not
#: the route. Tray n=200 seeds 1-3, `auto` at 300 s alternated in one
#: process: 21.4 / 40.5 / 76.2 s → 19.3 / 31.7 / 62.5 s (certification 10.0 /
#: 25.9 / 47.6 → 8.2 / 21.1 / 37.7 s); 0 turns it off.
SLACK_BRANCH_PRIORITY = 10
#: ...on problems of at least this many nodes: on tray n=60 (134 nodes) the
#: ``exact`` method's whole-instance MIP went from a median 0.77-0.80 s to
#: 1.52-1.71 s with it (``auto`` there: no difference).
SLACK_PRIORITY_FROM_NODES = 300
#: The SCIP branching rules ``solve_lazy``'s ``branching`` may name: pseudo-costs
#: alone, and inference history (the bound changes a branching caused).
BRANCHING_RULES = ("pscost", "inference")
#: The priority ``branching`` gives its rule: above every other rule's
#: (relpscost, SCIP's default, has 10000), so no strong branching. On one
#: problem either rule's time is far from the default's, either way (cells
#: of 100-300 nodes: a third to three times), which is what a race's
#: partner should be (:func:`jra_jax.exact.solver._race`).
BRANCHING_PRIORITY = 100_000


def solve_lazy(problem: ReconnectionProblem, cuts: list[np.ndarray], seconds: float, threads: int = 1,
               gap: float = 1e-9, scip_cuts: bool = True, light: bool = False, interrupter=None,
               random_seed: int | None = None, branching: str | None = None,
               started: float | None = None) -> MIPOutcome:
    """Solve ``problem`` with ``cuts`` as rows and further subtour rows added lazily.

    ``scip_cuts=False`` turns SCIP's own cutting planes off; ``light=True``
    its presolve and primal heuristics (the hint is there already);
    ``branching`` (one of :data:`BRANCHING_RULES`) puts that SCIP
    branching rule above its default, whose strong branching is most of
    its time on some problems. ``threads`` is
    accepted for symmetry with the other backends and ignored: SCIP runs one
    thread here (see below). ``started`` (a ``time.perf_counter()`` value,
    default: the call) is when the ``seconds`` began. Returns a
    :class:`~jra_jax.exact.result.MIPOutcome`.
    """
    from ortools.math_opt.python import mathopt

    if branching is not None and branching not in BRANCHING_RULES:
        raise ValueError(f"branching: {branching!r} is not one of {', '.join(BRANCHING_RULES)}")
    t0 = time.perf_counter() if started is None else started
    p = problem
    E = len(p.edges)
    model = mathopt.Model.from_model_proto(_model_proto(p, cuts))
    var = model.get_variable

    def subtour_row(S: np.ndarray):
        cross, rhs = p.cut_row(S)
        return mathopt.fast_sum(var(int(e)) for e in cross) >= rhs

    lazy = [0]

    def callback(data: "mathopt.CallbackData") -> "mathopt.CallbackResult":
        result = mathopt.CallbackResult()
        if data.event == mathopt.Event.MIP_SOLUTION and data.solution is not None:
            value = _dense(data.solution, E)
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
    # Building the model took part of the budget, and SCIP returns about
    # SCIP_END_SECONDS_PER_COLUMN per column after its limit (freeing its
    # problem, the solution handed back), and SCIP_START_SECONDS more outside
    # its clock: keep that in hand too.
    limit = float(seconds) - (time.perf_counter() - t0) - SCIP_END_SECONDS_PER_COLUMN * p.n_columns \
        - SCIP_START_SECONDS
    params = mathopt.SolveParameters(threads=1, relative_gap_tolerance=gap, absolute_gap_tolerance=0.0,
                                     random_seed=random_seed,
                                     time_limit=datetime.timedelta(seconds=max(SCIP_MIN_LIMIT, limit)),
                                     cuts=None if scip_cuts else mathopt.Emphasis.OFF,
                                     presolve=mathopt.Emphasis.OFF if light else None,
                                     heuristics=mathopt.Emphasis.OFF if light else None)
    if branching is not None:
        from ortools.math_opt.solvers.gscip import gscip_pb2

        rule = {f"branching/{branching}/priority": BRANCHING_PRIORITY}
        params.gscip.MergeFrom(gscip_pb2.GScipParameters(int_params=rule))
    # Only the nonzero values come back, to the callback and at the end: the
    # solution is a dict keyed by variable objects, and a tour uses one
    # column in five or fewer (n=300 cells: 1.4 ms per callback with every value).
    nonzero = mathopt.SparseVectorFilter(skip_zero_values=True)
    hints = []
    if p.hint is not None:
        hints = [mathopt.SolutionHint(variable_values={var(int(i)): float(h) for i, h in enumerate(p.column_hint())})]
    priorities = {}
    if SLACK_BRANCH_PRIORITY and p.n_nodes >= SLACK_PRIORITY_FROM_NODES:
        priorities = {var(int(c)): SLACK_BRANCH_PRIORITY for c in range(E, p.n_columns)}
    model_params = mathopt.ModelSolveParameters(solution_hints=hints, variable_values_filter=nonzero,
                                                branching_priorities=priorities)
    registration = mathopt.CallbackRegistration(events={mathopt.Event.MIP_SOLUTION}, add_lazy_constraints=True,
                                                mip_solution_filter=nonzero)
    # SCIP's event handler prints a harmless error line when the solve ends (OR-Tools 9.15).
    with quiet_fds(1, 2):
        res = mathopt.solve(model, mathopt.SolverType.GSCIP, params=params, model_params=model_params,
                            callback_reg=registration, cb=callback, interrupter=interrupter)
    T = mathopt.TerminationReason
    reason = res.termination.reason
    bound = res.termination.objective_bounds.dual_bound
    chosen = objective = None
    if res.has_primal_feasible_solution():
        chosen = _dense(res.variable_values(), E) > 0.5
        objective = float(p.cost[chosen].sum())
    if reason == T.OPTIMAL:
        status = OPTIMAL
    elif reason == T.INFEASIBLE:
        status = INFEASIBLE
    else:
        status = FEASIBLE if chosen is not None else NO_SOLUTION
    return MIPOutcome(status, chosen, objective, float(bound) if np.isfinite(bound) else None, lazy[0])


def _dense(values: dict, E: int) -> np.ndarray:
    """The edge columns' values from a (sparse) MathOpt solution dict: variable ids are column numbers."""
    out = np.zeros(E)
    for v, val in values.items():
        if v.id < E:
            out[v.id] = val
    return out


def _model_proto(p: ReconnectionProblem, cuts: list[np.ndarray]):
    """The MIP as a MathOpt ``ModelProto`` built from arrays: binary columns, then rows.

    Rows: degree (= rhs), the Large-α row (≥ min_kept), packings (≤ rhs),
    subtour cuts (≥ 2 − links crossing). Building it through the modelling
    API took 2e-5 s per column and 1e-5 s per nonzero (n=5000 certification:
    118 s against SCIP's 24 s); from arrays the rows are one sparse matrix.
    """
    from ortools.math_opt import model_pb2

    n = p.n_columns
    A, lower_rows, upper_rows = p.rows([p.cut_row(S) for S in cuts])
    A.sum_duplicates()  # also sorts each row's columns, which the proto requires
    proto = model_pb2.ModelProto(name="jra-reconnection")
    v = proto.variables
    v.ids.extend(range(n))
    lower = np.zeros(n)
    lower[np.flatnonzero(p.fixed)] = 1.0
    v.lower_bounds.extend(lower.tolist())
    v.upper_bounds.extend(np.ones(n).tolist())
    v.integers.extend([True] * n)
    cost = np.asarray(p.cost, float)
    proto.objective.maximize = False
    proto.objective.linear_coefficients.ids.extend(range(len(cost)))
    proto.objective.linear_coefficients.values.extend(cost.tolist())
    c = proto.linear_constraints
    c.ids.extend(range(A.shape[0]))
    c.lower_bounds.extend(lower_rows.tolist())
    c.upper_bounds.extend(upper_rows.tolist())
    mat = proto.linear_constraint_matrix
    mat.row_ids.extend(np.repeat(np.arange(A.shape[0]), np.diff(A.indptr)).tolist())
    mat.column_ids.extend(A.indices.tolist())
    mat.coefficients.extend(A.data.astype(float).tolist())
    return proto
