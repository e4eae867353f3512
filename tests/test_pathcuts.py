"""Path-cover rows (jra_jax.pathcuts): enumeration, validity for every tour, and what they add to the bound."""

import itertools

import numpy as np
import pytest

from jra_jax.bounds import subtour_bound
from jra_jax import Instance
from jra_jax.instance import generate, generate_tray, with_carry_factor
from jra_jax.pathcuts import arcs, maximal_path_covers, maximal_path_forests, separate
from jra_jax.solve import solve
from jra_jax.tour import Tour

from conftest import certified_like_exact


def _is_path_cover(arc_list, chosen):
    out, inn = {}, {}
    for a in chosen:
        u, v = arc_list[a]
        if u in out or v in inn:
            return False
        out[u], inn[v] = v, u
    for s in out:  # follow each path: coming back to s is a cycle
        u, steps = s, 0
        while u in out and steps <= len(out):
            u, steps = out[u], steps + 1
            if u == s:
                return False
    return True


def _check_maximal(pair_list, forced, is_valid, enumerate_maximal):
    """``enumerate_maximal`` gives exactly the inclusion-maximal subsets with ``forced`` that ``is_valid`` accepts."""
    A = len(pair_list)
    valid = [set(c) for r in range(A + 1) for c in itertools.combinations(range(A), r)
             if forced <= set(c) and is_valid(pair_list, c)]
    want = sorted(sorted(c) for c in valid if not any(c < d for d in valid))
    assert sorted(np.flatnonzero(row).tolist() for row in enumerate_maximal(pair_list, forced)) == want


def test_maximal_path_covers_match_brute_force():
    rng = np.random.default_rng(1)
    for _ in range(200):
        nodes = int(rng.integers(3, 8))
        items = nodes // 2 + 1
        arc_set = set()
        for _ in range(int(rng.integers(2, 13))):
            i, p = int(rng.integers(items)), int(rng.integers(items, nodes))
            arc_set.add((i, p) if rng.random() < 0.5 else (p, i))
        arc_list = sorted(arc_set)
        forced = frozenset([0]) if rng.random() < 0.3 else frozenset()
        _check_maximal(arc_list, forced, _is_path_cover, maximal_path_covers)


def _is_path_forest(edge_list, chosen):
    degree, parent = {}, {}

    def root(u):
        while parent.get(u, u) != u:
            u = parent[u]
        return u

    for a in chosen:
        u, v = edge_list[a]
        degree[u], degree[v] = degree.get(u, 0) + 1, degree.get(v, 0) + 1
        if degree[u] > 2 or degree[v] > 2 or root(u) == root(v):
            return False
        parent[root(u)] = root(v)
    return True


def test_maximal_path_forests_match_brute_force():
    rng = np.random.default_rng(2)
    for _ in range(200):
        items = int(rng.integers(2, 5))
        places = int(rng.integers(2, 5))
        edge_set = {(int(rng.integers(items)), int(rng.integers(items, items + places)))
                    for _ in range(int(rng.integers(2, 12)))}
        edge_list = sorted(edge_set)
        forced = frozenset([0]) if rng.random() < 0.3 else frozenset()
        _check_maximal(edge_list, forced, _is_path_forest, maximal_path_forests)


def _all_tours(inst):
    """(T, K, m, mp) bool: the (kind, item, column) pairs of every tour of a tiny square instance."""
    n, K = inst.n, inst.kinds
    out = []
    for qi in itertools.permutations(range(n)):
        for qp in itertools.permutations(range(n)):
            tour = Tour(q_I=np.array((n, *qi)), q_P=np.array((n, *qp)))
            x = np.zeros((K, inst.m, inst.mp), bool)
            e = tour.kind_edges(K)
            x[e[:, 0], e[:, 1], e[:, 2]] = True
            out.append(x)
    return np.stack(out)


@pytest.mark.parametrize("seed", range(6))
def test_path_rows_hold_for_every_tour(seed):
    # Separation is exact for any point x >= 0, LP point or not: rows cut
    # from random points must still hold for all 576 tours of n = 4.
    inst = with_carry_factor(generate(4, seed), 1.5)
    assert _rows_hold(inst, _all_tours(inst), seed, 0.35) > 0


