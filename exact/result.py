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
