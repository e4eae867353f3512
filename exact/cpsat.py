"""A second backend for :class:`ReconnectionProblem`: CP-SAT ``AddCircuit``.

Kept next to the LP-based solver (:mod:`jra_jax.exact.solver`) so the two can
be measured on the same problems (``benchmarks/bench_backends.py``); the
figures are in ``docs/history.md``. The circuit is directed, so an
undirected candidate edge becomes two arcs of which at most one is used, and
each L_t link (same-side or mixed ends alike) becomes two arcs of which
exactly one is used: the circuit needs no separate linking constraint.
"""

from __future__ import annotations

import time

import numpy as np

from ..status import FEASIBLE, INFEASIBLE, NO_SOLUTION, OPTIMAL
from .model import ReconnectionProblem
from .result import ExactResult

# CP-SAT needs integer costs; 1e-7 relative resolution on unit-square
# distances keeps the rounding far below the 1e-6 agreement we test for.
COST_SCALE = 1e7


def _oriented_hint(problem: ReconnectionProblem) -> dict[tuple[int, int], int] | None:
    """Orient the hint's edges plus the links into one directed cycle."""
    if problem.hint is None:
        return None
    adj: dict[int, list[tuple[int, tuple[str, int]]]] = {v: [] for v in range(problem.n_nodes)}
    for e in np.flatnonzero(problem.hint):
        u, v = map(int, problem.edges[e])
        adj[u].append((v, ("e", int(e))))
        adj[v].append((u, ("e", int(e))))
    for k, (u, v) in enumerate(problem.links):
        adj[int(u)].append((int(v), ("l", k)))
        adj[int(v)].append((int(u), ("l", k)))
    if any(len(a) != 2 for a in adj.values()):
        return None
    out: dict[tuple[int, int], int] = {}
    cur, key = 0, None
    for _ in range(problem.n_nodes):
        # Leave by the incidence we did not arrive on.
        nxt, key = adj[cur][0] if adj[cur][0][1] != key else adj[cur][1]
        out[(cur, nxt)] = 1
        cur = nxt
    return out


def solve_reconnection_cpsat(problem: ReconnectionProblem, time_limit: float | None = None,
                             workers: int = 1) -> ExactResult:
    """Solve ``problem`` with CP-SAT's circuit constraint.

    Parameters
    ----------
    problem : ReconnectionProblem
    time_limit : float, optional
        Seconds for CP-SAT (model building is not counted by CP-SAT but is
        in the returned ``seconds``).
    workers : int
        CP-SAT search workers (pin to the cores you mean to use).
    """
    from ortools.sat.python import cp_model

    t0 = time.perf_counter()
    p = problem
    if len(p.edges) == 0 and len(p.links) == 0:
        return ExactResult(INFEASIBLE, None, None, None, time.perf_counter() - t0)
    model = cp_model.CpModel()
    if p.kinds == 2:
        return _solve_directed(p, model, time_limit, workers, t0)
    arcs, fwd, bwd = [], [], []
    for e, (u, v) in enumerate(p.edges):
        a, b = model.NewBoolVar(""), model.NewBoolVar("")
        arcs += [(int(u), int(v), a), (int(v), int(u), b)]
        fwd.append(a)
        bwd.append(b)
        model.AddBoolOr([a.Not(), b.Not()])
        if p.fixed[e]:
            model.AddBoolOr([a, b])
    for u, v in p.links:
        a, b = model.NewBoolVar(""), model.NewBoolVar("")
        arcs += [(int(u), int(v), a), (int(v), int(u), b)]
        model.AddExactlyOne([a, b])
    _spare_loops(p, model, arcs)
    model.AddCircuit(arcs)
    if p.min_kept > 0:
        on = np.flatnonzero(p.tour_edge)
        model.Add(sum(fwd[e] + bwd[e] for e in on) >= p.min_kept)
    icost = np.rint(p.cost * COST_SCALE).astype(np.int64)
    model.Minimize(sum(int(c) * (fwd[e] + bwd[e]) for e, c in enumerate(icost)))
    hint = _oriented_hint(p)
    if hint is not None:
        for u, v, lit in arcs:
            model.AddHint(lit, hint.get((u, v), 0))
    return _run(p, model, time_limit, workers, t0,
                lambda solver: [bool(solver.Value(a)) or bool(solver.Value(b)) for a, b in zip(fwd, bwd)])


