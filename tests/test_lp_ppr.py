import sys

import numpy as np
import pytest

from jra_jax import generate, kopt, validate
from jra_jax.bounds import subtour_bound
from jra_jax.errors import InputError
from jra_jax.instance import with_carry_factor
from jra_jax.lp_ppr import grid, grid_cells, grid_side, lp_ppr_pass, never_settled, priced_neighbours, transplant
from jra_jax.merge import initial_tour
from jra_jax.options import SETTLED_FIRST_K, SETTLED_FIRST_SECONDS_PER_ITEM
from jra_jax.options import parse_schedule as _schedule
from jra_jax.solve import (GRID_OFFSETS, ONE_SHIFT_SECONDS_PER_ITEM, POLISH_K, SHIFTED_GRID, SHORT_BOUND_SHARE,
                           WHOLE_LAST_PASS_SECONDS_PER_ITEM, _fresh_shifts, _settles, solve)
from jra_jax.stop import StoppingCriterion

from conftest import brute_force_optimum


@pytest.mark.parametrize("per_cell", [5, 20, 1000])
def test_grid_cells_partition_every_node(per_cell):
    inst = generate(60, 2)
    for shift in (0.0, 0.5):
        cells = grid_cells(inst, per_cell, shift)
        nodes = np.concatenate(cells)
        assert np.array_equal(np.sort(nodes), np.arange(2 * inst.m))
    g = max(1, int(np.ceil(np.sqrt(inst.n / per_cell))))
    assert len(grid_cells(inst, per_cell)) <= g * g


def test_priced_neighbours_takes_k_lowest_from_both_sides():
    rng = np.random.default_rng(3)
    rc = rng.random((9, 9))
    keep = priced_neighbours(rc, 2)[0]
    for i in range(9):
        assert keep[i, np.argsort(rc[i])[:2]].all()
        assert keep[np.argsort(rc[:, i])[:2], i].all()
    assert keep.sum() <= 2 * 2 * 9
    assert priced_neighbours(rc, 9).all()
    with pytest.raises(InputError):
        priced_neighbours(rc, 0)


def test_lp_ppr_never_worse_and_valid():
    for seed in range(3):
        inst = generate(80, 40 + seed)
        tour = initial_tour(inst).tour
        b = subtour_bound(inst, tour)
        new, info = lp_ppr_pass(inst, tour, b.reduced_costs(inst), k=3, per_cell=20, cuts=b.cuts)
        validate(new, inst)
        assert new.cost(inst) <= tour.cost(inst) + 1e-12
        assert info.regions > 0 and info.cost == pytest.approx(new.cost(inst))


def test_lp_ppr_other_grid_offsets_partition_and_never_worse():
    inst = generate(80, 77)
    for shift in (0.25, 0.75):
        nodes = np.concatenate(grid_cells(inst, 20, shift))
        assert np.array_equal(np.sort(nodes), np.arange(2 * inst.m))
    tour = initial_tour(inst).tour
    b = subtour_bound(inst, tour)
    new, info = lp_ppr_pass(inst, tour, b.reduced_costs(inst), k=3, per_cell=20, cuts=b.cuts, shifts=(0.25,))
    validate(new, inst)
    assert new.cost(inst) <= tour.cost(inst) + 1e-12
    assert info.regions == len([c for c in grid_cells(inst, 20, 0.25) if c.size >= 4])


@pytest.mark.parametrize("shift", [0.0, 0.5])
def test_grid_cells_partition_the_nodes_and_same_colours_never_share_a_side(shift):
    inst = generate(200, 5)
    cells, where = grid(inst, 20, shift)
    assert len(cells) == len(where) and len({tuple(w) for w in where}) == len(where)
    every = np.concatenate(cells)
    assert np.array_equal(np.sort(every), np.arange(2 * inst.m))  # each node in exactly one cell
    points = np.concatenate([inst.item_xy, inst.place_xy])
    g = int(np.ceil(np.sqrt(inst.n / 20)))
    size = (points.max(0) - points.min(0)) / g
    for free in cells:  # a cell's points fit in one cell of the grid
        assert (np.ptp(points[free], axis=0) <= size + 1e-12).all()
    colour = where.sum(1) % 2
    lo = np.array([points[f].min(0) for f in cells])
    hi = np.array([points[f].max(0) for f in cells])
    for a in range(len(cells)):
        for b in range(a + 1, len(cells)):
            if colour[a] != colour[b]:
                continue
            # Cells of one colour are solved side by side: geometrically they
            # are diagonal neighbours (apart on both axes) or a whole cell apart.
            gap = np.maximum(lo[b] - hi[a], lo[a] - hi[b])
            assert (gap >= -1e-12).all() or (gap >= size - 1e-12).any()


