"""Reading and writing instances and known optima.

Formats
-------
Dataset CSV (the paper's)
    Columns ``Experiment,Egg_ID,pX,pY,tX,tY``; one block of n rows per
    experiment; item ``Egg_ID`` at ``(pX, pY)``, a placeholder at
    ``(tX, tY)`` (row order carries no pairing). Start and goal are at the
    origin.
Optimal CSV
    Columns ``experiment_id,best_cost,dt,edges``; ``experiment_id`` k is
    ``Experiment`` 1000+k; ``edges`` lists ``(item, placeholder)`` pairs in the
    node numbering of :mod:`jra_jax.instance`.
JSON instance (``"format": "jra-instance"``, ``"version": 1``)
    ``{"format": "jra-instance", "version": 1, "name": str, "experiment":
    int|null, "items": [[x, y], ...], "placeholders": [[x, y], ...],
    "start": [x, y], "goal": [x, y]}``; ``start`` and ``goal`` are optional
    (default the origin).

Every problem with a file raises :class:`~jra_jax.errors.InputError` whose
message names the file, the line and the field.
"""

from __future__ import annotations

import ast
import csv
import json
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import InputError
from .instance import Instance

DATA_COLUMNS = ("Experiment", "Egg_ID", "pX", "pY", "tX", "tY")
OPTIMAL_COLUMNS = ("experiment_id", "best_cost", "dt", "edges")
#: experiment_id k of an optimal file is Experiment EXPERIMENT_OFFSET + k.
EXPERIMENT_OFFSET = 1000
INSTANCE_FORMAT = "jra-instance"


@dataclass(frozen=True)
class KnownOptimum:
    """A reference solution from an optimal file."""

    experiment: int
    cost: float
    seconds: float
    edges: np.ndarray  # (2m, 2) [item, placeholder] in node numbering


def _read_rows(path: Path, columns: tuple[str, ...]) -> list[tuple[int, dict[str, str]]]:
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            header = reader.fieldnames
            if header is None:
                raise InputError(f"{path}: the file is empty")
            header = [h.strip() for h in header]
            missing = [c for c in columns if c not in header]
            extra = [c for c in header if c not in columns]
            if missing:
                raise InputError(f"{path}: line 1: missing column(s) {', '.join(missing)}")
            if extra:
                raise InputError(f"{path}: line 1: unexpected column(s) {', '.join(extra)}")
            reader.fieldnames = header
            rows = []
            for row in reader:
                if None in row or any(row.get(c) is None for c in columns):
                    raise InputError(f"{path}: line {reader.line_num}: expected {len(columns)} fields")
                rows.append((reader.line_num, row))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a UTF-8 text file ({exc.reason})") from None
    except csv.Error as exc:
        raise InputError(f"{path}: malformed CSV ({exc})") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a file") from None
    if not rows:
        raise InputError(f"{path}: the file has a header but no rows")
    return rows


def _number(path: Path, line: int, row: dict[str, str], col: str, kind=float):
    text = row[col].strip()
    try:
        value = kind(text)
    except ValueError:
        raise InputError(f"{path}: line {line}, column {col}: {text!r} is not a valid {kind.__name__}") from None
    if kind is float and not np.isfinite(value):
        raise InputError(f"{path}: line {line}, column {col}: {text!r} is not a finite number")
    return value


def read_dataset(path: str | os.PathLike) -> dict[int, Instance]:
    """All experiments of a dataset CSV, keyed by their ``Experiment`` value (file order)."""
    path = Path(path)
    blocks: dict[int, list[tuple[int, dict[str, str]]]] = {}
    for line, row in _read_rows(path, DATA_COLUMNS):
        exp = _number(path, line, row, "Experiment", int)
        blocks.setdefault(exp, []).append((line, row))
    out = {}
    for exp, rows in blocks.items():
        seen: dict[int, int] = {}
        pts = np.empty((len(rows), 4))
        for k, (line, row) in enumerate(rows):
            egg = _number(path, line, row, "Egg_ID", int)
            if egg in seen:
                raise InputError(f"{path}: line {line}, column Egg_ID: {egg} repeats line {seen[egg]} in experiment {exp}")
            seen[egg] = line
            pts[k] = [_number(path, line, row, c) for c in ("pX", "pY", "tX", "tY")]
        out[exp] = Instance(pts[:, :2], pts[:, 2:], source=str(path), experiment=exp)
    return out


def read_experiment(path: str | os.PathLike, experiment: int | None = None) -> Instance:
    """One experiment of a dataset CSV; the first one in the file by default."""
    data = read_dataset(path)
    if experiment is None:
        return next(iter(data.values()))
    if experiment not in data:
        ids = sorted(data)
        raise InputError(f"{path}: no experiment {experiment}; the file has {ids[0]}..{ids[-1]} ({len(ids)} experiments)")
    return data[experiment]


