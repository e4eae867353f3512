"""The typed outcome every exact backend returns (MIP, HiGHS rounds, CP-SAT)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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


@dataclass(frozen=True)
class MIPOutcome:
    """What one branch-and-cut run returned (:func:`jra_jax.exact.lazy.solve_lazy`).

    ``reason`` is a status of :mod:`jra_jax.status`; ``x`` the best integer
    choice (bool mask, possibly not one cycle) or None; ``lazy`` the subtour
    rows added in callbacks.
    """

    reason: str
    x: np.ndarray | None
    objective: float | None
    bound: float | None
    lazy: int = 0
