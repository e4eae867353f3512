"""Costs far from 1: solved on an exactly scaled copy, reported in the user's units."""

import numpy as np
import pytest

from conftest import brute_force_general, brute_force_optimum
from jra_jax import Instance, InputError, generate
from jra_jax.io import read_dataset
from jra_jax.solve import solve
from jra_jax.tour import validate


def _times(inst, s, **kw):
    return Instance(inst.items * s, inst.placeholders * s, inst.start * s, inst.goal * s, **kw)


def test_scaled_multiplies_every_cost_exactly_by_a_power_of_two():
    g = generate(12, 3, types=3)
    h = g.scaled(2.0 ** -17)
    assert np.array_equal(h.arc_costs, g.arc_costs * 2.0 ** -17)
    assert h.item_types == g.item_types and h.is_directed == g.is_directed
    load = np.array([[1.0, np.inf, 2.0], [3.0, 4.0, np.inf], [5.0, 6.0, 0.5]])
    m = Instance.from_matrices(load, load.T.copy()).scaled(8.0)
    assert np.array_equal(m.load_costs, load * 8.0)  # forbidden stays forbidden
    with pytest.raises(InputError, match="positive"):
        g.scaled(0.0)


def test_normalising_factor_leaves_unit_scale_alone(data_dir):
    inst = read_dataset(data_dir / "n10_data.csv")[1000]
    assert inst.normalising_factor() == 1.0
    big = _times(inst, 1e5)
    f = big.normalising_factor()
    assert f == 2.0 ** round(np.log2(f)) and 0.5 <= big.cost_scale() * f <= 2.0
    tiny = _times(inst, 1e-5)
    assert tiny.normalising_factor() > 1.0
    same = Instance(np.zeros((3, 2)), np.zeros((3, 2)))
    assert same.normalising_factor() == 1.0  # every cost 0: nothing to scale


@pytest.mark.parametrize("scale", [1e5, 1e-5, 3.7e6])
def test_far_scales_reach_the_brute_force_optimum_in_user_units(scale):
    base = generate(4, 7)
    inst = _times(base, scale)
    best, _ = brute_force_optimum(inst)
    for method, kw in (("exact", {}), ("auto", {}), ("auto", {"route": "certify"}), ("merge", {})):
        res = solve(inst, method, **kw)
        validate(res.tour, inst)
        assert res.instance is inst
        assert res.cost == pytest.approx(res.tour.cost(inst), rel=1e-15)
        assert res.stats["cost_factor"] == inst.normalising_factor()
        if method != "merge":
            assert res.status == "optimal"
            assert res.cost == pytest.approx(best, rel=1e-9)
            assert res.lower_bound <= res.cost * (1 + 1e-9)
            assert res.lower_bound == pytest.approx(best, rel=1e-6)
        assert all(st.cost >= best * (1 - 1e-9) for st in res.stages)


def test_far_scaled_matrices_and_open_tours():
    rng = np.random.default_rng(4)
    n = 4
    load, empty = rng.random((n + 1, n + 1)) * 1e7, rng.random((n + 1, n + 1)) * 1e7
    load[0, 1] = np.inf
    best, _ = brute_force_general(load, empty)
    res = solve(Instance.from_matrices(load, empty), "auto")
    assert res.status == "optimal" and res.cost == pytest.approx(best, rel=1e-9)
    base = generate(4, 2)
    closed, opened = _times(base, 1e6), _times(base, 1e6, closed=False)
    assert solve(opened, "auto").cost <= solve(closed, "auto").cost * (1 + 1e-12)


def test_a_far_scale_gives_the_unit_scale_tour():
    """Scaling by a power of two is exact: the same tour, its cost times the scale."""
    base = generate(30, 11)
    ref = solve(base, "auto")
    big = solve(base.scaled(2.0 ** 20), "auto")
    assert big.status == ref.status == "optimal"
    assert big.cost == pytest.approx(ref.cost * 2.0 ** 20, rel=1e-12)


@pytest.mark.parametrize("near", [0, 5])
def test_two_opt_called_directly_on_far_costs_ends_like_the_unit_scale(near):
    """The 2-opt's improving test is relative: at 2^17 times the costs it makes the unit square's moves."""
    from jra_jax.merge import initial_tour
    from jra_jax.moves import two_opt_tour

    base = generate(60, 5)
    start = initial_tour(base).tour
    ref, k_ref = two_opt_tour(base, start, near=near)
    big = base.scaled(2.0 ** 17)
    got, k = two_opt_tour(big, start, near=near, max_moves=10 * max(k_ref, 1))
    assert k == k_ref and got.cost(big) == pytest.approx(ref.cost(base) * 2.0 ** 17, rel=1e-12)
