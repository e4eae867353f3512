"""Peer solvers for side-by-side benchmarks: LKH-3 (elkai) and OR-Tools routing.

Symmetric instances become a symmetric TSP on 2n+1 nodes: the fixed
start/goal pair collapses into one depot (exact: that edge is in every
tour), same-side edges cost a penalty no valid tour pays, and every other
edge is the cost scaled to integers.

Directed instances (types, asymmetric or forbidden arcs) become an ATSP on
the same 2n+1 nodes: depot → item i costs the empty move from the start,
item i → placeholder j the carry arc, placeholder j → item i the empty move,
placeholder j → depot the move to the goal; same-side arcs and forbidden
arcs (other types, null costs) get the penalty. elkai sends an asymmetric
matrix to LKH-3 as TYPE ATSP.
"""

from __future__ import annotations

import numpy as np

from jra_jax.instance import Instance
from jra_jax.tour import Tour

SCALE = 1_000_000  # integer costs in micro-units: ties below 1e-6 are lost


def _unit(instance: Instance) -> float:
    """Integer units per cost unit: SCALE on the scale ``solve`` works at (``Instance.normalising_factor``),
    less where the largest finite cost would overflow LKH-3's integers.

    With SCALE alone, costs up to 1000 (a 1000 x 1 strip) or 13 (points on
    a 10 x 10 integer grid) made them overflow: LKH-3's assertion
    ``Gain % Precision == 0`` failed and killed the process.
    """
    C = instance.arc_costs
    top = float(np.max(C[np.isfinite(C)], initial=1.0))
    return min(SCALE * instance.normalising_factor(), 2e6 / max(top, 1e-12))


def tsp_matrix(instance: Instance) -> np.ndarray:
    """Integer (2n+1, 2n+1) TSP matrix: node 0 the depot, 1..n items, n+1..2n placeholders."""
    n = instance.n
    C = instance.costs * _unit(instance) / SCALE
    N = 2 * n + 1
    # Large enough that no tour takes a same-side edge, small enough that LKH,
    # which multiplies costs by its PRECISION (100), stays inside 32-bit ints.
    big = int(3 * SCALE * (C.max() + 1e-3))
    M = np.full((N, N), big, dtype=np.int64)
    np.fill_diagonal(M, 0)
    cross = np.rint(C[:n, :n] * SCALE).astype(np.int64)
    M[1:n + 1, n + 1:] = cross
    M[n + 1:, 1:n + 1] = cross.T
    M[0, 1:n + 1] = M[1:n + 1, 0] = np.rint(C[:n, n] * SCALE)  # start placeholder to item i
    M[0, n + 1:] = M[n + 1:, 0] = np.rint(C[n, :n] * SCALE)  # placeholder j to goal
    return M


def tour_from_tsp(instance: Instance, order: list[int]) -> Tour:
    """Our tour from a TSP node order starting at the depot (either direction)."""
    n = instance.n
    order = [v for v in order if v != 0]
    if len(order) != 2 * n:
        raise ValueError(f"TSP tour visits {len(order)} nodes, expected {2 * n}")
    if order[0] > n:  # first move is to a placeholder: read it the other way
        order = order[::-1]
    items = np.array(order[0::2]) - 1
    places = np.array(order[1::2]) - n - 1
    if (items < 0).any() or (items >= n).any() or (places < 0).any() or (places >= n).any():
        raise ValueError("TSP tour uses a same-side edge")
    return Tour.from_sequences(np.concatenate([[n], items]), np.concatenate([[n], places]))


