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
    Optional columns ``pType,tType``: the types (strings) of the row's item
    and placeholder; both sides must hold the same multiset of types.
JSON instance (``"format": "jra-instance"``, ``"version": 1`` or ``2``)
    ``{"format": "jra-instance", "version": 2, "name": str, "experiment":
    int|null, "items": [[x, y], ...], "placeholders": [[x, y], ...],
    "start": [x, y], "goal": [x, y], "item_types": [str|int, ...],
    "placeholder_types": [...], "metric": "euclidean" | "manhattan" |
    "chebyshev", "load_costs": [[...]], "empty_costs": [[...]], "closed": bool}``.
    ``start`` and ``goal`` are optional (default the origin); version 1
    has the coordinate fields only. ``load_costs[i][j]`` (n+1)×(n+1) is
    carrying item i to placeholder j (row n the goal, column n the start);
    ``empty_costs[j][i]`` the empty move from placeholder j to item i (row n
    the start, column n the goal); ``null`` forbids an arc. The matrices
    override the metric; with both, coordinates may be omitted.
    ``"closed": false`` makes the tour open: the arm stays at the last
    placeholder, so the move from there to the goal costs 0.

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
from .status import slack

DATA_COLUMNS = ("Experiment", "Egg_ID", "pX", "pY", "tX", "tY")
#: Optional dataset columns: the type of the row's item and of its placeholder.
TYPE_COLUMNS = ("pType", "tType")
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


def _read_rows(path: Path, columns: tuple[str, ...],
               optional: tuple[str, ...] = ()) -> list[tuple[int, dict[str, str]]]:
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            header = reader.fieldnames
            if header is None:
                raise InputError(f"{path}: the file is empty")
            header = [h.strip() for h in header]
            missing = [c for c in columns if c not in header]
            extra = [c for c in header if c not in columns and c not in optional]
            present = [c for c in optional if c in header]
            if present and len(present) != len(optional):
                raise InputError(f"{path}: line 1: column(s) {', '.join(present)} without "
                                 f"{', '.join(c for c in optional if c not in header)}; give both or neither")
            columns = columns + tuple(present)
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


def read_dataset(path: str | os.PathLike, metric: str = "euclidean") -> dict[int, Instance]:
    """All experiments of a dataset CSV, keyed by their ``Experiment`` value (file order).

    Optional columns ``pType,tType`` give the types of the row's item and
    placeholder; ``metric`` applies to the coordinates. A row with empty
    ``pX,pY`` (and ``pType``) holds a spare placeholder and no item.
    """
    path = Path(path)
    blocks, typed = _blocks(path)
    return {exp: _experiment(path, exp, rows, typed, metric) for exp, rows in blocks.items()}


def _blocks(path: Path) -> tuple[dict[int, list[tuple[int, dict[str, str]]]], bool]:
    """The file's rows grouped by experiment (line numbers kept), and whether it has type columns."""
    blocks: dict[int, list[tuple[int, dict[str, str]]]] = {}
    typed = False
    for line, row in _read_rows(path, DATA_COLUMNS, TYPE_COLUMNS):
        exp = _number(path, line, row, "Experiment", int)
        blocks.setdefault(exp, []).append((line, row))
        typed = "pType" in row
    return blocks, typed


def _experiment(path: Path, exp: int, rows: list[tuple[int, dict[str, str]]], typed: bool, metric: str) -> Instance:
    """One experiment's rows as an Instance, every field checked."""
    seen: dict[int, int] = {}
    items, places, item_types, place_types = [], [], [], []
    for line, row in rows:
        egg = _number(path, line, row, "Egg_ID", int)
        if egg in seen:
            raise InputError(f"{path}: line {line}, column Egg_ID: {egg} repeats line {seen[egg]} in experiment {exp}")
        seen[egg] = line
        spare = not row["pX"].strip() and not row["pY"].strip()
        if not spare:
            items.append([_number(path, line, row, c) for c in ("pX", "pY")])
        places.append([_number(path, line, row, c) for c in ("tX", "tY")])
        if typed:
            pair = (row["pType"].strip(), row["tType"].strip())
            if spare and pair[0]:
                raise InputError(f"{path}: line {line}, column pType: a spare placeholder's row (empty pX,pY) "
                                 "has no item, so no item type")
            for col, value in zip(TYPE_COLUMNS, pair):
                if not value and not (spare and col == "pType"):
                    raise InputError(f"{path}: line {line}, column {col}: empty type")
            if not spare:
                item_types.append(pair[0])
            place_types.append(pair[1])
    kwargs = {"metric": metric}
    if typed:
        kwargs.update(item_types=item_types, placeholder_types=place_types)
    try:
        return Instance(np.array(items, float).reshape(-1, 2), np.array(places, float),
                        source=str(path), experiment=exp, **kwargs)
    except InputError as exc:
        raise InputError(f"{exc} (experiment {exp})") from None