def test_transplant_applies_an_exchange_or_refuses():
    from jra_jax.moves import two_opt_tour

    inst = generate(30, 8)
    base = initial_tour(inst).tour
    changed = two_opt_tour(inst, base, 1)[0]
    assert changed.cost(inst) < base.cost(inst)
    # Onto the tour it came from, the exchange gives the changed tour back.
    same = transplant(base, changed, base)
    assert np.array_equal(np.sort(same.edges(), 0), np.sort(changed.edges(), 0))
    # An exchange whose removed edges are already gone does not fit.
    assert transplant(base, changed, changed) is None


@pytest.mark.parametrize("pool_kind", ["threads", "processes"])
def test_parallel_lp_ppr_is_valid_and_never_worse(pool_kind):
    from concurrent.futures import ThreadPoolExecutor

    from jra_jax.workers import spawn_pool

    inst = generate(120, 61)
    tour = initial_tour(inst).tour
    b = subtour_bound(inst, tour)
    rc = b.reduced_costs(inst)
    serial, _ = lp_ppr_pass(inst, tour, rc, k=3, per_cell=15, cuts=b.cuts)
    pool = ThreadPoolExecutor(2) if pool_kind == "threads" else spawn_pool(2)
    with pool:
        new, info = lp_ppr_pass(inst, tour, rc, k=3, per_cell=15, cuts=b.cuts, pool=pool)
    validate(new, inst)
    assert new.cost(inst) <= tour.cost(inst) + 1e-12
    assert info.regions == len([c for s in (0.0, 0.5) for c in grid_cells(inst, 15, s) if c.size >= 4])
    # Not the same moves in general, but the same kind of improvement.
    assert new.cost(inst) < tour.cost(inst) and serial.cost(inst) < tour.cost(inst)


def test_auto_rejects_bad_workers():
    with pytest.raises(InputError, match="workers"):
        solve(generate(160, 1), "auto", workers=0)
    with pytest.raises(InputError, match="parallel: 'fibres' is not one of threads, processes"):
        solve(generate(160, 1), "auto", workers=2, parallel="fibres")


def test_auto_with_cell_threads_certifies_like_one_worker():
    inst = generate(160, 7)
    one = solve(inst, "auto", lp_ppr="3@40,4@160")
    two = solve(inst, "auto", lp_ppr="3@40,4@160", workers=2)  # threads: the default kind
    validate(two.tour, inst)
    assert one.status == two.status == "optimal"
    assert two.cost == pytest.approx(one.cost, rel=1e-9)


def test_thread_cells_lose_a_failing_cell_not_the_pass(monkeypatch):
    import jra_jax.lp_ppr as lp

    inst = generate(120, 61)
    tour = initial_tour(inst).tour
    b = subtour_bound(inst, tour)
    real, calls = lp._solve_cell, []

    def every_third_fails(*job):
        calls.append(1)
        if len(calls) % 3 == 0:
            raise RuntimeError("a native solver failed")
        return real(*job)

    monkeypatch.setattr(lp, "_solve_cell", every_third_fails)
    pool = lp.cell_pool(2, "threads")
    try:
        new, info = lp_ppr_pass(inst, tour, b.reduced_costs(inst), k=3, per_cell=15, cuts=b.cuts, pool=pool)
    finally:
        pool.close()
    validate(new, inst)
    assert info.failed >= 1 and info.regions >= 1
    assert new.cost(inst) <= tour.cost(inst) + 1e-12
    with pytest.raises(InputError, match="kind"):
        lp.cell_pool(2, "fibres")


def test_cells_finished_before_the_stop_are_kept(monkeypatch):
    # A limit that has come while the cells ran must not throw away the ones
    # that finished (a 10 s n=1000 solve lost its whole first pass that way).
    from concurrent.futures import Executor, Future

    import jra_jax.lp_ppr as lp

    class AtOnce(Executor):
        def submit(self, fn, *args):
            fut = Future()
            fut.set_result(fn(*args))
            return fut

    monkeypatch.setattr(lp, "solve_cell_job", lambda job: job[1] * 10)
    out = lp._run_cells(AtOnce(), [("job", i) for i in range(3)], stop=lambda: True)
    assert out == [0, 10, 20]


