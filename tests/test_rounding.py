"""LP rounding (jra_jax.rounding): a tour from the bound's LP point."""

import numpy as np
import pytest

from jra_jax import generate
from jra_jax.bounds import subtour_bound
from jra_jax.instance import generate_tray
from jra_jax.rounding import lp_rounding
from jra_jax.solve import solve
from jra_jax.stop import MaxRuntime
from jra_jax.tour import validate


def _pairs(tour):
    return {tuple(r) for r in tour.edges().tolist()}


def test_an_integral_lp_point_comes_back_as_its_own_tour():
    inst = generate(40, 2)
    tour = solve(inst, "merge").tour
    out = lp_rounding(inst, tour.kind_edges(1), np.ones(2 * inst.m))
    assert out is not None and _pairs(out) == _pairs(tour)


@pytest.mark.parametrize("n, seed", [(5, 1), (20, 3), (60, 4), (120, 5)])
def test_the_rounded_tour_is_valid_and_above_the_bound(n, seed):
    inst = generate(n, seed)
    b = subtour_bound(inst, solve(inst, "merge").tour)
    out = lp_rounding(inst, b.support, b.support_x)
    assert out is not None
    validate(out, inst)
    assert out.cost(inst) >= b.value - 1e-9


def test_any_fractional_point_gives_a_valid_tour():
    rng = np.random.default_rng(0)
    inst = generate(30, 7)
    m = inst.m
    for _ in range(20):
        q = int(rng.integers(1, 4 * m))
        support = np.stack([np.zeros(q, np.int64), rng.integers(0, m, q), rng.integers(0, m, q)], 1)
        support = np.unique(support, axis=0)
        out = lp_rounding(inst, support, rng.random(len(support)))
        assert out is not None
        validate(out, inst)


def test_too_many_free_slots_give_none(monkeypatch):
    import jra_jax.rounding as rounding

    inst = generate(30, 7)
    support = np.array([[0, inst.n, inst.n]])  # the fixed pair alone: every other node has two free slots
    assert lp_rounding(inst, support, np.ones(1)) is not None
    monkeypatch.setattr(rounding, "ASSIGN_UP_TO_SLOTS", 2 * inst.m - 3)
    assert lp_rounding(inst, support, np.ones(1)) is None


@pytest.mark.parametrize("n", [3, 8, 25])
def test_from_the_fixed_pair_alone_it_is_the_merge_of_an_assignment(n):
    # With nothing from the LP but the fixed pair, the joins are the paper's
    # two-way assignment and cycle merging in all but the order of ties.
    inst = generate(n, 11)
    out = lp_rounding(inst, np.array([[0, n, n]]), np.ones(1))
    assert out is not None
    validate(out, inst)
    assert out.cost(inst) <= 1.2 * solve(inst, "merge", two_opt=False).cost


def test_two_kinds_and_spare_placeholders_are_left_alone():
    typed = generate(20, 1, types=3)
    tray = generate_tray(10, 3, 4, seed=1)
    for inst in (typed, tray):
        assert inst.kinds == 2 or inst.spares
        tour = solve(inst, "merge").tour
        assert lp_rounding(inst, tour.kind_edges(inst.kinds), np.ones(2 * inst.m)) is None


def test_a_rounded_tour_that_meets_the_bound_ends_the_solve_proven():
    inst = generate(61, 3)  # its LP point rounds to the optimum
    res = solve(inst, route="certify", stop=MaxRuntime(5.0))
    validate(res.tour, inst)
    assert res.status == "optimal" and res.stages[-1].name == "LP rounding"
    assert res.lower_bound <= res.cost + 1e-9
    assert res.cost == pytest.approx(solve(inst, "exact").cost, rel=1e-9)


def test_the_settled_cell_frees_what_either_tour_leaves_unsettled():
    from jra_jax.lp_ppr import unsettled_nodes
    from jra_jax.solve import _unsettled

    inst = generate(120, 4)
    heuristic = solve(inst, "merge").tour
    b = subtour_bound(inst, heuristic)
    rounded = lp_rounding(inst, b.support, b.support_x)
    own = unsettled_nodes(inst, rounded, b.support, b.support_x)
    other = unsettled_nodes(inst, heuristic, b.support, b.support_x)
    assert len(own) < len(other)  # the rounded tour agrees with the LP on more nodes
    both = _unsettled(inst, rounded, b, also=heuristic)
    assert both is not None and set(both) == set(own) | set(other)
    assert set(_unsettled(inst, rounded, b)) == set(own)
