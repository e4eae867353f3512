"""The exact layer on OR-Tools and cvxpy (installed as :mod:`jra_jax.exact`).

The reconnection model shared by PPR sub-problems, Large-alpha and whole
instances lives here; see the README's architecture section.
"""


def preload() -> None:
    """Import OR-Tools' solver modules now rather than inside the first sub-problem.

    They are imported lazily (``import jra_jax`` stays light), and together
    take about 0.14 s (MathOpt 0.09 s, model_builder 0.045 s, max flow
    0.009 s). Imported inside an LP-PPR cell, that time fell outside the
    cell's limit: a 0.1 s n=100 solve ended after 0.17 s. ``auto`` calls this
    before its bound stage, where the time is still counted against the
    stop criterion.
    """
    from ortools.graph.python import max_flow  # noqa: F401
    from ortools.linear_solver.python import model_builder_helper  # noqa: F401
    from ortools.math_opt.python import mathopt  # noqa: F401
    from ortools.util.python import solve_interrupter  # noqa: F401