def write_dataset(path: str | os.PathLike, instances: list[Instance]) -> None:
    """Write instances (start and goal at the origin) in the dataset CSV format."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(DATA_COLUMNS)
        for k, inst in enumerate(instances):
            if inst.start.any() or inst.goal.any():
                raise InputError("the dataset CSV format has start and goal at the origin; use JSON")
            exp = inst.experiment if inst.experiment is not None else EXPERIMENT_OFFSET + k
            for i in range(inst.n):
                w.writerow([exp, i, *(repr(float(v)) for v in (*inst.items[i], *inst.placeholders[i]))])


def read_optimal(path: str | os.PathLike) -> dict[int, KnownOptimum]:
    """All known optima of an optimal CSV, keyed by ``Experiment`` (= 1000 + experiment_id)."""
    path = Path(path)
    out = {}
    for line, row in _read_rows(path, OPTIMAL_COLUMNS):
        k = _number(path, line, row, "experiment_id", int)
        cost = _number(path, line, row, "best_cost")
        dt = _number(path, line, row, "dt")
        try:
            edges = np.array(ast.literal_eval(row["edges"].strip()), dtype=np.int64)
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            raise InputError(f"{path}: line {line}, column edges: not a list of (item, placeholder) pairs") from None
        if edges.ndim != 2 or edges.shape[1] != 2:
            raise InputError(f"{path}: line {line}, column edges: not a list of (item, placeholder) pairs")
        out[EXPERIMENT_OFFSET + k] = KnownOptimum(EXPERIMENT_OFFSET + k, cost, dt, edges)
    return out


def check_optimum(instance: Instance, known: KnownOptimum, rtol: float = 1e-6):
    """The known optimum's tour on ``instance``; raises if it does not belong there.

    The edges must form a valid tour of the instance and their cost must match
    ``best_cost`` to ``rtol``: a mismatch means the optimal file is for other data.
    """
    from .errors import TourError
    from .tour import tour_from_global_edges

    where = f"optimal experiment {known.experiment}"
    try:
        tour = tour_from_global_edges(instance, known.edges)
    except TourError as exc:
        raise InputError(f"{where} does not fit {instance.label()}: {exc}") from None
    cost = tour.cost(instance)
    if abs(cost - known.cost) > rtol * max(1.0, abs(known.cost)):
        raise InputError(f"{where}: its edges cost {cost:.9g} on {instance.label()}, the file says {known.cost:.9g}")
    return tour


def instance_to_dict(instance: Instance) -> dict:
    return {
        "format": INSTANCE_FORMAT,
        "version": 1,
        "name": instance.source,
        "experiment": instance.experiment,
        "items": instance.items.tolist(),
        "placeholders": instance.placeholders.tolist(),
        "start": instance.start.tolist(),
        "goal": instance.goal.tolist(),
    }


def write_json(path: str | os.PathLike, instance: Instance) -> None:
    """Write an instance in the JSON instance format."""
    Path(path).write_text(json.dumps(instance_to_dict(instance), indent=1), encoding="utf-8")


def read_json(path: str | os.PathLike) -> Instance:
    """Read an instance in the JSON instance format."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != INSTANCE_FORMAT:
        raise InputError(f'{path}: not a JRA instance (needs "format": "{INSTANCE_FORMAT}")')
    if doc.get("version") != 1:
        raise InputError(f"{path}: field version: unsupported version {doc.get('version')!r} (this reader knows 1)")
    for key in ("items", "placeholders"):
        if key not in doc:
            raise InputError(f"{path}: missing field {key}")
    exp = doc.get("experiment")
    if exp is not None and not isinstance(exp, int):
        raise InputError(f"{path}: field experiment: must be an integer or null")
    kwargs = {}
    for key in ("start", "goal"):
        if key in doc:
            kwargs[key] = _field_points(path, doc[key], key, single=True)
    items = _field_points(path, doc["items"], "items")
    places = _field_points(path, doc["placeholders"], "placeholders")
    try:
        return Instance(items, places, source=str(path), experiment=exp, **kwargs)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


def _field_points(path: Path, value, key: str, single: bool = False) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{path}: field {key}: not a list of [x, y] numbers") from None
    if not single and arr.size == 0:
        arr = arr.reshape(0, 2)  # an empty list: let Instance say n = 0
    shape_ok = arr.shape == (2,) if single else (arr.ndim == 2 and arr.shape[1] == 2)
    if not shape_ok:
        raise InputError(f"{path}: field {key}: expected {'[x, y]' if single else 'a list of [x, y]'}, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr.reshape(-1, 2)))[0][0]
        raise InputError(f"{path}: field {key}: entry {bad} is not finite")
    return arr


def read_instance(path: str | os.PathLike, experiment: int | None = None) -> Instance:
    """Read a dataset CSV (one experiment) or a JSON instance, by file name."""
    path = Path(path)
    if path.suffix.lower() == ".json":
        if experiment is not None:
            raise InputError(f"{path}: a JSON instance holds one instance; --experiment does not apply")
        return read_json(path)
    return read_experiment(path, experiment)


def demo_instance() -> Instance:
    """The demo instance shipped with the package (n = 50, generated, seed 2026)."""
    ref = resources.files("jra_jax").joinpath("data/demo.json")
    with resources.as_file(ref) as p:
        inst = read_json(p)
    return Instance(inst.items, inst.placeholders, inst.start, inst.goal, source="demo", experiment=None)
