"""The general model: types, metrics, explicit and asymmetric matrices, forbidden arcs."""

import json

import numpy as np
import pytest

from conftest import brute_force_general, matrices_of
from jra_jax import Instance, InputError, generate
from jra_jax.bounds import subtour_bound
from jra_jax.io import read_dataset, read_instance, read_json, write_dataset, write_json
from jra_jax.solve import solve
from jra_jax.tour import validate


def _random_matrices(n, seed, forbid=0.0):
    rng = np.random.default_rng(seed)
    load = rng.random((n + 1, n + 1)) * 2
    empty = rng.random((n + 1, n + 1))
    if forbid:
        for M in (load, empty):
            off = rng.random(M.shape) < forbid
            M[off] = np.inf
        # keep one tour feasible: the identity assignment and the cyclic empty moves
        for k in range(n):
            load[k, k] = rng.random()
            empty[k, k + 1] = rng.random()
        empty[n, 0] = rng.random()
    load[n, n] = 0.1
    return load, empty


def _check(res, inst, best):
    validate(res.tour, inst)
    assert res.status == "optimal"
    assert res.cost == pytest.approx(best, rel=1e-9, abs=1e-12)
    assert res.lower_bound <= res.cost * (1 + 1e-9)


@pytest.mark.parametrize("method", ["exact", "auto", "auto-routed", "paper"])
@pytest.mark.parametrize("n,seed", [(3, 1), (4, 2), (5, 3)])
def test_typed_instances_equal_exhaustive_search(method, n, seed):
    inst = generate(n, seed, types=2)
    best, _ = brute_force_general(*matrices_of(inst))
    if method == "paper":
        res = solve(inst, "paper")
        validate(res.tour, inst)
        assert res.cost == pytest.approx(best, rel=1e-9)
        return
    opts = {"route": "certify"} if method == "auto-routed" else {}
    _check(solve(inst, method.split("-")[0], **opts), inst, best)


@pytest.mark.parametrize("method", ["exact", "auto", "auto-routed"])
@pytest.mark.parametrize("n,seed,forbid", [(3, 4, 0.0), (4, 5, 0.0), (5, 6, 0.0), (4, 7, 0.4), (5, 8, 0.3)])
def test_asymmetric_and_forbidden_arcs_equal_exhaustive_search(method, n, seed, forbid):
    load, empty = _random_matrices(n, seed, forbid)
    inst = Instance.from_matrices(load, empty)
    assert inst.is_directed
    best, _ = brute_force_general(load, empty)
    opts = {"route": "certify"} if method == "auto-routed" else {}
    _check(solve(inst, method.split("-")[0], **opts), inst, best)


@pytest.mark.parametrize("metric", ["manhattan", "chebyshev"])
def test_metrics_equal_exhaustive_search(metric):
    inst = generate(4, 11, metric=metric, types=2)
    best, _ = brute_force_general(*matrices_of(inst))
    _check(solve(inst, "auto"), inst, best)
    plain = generate(4, 12, metric=metric)
    assert not plain.is_directed
    _check(solve(plain, "auto", route="certify"), plain, brute_force_general(*matrices_of(plain))[0])


def test_carry_costs_differ_from_empty_moves():
    inst = generate(5, 13, carry_factor=1.5)
    assert inst.is_directed
    best, _ = brute_force_general(inst.load_costs, inst.empty_costs)
    _check(solve(inst, "auto"), inst, best)


def test_no_result_carries_an_item_to_another_type():
    for seed in range(6):
        inst = generate(40, seed, types=3)
        for method in ("merge", "auto"):
            res = solve(inst, method)
            ti = np.array(inst.item_types)[res.tour.q_I[1:]]
            tp = np.array(inst.placeholder_types)[res.tour.q_P[1:]]
            assert (ti == tp).all()