def _spare_loops(p: ReconnectionProblem, model, arcs: list) -> None:
    """Optional nodes (spare placeholders): a self-loop skips the node in AddCircuit; n_unused are skipped."""
    loops = []
    for v in p.slack_nodes:
        lit = model.NewBoolVar("")
        arcs.append((int(v), int(v), lit))
        loops.append(lit)
    if loops:
        model.Add(sum(loops) == int(p.n_unused))


def _run(p: ReconnectionProblem, model, time_limit: float | None, workers: int, t0: float, chosen_of) -> ExactResult:
    """Solve the CP-SAT model and turn its answer into an ExactResult (``chosen_of(solver)``: the chosen edges)."""
    from ortools.sat.python import cp_model

    solver = cp_model.CpSolver()
    solver.parameters.num_workers = int(workers)
    if time_limit is not None:
        solver.parameters.max_time_in_seconds = max(0.01, float(time_limit))
    status = solver.Solve(model)
    seconds = time.perf_counter() - t0
    if status == cp_model.INFEASIBLE:
        return ExactResult(INFEASIBLE, None, None, None, seconds)
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return ExactResult(NO_SOLUTION, None, None, None, seconds)
    chosen = np.array(chosen_of(solver), bool)
    objective = float(p.cost[chosen].sum())
    # The integer bound is on rounded costs; widen it by the worst rounding.
    slack = 0.5 / COST_SCALE * p.n_nodes
    bound = min(objective, solver.BestObjectiveBound() / COST_SCALE - slack)
    return ExactResult(OPTIMAL if status == cp_model.OPTIMAL else FEASIBLE, chosen, objective, bound, seconds)


def _solve_directed(p: ReconnectionProblem, model, time_limit: float | None, workers: int, t0: float) -> ExactResult:
    """K = 2: each candidate is one arc already (carry item → placeholder, empty placeholder → item),
    and each kept path one arc from its first node to its last, or from its last to its first when it
    may be reversed (``flips``)."""

    arcs, lits = [], []
    for e, (u, v) in enumerate(p.edges):
        lit = model.NewBoolVar("")
        tail, head = (int(u), int(v)) if p.kind[e] == 0 else (int(v), int(u))
        arcs.append((tail, head, lit))
        lits.append(lit)
        if p.fixed[e]:
            model.Add(lit == 1)
    turns = set(p.reversible().tolist())
    for k, (a, b) in enumerate(p.links):
        lit = model.NewBoolVar("")
        arcs.append((int(a), int(b), lit))
        if k in turns:  # travelled backwards: its cost is on a's arcs of the other kind
            back = model.NewBoolVar("")
            arcs.append((int(b), int(a), back))
            model.AddExactlyOne([lit, back])
            if p.hint is not None:
                model.AddHint(back, 0)
        else:
            model.Add(lit == 1)
    _spare_loops(p, model, arcs)
    model.AddCircuit(arcs)
    if p.min_kept > 0:
        model.Add(sum(lits[e] for e in np.flatnonzero(p.tour_edge)) >= p.min_kept)
    icost = np.rint(p.cost * COST_SCALE).astype(np.int64)
    model.Minimize(sum(int(c) * lits[e] for e, c in enumerate(icost)))
    if p.hint is not None:
        for e, lit in enumerate(lits):
            model.AddHint(lit, int(p.hint[e]))
    return _run(p, model, time_limit, workers, t0, lambda solver: [bool(solver.Value(lit)) for lit in lits])
