"""Batch solving: many instances, one row each, written as they finish.

``run_batch`` takes tasks (one per experiment of a dataset file, or per file
of a folder), solves them in this process, in a pool of worker processes, or
on a dask.distributed cluster, and appends one row per instance to a CSV or
JSON-lines file as soon as it is done, so an interrupted batch loses nothing
finished and ``resume=True`` skips what the output already holds. A failing
instance becomes a row with status ``error`` and the batch goes on.
"""

from __future__ import annotations

import csv
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

from .errors import InputError
from .workers import spawn_pool
from .status import ERROR

COLUMNS = ("key", "experiment", "n", "method", "cost", "lower_bound", "gap", "status", "seconds",
           "optimum", "deviation", "error")


@dataclass(frozen=True)
class Task:
    """One instance to solve: a file and, for dataset CSVs, the experiment."""

    path: str
    experiment: int | None
    metric: str | None = None

    @property
    def key(self) -> str:
        return f"{Path(self.path).name}:{self.experiment}" if self.experiment is not None else Path(self.path).name


def tasks_from(source: str | os.PathLike, metric: str | None = None) -> list[Task]:
    """Tasks of a dataset CSV (one per experiment) or of a folder of CSV/JSON instance files.

    ``metric`` applies to every instance's coordinates (see :func:`jra_jax.io.read_instance`).
    """
    from .io import read_dataset

    source = Path(source)
    if source.is_dir():
        files = sorted(p for p in source.iterdir() if p.suffix.lower() in (".csv", ".json"))
        if not files:
            raise InputError(f"{source}: no .csv or .json instance files in this folder")
    elif source.exists():
        files = [source]
    else:
        raise InputError(f"{source}: no such file or folder")
    tasks = []
    for f in files:
        if f.suffix.lower() == ".json":
            tasks.append(Task(str(f), None, metric))
        else:
            tasks += [Task(str(f), e, metric) for e in read_dataset(f)]
    return tasks


def solve_task(task: Task, method: str = "auto", time_limit: float | None = None,
               options: dict | None = None, optima: dict | None = None) -> dict:
    """Solve one task and return its row; errors become a row, never an exception."""
    from .io import read_instance
    from .solve import solve
    from .stop import MaxRuntime

    row = {c: None for c in COLUMNS}
    row.update(key=task.key, experiment=task.experiment, method=method)
    t0 = time.perf_counter()
    try:
        inst = read_instance(task.path, task.experiment, task.metric)
        row["n"] = inst.n
        stop = MaxRuntime(time_limit) if time_limit is not None else None
        res = solve(inst, method, stop=stop, **(options or {}))
        row.update(cost=res.cost, lower_bound=res.lower_bound, gap=res.gap, status=res.status,
                   seconds=res.seconds)
        if optima and task.experiment in optima:
            opt = optima[task.experiment].cost
            row.update(optimum=opt, deviation=(res.cost - opt) / opt)
    except Exception as exc:  # a batch must outlive any one instance
        row.update(status=ERROR, error=f"{type(exc).__name__}: {exc}", seconds=time.perf_counter() - t0)
    return row