def atsp_matrix(instance: Instance) -> np.ndarray:
    """Integer (2n+1, 2n+1) ATSP matrix of a directed instance (see the module docstring)."""
    n = instance.n
    L, E = (a * (_unit(instance) / SCALE) for a in (instance.load, instance.empty))
    finite = np.concatenate([L[np.isfinite(L)], E[np.isfinite(E)]])
    big = int(3 * SCALE * (finite.max() + 1e-3))
    N = 2 * n + 1
    M = np.full((N, N), big, dtype=np.int64)
    np.fill_diagonal(M, 0)

    def scaled(a):
        return np.where(np.isfinite(a), np.rint(np.where(np.isfinite(a), a, 0) * SCALE), big).astype(np.int64)

    M[1:n + 1, n + 1:] = scaled(L[:n, :n])       # carry item i -> placeholder j
    M[n + 1:, 1:n + 1] = scaled(E[:n, :n])       # empty placeholder j -> item i
    M[0, 1:n + 1] = scaled(E[n, :n])             # start -> item i
    M[n + 1:, 0] = scaled(E[:n, n])              # placeholder j -> goal
    return M


def peer_matrix(instance: Instance) -> np.ndarray:
    return atsp_matrix(instance) if instance.is_directed else tsp_matrix(instance)


def tour_from_atsp(instance: Instance, order: list[int]) -> Tour:
    """Our tour from a directed TSP node order (depot first, in the direction of travel)."""
    n = instance.n
    k = order.index(0)
    order = [v for v in order[k:] + order[:k] if v != 0]
    if len(order) != 2 * n or order[0] > n:
        raise ValueError("ATSP tour does not alternate item, placeholder from the depot")
    return tour_from_tsp(instance, order)


def lkh(instance: Instance, runs: int = 1, time_limit: float | None = None, total: bool = False) -> Tour:
    """LKH-3 through elkai's solver with default parameters (plus a time limit when given).

    ``TIME_LIMIT`` (the default) bounds each run's search only: the
    candidate set before it (the subtour-bound ascent for α-nearness) is not
    counted, so n=300 at 1 s took 1.42-1.81 s in ``solve_problem``.
    ``total=True`` gives ``TOTAL_TIME_LIMIT``, counted from LKH-3's start
    (the ascent itself is never interrupted): 1.00-1.01 s there.
    """
    from elkai import _elkai

    M = peer_matrix(instance)
    params = f"RUNS = {runs}\nPROBLEM_FILE = :stdin:\n"
    if time_limit is not None:
        params += f"{'TOTAL_TIME_LIMIT' if total else 'TIME_LIMIT'} = {float(time_limit)}\n"
    kind = "ATSP" if instance.is_directed else "TSP"
    rows = "\n".join(" ".join(map(str, r)) for r in M.tolist())
    problem = (f"TYPE : {kind}\nDIMENSION : {len(M)}\nEDGE_WEIGHT_TYPE : EXPLICIT\n"
               f"EDGE_WEIGHT_FORMAT : FULL_MATRIX\nEDGE_WEIGHT_SECTION\n{rows}\n")
    order = [v - 1 for v in _elkai.solve_problem(params, problem)]
    return tour_from_atsp(instance, order) if instance.is_directed else tour_from_tsp(instance, order)


def ortools_routing(instance: Instance, seconds: float = 30.0) -> Tour:
    """OR-Tools routing: cheapest-arc start, guided local search for ``seconds``."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    M = peer_matrix(instance)
    manager = pywrapcp.RoutingIndexManager(len(M), 1, 0)
    routing = pywrapcp.RoutingModel(manager)
    Ml = M.tolist()
    cb = routing.RegisterTransitCallback(
        lambda a, b: Ml[manager.IndexToNode(a)][manager.IndexToNode(b)])
    routing.SetArcCostEvaluatorOfAllVehicles(cb)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    params.time_limit.FromMilliseconds(int(seconds * 1000))
    sol = routing.SolveWithParameters(params)
    if sol is None:
        raise RuntimeError("OR-Tools routing found no solution")
    idx, order = routing.Start(0), []
    while not routing.IsEnd(idx):
        order.append(manager.IndexToNode(idx))
        idx = sol.Value(routing.NextVar(idx))
    return tour_from_atsp(instance, order) if instance.is_directed else tour_from_tsp(instance, order)


PEERS = {"lkh": lkh, "ortools": ortools_routing}