def test_path_rows_raise_the_carry_bound_to_the_optimum():
    # Carry moves 1.5x the empty move, n = 12 seed 5: the directed subtour LP
    # is 0.28 % below the optimum; the path-cover rows close it.
    inst = with_carry_factor(generate(12, 5), 1.5)
    res = solve(inst)
    assert res.status == "optimal"
    plain = subtour_bound(inst, res.tour, path_rounds=0)
    rows = subtour_bound(inst, res.tour, path_rounds=30)
    assert plain.value < res.cost * (1 - 1e-3)
    assert rows.stats["path_rows"] > 0
    assert plain.value < rows.value <= res.cost * (1 + 1e-9)
    # Their duals enter the reduced costs: no pair the optimum uses is fixed
    # away (the fixed pair is in every tour whatever its reduced cost).
    keep = rows.surviving_edges(inst, res.cost)
    e = res.tour.kind_edges(2)
    e = e[~(e == [0, inst.m - 1, inst.mp - 1]).all(1)]
    assert keep[e[:, 0], e[:, 1], e[:, 2]].all()
    assert keep.sum() < plain.surviving_edges(inst, res.cost).sum()


def test_path_separation_keeps_its_deadline():
    """separate() stops trying sets while the polar LP of those it has still fits before the deadline,
    and the polar LP itself gets only the time left (cut short, it gives no row)."""
    import time

    from jra_jax.pathcuts import _polar

    inst = with_carry_factor(generate(40, 3), 1.5)
    pairs = np.argwhere(np.isfinite(inst.arc_costs))
    tail, head = arcs(pairs, inst.m)
    fixed = int(np.flatnonzero((pairs == [0, inst.m - 1, inst.mp - 1]).all(1))[0])
    rng = np.random.default_rng(1)
    x = np.where(rng.random(len(pairs)) < 0.3, rng.choice([0.25, 0.5, 0.75], len(pairs)), 0.0)
    x[fixed] = 1.0
    assert separate(inst.m + inst.mp, tail, head, x, fixed)  # rows exist without a deadline
    assert separate(inst.m + inst.mp, tail, head, x, fixed, deadline=time.perf_counter() - 1.0) == []
    blocks = [(np.array([0.5, 0.5, 0.5]), np.array([[1, 1, 0], [0, 1, 1]], bool))]
    value, a = _polar(blocks)[0]
    assert value == pytest.approx(1.0) and a.sum() > 0
    assert _polar(blocks, 0.0)[0][0] == 0.0  # no time: no row from any block


def _rows_hold(inst, tours, seed, density, **options):
    """Rows separated (``options`` to :func:`separate`) from 15 random points over every pair hold for
    every tour in ``tours`` ((T, K, m, mp) bool) and cut the point they came from; returns their number."""
    pairs = np.argwhere(np.isfinite(inst.arc_costs))
    tail, head = arcs(pairs, inst.m)
    fixed = int(np.flatnonzero((pairs == [0, inst.m - 1, inst.mp - 1]).all(1))[0])
    rng = np.random.default_rng(seed)
    rows = 0
    for _ in range(15):
        x = np.where(rng.random(len(pairs)) < density, rng.choice([0.25, 0.5, 0.75, 1.0], len(pairs)), 0.0)
        x[fixed] = 1.0
        for cut in separate(inst.m + inst.mp, tail, head, x, fixed, **options):
            p = pairs[cut.columns]
            assert not options.get("undirected") or (p[:, 0] == 0).all()  # edges: one kind of pair
            lhs = (tours[:, p[:, 0], p[:, 1], p[:, 2]] * cut.coef).sum(1)
            assert lhs.max() <= 1 + 1e-9
            assert cut.coef @ x[cut.columns] > 1 + 1e-9  # and it is violated where it was cut
            rows += 1
    return rows


def _forest_rows_hold(inst, tours, seed):
    return _rows_hold(inst, tours, seed, 0.4, undirected=True, required=inst.m)


@pytest.mark.parametrize("seed", range(4))
def test_forest_rows_hold_for_every_symmetric_tour(seed):
    inst = generate(4, seed)
    assert _forest_rows_hold(inst, _all_tours(inst), seed) > 0


def _all_tray_tours(inst):
    """(T, m, mp) bool: the edges of every tour of a tiny tray (every item order, every injective slot choice)."""
    n, p = inst.n, inst.mp - 1
    out = []
    for order in itertools.permutations(range(n)):
        for slots in itertools.permutations(range(p), n):
            x = np.zeros((inst.m, inst.mp), bool)
            x[order[0], p] = x[n, p] = x[n, slots[-1]] = True  # start -> first item, goal -> start, last slot -> goal
            for k, (i, j) in enumerate(zip(order, slots)):
                x[i, j] = True
                if k + 1 < n:
                    x[order[k + 1], j] = True
            out.append(x)
    return np.stack(out)


