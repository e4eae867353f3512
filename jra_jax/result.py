"""The outcome of a solve: best tour, its cost, bound, status and per-stage record.

``Result.to_dict`` gives the versioned JSON result object written by
``jra solve --json``::

    {
      "format": "jra-result", "version": 1,
      "instance": {"source": str, "experiment": int | null, "n": int},
      "method": str,
      "cost": float,                  # tour length
      "lower_bound": float | null,    # a proven lower bound, if any
      "gap": float | null,            # (cost - lower_bound) / cost
      "status": "optimal" | "feasible" | "infeasible" | "no_solution",  # optimal only when proven
      "seconds": float,               # wall time of the solve, JIT included
      "stages": [{"name": str, "cost": float, "seconds": float, "bound": float | null}, ...],
      "sequence": [int, ...],         # visiting order: start, item, placeholder, ..., goal
      "edges": [[item, placeholder], ...]  # node numbering, fixed pair included
    }
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .instance import Instance
from .status import FEASIBLE
from .tour import Tour

RESULT_FORMAT = "jra-result"
RESULT_VERSION = 1


@dataclass(frozen=True)
class Stage:
    """One stage of a method: its name, the cost after it, its wall time, and the best bound known after it.

    ``tour`` is the stage's tour when the method kept it (for edge-difference
    counts such as the paper's N_d); it is not written to JSON.
    """

    name: str
    cost: float
    seconds: float
    tour: "Tour | None" = field(default=None, compare=False, repr=False)
    bound: float | None = None


@dataclass(frozen=True, eq=False)
class Result:
    """Best tour found by a solve, with what is known about its quality."""

    instance: Instance
    method: str
    tour: Tour | None
    cost: float
    seconds: float
    stages: tuple[Stage, ...] = ()
    lower_bound: float | None = None
    status: str = FEASIBLE
    stats: dict = field(default_factory=dict)

    @property
    def gap(self) -> float | None:
        """Relative optimality gap ``(cost - lower_bound) / cost``, or None without a bound."""
        return relative_gap(self.cost, self.lower_bound)

    def to_dict(self) -> dict:
        inst = self.instance
        return {
            "format": RESULT_FORMAT,
            "version": RESULT_VERSION,
            "instance": {"source": inst.source, "experiment": inst.experiment, "n": inst.n, "p": inst.p},
            "method": self.method,
            "cost": self.cost if self.tour is not None else None,
            "lower_bound": self.lower_bound,
            "gap": self.gap,
            "status": self.status,
            "seconds": self.seconds,
            "stages": [{"name": s.name, "cost": s.cost, "seconds": s.seconds, "bound": s.bound} for s in self.stages],
            "sequence": self.tour.sequence(self.instance.p).tolist() if self.tour is not None else [],
            "edges": self.tour.global_edges(self.instance.p).tolist() if self.tour is not None else [],
        }

    def write_json(self, path: str | os.PathLike) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=1), encoding="utf-8")

    def summary(self) -> str:
        """A few human lines: instance, method, cost, bound, and the stages."""
        inst = self.instance
        size = f"n={inst.n}" if inst.p == inst.n else f"n={inst.n}, p={inst.p}"
        lines = [f"instance  {inst.label()} ({size})",
                 f"method    {self.method}",
                 f"cost      {self.cost:.6f}",
                 f"status    {self.status}"]
        if self.lower_bound is not None:
            lines.append(f"bound     {self.lower_bound:.6f} (gap {100 * self.gap:.4f}%)")
        lines.append(f"seconds   {self.seconds:.3f}")
        for s in self.stages:
            lines.append(f"  {s.name:<12} cost {s.cost:.6f}  {s.seconds:8.3f} s")
        return "\n".join(lines)


def relative_gap(cost: float, lower_bound: float | None) -> float | None:
    """``(cost - lower_bound) / cost`` (0 when both are 0); None without a bound."""
    if lower_bound is None:
        return None
    if cost == 0:
        return 0.0
    return max(0.0, (cost - lower_bound) / abs(cost))


def result_from_dict(doc: dict, instance: Instance) -> Result:
    """Rebuild a :class:`Result` from :meth:`Result.to_dict` output for ``instance``."""
    from .tour import tour_from_global_edges, validate

    if doc.get("format") != RESULT_FORMAT or doc.get("version") != RESULT_VERSION:
        raise InputError(f"not a {RESULT_FORMAT} version {RESULT_VERSION} object")
    if doc["instance"]["n"] != instance.n:
        raise InputError(f"result is for n={doc['instance']['n']}, instance has n={instance.n}")
    if doc["instance"].get("p", instance.n) != instance.p:
        raise InputError(f"result is for p={doc['instance']['p']} placeholders, instance has p={instance.p}")
    stages = tuple(Stage(s["name"], float(s["cost"]), float(s["seconds"]), bound=s.get("bound")) for s in doc["stages"])
    if doc["cost"] is None:  # no tour: proven infeasible, or none found in time
        if doc["edges"]:
            raise InputError("result has edges but no cost")
        return Result(instance, doc["method"], None, float("inf"), float(doc["seconds"]), stages,
                      doc["lower_bound"], doc["status"])
    tour = tour_from_global_edges(instance, np.array(doc["edges"]))
    validate(tour, instance)
    return Result(instance, doc["method"], tour, float(doc["cost"]), float(doc["seconds"]),
                  stages, doc["lower_bound"], doc["status"])