def read_experiment(path: str | os.PathLike, experiment: int | None = None, metric: str = "euclidean") -> Instance:
    """One experiment of a dataset CSV; the first one in the file by default.

    Only that experiment is built and checked (a one-shot ``jra solve`` of one
    of 50 experiments spent 0.39 s building all of them).
    """
    path = Path(path)
    blocks, typed = _blocks(path)
    if not blocks:
        raise InputError(f"{path}: no experiments")
    if experiment is None:
        experiment = next(iter(blocks))
    if experiment not in blocks:
        ids = sorted(blocks)
        raise InputError(f"{path}: no experiment {experiment}; the file has {ids[0]}..{ids[-1]} ({len(ids)} experiments)")
    return _experiment(path, experiment, blocks[experiment], typed, metric)


def write_dataset(path: str | os.PathLike, instances: list[Instance]) -> None:
    """Write instances (start and goal at the origin) in the dataset CSV format."""
    typed = any(inst.item_types is not None for inst in instances)
    for inst in instances:
        if not inst.has_coordinates or inst.load_costs is not None:
            raise InputError(f"{inst.label()}: the dataset CSV format holds coordinates only; use JSON for cost matrices")
        if inst.start.any() or inst.goal.any():
            raise InputError("the dataset CSV format has start and goal at the origin; use JSON")
        if typed and inst.item_types is None:
            raise InputError(f"{inst.label()}: untyped instance in a typed file; write typed and untyped files apart")
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(DATA_COLUMNS + (TYPE_COLUMNS if typed else ()))
        for k, inst in enumerate(instances):
            exp = inst.experiment if inst.experiment is not None else EXPERIMENT_OFFSET + k
            for i in range(inst.p):  # rows past n hold spare placeholders: no item
                item = [repr(float(v)) for v in inst.items[i]] if i < inst.n else ["", ""]
                extra = [inst.item_types[i] if i < inst.n else "", inst.placeholder_types[i]] if typed else []
                w.writerow([exp, i, *item, *(repr(float(v)) for v in inst.placeholders[i]), *extra])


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
    if abs(cost - known.cost) > slack(known.cost, rtol):
        raise InputError(f"{where}: its edges cost {cost:.9g} on {instance.label()}, the file says {known.cost:.9g}")
    return tour


def _matrix_to_json(arr: np.ndarray) -> list:
    return [[None if not np.isfinite(v) else float(v) for v in row] for row in arr]


def instance_to_dict(instance: Instance) -> dict:
    """The JSON instance object: version 1 for the paper's plain case, version 2 otherwise."""
    doc: dict = {"format": INSTANCE_FORMAT, "version": 1, "name": instance.source, "experiment": instance.experiment}
    if instance.has_coordinates:
        doc.update(items=instance.items.tolist(), placeholders=instance.placeholders.tolist(),
                   start=instance.start.tolist(), goal=instance.goal.tolist())
    general = False
    if instance.item_types is not None:
        doc.update(item_types=list(instance.item_types), placeholder_types=list(instance.placeholder_types))
        general = True
    if instance.metric != "euclidean":
        doc["metric"] = instance.metric
        general = True
    if instance.load_costs is not None:
        doc.update(load_costs=_matrix_to_json(instance.load_costs), empty_costs=_matrix_to_json(instance.empty_costs))
        general = True
    if not instance.closed:
        doc["closed"] = False
        general = True
    if general:
        doc["version"] = 2
    return doc


def write_json(path: str | os.PathLike, instance: Instance) -> None:
    """Write an instance in the JSON instance format."""
    Path(path).write_text(json.dumps(instance_to_dict(instance), indent=1), encoding="utf-8")


JSON_VERSIONS = (1, 2)
_V1_KEYS = {"format", "version", "name", "experiment", "items", "placeholders", "start", "goal"}
_V2_KEYS = _V1_KEYS | {"item_types", "placeholder_types", "metric", "load_costs", "empty_costs", "closed"}