class RowWriter:
    """Appends rows to ``path`` (``.csv`` or ``.jsonl``), flushing each one."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.kind = "jsonl" if self.path.suffix.lower() in (".jsonl", ".json") else "csv"
        new = not self.path.exists() or self.path.stat().st_size == 0
        self.fh = open(self.path, "a", newline="", encoding="utf-8")
        if self.kind == "csv":
            self.csv = csv.DictWriter(self.fh, fieldnames=COLUMNS)
            if new:
                self.csv.writeheader()

    def write(self, row: dict) -> None:
        if self.kind == "csv":
            self.csv.writerow({k: "" if row.get(k) is None else row[k] for k in COLUMNS})
        else:
            self.fh.write(json.dumps({k: row.get(k) for k in COLUMNS}) + "\n")
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


def done_keys(path: str | os.PathLike) -> set[str]:
    """Keys of the rows already in an output file (for ``resume``); error rows are redone."""
    path = Path(path)
    if not path.exists():
        return set()
    keys = set()
    with open(path, newline="", encoding="utf-8") as fh:
        if path.suffix.lower() in (".jsonl", ".json"):
            for line in fh:
                line = line.strip()
                if not line:
                    continue
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    continue  # a line cut short by a kill
                if row.get("status") != ERROR:
                    keys.add(row["key"])
        else:
            for row in csv.DictReader(fh):
                if row.get("key") and row.get("status") not in (ERROR, "", None):
                    keys.add(row["key"])
    return keys


class Progress:
    """One self-rewriting line on stderr: done/total, running mean gap, elapsed."""

    def __init__(self, total: int, stream=None):
        self.total, self.done, self.gaps, self.errors = total, 0, [], 0
        self.stream = stream if stream is not None else sys.stderr
        self.t0 = time.perf_counter()

    def update(self, row: dict) -> None:
        self.done += 1
        if row.get("status") == ERROR:
            self.errors += 1
        elif row.get("gap") is not None:
            self.gaps.append(row["gap"])
        width = 30
        fill = int(width * self.done / max(1, self.total))
        gap = f"{100 * sum(self.gaps) / len(self.gaps):.4f}%" if self.gaps else "-"
        self.stream.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} "
                          f"mean gap {gap} errors {self.errors} {time.perf_counter() - self.t0:.0f}s")
        if self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()


def run_batch(tasks: Iterable[Task], out: str | os.PathLike, method: str = "auto",
              time_limit: float | None = None, workers: int = 1, options: dict | None = None,
              optima: dict | None = None, resume: bool = False, dask_address: str | None = None,
              progress: bool = True, on_row: Callable[[dict], None] | None = None) -> list[dict]:
    """Solve ``tasks`` and append their rows to ``out``; returns the rows of this run.

    Parameters
    ----------
    workers : int
        Worker processes (1: solve in this process). Each is pinned to one
        thread per library (see :data:`jra_jax.workers.PINNED_ENV`).
    resume : bool
        Skip tasks whose key already has a non-error row in ``out``.
    dask_address : str, optional
        Address of a dask.distributed scheduler (or a ``distributed.Client``
        object) to send the tasks to instead of local processes.
    """
    tasks = list(tasks)
    if workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    if resume:
        skip = done_keys(out)
        tasks = [t for t in tasks if t.key not in skip]
    elif Path(out).exists() and Path(out).stat().st_size > 0:
        raise InputError(f"{out}: exists; pass --resume to add to it or choose another --out")
    writer = RowWriter(out)
    bar = Progress(len(tasks)) if progress and tasks else None
    rows: list[dict] = []

    def finish(row: dict) -> None:
        writer.write(row)
        rows.append(row)
        if bar is not None:
            bar.update(row)
        if on_row is not None:
            on_row(row)

    args = (method, time_limit, options or {}, optima)
    try:
        if dask_address is not None:
            _run_dask(tasks, args, dask_address, finish)
        elif workers == 1:
            for t in tasks:
                finish(solve_task(t, *args))
        else:
            _run_pool(tasks, args, workers, finish)
    finally:
        writer.close()
    return rows


def _run_pool(tasks: list[Task], args: tuple, workers: int, finish: Callable[[dict], None]) -> None:
    from concurrent.futures import as_completed

    pool = spawn_pool(workers)
    try:
        futures = [pool.submit(solve_task, t, *args) for t in tasks]
        for f in as_completed(futures):
            finish(f.result())
    except KeyboardInterrupt:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _run_dask(tasks: list[Task], args: tuple, address, finish: Callable[[dict], None]) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError("--dask needs dask.distributed: pip install 'jra-jax[dask]'") from None
    client = address if isinstance(address, Client) else Client(address)
    try:
        futures = client.map(solve_task, tasks, *[[a] * len(tasks) for a in args], pure=False)
        for f in as_completed(futures):
            finish(f.result())
    finally:
        if client is not address:
            client.close()