@pytest.mark.parametrize("n", [3, 4, 5])
def test_lp_ppr_with_every_pair_in_one_cell_is_exact(n):
    # One cell holding every node and k = m allows every pair: PPR on the whole instance.
    inst = generate(n, 120 + n)
    best, _ = brute_force_optimum(inst)
    tour = initial_tour(inst).tour
    b = subtour_bound(inst, tour)
    new, _ = lp_ppr_pass(inst, tour, b.reduced_costs(inst), k=inst.m, per_cell=10 * n)
    assert new.cost(inst) == pytest.approx(best, abs=1e-9)


def test_schedule_parsing():
    assert _schedule("4@250,6@600") == ((4, 250), (6, 600))
    assert _schedule(((4, 250),)) == ((4, 250),)
    assert _schedule("none") == () and _schedule(None) == ()
    for bad in ("4x250", "0@10", "a@b"):
        with pytest.raises(InputError, match="lp_ppr"):
            _schedule(bad)


def test_auto_with_lp_ppr_certifies_small_instance():
    inst = generate(160, 7)
    res = solve(inst, "auto", lp_ppr="3@40,4@160")
    assert res.status == "optimal"
    assert any(st.name.startswith("LP-PPR") for st in res.stages)
    ref = solve(inst, "exact")
    assert res.cost == pytest.approx(ref.cost, rel=1e-9)


def test_parallel_lp_ppr_on_a_resilient_pool_and_a_lost_cell():
    from jra_jax.lp_ppr import cell_pool, solve_cell_job
    from jra_jax.workers import WorkerDied

    inst = generate(120, 61)
    tour = initial_tour(inst).tour
    b = subtour_bound(inst, tour)
    rc = b.reduced_costs(inst)
    pool = cell_pool(2)
    try:
        new, info = lp_ppr_pass(inst, tour, rc, k=3, per_cell=15, cuts=b.cuts, pool=pool)
        again, _ = lp_ppr_pass(inst, new, rc, k=3, per_cell=15, cuts=b.cuts, pool=pool)  # workers reused
        assert len(pool.procs) <= 2
    finally:
        pool.close()
    validate(new, inst)
    assert again.cost(inst) <= new.cost(inst) < tour.cost(inst) and info.failed == 0
    # A job that raises in its worker comes back as the exception: the cell is lost, not the pass.
    assert isinstance(solve_cell_job(("not a problem",) + (None,) * 5), Exception)
    assert WorkerDied("x").why == "x"


def test_default_workers_follow_the_cores(monkeypatch):
    import os

    from jra_jax.options import AutoOptions, default_workers

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0}, raising=False)
    assert default_workers() == 1 and AutoOptions().workers == 1
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(8)), raising=False)
    assert default_workers() == 2 and AutoOptions().workers == 2
    assert AutoOptions(workers=3).workers == 3


def test_cell_share_caps_cells_of_a_grid_but_not_a_lone_cell(monkeypatch):
    import jra_jax.lp_ppr as lp
    from jra_jax.stop import MaxRuntime

    inst = generate(120, 61)
    tour = initial_tour(inst).tour
    b = subtour_bound(inst, tour)
    seen = []

    def record(instance, tour, regions, tally, *, region_time_limit=None, **kw):
        seen.append((len(regions), region_time_limit))
        return tour

    monkeypatch.setattr(lp, "reconnect_regions", record)
    rc = b.reduced_costs(inst)
    lp_ppr_pass(inst, tour, rc, k=3, per_cell=15, stop=MaxRuntime(60), cell_share=0.1, shifts=(0.0,))
    lp_ppr_pass(inst, tour, rc, k=3, per_cell=1000, stop=MaxRuntime(60), cell_share=0.1, shifts=(0.0,))
    lp_ppr_pass(inst, tour, rc, k=3, per_cell=15, cell_share=0.1, shifts=(0.0,))  # no limit: no cap
    (many, capped), (one, lone), (_, unlimited) = seen
    assert many > 1 and 5.0 < capped <= 6.0
    assert one == 1 and lone == 30.0 and unlimited == 30.0


