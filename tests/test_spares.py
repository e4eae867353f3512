"""Spare placeholders (p > n): more slots than items, through every method, the bound and the formats."""

import itertools
import json

import numpy as np
import pytest
from jra_jax.cli.main import main

from jra_jax import InputError, Instance
from jra_jax.bounds import subtour_bound
from jra_jax.instance import generate_tray
from jra_jax.io import read_dataset, read_json, write_dataset, write_json
from jra_jax.result import result_from_dict
from jra_jax.solve import solve
from jra_jax.spares import spare_swaps
from jra_jax.tour import Tour, validate

from conftest import certified_like_exact


def brute_force_spares(items, places, item_types=None, place_types=None, closed=True):
    """Cheapest tour by enumeration, from the coordinates: every item order, every injective choice of slots.

    Start and goal at the origin; Euclidean; a carry needs equal types; an
    open tour pays nothing for the last move to the goal.
    """
    items, places = np.asarray(items, float), np.asarray(places, float)
    n, p = len(items), len(places)
    d = lambda a, b: float(np.hypot(*(a - b)))  # noqa: E731
    origin = np.zeros(2)
    best = np.inf
    for order in itertools.permutations(range(n)):
        for slots in itertools.permutations(range(p), n):
            if item_types is not None and any(str(item_types[i]) != str(place_types[j]) for i, j in zip(order, slots)):
                continue
            c = d(origin, items[order[0]])
            for k, (i, j) in enumerate(zip(order, slots)):
                c += d(items[i], places[j])
                if k + 1 < n:
                    c += d(places[j], items[order[k + 1]])
            c += d(places[slots[-1]], origin) if closed else 0.0
            best = min(best, c)
    return best


def _cases():
    rng = np.random.default_rng(2026)
    out = []
    for k in range(10):
        n = int(rng.integers(1, 5))
        p = int(rng.integers(n + 1, 7))
        kw = {"closed": k % 3 != 2}
        if k % 2:
            t = rng.integers(0, 2, n)
            kw.update(item_types=[int(v) for v in t],
                      placeholder_types=[int(v) for v in np.concatenate([t, rng.integers(0, 2, p - n)])])
        out.append((rng.random((n, 2)), rng.random((p, 2)), kw))
    return out


CASES = _cases()


@pytest.mark.parametrize("case", range(len(CASES)))
@pytest.mark.parametrize("method", ["exact", "auto"])
def test_spares_match_brute_force(case, method):
    items, places, kw = CASES[case]
    inst = Instance(items, places, **kw)
    best = brute_force_spares(items, places, kw.get("item_types"), kw.get("placeholder_types"), kw["closed"])
    res = solve(inst, method)
    validate(res.tour, inst)
    assert res.status == "optimal"
    assert res.cost == pytest.approx(best, rel=1e-9, abs=1e-12)
    assert res.lower_bound <= res.cost * (1 + 1e-9)


@pytest.mark.parametrize("case", range(len(CASES)))
def test_spare_bounds_never_exceed_the_optimum(case):
    items, places, kw = CASES[case]
    inst = Instance(items, places, **kw)
    best = brute_force_spares(items, places, kw.get("item_types"), kw.get("placeholder_types"), kw["closed"])
    for solver in ("HIGHS-WARM", "HIGHS", "CLARABEL"):
        assert subtour_bound(inst, solver=solver).value <= best * (1 + 1e-9)
    for method in ("merge", "paper"):
        res = solve(inst, method)
        validate(res.tour, inst)
        assert res.cost >= best * (1 - 1e-9)
        assert res.lower_bound is None or res.lower_bound <= best * (1 + 1e-9)


def test_no_spare_placeholder_in_the_edges():
    inst = generate_tray(12, 3, 5, seed=4)
    res = solve(inst, "auto")
    assert res.status == "optimal"
    n, p = inst.n, inst.p
    doc = res.to_dict()
    edges = np.array(doc["edges"])
    assert edges.shape == (2 * (n + 1), 2)
    used = set(edges[:, 1].tolist())
    assert len(used) == n + 1 and n + p + 1 in used and all(n + 1 <= v <= n + p + 1 for v in used)
    assert [n, n + p + 1] in edges.tolist()
    seq = doc["sequence"]
    assert seq[0] == n + p + 1 and seq[-1] == n and len(seq) == 2 * n + 2
    again = result_from_dict(json.loads(json.dumps(doc)), inst)
    assert again.cost == pytest.approx(res.cost)


