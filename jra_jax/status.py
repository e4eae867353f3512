"""The one status vocabulary of results, stages and exact solves.

Plain strings, so that they compare, print and serialise as themselves:

``OPTIMAL``      proven: a bound meets the tour's cost.
``FEASIBLE``     a valid tour, not proven optimal (a time limit, or no exact stage).
``INFEASIBLE``   proven that no tour exists (for a sub-problem: no reconnection).
``NO_SOLUTION``  nothing found in time, nothing proven.
``ERROR``        a batch row whose instance failed.
"""

OPTIMAL = "optimal"
FEASIBLE = "feasible"
INFEASIBLE = "infeasible"
NO_SOLUTION = "no_solution"
ERROR = "error"

STATUSES = (OPTIMAL, FEASIBLE, INFEASIBLE, NO_SOLUTION, ERROR)

#: Relative tolerance of every "proven" and "improved" comparison of costs.
RTOL = 1e-9


def slack(value: float, rtol: float = RTOL) -> float:
    """Absolute tolerance for comparing costs near ``value``: ``rtol · max(1, |value|)``."""
    return rtol * max(1.0, abs(value))


def meets(upper: float, lower: float | None, rtol: float = RTOL) -> bool:
    """Whether a tour of cost ``upper`` is proven optimal by the bound ``lower``."""
    return lower is not None and upper <= lower + slack(lower, rtol)