@pytest.mark.parametrize("carry", [1.0, 1.5])
def test_the_bounds_lp_point_meets_every_degree_row(carry):
    # support/support_x is the last LP's point: each node has degree 2 (one
    # carry and one empty arc per node when the costs are directed).
    from jra_jax.instance import with_carry_factor

    inst = generate(25, 4)
    if carry != 1.0:
        inst = with_carry_factor(inst, carry)
    b = subtour_bound(inst, solve(inst, "merge").tour, comb_rounds=0)
    m, K = inst.m, inst.kinds
    deg = np.zeros((K, 2 * m))
    np.add.at(deg, (b.support[:, 0], b.support[:, 1]), b.support_x)
    np.add.at(deg, (b.support[:, 0], b.support[:, 2] + m), b.support_x)
    np.testing.assert_allclose(deg, 2.0 / K, atol=1e-7)
    assert (b.support_x > 0).all()


def test_unsettled_nodes_are_those_with_fewer_than_two_tour_edges_at_one():
    from jra_jax.lp_ppr import unsettled_nodes

    inst = generate(15, 2)
    tour = solve(inst, "merge").tour
    e = tour.kind_edges(1)
    assert len(unsettled_nodes(inst, tour, e, np.ones(len(e)))) == 0
    assert len(unsettled_nodes(inst, tour, e, np.full(len(e), 0.5))) == 2 * inst.m
    # Drop one edge from the support: its two ends are no longer settled.
    out = unsettled_nodes(inst, tour, e[1:], np.ones(len(e) - 1))
    np.testing.assert_array_equal(out, np.sort([e[0, 1], e[0, 2] + inst.m]))


def test_settled_cells_follow_the_first_pass_when_asked_and_never_worsen_the_tour():
    inst = generate(60, 3)
    on = solve(inst, "auto", route="certify", lp_ppr="4@15,4@60", settled=True)
    names = [st.name for st in on.stages]
    validate(on.tour, inst)
    assert on.status == "optimal"
    first = names.index("LP-PPR 1")
    if names[first + 1:first + 2] == ["LP-settled k=3"]:
        costs = [st.cost for st in on.stages[first:]]
        assert all(b <= a + 1e-9 for a, b in zip(costs, costs[1:]))
    else:  # the first pass proved the tour: nothing left to settle
        assert on.stages[first].cost <= on.lower_bound + 1e-9
    off = solve(inst, "auto", route="certify", lp_ppr="4@15,4@60")  # no limit: not by default
    assert not any(st.name.startswith("LP-settled") for st in off.stages)
    assert off.cost == pytest.approx(on.cost, abs=1e-9)


class _Left(StoppingCriterion):
    """Never fires, and always reports ``seconds`` left: the time rules see a short limit, the stages all run."""

    def __init__(self, seconds: float):
        self.seconds = seconds

    def remaining(self) -> float:
        return self.seconds

    def __call__(self) -> bool:
        return False


def test_a_short_limit_below_the_settled_size_puts_one_settled_cell_before_the_grid(monkeypatch):
    # The bound runs to the end: cut by its clock (SHORT_BOUND_SHARE) on a slow
    # machine, its LP point, and so the unsettled nodes, would depend on the machine.
    monkeypatch.setattr(sys.modules["jra_jax.solve"], "SHORT_BOUND_SHARE", None)
    inst = generate(120, 4)  # 81 of 242 nodes unsettled after the 2-opt (seed 3: over SETTLED_MAX_SHARE)
    short = SETTLED_FIRST_SECONDS_PER_ITEM * inst.n * 0.9
    on = solve(inst, "auto", stop=_Left(short), route="certify")
    names = [st.name for st in on.stages]
    validate(on.tour, inst)
    after = [name for name in names[names.index("bound") + 1:] if name != "LP rounding"]
    assert after[0] == f"LP-settled k={SETTLED_FIRST_K}"
    assert sum(name.startswith("LP-settled") for name in names) == 1  # none after the first pass below 150 items
    costs = [st.cost for st in on.stages[names.index("bound"):]]
    assert all(b <= a + 1e-9 for a, b in zip(costs, costs[1:]))
    longer = solve(inst, "auto", stop=_Left(short / 0.8), route="certify")
    assert not any(st.name.startswith("LP-settled") for st in longer.stages)
    never = solve(inst, "auto", stop=_Left(short), route="certify", settled=False)
    assert not any(st.name.startswith("LP-settled") for st in never.stages)