def read_json(path: str | os.PathLike) -> Instance:
    """Read an instance in the JSON instance format (versions 1 and 2)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a file") from None
    return instance_from_dict(doc, str(path))


def instance_from_dict(doc: dict, source: str = "memory") -> Instance:
    """An instance from a parsed JSON instance object; errors name ``source`` and the field."""
    path = source
    if not isinstance(doc, dict) or doc.get("format") != INSTANCE_FORMAT:
        raise InputError(f'{path}: not a JRA instance (needs "format": "{INSTANCE_FORMAT}")')
    version = doc.get("version")
    if version not in JSON_VERSIONS:
        raise InputError(f"{path}: field version: unsupported version {version!r} (this reader knows 1 and 2)")
    unknown = set(doc) - (_V1_KEYS if version == 1 else _V2_KEYS)
    if unknown:
        raise InputError(f"{path}: unknown field(s) {', '.join(sorted(unknown))} for version {version}")
    matrices = "load_costs" in doc or "empty_costs" in doc
    for key in ("items", "placeholders"):
        if key not in doc and not matrices:
            raise InputError(f"{path}: missing field {key}")
    exp = doc.get("experiment")
    if exp is not None and (not isinstance(exp, int) or isinstance(exp, bool)):
        raise InputError(f"{path}: field experiment: must be an integer or null")
    kwargs: dict = {}
    for key in ("start", "goal"):
        if key in doc:
            kwargs[key] = _field_points(path, doc[key], key, single=True)
    items = _field_points(path, doc["items"], "items") if "items" in doc else None
    places = _field_points(path, doc["placeholders"], "placeholders") if "placeholders" in doc else None
    for key in ("item_types", "placeholder_types"):
        if key in doc:
            value = doc[key]
            if not isinstance(value, list) or not all(isinstance(t, (str, int)) and not isinstance(t, bool)
                                                      for t in value):
                raise InputError(f"{path}: field {key}: must be a list of strings or integers")
            kwargs[key] = value
    if "metric" in doc:
        kwargs["metric"] = doc["metric"]
    if "closed" in doc:
        kwargs["closed"] = doc["closed"]
    for key in ("load_costs", "empty_costs"):
        if key in doc:
            kwargs[key] = _field_matrix(path, doc[key], key)
    try:
        return Instance(items, places, source=source, experiment=exp, **kwargs)
    except InputError as exc:
        msg = str(exc)
        raise InputError(msg if msg.startswith(f"{source}:") else f"{source}: {msg}") from None


def _field_matrix(path: str, value, key: str) -> np.ndarray:
    """A JSON matrix with null for forbidden arcs, as floats with inf; one-line errors on bad entries."""
    if not isinstance(value, list) or not all(isinstance(r, list) for r in value):
        raise InputError(f"{path}: field {key}: must be a list of rows")
    out = np.empty((len(value), len(value[0]) if value else 0))
    for r, row in enumerate(value):
        if len(row) != out.shape[1]:
            raise InputError(f"{path}: field {key}: row {r} has {len(row)} entries, row 0 has {out.shape[1]}")
        for c, v in enumerate(row):
            if v is None:
                out[r, c] = np.inf
            elif isinstance(v, (int, float)) and not isinstance(v, bool):
                if not np.isfinite(v):
                    raise InputError(f"{path}: field {key}[{r}][{c}]: {v} is not finite; use null for a forbidden arc")
                out[r, c] = v
            else:
                raise InputError(f"{path}: field {key}[{r}][{c}]: {v!r} is not a number or null")
    return out


def _field_points(path: str, value, key: str, single: bool = False) -> np.ndarray:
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


def read_instance(path: str | os.PathLike, experiment: int | None = None, metric: str | None = None,
                  closed: bool | None = None) -> Instance:
    """Read a dataset CSV (one experiment) or a JSON instance, by file name.

    ``metric`` applies to a CSV's coordinates; for a JSON instance it
    replaces the file's ``metric`` (matrices in the file still override it).
    ``closed=False`` makes the tour open (no paid return to the goal).
    """
    path = Path(path)
    if path.suffix.lower() == ".json":
        if experiment is not None:
            raise InputError(f"{path}: a JSON instance holds one instance; --experiment does not apply")
        inst = read_json(path)
    else:
        inst = read_experiment(path, experiment, metric or "euclidean")
    return with_overrides(inst, metric=metric, closed=closed)


def with_overrides(instance: Instance, *, metric: str | None = None, closed: bool | None = None) -> Instance:
    """The same instance with another metric on its coordinates and/or another ``closed``; None keeps each."""
    import dataclasses

    changes = {k: v for k, v in (("metric", metric), ("closed", closed))
               if v is not None and v != getattr(instance, k)}
    return dataclasses.replace(instance, **changes) if changes else instance


def demo_instance() -> Instance:
    """The demo instance shipped with the package (n = 50, generated, seed 2026)."""
    ref = resources.files("jra_jax").joinpath("data/demo.json")
    with resources.as_file(ref) as p:
        inst = read_json(p)
    return Instance(inst.items, inst.placeholders, inst.start, inst.goal, source="demo", experiment=None)


def check_writable(path: str | os.PathLike, flag: str) -> None:
    """Refuse, before any solving, an output path that cannot be written (one line, naming the flag)."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{flag} {path}: is a folder, not a file")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{flag} {path}: folder {parent} does not exist")
    if path.exists():
        ok = os.access(path, os.W_OK)
    else:
        ok = os.access(parent, os.W_OK | os.X_OK)
    if not ok:
        raise InputError(f"{flag} {path}: not writable")
