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