def test_the_bound_gets_a_share_of_a_limit_that_calls_for_the_settled_cell_first(monkeypatch):
    # Where the settled cell will come first, the bound's LP may use only
    # SHORT_BOUND_SHARE of the time left; with more time, with the settled
    # option given, or in the paper method (no settled cell), all of it.
    import jra_jax.bounds as bounds_module

    seen = []
    real = bounds_module.subtour_bound

    def spy(*args, **kwargs):
        seen.append(kwargs["time_limit"])
        return real(*args, **kwargs)

    monkeypatch.setattr(bounds_module, "subtour_bound", spy)
    inst = generate(120, 4)
    short = SETTLED_FIRST_SECONDS_PER_ITEM * inst.n * 0.9
    for method, left, options, share in [("auto", short, {"route": "certify"}, SHORT_BOUND_SHARE),
                                         ("auto", short / 0.8, {"route": "certify"}, 1.0),
                                         ("auto", short, {"route": "certify", "settled": False}, 1.0),
                                         ("paper", short, {}, 1.0)]:  # Large-α's LP candidates: no settled cell
        seen.clear()
        res = solve(inst, method, stop=_Left(left), **options)
        validate(res.tour, inst)
        assert seen[0] == pytest.approx(share * left)
        assert res.lower_bound <= res.cost + 1e-9


def test_with_little_time_left_the_whole_instance_pass_is_a_shifted_grid_instead():
    inst = generate(120, 4)
    short = solve(inst, "auto", stop=_Left(0.9 * WHOLE_LAST_PASS_SECONDS_PER_ITEM * inst.n), route="certify",
                  settled=False)
    validate(short.tour, inst)
    r = short.stats["lp_ppr_shifted"]
    last = short.stats[f"lp_ppr_{r}"]
    assert last["per_cell"] == 100  # SCHEDULE_MID's pass before 4@300...
    # ...on offsets that neither it nor 4@50 (the same 2 x 2 grid at n=120) ran on
    assert not set(last["shifts"]) & {x for q in range(1, r) for x in short.stats[f"lp_ppr_{q}"]["shifts"]}
    roomy = solve(inst, "auto", stop=_Left(1.1 * WHOLE_LAST_PASS_SECONDS_PER_ITEM * inst.n), route="certify",
                  settled=False)
    assert "lp_ppr_3" in roomy.stats and "lp_ppr_shifted" not in roomy.stats
    assert [roomy.stats[f"lp_ppr_{r}"]["shifts"] for r in (1, 2, 3)] == [[0.0, 0.5], list(SHIFTED_GRID), [0.0, 0.5]]


def test_a_pass_on_the_grid_of_an_earlier_one_moves_its_borders():
    used: set[float] = set()
    assert _fresh_shifts((0.0, 0.5), used) == (0.0, 0.5)
    assert _fresh_shifts((0.0, 0.5), used) == SHIFTED_GRID
    assert _fresh_shifts((0.0,), used) == (GRID_OFFSETS[2][0],)  # one grid: the first offset not yet run
    assert used == {0.0, 0.5, *SHIFTED_GRID, GRID_OFFSETS[2][0]}
    every = {x for offsets in GRID_OFFSETS for x in offsets}
    assert _fresh_shifts((0.0, 0.5), every) == (0.0, 0.5)  # nothing fresh left: as asked
    assert grid_side(1000, 250) == grid_side(1000, 600) == 2
    assert len(grid(generate(1000, 1), 250)[1]) == 2 * 2


def test_with_settled_cells_after_it_and_little_time_left_the_first_pass_runs_on_one_grid():
    inst = generate(120, 4)
    limit = ONE_SHIFT_SECONDS_PER_ITEM * inst.n
    shifts = {}
    for name, left, settled in [("short", 0.9 * limit, True), ("roomy", 1.1 * limit, True),
                                ("no settled cells", 0.9 * limit, False)]:
        res = solve(inst, "auto", stop=_Left(left), route="certify", settled=settled)
        validate(res.tour, inst)
        assert res.lower_bound <= res.cost + 1e-9
        shifts[name] = res.stats["lp_ppr_1"]["shifts"]
    assert shifts == {"short": [0.0], "roomy": [0.0, 0.5], "no settled cells": [0.0, 0.5]}


def test_the_one_grid_rule_waits_for_an_lp_that_settled_cells_can_use():
    # Carry-cost: the LP runs chains both ways at 0.5, and no tour settles 93 % of the nodes.
    for inst, settles in [(generate(120, 4), True), (with_carry_factor(generate(120, 5), 1.5), False)]:
        tour = initial_tour(inst).tour
        b = subtour_bound(inst, tour)
        assert _settles(inst, b) is settles


