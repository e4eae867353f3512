"""Comb inequalities (jra_jax.combs): well formed, valid for every tour, and a bound that stays below the optimum."""

from pathlib import Path

import numpy as np
import pytest

from jra_jax import generate
from jra_jax.bounds import subtour_bound
from jra_jax.combs import Comb, separate
from jra_jax.io import check_optimum, read_dataset, read_optimal
from jra_jax.solve import solve
from jra_jax.tour import Tour


def tour_point(instance, tour: Tour):
    """The tour as an LP point: (a, b) node pairs in the LP numbering (items, then m + column), all at 1."""
    ke = tour.kind_edges(instance.kinds)
    return ke[:, 1], ke[:, 2] + instance.m, np.ones(len(ke))


def bound_combs(bound) -> list[Comb]:
    sets, row, _, _ = bound.combs
    return [Comb(sets[row == r][0], tuple(sets[row == r][1:])) for r in range(int(row.max()) + 1)]


def check_well_formed(comb: Comb, N: int) -> None:
    t = len(comb.teeth)
    assert t >= 3 and t % 2 == 1
    assert comb.handle.shape == (N,) and 0 < comb.handle.sum() < N
    for j, T in enumerate(comb.teeth):
        assert (T & comb.handle).any() and (T & ~comb.handle).any()
        for U in comb.teeth[:j]:
            assert not (T & U).any()


@pytest.fixture(scope="module")
def n300():
    d = Path(__file__).parent / "data"
    inst = read_dataset(d / "n300_data.csv")[1000]
    known = read_optimal(d / "n300_optimal.csv")[1000]
    return inst, check_optimum(inst, known), known.cost


def test_combs_cut_the_lp_and_hold_for_the_optimal_tour(n300):
    inst, opt_tour, opt = n300
    plain = subtour_bound(inst, opt_tour, comb_rounds=0, path_rounds=0)
    strong = subtour_bound(inst, opt_tour, path_rounds=0)
    assert strong.stats["combs"] > 0
    assert plain.value < strong.value <= opt * (1 + 1e-9)
    a, b, z = tour_point(inst, opt_tour)
    for comb in bound_combs(strong):
        check_well_formed(comb, inst.m + inst.mp)
        assert comb.violation(a, b, z) <= 1e-9  # the optimal tour satisfies every row
        lhs = (comb.inside(a, b) * z).sum()
        assert lhs <= comb.rhs + 1e-9


def test_separated_combs_hold_for_random_tours():
    # A comb is valid for every tour, not just good ones: random tours of the
    # same instance satisfy every row separated from its LP point.
    inst = generate(120, 7)
    bound = subtour_bound(inst, solve(inst, "merge").tour)
    combs = bound_combs(bound) if bound.combs is not None else []
    assert combs, "expected combs on this instance"
    rng = np.random.default_rng(0)
    for _ in range(200):
        q_I = np.concatenate([[inst.n], rng.permutation(inst.n)])
        q_P = np.concatenate([[inst.n], rng.permutation(inst.n)])
        a, b, z = tour_point(inst, Tour.from_sequences(q_I, q_P))
        for comb in combs:
            assert comb.violation(a, b, z) <= 1e-9


def test_separate_finds_the_textbook_comb():
    # Three tight teeth {u_j, v_j} hanging off a handle of three nodes joined at
    # one half: the classical fractional point with x(δ(H)) = 3 < t + 1.
    # Nodes: handle 0, 1, 2 (a triangle at ½), tips 3, 4, 5 (another triangle
    # at ½), spokes 0-3, 1-4, 2-5 at 1.
    a = np.array([0, 1, 2, 3, 4, 5, 0, 1, 2])
    b = np.array([1, 2, 0, 4, 5, 3, 3, 4, 5])
    z = np.array([.5, .5, .5, .5, .5, .5, 1., 1., 1.])
    found = separate(6, a, b, z)
    assert found
    best = found[0]
    check_well_formed(best, 6)
    assert best.violation(a, b, z) == pytest.approx(1.0)


def test_no_combs_with_spare_placeholders():
    from jra_jax.instance import generate_tray

    inst = generate_tray(20, 4, 6, seed=1)
    bound = subtour_bound(inst, solve(inst, "merge").tour)
    assert bound.stats["combs"] == 0 and bound.combs is None


def test_auto_with_combs_proves_the_known_optima(data_dir):
    data = read_dataset(data_dir / "n100_data.csv")
    optima = read_optimal(data_dir / "n100_optimal.csv")
    for e, known in optima.items():
        res = solve(data[e], route="certify", comb_rounds=20)
        assert res.status == "optimal"
        assert res.cost == pytest.approx(known.cost, rel=1e-4)


def test_separation_stops_at_its_deadline():
    import time

    a = np.array([0, 1, 2, 3, 4, 5, 0, 1, 2])
    b = np.array([1, 2, 0, 4, 5, 3, 3, 4, 5])
    z = np.array([.5, .5, .5, .5, .5, .5, 1., 1., 1.])
    assert separate(6, a, b, z, deadline=time.perf_counter() - 1.0) == []
    assert separate(6, a, b, z, deadline=time.perf_counter() + 60.0)


def test_bound_with_combs_keeps_its_time_limit():
    import time

    inst = generate(400, 3)
    tour = solve(inst, "merge").tour
    t = time.perf_counter()
    b = subtour_bound(inst, tour, time_limit=0.5, comb_rounds=20)
    assert time.perf_counter() - t < 0.5 + 0.5  # one LP solve may finish after the limit
    assert b.value <= tour.cost(inst)


def test_auto_skips_combs_when_the_time_left_is_short(monkeypatch):
    import jra_jax.solve as S
    from jra_jax.stop import MaxRuntime

    monkeypatch.setattr(S, "COMBS_FROM_ITEMS", 50)
    inst = generate(60, 11)
    unlimited = solve(inst, route="certify")
    assert unlimited.stats["comb_rounds"] == S.COMB_ROUNDS
    short = solve(inst, route="certify", stop=MaxRuntime(0.06 * 60 / 2))
    assert short.stats["comb_rounds"] == 0 and short.stats["bound_combs"] == 0
    assert solve(inst, route="certify", comb_rounds=3).stats["comb_rounds"] == 3
