"""Faults a batch or a solve must survive: dead workers, torn rows, concurrent writers, signals, bad paths.

Real processes, each bounded in time.
"""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fault_helpers import allocate, cores_and_pid, square_or_die
from jra_jax import generate
from jra_jax.batch import RowWriter, run_batch, scan_output, tasks_from
from jra_jax.cli.main import main
from jra_jax.errors import InputError
from jra_jax.io import write_json
from jra_jax.workers import ResilientPool, WorkerDied, spawn_pool, usable_cores

JRA = [sys.executable, "-m", "jra_jax.cli.main"]


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_pool_replaces_a_dead_worker_and_reports_its_job():
    pool = ResilientPool(2, square_or_die)
    try:
        got = dict(pool.imap_unordered(range(8)))
    finally:
        pool.close()
    assert sorted(got) == list(range(8))
    assert isinstance(got[3], WorkerDied) and "SIGKILL" in got[3].why and "out of memory" in got[3].why
    assert all(got[k] == k * k for k in range(8) if k != 3)


@pytest.mark.skipif(len(usable_cores()) < 2, reason="needs two cores")
def test_workers_each_keep_to_a_core_of_their_own_and_a_replacement_takes_the_dead_ones(monkeypatch):
    import jra_jax.workers as workers_module

    cores = usable_cores()[:2]  # as on a 2-core machine, whatever this one has
    monkeypatch.setattr(workers_module, "usable_cores", lambda: list(cores))
    pool = ResilientPool(2, cores_and_pid)
    try:
        pins = {pid: c for _, (c, pid) in pool.imap_unordered(range(6))}
        assert all(len(c) == 1 and c[0] in cores for c in pins.values())
        assert len(pins) == 2 and len(set(pins.values())) == 2  # two workers, two distinct cores
        victim, its_core = next(iter(pins.items()))
        os.kill(victim, signal.SIGKILL)
        time.sleep(0.2)
        again = [r for _, r in pool.imap_unordered(range(6))]
    finally:
        pool.close()
    after = {r[1]: r[0] for r in again if not isinstance(r, WorkerDied)}
    assert victim not in after and its_core in after.values()  # the replacement got the dead worker's core
    assert len(set(after.values())) == len(after) == 2
    # Three workers on two cores: the third is left as the parent is.
    pool = ResilientPool(3, cores_and_pid)
    try:
        got = {pid: c for _, (c, pid) in pool.imap_unordered(range(12))}
    finally:
        pool.close()
    assert len(got) == 3 and sorted(len(c) for c in got.values())[:2] == [1, 1]
    assert len({c for c in got.values() if len(c) == 1}) == 2
    ex = spawn_pool(2)
    try:
        pinned = {pid: c for c, pid in ex.map(cores_and_pid, range(6))}
    finally:
        ex.shutdown()
    assert all(len(c) == 1 for c in pinned.values()) and len(set(pinned.values())) == len(pinned)


def test_memory_limit_turns_a_huge_allocation_into_an_error_not_a_death():
    pool = ResilientPool(1, allocate, max_bytes=2 * 2**30)
    try:
        got = dict(pool.imap_unordered([10, 8000]))
    finally:
        pool.close()
    assert got[10].startswith("ok") and got[8000] == "MemoryError"


def _instances(folder: Path, count: int, n: int = 40) -> None:
    folder.mkdir()
    for s in range(count):
        write_json(folder / f"i{s:02d}.json", generate(n, s))


