import csv
import json

import pytest

from jra_jax.batch import done_keys, run_batch, tasks_from
from jra_jax.cli.main import main
from jra_jax.errors import InputError
from jra_jax.io import read_optimal, write_json
from jra_jax import generate


def _rows(path):
    with open(path, newline="") as fh:
        return sorted(csv.DictReader(fh), key=lambda r: r["key"])


def test_batch_cli_with_optima_and_resume(data_dir, tmp_path, capsys):
    out = tmp_path / "r.csv"
    args = ["batch", str(data_dir / "n100_data.csv"), "--out", str(out), "--method", "auto",
            "--optimal", str(data_dir / "n100_optimal.csv")]
    assert main(args) == 0
    rows = _rows(out)
    assert [r["key"] for r in rows] == ["n100_data.csv:1000", "n100_data.csv:1001"]
    known = read_optimal(data_dir / "n100_optimal.csv")
    for r in rows:
        assert r["status"] == "optimal"
        assert float(r["cost"]) == pytest.approx(known[int(r["experiment"])].cost, rel=1e-6)
        assert abs(float(r["deviation"])) < 1e-6 and float(r["lower_bound"]) <= float(r["cost"])
    assert "mean gap" in capsys.readouterr().err
    # Without --resume an existing output is refused; with it nothing is redone.
    assert main(args) == 2
    assert main(args + ["--resume"]) == 0
    assert "0 solved now (2 already" in capsys.readouterr().out
    assert len(_rows(out)) == 2


def test_resume_after_a_partial_run_redoes_only_the_rest(data_dir, tmp_path):
    out = tmp_path / "r.jsonl"
    tasks = tasks_from(data_dir / "n10_data.csv")
    run_batch(tasks[:1], out, method="merge", progress=False)
    rows = run_batch(tasks, out, method="merge", resume=True, progress=False)
    assert [r["key"] for r in rows] == [t.key for t in tasks[1:]]
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert sorted(r["key"] for r in lines) == sorted(t.key for t in tasks)
    # A line cut short by a kill is ignored and that instance is redone.
    out.write_text(out.read_text() + '{"key": "n10_data.csv:99", "sta')
    assert done_keys(out) == {t.key for t in tasks}


def test_failing_instance_is_a_row_not_a_crash(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    good = tmp_path / "good.json"
    write_json(good, generate(5, 1))
    rows = run_batch(tasks_from(tmp_path), tmp_path / "out.csv", method="merge", progress=False)
    by = {r["key"]: r for r in rows}
    assert by["bad.json"]["status"] == "error" and "not valid JSON" in by["bad.json"]["error"]
    assert by["good.json"]["status"] == "feasible"


def test_process_pool_and_dask_give_the_same_rows(data_dir, tmp_path):
    distributed = pytest.importorskip("distributed")
    tasks = tasks_from(data_dir / "n10_data.csv")
    pool = run_batch(tasks, tmp_path / "pool.csv", method="exact", workers=2, progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        dask = run_batch(tasks, tmp_path / "dask.csv", method="exact", dask_address=client, progress=False)
    key = lambda r: r["key"]  # noqa: E731
    strip = lambda r: {k: v for k, v in r.items() if k != "seconds"}  # noqa: E731
    assert [strip(r) for r in sorted(pool, key=key)] == [strip(r) for r in sorted(dask, key=key)]
    assert all(r["status"] == "optimal" for r in pool)


def test_batch_input_errors(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        tasks_from(tmp_path / "missing.csv")
    with pytest.raises(InputError, match="no .csv or .json"):
        tasks_from(tmp_path)
    with pytest.raises(InputError, match="workers"):
        run_batch([], tmp_path / "o.csv", workers=0)


def test_side_by_side_auto_solves_get_one_cell_worker_each():
    from jra_jax.batch import per_instance_options

    assert per_instance_options("auto", None, side_by_side=True) == {"workers": 1}
    assert per_instance_options("auto", {"workers": 2}, side_by_side=True) == {"workers": 2}
    assert per_instance_options("auto", {"route": "exact"}, side_by_side=False) == {"route": "exact"}
    assert per_instance_options("exact", {}, side_by_side=True) == {}  # no cells, no workers option


def test_a_batch_of_short_solves_compiles_the_final_three_opt_between_instances(tmp_path):
    """After a time-limited auto solve asked for the final 3-opt, the worker compiles it before the next
    instance (never inside a solve under 2 s); the rows stay solved."""
    from jra_jax import kopt
    from jra_jax.batch import Task, solve_task
    from jra_jax.kopt import compiled_for

    path = tmp_path / "n53.json"
    write_json(path, generate(53, 2))  # m = 54, a size no other test compiles; 0.3 s: the certify route
    assert not compiled_for(54)
    for _ in range(6):  # the first solves of a process may stop before the bound, which asks for the 3-opt
        row = solve_task(Task(str(path), None, None, None), "auto", time_limit=0.3)
        assert row["status"] in ("optimal", "feasible") and not row["error"]
        if kopt._ASKED.get((54, kopt.K_CANDIDATES, False)):
            break
    assert kopt._ASKED.get((54, kopt.K_CANDIDATES, False)) and compiled_for(54)