def test_euclidean_as_matrices_has_the_same_optimum(data_dir):
    inst = read_dataset(data_dir / "n10_data.csv")[1000]
    D = inst.costs
    as_matrices = Instance.from_matrices(D, D.T)
    assert not as_matrices.is_directed
    forced = Instance(inst.items, inst.placeholders, directed=True)
    a = solve(inst, "exact")
    b = solve(as_matrices, "exact")
    c = solve(forced, "exact")
    assert a.status == b.status == c.status == "optimal"
    assert b.cost == pytest.approx(a.cost, rel=1e-12) and c.cost == pytest.approx(a.cost, rel=1e-12)


def test_symmetric_instance_has_the_same_bound_in_the_directed_formulation(data_dir):
    inst = read_dataset(data_dir / "n100_data.csv")[1000]
    forced = Instance(inst.items, inst.placeholders, directed=True)
    tour = solve(inst, "merge").tour
    # The subtour LP itself; combs and path-cover rows are separated on
    # whichever LP vertex each formulation lands on, so they may differ.
    a = subtour_bound(inst, tour, comb_rounds=0, path_rounds=0)
    b = subtour_bound(forced, tour, comb_rounds=0, path_rounds=0)
    assert b.value == pytest.approx(a.value, rel=1e-9)
    assert b.candidates.shape == (2, inst.m, inst.m) and a.candidates.shape == (1, inst.m, inst.m)


def test_typed_bound_is_below_the_typed_optimum():
    inst = generate(60, 3, types=4)
    res = solve(inst, "auto")
    assert res.status == "optimal"
    b = subtour_bound(inst, res.tour)
    assert b.value <= res.cost * (1 + 1e-9)
    assert b.value >= res.cost * 0.99


# --- loaders -----------------------------------------------------------------

def test_dataset_type_columns_round_trip(tmp_path):
    insts = [generate(6, s, types=3) for s in range(2)]
    insts = [Instance(i.items, i.placeholders, experiment=1000 + k, item_types=i.item_types,
                      placeholder_types=i.placeholder_types) for k, i in enumerate(insts)]
    path = tmp_path / "typed.csv"
    write_dataset(path, insts)
    assert path.read_text().splitlines()[0] == "Experiment,Egg_ID,pX,pY,tX,tY,pType,tType"
    back = read_dataset(path)
    for k, inst in enumerate(insts):
        assert back[1000 + k].item_types == inst.item_types
        assert back[1000 + k].placeholder_types == inst.placeholder_types


