import json
import subprocess
import sys

import pytest

from jra_jax import generate

from jra_jax.cli.main import main
from jra_jax.io import demo_instance
from jra_jax.result import result_from_dict


def test_solve_demo_json_and_plot(tmp_path, capsys):
    out, png = tmp_path / "r.json", tmp_path / "t.png"
    assert main(["solve", "--method", "merge", "--json", str(out), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "n=50" in text and "merge" in text
    doc = json.loads(out.read_text())
    for key in ("instance", "method", "cost", "lower_bound", "gap", "status", "seconds", "stages", "sequence", "edges"):
        assert key in doc
    assert doc["status"] == "feasible" and 0 < doc["lower_bound"] < doc["cost"]  # the two-matching bound
    assert doc["instance"] == {"source": "demo", "experiment": None, "n": 50, "p": 50}
    assert [50, 101] in doc["edges"] and len(doc["edges"]) == 102
    assert doc["sequence"][0] == 101 and doc["sequence"][-1] == 50
    back = result_from_dict(doc, demo_instance())
    assert back.cost == pytest.approx(doc["cost"]) and back.tour.cost(demo_instance()) == pytest.approx(doc["cost"])
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_solve_dataset_experiment(data_dir, capsys, tmp_path):
    out = tmp_path / "r.json"
    assert main(["solve", str(data_dir / "n10_data.csv"), "--experiment", "1002", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["instance"]["experiment"] == 1002 and doc["instance"]["n"] == 10


def test_bad_input_exits_2_with_one_line(data_dir, capsys):
    assert main(["solve", str(data_dir / "nope.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nope.csv" in err
    assert main(["solve", str(data_dir / "n10_data.csv"), "--experiment", "5"]) == 2
    assert "no experiment 5" in capsys.readouterr().err


def test_console_script_runs():
    proc = subprocess.run([sys.executable, "-m", "jra_jax.cli.main", "solve", "--time-limit", "30"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "cost" in proc.stdout


def test_bound_command_prints_a_bound_below_the_solve(capsys):
    assert main(["bound"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("instance") and "lower bound" in text and "Running HiGHS" not in text
    value = float(text.split("lower bound")[1].split()[0])
    assert main(["solve", "--json", "/dev/null"]) == 0  # auto is the default
    out = capsys.readouterr().out
    assert "optimal" in out
    cost = float(out.split("cost")[1].split()[0])
    assert value <= cost * (1 + 1e-9)


def test_paper_options_on_the_cli(tmp_path, capsys):
    out = tmp_path / "r.json"
    args = ["solve", "--method", "paper", "--n-in", "10", "--step", "4", "--polish-rounds", "1",
            "--alpha", "0.05,0.1", "--json", str(out)]
    assert main(args) == 0
    doc = json.loads(out.read_text())
    assert [s["name"] for s in doc["stages"]] == ["merge", "2-opt", "JAR-merge", "polish 1", "bound",
                                                  "large α=0.05", "large α=0.1"]
    assert doc["lower_bound"] <= doc["cost"]


@pytest.mark.parametrize("args, message", [
    (["solve", "--method", "merge", "--alpha", "0.1"], "unknown option(s) for method 'merge': alpha"),
    (["solve", "--method", "paper", "--alpha", "x"], "not a number or a comma list"),
    (["solve", "--method", "paper", "--alpha", "2"], "must lie in [0, 1]"),
    (["solve", "--method", "merge", "--radius", "0.1"], "unknown option(s) for method 'merge': radius"),
    (["solve", "--method", "paper", "--lp-ppr", "4@50"], "unknown option(s) for method 'paper': lp_ppr"),
    (["solve", "--method", "exact", "--workers", "2"], "unknown option(s) for method 'exact': workers"),
    (["solve", "--lp-ppr", "4x50"], "lp_ppr must look like"),
    (["solve", "--method", "paper", "--step", "0"], "step must be a whole number >= 1"),
    (["solve", "--threads", "0"], "threads must be a whole number >= 1"),
])
def test_option_errors_before_solving(args, message, capsys):
    assert main(args) == 2
    out = capsys.readouterr()
    assert message in out.err
    assert out.out == ""  # refused before any stage ran


def test_cli_flags_match_the_option_definitions():
    # Every option flag names a field of the options classes, and every field
    # is reachable from the command line or listed here as API-only.
    from jra_jax.cli.main import OPTION_FLAGS, build_parser
    from jra_jax.options import field_names

    fields = field_names("auto")
    assert set(OPTION_FLAGS.values()) <= fields
    api_only = {"jar_merge", "jar_k", "candidates", "circle_time_limit", "skip_unchanged", "settled"}
    switches = {"two_opt", "three_opt", "ils"}  # store_true flags: --no-two-opt, --three-opt, --ils
    assert fields - set(OPTION_FLAGS.values()) - switches == api_only
    solve_parser = build_parser()._subparsers._group_actions[0].choices["solve"]
    dests = {a.dest for a in solve_parser._actions}
    assert set(OPTION_FLAGS) <= dests and {"no_two_opt", "three_opt", "ils"} <= dests


def test_unknown_option_raises_for_every_method():
    from jra_jax import InputError
    from jra_jax.solve import solve

    for method in ("merge", "exact", "paper", "auto"):
        with pytest.raises(InputError, match="unknown option"):
            solve(generate(3, 0), method, polish_round=1)


def test_cli_three_opt_and_ils_flags(capsys):
    from jra_jax.cli.main import main

    assert main(["solve", "--method", "merge", "--three-opt"]) == 0
    assert "3-opt" in capsys.readouterr().out
    assert main(["solve", "--method", "merge", "--ils", "--time-limit", "0.3"]) == 0
    assert "3-opt + kicks" in capsys.readouterr().out
    assert main(["solve", "--method", "merge", "--ils"]) == 2
    assert "time limit" in capsys.readouterr().err


def test_bound_comb_rounds_flag(capsys):
    assert main(["bound", "--comb-rounds", "0"]) == 0
    plain = capsys.readouterr().out
    assert ", 0 combs, " in plain
    assert main(["bound"]) == 0
    combed = capsys.readouterr().out
    value = lambda text: float(text.split("lower bound")[1].split()[0])  # noqa: E731
    assert value(combed) >= value(plain) - 1e-9
    assert main(["bound", "--comb-rounds", "-1"]) == 2
    assert "--comb-rounds" in capsys.readouterr().err


def test_bound_path_rounds_flag(tmp_path, capsys):
    from jra_jax.instance import generate, with_carry_factor
    from jra_jax.io import write_json

    path = tmp_path / "carry.json"
    write_json(path, with_carry_factor(generate(12, 5), 1.5))
    value = lambda text: float(text.split("lower bound")[1].split()[0])  # noqa: E731
    assert main(["bound", str(path), "--path-rounds", "0"]) == 0
    plain = capsys.readouterr().out
    assert ", 0 path rows)" in plain
    assert main(["bound", str(path)]) == 0
    rows = capsys.readouterr().out
    assert ", 0 path rows)" not in rows
    assert value(rows) > value(plain) + 1e-6
    assert main(["bound", "--path-rounds", "-1"]) == 2
    assert "--path-rounds" in capsys.readouterr().err


def test_progress_reports_every_stage_as_it_ends(capsys):
    """solve(progress=...) sees the stages of Result.stages, in order, with their costs and bounds, and the
    clock since the start; on a copy solved scaled (coordinates in micrometres) in the user's units."""
    from jra_jax.instance import generate_tray
    from jra_jax.solve import progress_line, solve

    for inst in (generate(30, 4), generate(30, 4).scaled(2.0 ** 20), generate_tray(8, 3, 4, 1)):
        seen = []
        res = solve(inst, progress=lambda st, elapsed: seen.append((st, elapsed)))
        assert [st.name for st, _ in seen] == [st.name for st in res.stages]
        assert [st.cost for st, _ in seen] == pytest.approx([st.cost for st in res.stages])
        assert all(a <= b for (_, a), (_, b) in zip(seen, seen[1:])) and seen[-1][1] <= res.seconds + 1e-6
        assert seen[-1][0].cost == pytest.approx(res.cost) and seen[-1][0].bound == pytest.approx(res.lower_bound)
        assert "cost" in progress_line(*seen[-1]) and "gap 0.0000 %" in progress_line(*seen[-1])
    from jra_jax import InputError

    with pytest.raises(InputError, match="progress must be a callable"):
        solve(generate(5, 0), progress="yes")
    assert main(["solve", "--method", "merge", "--progress"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert [line.split()[3] for line in err] == ["merge", "2-opt"] and all("bound" in line for line in err)
    assert main(["solve", "--method", "merge", "--no-progress"]) == 0
    assert capsys.readouterr().err == ""