@pytest.mark.parametrize("seed", range(4))
def test_forest_rows_hold_for_every_tray_tour(seed):
    # With spare placeholders a slot may stay empty: a tour restricted to S is
    # still a path forest, on the slots it uses.
    rng = np.random.default_rng(seed)
    inst = Instance(rng.random((3, 2)), rng.random((5, 2)))
    assert _forest_rows_hold(inst, _all_tray_tours(inst)[:, None], seed) > 0


def test_forest_rows_keep_symmetric_bounds_below_the_optimum():
    # K = 1: path forests of the edges inside small sets, on top of the combs.
    found = 0
    for seed in (3, 5, 8):
        inst = generate(30, seed)
        res = solve(inst)
        assert res.status == "optimal"
        plain = subtour_bound(inst, res.tour, path_rounds=0)
        rows = subtour_bound(inst, res.tour, path_rounds=30)
        assert plain.value - 1e-9 <= rows.value <= res.cost * (1 + 1e-9)
        found += rows.stats["path_rows"]
        # Their duals enter the reduced costs: no edge of the optimum is fixed away.
        keep = rows.surviving_edges(inst, res.cost)
        e = res.tour.kind_edges(1)
        e = e[~(e == [0, inst.m - 1, inst.mp - 1]).all(1)]
        assert keep[e[:, 0], e[:, 1], e[:, 2]].all()
    assert found > 0


def _paths_at_every_size(monkeypatch):
    """``auto`` separates path rows from PATHS_FROM_ITEMS items on; these checks need them on small instances."""
    import sys

    monkeypatch.setattr(sys.modules["jra_jax.solve"], "PATHS_FROM_ITEMS", 0)


@pytest.mark.parametrize("n, seed", [(12, 2), (12, 5), (12, 6), (16, 4), (16, 7)])
def test_certification_with_path_rows_keeps_the_optimum(n, seed, monkeypatch):
    # The certify route puts the bound's active path rows into its MIP (as
    # packing rows with coefficients): it must end at the optimum the exact
    # method (no path rows) proves, from a tour that is not optimal yet.
    _paths_at_every_size(monkeypatch)
    res = certified_like_exact(with_carry_factor(generate(n, seed), 1.5))
    assert res.stats["bound_path_rows"] > 0 and "certify" in [st.name for st in res.stages]


@pytest.mark.parametrize("n, seed", [(16, 4), (20, 1), (20, 3)])
def test_certification_with_forest_rows_keeps_the_symmetric_optimum(n, seed, monkeypatch):
    import sys

    _paths_at_every_size(monkeypatch)
    # Certification is the subject: LP rounding would prove some of these before it.
    monkeypatch.setattr(sys.modules["jra_jax.solve"], "LP_ROUNDING", False)
    res = certified_like_exact(generate(n, seed))
    assert res.stats["bound_path_rows"] > 0 and "certify" in [st.name for st in res.stages]


def test_forest_rows_on_a_tray_keep_its_optimum(monkeypatch):
    # A tray with a slack per slot: the rows' validity does not depend on
    # which slots the tour uses.
    _paths_at_every_size(monkeypatch)
    res = certified_like_exact(generate_tray(40, 6, 8, seed=2))
    assert res.stats["bound_path_rows"] > 0


def test_forest_rows_hold_at_the_datasets_optimal_tours():
    # The dataset's optimal tours (Gurobi, n=100 and n=300 excerpts in
    # tests/data) satisfy every active row, and the bound stays below them.
    from pathlib import Path

    from jra_jax.io import check_optimum, read_dataset, read_optimal

    d = Path(__file__).parent / "data"
    rows = 0
    for n in (100, 300):
        inst = read_dataset(d / f"n{n}_data.csv")[1000]
        known = read_optimal(d / f"n{n}_optimal.csv")[1000]
        tour = check_optimum(inst, known)
        b = subtour_bound(inst, tour, path_rounds=30)
        assert b.value <= known.cost * (1 + 1e-9)
        if b.paths is None:
            continue
        pairs, row, a, _ = b.paths
        x = np.zeros(inst.arc_costs.shape, bool)
        e = tour.kind_edges(1)
        x[e[:, 0], e[:, 1], e[:, 2]] = True
        lhs = np.bincount(row, a * x[pairs[:, 0], pairs[:, 1], pairs[:, 2]])
        assert lhs.max() <= 1 + 1e-9
        rows += len(lhs)
    assert rows > 0