def test_never_settled_nodes_have_fewer_than_two_lp_edges_at_one():
    inst = generate(3, 1)  # m = 4: items 0..3, placeholder columns 0..3 (nodes 4..7)
    support = np.array([[0, 0, 0], [0, 0, 1], [0, 1, 1], [0, 1, 2], [0, 2, 2], [0, 2, 3], [0, 3, 3], [0, 3, 0]])
    x = np.array([1.0, 1.0, 0.5, 0.5, 0.5, 0.5, 1.0, 1.0])
    assert never_settled(inst, support, x).tolist() == [1, 2, 5, 6, 7]
    assert never_settled(inst, support, np.ones(8)).tolist() == []


def test_a_tour_too_unsettled_for_the_first_settled_cell_gets_the_3_opt_first(monkeypatch):
    monkeypatch.setattr(sys.modules["jra_jax.solve"], "SHORT_BOUND_SHARE", None)  # as above
    # The heuristic's own tour: a rounded one settles most nodes.
    monkeypatch.setattr(sys.modules["jra_jax.solve"], "LP_ROUNDING", False)
    inst = generate(120, 3)  # over SETTLED_MAX_SHARE unsettled after the 2-opt
    kopt.prepare(inst.m, POLISH_K).result()
    res = solve(inst, "auto", stop=_Left(SETTLED_FIRST_SECONDS_PER_ITEM * inst.n * 0.9), route="certify")
    validate(res.tour, inst)
    names = [st.name for st in res.stages]
    assert names[names.index("bound") + 1] == "3-opt"
    costs = [st.cost for st in res.stages[names.index("bound"):]]
    assert all(b <= a + 1e-9 for a, b in zip(costs, costs[1:]))


def test_many_unsettled_nodes_are_split_into_pieces_and_only_they_are_freed(monkeypatch):
    import jra_jax.lp_ppr as lp_ppr_module
    import jra_jax.ppr as ppr_module

    freed = []
    real_prepare = ppr_module.prepare

    def recording(instance, tour, free, **kwargs):
        freed.append(np.asarray(free))
        return real_prepare(instance, tour, free, **kwargs)

    inst = generate(80, 5)
    start = solve(inst, "merge").tour
    bound = subtour_bound(inst, start, comb_rounds=0)
    free = lp_ppr_module.unsettled_nodes(inst, start, bound.support, bound.support_x)
    assert len(free) > 20
    # The pieces, computed here from their definition: free nodes joined by tour or LP-support edges.
    from scipy.sparse.csgraph import connected_components
    from scipy.sparse import coo_matrix

    N = inst.m + inst.mp
    e = np.concatenate([start.kind_edges(inst.kinds), bound.support[bound.support_x > 1e-6]])
    a, b = e[:, 1], e[:, 2] + inst.m
    on = np.isin(a, free) & np.isin(b, free)
    piece = connected_components(coo_matrix((np.ones(on.sum()), (a[on], b[on])), shape=(N, N)), directed=False)[1]
    for cap in (8, 30, len(free)):
        cells, where = lp_ppr_module.unsettled_pieces(inst, start, bound.support, bound.support_x, free, cap)
        # The cells partition the free nodes; packed cells keep to the cap, split pieces to their quadrant.
        assert np.array_equal(np.sort(np.concatenate(cells)), np.sort(free)) and len(where) == len(cells)
        quads, _ = lp_ppr_module.grid(inst, inst.n / 4)
        for cell in cells:
            assert len(cell) <= cap or any(np.isin(cell, q).all() for q in quads)
        # A cell is whole pieces (no tour or LP edge leaves it to another free
        # node), or a part of one piece too large for the cap.
        for cell in cells:
            piece_of_cell = np.unique(piece[cell])
            whole = np.isin(np.flatnonzero(np.isin(piece, piece_of_cell)), cell).all()
            assert whole or (len(piece_of_cell) == 1 and (piece == piece_of_cell[0]).sum() > cap)
    assert len(lp_ppr_module.unsettled_pieces(inst, start, bound.support, bound.support_x, free, len(free))[0]) == 1
    monkeypatch.setattr(lp_ppr_module, "prepare", recording)
    monkeypatch.setattr(ppr_module, "prepare", recording)
    cells, where = lp_ppr_module.unsettled_pieces(inst, start, bound.support, bound.support_x, free, 30)
    tour, info = lp_ppr_module.lp_ppr_cells(inst, start, bound.reduced_costs(inst), 4, cells, where, cuts=bound.cuts)
    validate(tour, inst)
    assert tour.cost(inst) <= start.cost(inst) + 1e-9
    assert info.regions >= 2 and all(np.isin(f, free).all() for f in freed)

    # In auto: with more unsettled nodes than the threshold and too little time
    # per node for one cell, the settled stage runs as pieces.
    from jra_jax.stop import MaxRuntime

    monkeypatch.setattr(lp_ppr_module, "SETTLED_SPLIT_ABOVE", 4)
    monkeypatch.setattr(lp_ppr_module, "SETTLED_SPLIT_SECONDS_PER_NODE", 1e6)
    res = solve(generate(60, 3), "auto", stop=MaxRuntime(60), route="certify", lp_ppr="4@15,4@60", settled=True)
    validate(res.tour, generate(60, 3))
    assert res.status == "optimal"
    assert all(("cells" in s) == (s["free"] > 4) for s in res.stats.get("lp_settled", []))
    # ...and, whatever the time, with more than SETTLED_ONE_CELL_MAX of them.
    monkeypatch.setattr(lp_ppr_module, "SETTLED_SPLIT_SECONDS_PER_NODE", 0.0)
    monkeypatch.setattr(lp_ppr_module, "SETTLED_ONE_CELL_MAX", 10)
    res = solve(generate(60, 3), "auto", stop=MaxRuntime(60), route="certify", lp_ppr="4@15,4@60", settled=True)
    validate(res.tour, generate(60, 3))
    assert res.status == "optimal"
    settled = res.stats.get("lp_settled", [])
    assert settled and all(("cells" in s) == (s["free"] > 10) for s in settled)