def test_dataset_type_counts_must_match(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("Experiment,Egg_ID,pX,pY,tX,tY,pType,tType\n"
                    "1000,0,0.1,0.1,0.2,0.2,a,a\n1000,1,0.3,0.3,0.4,0.4,a,b\n")
    with pytest.raises(InputError, match=r"type 'a': 2 items but 1 placeholders"):
        read_dataset(path)


def test_json_v2_round_trip(tmp_path):
    inst = generate(5, 2, types=2, metric="chebyshev")
    path = tmp_path / "i.json"
    write_json(path, inst)
    doc = json.loads(path.read_text())
    assert doc["version"] == 2 and doc["metric"] == "chebyshev"
    back = read_json(path)
    assert back.item_types == inst.item_types and back.metric == "chebyshev"
    assert np.array_equal(back.load, inst.load) and np.array_equal(back.empty, inst.empty)
    load, empty = _random_matrices(4, 1, forbid=0.3)
    m = Instance.from_matrices(load, empty, experiment=7)
    write_json(path, m)
    doc = json.loads(path.read_text())
    assert "items" not in doc and any(v is None for row in doc["load_costs"] for v in row)
    back = read_json(path)
    assert back.experiment == 7 and not back.has_coordinates
    assert np.array_equal(back.load_costs, m.load_costs)


def test_json_v1_still_loads(data_dir, tmp_path):
    path = tmp_path / "v1.json"
    path.write_text(json.dumps({"format": "jra-instance", "version": 1, "items": [[0.1, 0.2]],
                                "placeholders": [[0.5, 0.5]]}))
    assert read_instance(path).n == 1


def _v2(tmp_path, **fields):
    doc = {"format": "jra-instance", "version": 2, **fields}
    path = tmp_path / "x.json"
    path.write_text(json.dumps(doc).replace("NaN", "NaN"))
    return path


@pytest.mark.parametrize("fields,message", [
    ({"load_costs": [[0, 1], [1, 0]], "empty_costs": [[0, 1]]}, r"empty_costs: expected shape \(2, 2\)"),
    ({"load_costs": [[0, -1], [1, 0]], "empty_costs": [[0, 1], [1, 0]]}, r"load_costs\[0\]\[1\] is -1"),
    ({"load_costs": [[None, 1], [1, 0]], "empty_costs": [[0, 1], [1, 0]]}, r"load_costs row 0: item 0 has no allowed carry"),
    ({"load_costs": [[0, 1], [1, 0]], "empty_costs": [[0, None], [None, 0]]}, r"empty_costs row 1: no allowed empty move from"),
    ({"load_costs": [[0, "x"], [1, 0]], "empty_costs": [[0, 1], [1, 0]]}, r"load_costs\[0\]\[1\]: 'x' is not a number"),
    ({"load_costs": [[0, 1], [1, 0]]}, "give both load_costs and empty_costs"),
    ({"items": [[0, 0]], "placeholders": [[1, 1]], "metric": "taxicab"}, "metric: 'taxicab'"),
    ({"items": [[0, 0]], "placeholders": [[1, 1]], "item_types": ["a"]}, "item_types and placeholder_types together"),
    ({"items": [[0, 0]], "placeholders": [[1, 1]], "colour": 3}, "unknown field"),
])
def test_bad_general_json_gives_one_line(tmp_path, fields, message):
    with pytest.raises(InputError, match=message) as err:
        read_json(_v2(tmp_path, **fields))
    assert "\n" not in str(err.value)


def test_nan_in_a_matrix_is_refused():
    with pytest.raises(InputError, match=r"load_costs\[1\]\[0\] is NaN"):
        Instance.from_matrices([[0.0, 1.0], [np.nan, 0.0]], [[0.0, 1.0], [1.0, 0.0]])


def test_no_compatible_assignment_is_an_input_error():
    load = np.array([[np.inf, 1.0, np.inf], [np.inf, 1.0, np.inf], [1.0, 1.0, 0.0]])
    with pytest.raises(InputError, match="no allowed carry arc|avoids the forbidden arcs"):
        solve(Instance.from_matrices(load, np.ones((3, 3))), "auto")


def _no_tour_instance():
    inf = np.inf
    load = np.array([[1.0, inf, inf], [inf, 1.0, inf], [inf, inf, 0.0]])
    # p0 -> goal only, p1 -> item 1 only, start -> item 0 only: the carry
    # assignment is forced to the identity and no order of the two pairs works.
    empty = np.array([[inf, inf, 1.0], [inf, 1.0, inf], [1.0, inf, inf]])
    return Instance.from_matrices(load, empty, source="no-tour")


def test_proven_infeasible_instance_has_no_tour():
    inst = _no_tour_instance()
    assert brute_force_general(inst.load_costs, inst.empty_costs)[0] == np.inf
    res = solve(inst, "auto")
    assert res.status == "infeasible" and res.tour is None
    doc = res.to_dict()
    assert doc["edges"] == [] and doc["cost"] is None
    from jra_jax.result import result_from_dict

    again = result_from_dict(json.loads(json.dumps(doc)), inst)
    assert again.tour is None and again.status == "infeasible" and again.cost == np.inf


def test_cli_exit_3_when_infeasible_and_metric_flag(tmp_path, data_dir):
    from jra_jax.cli.main import main

    path = tmp_path / "none.json"
    write_json(path, _no_tour_instance())
    assert main(["solve", str(path)]) == 3
    out = tmp_path / "r.json"
    assert main(["solve", str(data_dir / "n10_data.csv"), "--metric", "chebyshev", "--json", str(out)]) == 0
    cheb = json.loads(out.read_text())
    inst = read_instance(data_dir / "n10_data.csv", metric="chebyshev")
    best = solve(inst, "exact")
    assert cheb["cost"] == pytest.approx(best.cost) and cheb["status"] == "optimal"
    assert main(["solve", str(path), "--plot", str(tmp_path / "x.png")]) == 2  # no coordinates: refused before solving


def test_plot_draws_typed_tour(tmp_path):
    from jra_jax.plotting import save_tour_plot

    inst = generate(12, 1, types=3)
    res = solve(inst, "merge")
    save_tour_plot(tmp_path / "t.png", inst, res.tour, title="x" * 200)
    assert (tmp_path / "t.png").stat().st_size > 10_000


# --- open tours ----------------------------------------------------------------

@pytest.mark.parametrize("types", [0, 2])
@pytest.mark.parametrize("n,seed", [(3, 21), (4, 22), (5, 23)])
def test_open_tours_equal_exhaustive_search_and_cost_no_more_than_closed(types, n, seed):
    closed = generate(n, seed, types=types)
    inst = generate(n, seed, types=types, closed=False)
    assert inst.is_directed == inst.typed  # an open tour keeps the symmetric formulation
    load, empty = matrices_of(inst)
    empty[:n, n] = 0.0  # written independently: the return to the goal is free
    best, _ = brute_force_general(load, empty)
    for method, opts in (("exact", {}), ("auto", {}), ("auto", {"route": "certify"})):
        _check(solve(inst, method, **opts), inst, best)
    assert best <= solve(closed, "exact").cost + 1e-12


def test_open_tour_round_trips_and_cli_flag(tmp_path, data_dir):
    from jra_jax.cli.main import main

    inst = generate(6, 3, closed=False)
    path = tmp_path / "open.json"
    write_json(path, inst)
    assert json.loads(path.read_text())["closed"] is False
    assert read_json(path).closed is False
    out = tmp_path / "r.json"
    assert main(["solve", str(data_dir / "n10_data.csv"), "--open", "--json", str(out)]) == 0
    opened = json.loads(out.read_text())
    closed = solve(read_dataset(data_dir / "n10_data.csv")[1000], "exact")
    assert opened["status"] == "optimal" and opened["cost"] < closed.cost


@pytest.mark.parametrize("backend", ["mip-highs", "cpsat"])
def test_other_backends_on_directed_instances(backend):
    load, empty = _random_matrices(5, 31, forbid=0.2)
    inst = Instance.from_matrices(load, empty)
    best, _ = brute_force_general(load, empty)
    _check(solve(inst, "exact", backend=backend), inst, best)
    typed = generate(5, 32, types=2)
    _check(solve(typed, "exact", backend=backend), typed, brute_force_general(*matrices_of(typed))[0])


def test_matrix_only_instances_use_cost_neighbourhoods():
    from jra_jax.merge import initial_tour
    from jra_jax.moves import two_opt_batch

    base = generate(60, 4)
    m = Instance.from_matrices(base.costs, base.costs.T)
    near = initial_tour(m, near=8)  # the neighbour rule needs no coordinates here
    validate(near.tour, m)
    assert near.tour.cost(m) <= initial_tour(m, near=0).tour.cost(m) * 1.05
    (tour, _), = two_opt_batch([m], [near.tour])
    validate(tour, m)
    res = solve(m, "auto", route="certify")
    assert res.status == "optimal" and res.cost == pytest.approx(solve(base, "exact").cost, rel=1e-9)


def test_directed_ppr_on_partial_free_sets_agrees_across_backends():
    # Kept paths become directed links: CP-SAT's circuit needs their direction,
    # the MIP only their ends; both must find the same best reconnection.
    from jra_jax.merge import initial_tour
    from jra_jax.ppr import ppr

    inst = generate(14, 5, types=2, carry_factor=1.4)
    assert inst.is_directed
    tour = initial_tour(inst).tour
    rng = np.random.default_rng(3)
    for _ in range(6):
        free = rng.choice(2 * inst.m, size=10, replace=False)
        a = ppr(inst, tour, free, backend="mip")
        b = ppr(inst, tour, free, backend="cpsat")
        validate(a.tour, inst)
        validate(b.tour, inst)
        assert a.tour.cost(inst) <= tour.cost(inst) + 1e-12
        assert a.tour.cost(inst) == pytest.approx(b.tour.cost(inst), rel=1e-6)
        tour = a.tour