def test_far_spares_change_nothing():
    """Spare slots far away are never worth using: the optimum is the square instance's, edge for edge."""
    rng = np.random.default_rng(5)
    items, places = rng.random((7, 2)), rng.random((7, 2))
    square = solve(Instance(items, places), "auto")
    far = np.vstack([places, 50 + rng.random((3, 2))])
    spares = solve(Instance(items, far), "auto")
    assert spares.status == square.status == "optimal"
    assert spares.cost == pytest.approx(square.cost, rel=1e-12)
    shift = lambda e: [[i, j if j < 15 else 18] for i, j in e]  # noqa: E731  (the start moves from 15 to 18)
    assert sorted(map(tuple, spares.tour.global_edges(10).tolist())) == \
        sorted(map(tuple, shift(square.tour.global_edges().tolist())))


def test_p_equal_n_is_the_square_instance():
    rng = np.random.default_rng(6)
    items, places = rng.random((9, 2)), rng.random((9, 2))
    a = solve(Instance(items, places), "auto")
    b = solve(Instance.from_matrices(*_user_matrices(items, places)), "auto")
    assert a.cost == pytest.approx(b.cost, rel=1e-12)
    assert a.tour.global_edges().tolist() == b.tour.global_edges().tolist()


def _user_matrices(items, places):
    I = np.vstack([items, [[0, 0]]])
    P = np.vstack([places, [[0, 0]]])
    D = np.linalg.norm(I[:, None] - P[None], axis=-1)
    return D, D.T.copy()


def test_rectangular_matrices_equal_coordinates():
    rng = np.random.default_rng(8)
    items, places = rng.random((3, 2)), rng.random((5, 2))
    load, empty = _user_matrices(items, places)
    assert load.shape == (4, 6) and empty.shape == (6, 4)
    a = solve(Instance(items, places), "exact")
    b = solve(Instance.from_matrices(load, empty), "exact")
    assert a.cost == pytest.approx(b.cost, rel=1e-12) == pytest.approx(brute_force_spares(items, places))


def test_open_never_costs_more_than_closed():
    for seed in range(3):
        closed = generate_tray(8, 2, 5, seed=seed)
        opened = generate_tray(8, 2, 5, seed=seed, closed=False)
        a, b = solve(closed, "auto"), solve(opened, "auto")
        assert a.status == b.status == "optimal"
        assert b.cost <= a.cost + 1e-12


def test_spare_swaps_keep_tours_valid_and_never_cost_more():
    inst = generate_tray(10, 3, 6, seed=1, types=2)
    rng = np.random.default_rng(0)
    cols = np.flatnonzero(np.arange(inst.mp) != inst.n)
    ptypes = np.asarray(inst.placeholder_types)[inst.column_placeholder[cols]]
    for _ in range(5):
        order = rng.permutation(inst.n)
        q_P = [inst.n]
        taken = set()
        for i in order:  # a random compatible slot for each item
            ok = [c for c, t in zip(cols, ptypes) if t == inst.item_types[i] and c not in taken]
            c = int(rng.choice(ok))
            taken.add(c)
            q_P.append(c)
        tour = Tour.from_sequences(np.concatenate([[inst.n], order]), np.array(q_P), inst.mp)
        validate(tour, inst)
        better, moves = spare_swaps(inst, tour)
        validate(better, inst)
        assert better.cost(inst) <= tour.cost(inst) + 1e-12
        assert (moves > 0) == (better.cost(inst) < tour.cost(inst))
        # spare_swaps evaluates in numpy; the jitted form picks the same move.
        from jra_jax.spares import swap_gains, swap_gains_kernel

        A = inst.arc_costs
        args = (A[0], A[inst.kinds - 1], tour.q_I[1:], np.roll(tour.q_I, -1)[1:], tour.q_P[1:],
                tour.spare_columns(inst.mp))
        k, gain = swap_gains(*args)
        k_jax, gain_jax = swap_gains_kernel(*(np.asarray(a) for a in args))
        assert int(k) == int(k_jax) and float(gain) == float(gain_jax)