@pytest.mark.parametrize("carry", [None, 1.5])
def test_a_whole_instance_cell_takes_the_bounds_rows_and_stays_exact(monkeypatch, carry):
    # With the bound's path-cover / path-forest rows as rows of the one cell
    # that holds every node (k = m allows every pair), the cell is the whole
    # instance's MIP with valid rows added: it must still end at the optimum.
    import jra_jax.ppr as ppr_module
    from jra_jax.instance import with_carry_factor

    inst = generate(16, 4)  # its LP has active path rows with and without carry costs
    inst = with_carry_factor(inst, carry) if carry else inst
    exact = solve(inst, "exact")
    tour = initial_tour(inst).tour
    b = subtour_bound(inst, tour)
    assert b.paths is not None and len(b.paths[3]) > 0
    rows = []
    real = ppr_module.solve_problem

    def spy(problem, **kw):
        rows.append(len(problem.packings))
        return real(problem, **kw)

    monkeypatch.setattr(ppr_module, "solve_problem", spy)
    new, _ = lp_ppr_pass(inst, tour, b.reduced_costs(inst), k=inst.m, per_cell=10 * inst.n,
                         shifts=(0.0,), blossoms=b.blossoms, paths=b.paths)
    validate(new, inst)
    assert new.cost(inst) == pytest.approx(exact.cost, rel=1e-9)
    assert len(rows) == 1 and rows[0] > 0


def test_the_later_settled_k_waits_for_enough_time_per_unsettled_node(monkeypatch):
    import jra_jax.lp_ppr as lp_ppr_module
    import jra_jax.solve as solve_module
    from jra_jax.stop import MaxRuntime

    inst = generate(60, 3)
    runs = {}
    for per_node in (0.0, 1e6):
        monkeypatch.setattr(solve_module, "SETTLED_LATER_SECONDS_PER_NODE", per_node)
        res = solve(inst, "auto", stop=MaxRuntime(60), route="certify", lp_ppr="4@15,4@60", settled=True)
        validate(res.tour, inst)
        assert res.status == "optimal"
        runs[per_node] = res
    ks = [s["k"] for s in runs[0.0].stats["lp_settled"]]
    assert ks[:2] == list(lp_ppr_module.SETTLED_KS) and "lp_settled_skipped" not in runs[0.0].stats
    assert runs[1e6].stats["lp_settled_skipped"] == lp_ppr_module.SETTLED_KS[1]
    assert [s["k"] for s in runs[1e6].stats["lp_settled"]][0] == lp_ppr_module.SETTLED_KS[0]
