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
import io
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

from .errors import InputError
from .io import check_writable
from .status import ERROR, STATUSES

COLUMNS = ("key", "experiment", "n", "method", "cost", "lower_bound", "gap", "status", "seconds",
           "optimum", "deviation", "error")


@dataclass(frozen=True)
class Task:
    """One instance to solve: a file and, for dataset CSVs, the experiment."""

    path: str
    experiment: int | None
    metric: str | None = None
    closed: bool | None = None

    @property
    def key(self) -> str:
        return f"{Path(self.path).name}:{self.experiment}" if self.experiment is not None else Path(self.path).name


def tasks_from(source: str | os.PathLike, metric: str | None = None, closed: bool | None = None) -> list[Task]:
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
            tasks.append(Task(str(f), None, metric, closed))
        else:
            tasks += [Task(str(f), e, metric, closed) for e in read_dataset(f)]
    return tasks


def solve_task(task: Task, method: str = "auto", time_limit: float | None = None,
               options: dict | None = None, optima: dict | None = None) -> dict:
    """Solve one task and return its row; errors become a row, never an exception."""
    from .io import read_instance
    from .solve import solve
    from .stop import MaxRuntime

    row = _blank_row(task, method)
    t0 = time.perf_counter()
    try:
        inst = read_instance(task.path, task.experiment, task.metric, task.closed)
        row["n"] = inst.n
        stop = MaxRuntime(time_limit) if time_limit is not None else None
        res = solve(inst, method, stop=stop, **(options or {}))
        row.update(cost=res.cost, lower_bound=res.lower_bound, gap=res.gap, status=res.status,
                   seconds=res.seconds)
        if optima and task.experiment in optima:
            opt = optima[task.experiment].cost
            row.update(optimum=opt, deviation=(res.cost - opt) / opt)
        if method == "auto" and time_limit is not None:
            # Between instances, outside every row's seconds: the next solve of
            # this size gets the final 3-opt, which a short solve never compiles.
            # The 50 n=100 experiments at 0.3 s, one worker: mean deviation
            # +0.0775 % without, +0.0454 % with (batch wall 19.1 / 19.5 s).
            from .kopt import prepare_if_asked
            from .solve import POLISH_K

            try:
                prepare_if_asked(inst.m, POLISH_K, inst.is_directed)
            except Exception:  # noqa: BLE001 - the row is solved; a later solve just goes without the 3-opt
                pass
    except Exception as exc:  # a batch must outlive any one instance
        row.update(status=ERROR, error=f"{type(exc).__name__}: {exc}", seconds=time.perf_counter() - t0)
    return row


def _blank_row(task: Task, method: str) -> dict:
    """A row of :data:`COLUMNS` naming the task and the method, every result field empty."""
    row = {c: None for c in COLUMNS}
    row.update(key=task.key, experiment=task.experiment, method=method)
    return row


class OutputLocked(InputError):
    """Another process is writing to the same output file."""