def test_spare_input_errors(tmp_path):
    with pytest.raises(InputError, match="3 items but 2 placeholders"):
        Instance(np.zeros((3, 2)), np.zeros((2, 2)))
    with pytest.raises(InputError, match="type 'b': 2 items but 1 placeholders; each type needs at least as many"):
        Instance(np.zeros((3, 2)), np.zeros((4, 2)), item_types=["a", "b", "b"], placeholder_types=["a", "a", "a", "b"])
    with pytest.raises(InputError, match=r"empty_costs: expected shape \(5, 3\)"):
        Instance.from_matrices(np.ones((3, 5)), np.ones((3, 3)))
    with pytest.raises(InputError, match="2 items but 1 placeholders"):
        Instance.from_matrices(np.ones((3, 2)), np.ones((2, 3)))
    path = tmp_path / "tray.json"
    path.write_text(json.dumps({"format": "jra-instance", "version": 2, "items": [[0, 0], [1, 1]],
                                "placeholders": [[0, 1]]}))
    with pytest.raises(InputError, match="2 items but 1 placeholders"):
        read_json(path)


def test_spare_rows_in_the_dataset_csv(tmp_path):
    inst = generate_tray(5, 2, 4, seed=3, types=0)
    typed = generate_tray(4, 2, 4, seed=3, types=2)
    for one in (inst, typed):
        path = tmp_path / "tray.csv"
        write_dataset(path, [one])
        back = read_dataset(path)[1000]
        assert back.n == one.n and back.p == one.p
        assert np.array_equal(back.placeholders, one.placeholders)
        assert back.placeholder_types == one.placeholder_types
        assert solve(back, "auto").cost == pytest.approx(solve(one, "auto").cost, rel=1e-12)
    path.write_text("Experiment,Egg_ID,pX,pY,tX,tY,pType,tType\n1000,0,0.1,0.2,0.3,0.4,a,a\n"
                    "1000,1,,,0.5,0.5,a,b\n")
    with pytest.raises(InputError, match="line 3, column pType"):
        read_dataset(path)


