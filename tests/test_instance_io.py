import json

import numpy as np
import pytest

from jra_jax import InputError, Instance, generate
from jra_jax.io import (check_optimum, demo_instance, read_dataset, read_experiment, read_instance,
                        read_json, read_optimal, write_dataset, write_json)


def test_dataset_blocks_and_order(data_dir):
    data = read_dataset(data_dir / "n10_data.csv")
    assert list(data) == [1000, 1001, 1002]
    inst = data[1001]
    assert inst.n == 10 and inst.m == 11 and inst.experiment == 1001
    assert np.array_equal(inst.item_xy[-1], [0, 0]) and np.array_equal(inst.place_xy[-1], [0, 0])
    assert read_experiment(data_dir / "n10_data.csv").experiment == 1000


def test_costs_match_numpy():
    inst = generate(7, seed=3)
    ref = np.linalg.norm(inst.item_xy[:, None] - inst.place_xy[None], axis=-1)
    assert np.allclose(inst.costs, ref, rtol=0, atol=1e-14)


def test_csv_round_trip(tmp_path):
    insts = [Instance(generate(5, s).items, generate(5, s).placeholders, experiment=1000 + s) for s in range(3)]
    write_dataset(tmp_path / "d.csv", insts)
    back = read_dataset(tmp_path / "d.csv")
    for inst in insts:
        assert np.array_equal(back[inst.experiment].items, inst.items)
        assert np.array_equal(back[inst.experiment].placeholders, inst.placeholders)


def test_json_round_trip(tmp_path):
    inst = Instance(generate(6, 1).items, generate(6, 1).placeholders, start=[0.5, 0.1], goal=[0.2, 0.9],
                    experiment=7)
    write_json(tmp_path / "i.json", inst)
    back = read_instance(tmp_path / "i.json")
    for f in ("items", "placeholders", "start", "goal"):
        assert np.array_equal(getattr(back, f), getattr(inst, f))
    assert back.experiment == 7


def test_generator_is_seeded():
    a, b, c = generate(20, 5), generate(20, 5), generate(20, 6)
    assert np.array_equal(a.items, b.items) and not np.array_equal(a.items, c.items)
    assert (a.items >= 0).all() and (a.items <= 1).all()


def test_demo_instance():
    inst = demo_instance()
    assert inst.n == 50 and inst.source == "demo"


def test_optimal_file_fits_instance(data_dir):
    opt = read_optimal(data_dir / "n100_optimal.csv")
    data = read_dataset(data_dir / "n100_data.csv")
    assert set(opt) == {1000, 1001}
    for exp, known in opt.items():
        tour = check_optimum(data[exp], known)
        assert tour.cost(data[exp]) == pytest.approx(known.cost, rel=1e-12)
    with pytest.raises(InputError, match="optimal experiment 1001"):
        check_optimum(data[1000], opt[1001])


@pytest.mark.parametrize("text, needle", [
    ("", "empty"),
    ("Experiment,Egg_ID,pX,pY,tX\n1000,0,0.1,0.2,0.3\n", "missing column"),
    ("Experiment,Egg_ID,pX,pY,tX,tY,zz\n1000,0,0.1,0.2,0.3,0.4,1\n", "unexpected column"),
    ("Experiment,Egg_ID,pX,pY,tX,tY\n1000,0,0.1,abc,0.3,0.4\n", "line 2, column pY"),
    ("Experiment,Egg_ID,pX,pY,tX,tY\n1000,0,0.1,nan,0.3,0.4\n", "line 2, column pY"),
    ("Experiment,Egg_ID,pX,pY,tX,tY\n1000,0,0.1,0.2,0.3,0.4\n1000,0,0.1,0.2,0.3,0.4\n", "line 3, column Egg_ID"),
    ("Experiment,Egg_ID,pX,pY,tX,tY\n1000,0,0.1,0.2,0.3\n", "line 2"),
    ("Experiment,Egg_ID,pX,pY,tX,tY\n", "no rows"),
])
def test_bad_csv_names_the_problem(tmp_path, text, needle):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=needle) as err:
        read_dataset(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_unknown_experiment(data_dir):
    with pytest.raises(InputError, match="no experiment 999"):
        read_experiment(data_dir / "n10_data.csv", 999)


@pytest.mark.parametrize("doc, needle", [
    ("{", "not valid JSON"),
    (json.dumps({"format": "other"}), "not a JRA instance"),
    (json.dumps({"format": "jra-instance", "version": 1, "items": [[0, 0]]}), "missing field placeholders"),
    (json.dumps({"format": "jra-instance", "version": 1, "items": [[0, 0]], "placeholders": [[0, "x"]]}),
     "field placeholders"),
    (json.dumps({"format": "jra-instance", "version": 1, "items": [[0, 0]], "placeholders": []}),
     "placeholders"),
    (json.dumps({"format": "jra-instance", "version": 1, "items": [], "placeholders": []}), "n = 0|placeholders"),
])
def test_bad_json(tmp_path, doc, needle):
    path = tmp_path / "bad.json"
    path.write_text(doc)
    with pytest.raises(InputError, match=needle):
        read_json(path)


def test_instance_validation():
    with pytest.raises(InputError, match="3 items but 2 placeholders"):
        Instance(np.zeros((3, 2)), np.zeros((2, 2)))
    with pytest.raises(InputError, match="not a finite number"):
        Instance(np.array([[0.0, np.inf]]), np.zeros((1, 2)))
    with pytest.raises(InputError):
        generate(0)


def test_read_experiment_builds_only_the_experiment_asked_for(tmp_path):
    """One experiment of a file is read without building (or checking) the others; read_dataset checks all."""
    path = tmp_path / "two.csv"
    path.write_text("Experiment,Egg_ID,pX,pY,tX,tY\n"
                    "1000,0,0.1,0.2,0.3,0.4\n1000,1,0.5,0.6,0.7,0.8\n"
                    "1001,0,0.1,0.2,0.3,0.4\n1001,0,0.5,0.6,0.7,0.8\n")  # 1001 repeats Egg_ID 0
    inst = read_experiment(path, 1000)
    assert inst.experiment == 1000 and inst.n == 2
    assert read_experiment(path).experiment == 1000
    with pytest.raises(InputError, match="line 5, column Egg_ID: 0 repeats line 4 in experiment 1001"):
        read_experiment(path, 1001)
    with pytest.raises(InputError, match="repeats"):
        read_dataset(path)
    with pytest.raises(InputError, match="no experiment 7"):
        read_experiment(path, 7)