@pytest.mark.slow
def test_batch_goes_on_after_a_worker_is_killed(tmp_path):
    _instances(tmp_path / "in", 8, n=80)
    out = tmp_path / "r.csv"
    proc = subprocess.Popen(JRA + ["batch", str(tmp_path / "in"), "--out", str(out), "--workers", "2",
                                   "--method", "exact", "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    import psutil

    deadline = time.time() + 120
    killed = None
    while time.time() < deadline and killed is None:
        children = psutil.Process(proc.pid).children(recursive=True)
        if out.exists() and len(_rows(out)) >= 1 and children:
            killed = children[0].pid
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.05)
    assert killed is not None, "the batch never got going"
    stdout, stderr = proc.communicate(timeout=180)
    rows = _rows(out)
    assert sorted(r["key"] for r in rows) == sorted(f"i{s:02d}.json" for s in range(8))  # each once
    errors = [r for r in rows if r["status"] == "error"]
    assert len(errors) <= 1
    assert all("SIGKILL" in r["error"] for r in errors)
    assert proc.returncode == (1 if errors else 0), stderr
    assert "Traceback" not in stderr


def test_torn_last_row_is_cut_and_redone_on_resume(tmp_path, capsys):
    tasks = tasks_from(Path(__file__).parent / "data" / "n10_data.csv")
    for suffix in ("csv", "jsonl"):
        out = tmp_path / f"r.{suffix}"
        run_batch(tasks, out, method="merge", progress=False)
        data = out.read_bytes()
        out.write_bytes(data[:-40])  # a crash 40 bytes before the end
        report = scan_output(out, repair=False)
        assert report.truncated > 0 and len(report.done) == len(tasks) - 1
        rows = run_batch(tasks, out, method="merge", resume=True, progress=False)
        assert len(rows) == 1
        assert "torn last row" in capsys.readouterr().err
        again = scan_output(out, repair=False)
        assert again.truncated == 0 and again.bad_lines == [] and again.done == {t.key for t in tasks}
        lines = out.read_text().splitlines()
        assert len(lines) == len(tasks) + (1 if suffix == "csv" else 0)  # header + one row per instance


def test_corrupt_rows_are_reported_never_counted_as_done(tmp_path, capsys):
    tasks = tasks_from(Path(__file__).parent / "data" / "n10_data.csv")
    out = tmp_path / "r.csv"
    run_batch(tasks, out, method="merge", progress=False)
    lines = out.read_text().splitlines(keepends=True)
    fields = next(csv.reader([lines[1]]))
    fields[7] = "1054"  # the status column of a row written onto a torn one
    lines[1] = ",".join(fields) + "\r\n"
    out.write_text("".join(lines))
    report = scan_output(out, repair=False)
    assert report.bad_lines and "status '1054'" in report.bad_lines[0][1]
    assert len(report.done) == len(tasks) - 1
    rows = run_batch(tasks, out, method="merge", resume=True, progress=False)
    assert [r["key"] for r in rows] == [fields[0]]
    assert "line 2 is not a clean row" in capsys.readouterr().err


def test_a_second_writer_on_the_same_output_is_refused(tmp_path):
    out = tmp_path / "r.csv"
    first = RowWriter(out)
    try:
        with pytest.raises(InputError, match="another jra batch is writing"):
            run_batch(tasks_from(Path(__file__).parent / "data" / "n10_data.csv"), out, method="merge",
                      resume=True, progress=False)
    finally:
        first.close()
    assert run_batch(tasks_from(Path(__file__).parent / "data" / "n10_data.csv"), out, method="merge",
                     resume=True, progress=False)


def test_unwritable_outputs_are_refused_before_solving(tmp_path, capsys):
    missing = tmp_path / "missing" / "r.json"
    for args in (["solve", "--json", str(missing)], ["solve", "--plot", str(tmp_path / "nope" / "p.png")],
                 ["solve", "--json", str(tmp_path)],
                 ["batch", str(Path(__file__).parent / "data" / "n10_data.csv"), "--out", str(tmp_path / "x" / "r.csv")]):
        assert main(args) == 2
        out = capsys.readouterr()
        assert out.out == "" and out.err.count("\n") == 1 and "jra: error:" in out.err


@pytest.mark.slow
def test_sigterm_stops_a_batch_keeping_finished_rows(tmp_path):
    _instances(tmp_path / "in", 6, n=120)
    out = tmp_path / "r.csv"
    proc = subprocess.Popen(JRA + ["batch", str(tmp_path / "in"), "--out", str(out), "--method", "exact",
                                   "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not (out.exists() and len(_rows(out)) >= 1):
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, stderr
    kept = _rows(out)
    assert 1 <= len(kept) < 6 and all(r["status"] == "optimal" for r in kept)
    # Resume finishes the rest, each instance exactly once.
    assert main(["batch", str(tmp_path / "in"), "--out", str(out), "--method", "exact", "--resume",
                 "--no-progress"]) == 0
    assert sorted(r["key"] for r in _rows(out)) == sorted(f"i{s:02d}.json" for s in range(6))


@pytest.mark.slow
def test_sigint_to_solve_returns_the_best_tour_so_far(tmp_path):
    inst = tmp_path / "big.json"
    # n=1000: the whole solve takes a minute or more, far longer than the 6 s
    # before the signal (n=600 certified in 6-7 s on a fast run, and the
    # signal then came after the end).
    write_json(inst, generate(1000, 3))
    res = tmp_path / "r.json"
    proc = subprocess.Popen(JRA + ["solve", str(inst), "--json", str(res), "--route", "certify"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(6)  # imports, merge, 2-opt: JAR-merge or the bound is running now
    assert proc.poll() is None, "the solve ended before the signal"
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    doc = json.loads(res.read_text())
    assert doc["status"] == "feasible" and len(doc["edges"]) == 2 * 1001
    assert "interrupted" in stderr  # (the first notice can land while a solver has fd 2 silenced)


@pytest.mark.slow
def test_solve_survives_a_killed_lp_ppr_worker(tmp_path):
    import psutil

    inst = tmp_path / "g.json"
    write_json(inst, generate(600, 4))
    res = tmp_path / "r.json"
    proc = subprocess.Popen(JRA + ["solve", str(inst), "--workers", "2", "--parallel", "processes", "--time-limit", "25",
                             "--json", str(res)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed, deadline = None, time.time() + 25
    while proc.poll() is None and killed is None and time.time() < deadline:
        kids = psutil.Process(proc.pid).children(recursive=True)
        if kids:  # the LP-PPR cell workers exist only while the passes run
            time.sleep(1.0)
            try:
                os.kill(kids[0].pid, signal.SIGKILL)
                killed = kids[0].pid
            except ProcessLookupError:
                pass
        time.sleep(0.05)
    stdout, stderr = proc.communicate(timeout=150)
    assert killed is not None, "no LP-PPR worker was seen"
    assert proc.returncode == 0, stderr
    doc = json.loads(res.read_text())
    assert doc["status"] in ("optimal", "feasible") and len(doc["edges"]) == 2 * 601
    assert "Traceback" not in stderr


def test_quiet_blocks_in_threads_give_stdout_back():
    # Cells solved in two threads silence the native solvers at overlapping
    # times; uncounted, the second block's exit restored the first's /dev/null.
    import threading

    from jra_jax.quiet import quiet_fds

    before = os.fstat(1)
    inside_null = []

    def work(delay):
        for _ in range(30):
            with quiet_fds(1, 2):
                inside_null.append(os.path.samestat(os.fstat(1), os.stat(os.devnull)))
                time.sleep(delay)

    threads = [threading.Thread(target=work, args=(d,)) for d in (0.001, 0.0017)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(inside_null) and len(inside_null) == 60
    assert os.path.samestat(os.fstat(1), before)