def test_cli_solves_a_tray(tmp_path, capsys):
    inst = generate_tray(10, 3, 4, seed=2, types=2)
    path = tmp_path / "tray.json"
    write_json(path, inst)
    out = tmp_path / "result.json"
    assert main(["solve", str(path), "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["status"] == "optimal" and doc["instance"]["p"] == 12
    assert read_json(path).p == 12
    assert main(["bound", str(path)]) == 0
    assert "lower bound" in capsys.readouterr().out


@pytest.mark.parametrize("seed,types", [(1, 0), (2, 2)])
def test_auto_equals_the_whole_instance_mip_on_trays(seed, types):
    """Two independent paths to the optimum: auto (LP, support, LP-PPR, certify) and exact (the whole MIP)."""
    inst = generate_tray(24, 4, 8, seed=seed, types=types)
    a, b = solve(inst, "auto"), solve(inst, "exact")
    assert a.status == b.status == "optimal"
    validate(a.tour, inst)
    assert a.cost == pytest.approx(b.cost, rel=1e-9)
    assert len(a.tour.spare_columns(inst.mp)) == inst.spares


def test_restrict_and_lift_round_trip():
    inst = generate_tray(6, 2, 5, seed=3, types=2)
    from jra_jax.tour import lift

    keep = inst.user_columns[::-1][:8]  # any >= n columns, in any order
    sub = inst.restrict(keep)
    assert sub.n == inst.n and sub.p == 8
    res = solve(sub, "exact")
    tour = lift(res.tour, keep, inst.mp)
    validate(tour, inst)
    assert tour.cost(inst) == pytest.approx(res.cost, rel=1e-12)
    with pytest.raises(InputError, match="at least 6 distinct"):
        inst.restrict(keep[:5])


@pytest.mark.parametrize("parallel", [False, True])
def test_lp_ppr_moves_items_to_empty_slots(parallel):
    """LP-PPR cells make free slots optional; side by side in workers the exchanges transplant onto the tour."""
    from jra_jax.lp_ppr import cell_pool, lp_ppr_pass
    from jra_jax.spares import first_tour

    inst = generate_tray(40, 6, 8, seed=5, types=2)
    start = first_tour(inst)
    bound = subtour_bound(inst, start)
    pool = cell_pool(2) if parallel else None
    try:
        tour, info = lp_ppr_pass(inst, start, bound.reduced_costs(inst), 4, 10, cuts=bound.cuts, pool=pool)
    finally:
        if pool is not None:
            pool.close()
    validate(tour, inst)
    assert info.improved > 0 and tour.cost(inst) < start.cost(inst)
    assert len(tour.spare_columns(inst.mp)) == inst.spares


def test_blossom_rows_keep_the_bound_below_the_optimum():
    """Blossoms with slot use (x(E(H)) + x(F) + Σ s_v <= |H| + (|F| - 1)/2) are valid: never above the optimum."""
    from jra_jax.ppr import ppr
    from jra_jax.spares import first_tour

    rows = 0
    for seed in range(12):
        inst = generate_tray(8 + seed % 6, 3, 5, seed=seed)
        start = first_tour(inst)
        bound = subtour_bound(inst, start)
        best = solve(inst, "exact").cost
        assert bound.value <= best * (1 + 1e-9)
        if len(bound.blossoms[3]):
            rows += len(bound.blossoms[3])
            # The same rows as packings of the whole-instance MIP keep its optimum.
            res = ppr(inst, start, np.arange(inst.m + inst.mp), cuts=bound.cuts, blossoms=bound.blossoms)
            assert res.status == "optimal" and res.tour.cost(inst) == pytest.approx(best, rel=1e-9)
    assert rows > 0  # the family is exercised


def test_every_blossom_row_holds_at_the_optimal_tour():
    """Each blossom with slot use the bound adds, inner odd cuts included, is satisfied by the optimal tour."""
    rows = 0
    for seed in range(10):
        inst = generate_tray(6 + seed % 5, 3, 4, seed=seed)
        best = solve(inst, "exact")
        assert best.status == "optimal"
        m = inst.m
        chosen = np.zeros((m, inst.mp), bool)
        chosen[tuple(best.tour.edges().T)] = True
        used = np.zeros(m + inst.mp, bool)
        used[:m] = True
        used[m + best.tour.q_P] = True
        H_all, F_all, rhs_all, _ = subtour_bound(inst, best.tour).blossoms
        for H, F, rhs in zip(H_all, F_all, rhs_all):
            inside = chosen & H[:m, None] & H[None, m:]
            lhs = inside.sum() + chosen[F[:, 1], F[:, 2]].sum() + (H & ~used).sum()  # s_v = 1 at an empty slot
            assert lhs <= rhs + 1e-9
            rows += 1
    assert rows > 0


def test_odd_cuts_inside_components_raise_the_tray_bound():
    """The Gomory-Hu search inside the fractional components finds blossoms the components miss."""
    inst = generate_tray(10, 3, 4, seed=5)
    best = solve(inst, "exact").cost
    with_inner = subtour_bound(inst).value
    components_only = subtour_bound(inst, odd_cut_rounds=0).value
    assert components_only < with_inner - 1e-4 * best and with_inner <= best * (1 + 1e-9)


def test_seed_cuts_never_force_a_spare_into_the_tour():
    """A cut set whose items sit inside kept paths is, restricted to the cell, optional slots only: dropped.

    Any set with a mandatory node on both sides is a valid row of the cell;
    the cell with such seeds must have the same optimum as without them.
    """
    from jra_jax.ppr import ppr, prepare
    from jra_jax.spares import first_tour

    inst = generate_tray(12, 3, 6, seed=4)
    tour = first_tour(inst)
    m = inst.m
    spare = m + tour.spare_columns(inst.mp)
    free = np.concatenate([spare, m + tour.kind_edges(inst.kinds)[1:4, 2]])
    outside = np.setdiff1d(np.arange(inst.n), prepare(inst, tour, free)[0].node_ids)  # items of kept paths
    assert len(outside)
    cuts = np.zeros((len(spare), m + inst.mp), bool)
    for r, c in enumerate(spare):  # {spare slot c, an item the cell does not hold}
        cuts[r, [c, outside[r % len(outside)]]] = True
    problem, seeds = prepare(inst, tour, free, cuts=cuts)
    assert problem.mandatory is not None
    assert all(problem.mandatory[S].any() and problem.mandatory[np.setdiff1d(np.arange(problem.n_nodes), S)].any()
               for S in seeds)
    plain, seeded = ppr(inst, tour, free), ppr(inst, tour, free, cuts=cuts)
    assert plain.status == seeded.status == "optimal"
    assert seeded.tour.cost(inst) == pytest.approx(plain.tour.cost(inst), rel=1e-12)


def test_whole_instance_passes_only_when_certification_does_not_fit(monkeypatch):
    """After the support stage, auto certifies at once when it can; LP-PPR on the whole instance otherwise."""
    import jra_jax.solve as solve_module
    from jra_jax.stop import MaxRuntime

    monkeypatch.setattr(solve_module, "EXACT_BELOW_ITEMS", 10)  # the LP-PPR route of n >= 150, on n=24
    inst = generate_tray(24, 4, 8, seed=7)  # the support keeps spares: its own LP-PPR passes run
    res = solve(inst, "auto")
    names = [st.name for st in res.stages]
    assert "support" in res.stats and any(name.startswith("support: LP-PPR") for name in names)
    assert not any(name.startswith("LP-PPR") for name in names) and "certify" in names
    assert res.status == "optimal" and res.cost == pytest.approx(solve(inst, "exact").cost, rel=1e-9)
    monkeypatch.setattr(solve_module, "CERTIFY_SECONDS_PER_PAIR", 1e6)  # certification never fits
    res = solve(inst, "auto", stop=MaxRuntime(30))
    validate(res.tour, inst)
    assert any(st.name.startswith("LP-PPR") for st in res.stages) and "certify" not in [st.name for st in res.stages]


def _tray_tours(inst):
    """(cost, used columns) of every tour of a tiny instance with spare placeholders."""
    n = inst.n
    out = []
    for order in itertools.permutations(range(n)):
        for slots in itertools.permutations(inst.user_columns, n):
            tour = Tour(q_I=np.array((n, *order)), q_P=np.array((n, *slots)))
            out.append((tour.cost(inst), frozenset(int(v) for v in slots)))
    return out


def test_required_places_are_used_by_every_cheaper_tour():
    # Reduced-cost fixing of the slacks: a column required against U is used
    # by every tour cheaper than U, for every U (each tour's cost in turn).
    found = 0
    for seed in range(6):
        rng = np.random.default_rng(100 + seed)
        n, p = (3, 5) if seed % 2 else (3, 6)
        inst = Instance(rng.random((n, 2)), rng.random((p, 2)))
        tours = _tray_tours(inst)
        b = subtour_bound(inst)
        assert b.spare_rc is not None and len(b.spare_rc) == len(inst.user_columns)
        for upper in sorted({c for c, _ in tours}):
            required = set(int(v) for v in b.required_places(inst, upper))
            found += len(required)
            assert all(required <= used for c, used in tours if c < upper * (1 - 1e-9))
    assert found > 0


def test_certification_with_required_places_keeps_the_optimum():
    # The certify route makes required slots mandatory in its MIP: the same
    # optimum as the whole-instance MIP with every slot optional.
    res = certified_like_exact(generate_tray(40, 6, 8, seed=3))
    assert res.stats["required_places"] > 0


def test_slot_first_branching_keeps_the_optimum(monkeypatch):
    # The slacks' branching priority (on from 300 nodes) only changes SCIP's
    # search order: with it on every problem, the tiny trays still match the brute force.
    import jra_jax.exact.lazy as lazy

    monkeypatch.setattr(lazy, "SLACK_PRIORITY_FROM_NODES", 0)
    for items, places, kw in CASES[:6]:
        inst = Instance(items, places, **kw)
        best = brute_force_spares(items, places, kw.get("item_types"), kw.get("placeholder_types"), kw["closed"])
        res = solve(inst, "exact")
        validate(res.tour, inst)
        assert res.status == "optimal" and res.cost == pytest.approx(best, rel=1e-9, abs=1e-12)
    res = solve(generate_tray(40, 6, 8, seed=4), "auto")
    assert res.status == "optimal"


def test_a_tray_whose_items_sit_in_its_slots_runs_lp_ppr_before_certification_and_is_proven():
    """Items in the slots of a 5 x 6 tray: the support stage's tour is far above the bound, so LP-PPR runs first."""
    rng = np.random.default_rng(3)
    xs, ys = np.meshgrid(np.arange(6) / 6, np.arange(5) / 5)
    P = np.c_[xs.ravel(), ys.ravel()]
    inst = Instance(P[rng.choice(len(P), 24, replace=False)].copy(), P)
    res = solve(inst)
    validate(res.tour, inst)
    assert any("LP-PPR" in s.name for s in res.stages)
    exact = solve(inst, "exact")
    assert res.status == exact.status == "optimal"
    assert res.cost == pytest.approx(exact.cost, rel=1e-9)