class RowWriter:
    """Appends rows to ``path`` (``.csv`` or ``.jsonl``): each row one ``write``, flushed and fsync'd.

    The file is locked (``flock``, exclusive, not blocking) for as long as
    the writer is open, so two batches pointed at one output cannot
    interleave rows: the second is refused with :class:`OutputLocked`.
    fsync per row cost 0.31 ms on this machine's /work disk (flush alone
    0.012 ms; 500 rows each), against solves of 10 ms and more, so every
    row is on disk when it is reported.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.kind = "jsonl" if self.path.suffix.lower() in (".jsonl", ".json") else "csv"
        new = not self.path.exists() or self.path.stat().st_size == 0
        self.fh = open(self.path, "a", newline="", encoding="utf-8")
        try:
            import fcntl

            fcntl.flock(self.fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # no flock on this platform: no lock
            pass
        except OSError:
            self.fh.close()
            raise OutputLocked(f"{self.path}: another jra batch is writing to this file; "
                               "wait for it or choose another --out") from None
        if self.kind == "csv" and new:
            self._put(self._csv_line(COLUMNS))

    def _put(self, text: str) -> None:
        self.fh.write(text)
        self.fh.flush()
        os.fsync(self.fh.fileno())

    @staticmethod
    def _csv_line(fields) -> str:
        buf = io.StringIO()
        csv.writer(buf).writerow(fields)
        return buf.getvalue()

    def write(self, row: dict) -> None:
        if self.kind == "csv":
            self._put(self._csv_line(["" if row.get(k) is None else row[k] for k in COLUMNS]))
        else:
            self._put(json.dumps({k: row.get(k) for k in COLUMNS}) + "\n")

    def close(self) -> None:
        self.fh.close()


_NUMERIC = {"n": int, "cost": float, "lower_bound": float, "gap": float, "seconds": float,
            "optimum": float, "deviation": float}


def _row_problem(row: dict) -> str | None:
    """Why a parsed row is not a clean row of ours, or None."""
    if not row.get("key"):
        return "no key"
    if row.get("status") not in STATUSES:
        return f"status {row.get('status')!r} is not a status"
    for col, kind in _NUMERIC.items():
        v = row.get(col)
        if v in (None, ""):
            continue
        try:
            kind(v)
        except (TypeError, ValueError):
            return f"{col} {v!r} is not a number"
    return None


@dataclass
class ResumeReport:
    """What :func:`scan_output` found: finished keys, the torn tail it cut, and the rows it could not read."""

    done: set = field(default_factory=set)
    truncated: int = 0
    bad_lines: list = field(default_factory=list)  # (line number, reason)


def scan_output(path: str | os.PathLike, repair: bool = True) -> ResumeReport:
    """Read an output file for ``resume``: keys of clean non-error rows, torn and corrupt rows reported.

    A last line without its newline is what a crash or a full disk during a
    write leaves: with ``repair`` it is cut off (the file is truncated to the
    last complete row) and its instance is redone. Rows that do not parse, or
    whose fields are not ours, are listed in ``bad_lines`` and never counted
    as done.
    """
    path = Path(path)
    report = ResumeReport()
    if not path.exists() or path.stat().st_size == 0:
        return report
    data = path.read_bytes()
    if not data.endswith(b"\n"):
        cut = data.rfind(b"\n") + 1
        report.truncated = len(data) - cut
        if repair:
            with open(path, "r+b") as fh:
                fh.truncate(cut)
        data = data[:cut]
    text = data.decode("utf-8", errors="replace")
    jsonl = path.suffix.lower() in (".jsonl", ".json")
    lines = text.splitlines()
    if not jsonl:
        if not lines:
            return report
        header = next(csv.reader([lines[0]]))
        if tuple(header) != COLUMNS:
            raise InputError(f"{path}: line 1: not a jra batch CSV (columns {', '.join(header)})")
    for number, line in enumerate(lines, start=1):
        if not jsonl and number == 1 or not line.strip():
            continue
        if jsonl:
            try:
                row = json.loads(line)
                if not isinstance(row, dict):
                    raise ValueError("not an object")
            except ValueError as exc:
                report.bad_lines.append((number, f"not JSON ({exc})"))
                continue
        else:
            fields = next(csv.reader([line]))
            if len(fields) != len(COLUMNS):
                report.bad_lines.append((number, f"{len(fields)} fields, expected {len(COLUMNS)}"))
                continue
            row = dict(zip(COLUMNS, fields))
        why = _row_problem(row)
        if why is not None:
            report.bad_lines.append((number, why))
        elif row["status"] != ERROR:
            report.done.add(row["key"])
    return report


def done_keys(path: str | os.PathLike) -> set[str]:
    """Keys of the clean, non-error rows already in an output file (for ``resume``)."""
    return scan_output(path, repair=False).done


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
              progress: bool = True, on_row: Callable[[dict], None] | None = None,
              max_memory: int | None = None) -> list[dict]:
    """Solve ``tasks`` and append their rows to ``out``; returns the rows of this run.

    Parameters
    ----------
    workers : int
        Worker processes (1: solve in this process). Each is pinned to one
        thread per library (see :data:`jra_jax.workers.PINNED_ENV`); a worker
        that dies (SIGKILL, out of memory, a native crash) gives its instance
        an error row naming the signal and is replaced. With more than one
        worker (or dask), ``auto`` solves get ``workers=1`` unless
        ``options`` says otherwise: the batch already uses a core per instance.
    max_memory : int, optional
        Bytes of address space per worker (``workers > 1``): an instance that
        needs more fails with an error row instead of taking the machine down.
    resume : bool
        Skip tasks whose key already has a non-error row in ``out``.
    dask_address : str, optional
        Address of a dask.distributed scheduler (or a ``distributed.Client``
        object) to send the tasks to instead of local processes.
    """
    tasks = list(tasks)
    if workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    check_writable(out, "--out")
    if not resume and Path(out).exists() and Path(out).stat().st_size > 0:
        raise InputError(f"{out}: exists; pass --resume to add to it or choose another --out")
    writer = RowWriter(out)  # locked from here on: no other batch scans or writes it meanwhile
    if resume:
        try:
            report = scan_output(out)
        except InputError:
            writer.close()
            raise
        if report.truncated:
            warn(f"jra: {out}: cut a torn last row ({report.truncated} bytes); its instance is redone")
        for number, why in report.bad_lines:
            warn(f"jra: {out}: line {number} is not a clean row ({why}); its instance is redone")
        tasks = [t for t in tasks if t.key not in report.done]
    bar = Progress(len(tasks)) if progress and tasks else None
    rows: list[dict] = []

    def finish(row: dict) -> None:
        writer.write(row)
        rows.append(row)
        if bar is not None:
            bar.update(row)
        if on_row is not None:
            on_row(row)

    args = (method, time_limit, per_instance_options(method, options, workers > 1 or dask_address is not None),
            optima)
    try:
        if dask_address is not None:
            _run_dask(tasks, args, dask_address, finish)
        elif workers == 1:
            for t in tasks:
                finish(solve_task(t, *args))
        else:
            _run_pool(tasks, args, workers, finish, max_memory)
    finally:
        writer.close()
    return rows


def per_instance_options(method: str, options: dict | None, side_by_side: bool) -> dict:
    """The options each solve of a batch gets: with instances ``side_by_side``, ``auto`` solves its cells in turn.

    The batch already gives each instance a core; ``auto``'s default
    ``workers`` (one cell per core) would double the busy threads. An
    explicit ``workers`` option is kept.
    """
    out = dict(options or {})
    if method == "auto" and side_by_side and "workers" not in out:
        out["workers"] = 1
    return out


def warn(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _run_pool(tasks: list[Task], args: tuple, workers: int, finish: Callable[[dict], None],
              max_memory: int | None = None) -> None:
    from .workers import ResilientPool, WorkerDied

    pool = ResilientPool(workers, solve_task, args, max_bytes=max_memory)
    try:
        for task, row in pool.imap_unordered(tasks):
            if isinstance(row, WorkerDied):
                row = {**_blank_row(task, args[0]), "status": ERROR, "error": row.why}
            finish(row)
    except BaseException:
        pool.close(kill=True)
        raise
    pool.close()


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
