"""Time limits, solver faults and degenerate geometry."""

import sys

import numpy as np
import pytest

from jra_jax import Instance, InputError, SolverError, generate, validate
from jra_jax.instance import check_dense_fits
from jra_jax.solve import METHODS, solve
from jra_jax.stop import MaxRuntime, NoLimit

from conftest import brute_force_optimum


@pytest.fixture(scope="module")
def big():
    inst = generate(250, 8)
    solve(inst, "merge")  # compile the kernels for this size outside the timed solves
    return inst


@pytest.mark.parametrize("method", ["exact", "paper", "auto"])
def test_time_limit_is_honoured(big, method):
    limit = 2.0
    res = solve(big, method, stop=MaxRuntime(limit))
    assert res.seconds <= 1.1 * limit + 1.0
    validate(res.tour, big)
    assert res.status in ("feasible", "optimal")
    if res.lower_bound is not None:
        assert res.lower_bound <= res.cost * (1 + 1e-9)


def test_solver_failure_falls_back_to_the_best_tour(monkeypatch):
    import jra_jax.ppr as ppr_module

    calls = {"n": 0}
    real = ppr_module.solve_problem

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise SolverError("simulated numerical trouble")
        return real(*args, **kwargs)

    monkeypatch.setattr(ppr_module, "solve_problem", flaky)
    inst = generate(40, 4)
    res = solve(inst, "paper")
    validate(res.tour, inst)
    assert res.status == "feasible" and "simulated" in res.stats["error"]
    assert res.cost <= min(s.cost for s in res.stages) + 1e-12


GEOMETRIES = {
    "identical": Instance(np.zeros((4, 2)), np.zeros((4, 2))),
    "collinear": Instance(np.c_[np.arange(5.0), np.zeros(5)], np.c_[np.arange(5.0) + 0.5, np.zeros(5)]),
    "duplicates": Instance(np.array([[0.3, 0.3]] * 3 + [[0.7, 0.1]]), np.array([[0.3, 0.3]] * 2 + [[0.9, 0.9]] * 2)),
    "n1": Instance(np.array([[0.2, 0.4]]), np.array([[0.6, 0.1]])),
    "n2": generate(2, 1),
    "n3": generate(3, 1),
}


@pytest.mark.parametrize("name", sorted(GEOMETRIES))
@pytest.mark.parametrize("method", sorted(METHODS))
def test_degenerate_geometry_gives_valid_tours(name, method):
    inst = GEOMETRIES[name]
    res = solve(inst, method)
    validate(res.tour, inst)
    best, _ = brute_force_optimum(inst)
    assert res.cost >= best - 1e-9
    if method in ("exact", "auto"):
        assert res.status == "optimal" and res.cost == pytest.approx(best, abs=1e-9)
    if res.lower_bound is not None:
        assert res.lower_bound <= best + 1e-9


def test_dense_memory_is_checked_before_allocating():
    with pytest.raises(InputError, match="GiB"):
        check_dense_fits(100_001, memory=8 * 2**30)
    check_dense_fits(1001, memory=8 * 2**30)


def test_gap_arithmetic():
    from jra_jax.result import relative_gap

    assert relative_gap(10.0, 9.0) == pytest.approx(0.1)
    assert relative_gap(10.0, 10.0) == 0.0
    assert relative_gap(10.0, None) is None
    assert relative_gap(0.0, 0.0) == 0.0


def test_time_limit_is_remaining_time_capped():
    from jra_jax.stop import MaxRuntime, NoLimit

    assert NoLimit().time_limit() is None
    assert NoLimit().time_limit(3.0) == 3.0
    clock = MaxRuntime(100.0)
    clock.start()
    assert 99.0 < clock.time_limit() <= 100.0
    assert clock.time_limit(5.0) == 5.0
    assert 99.0 < clock.time_limit(None) <= 100.0
    assert (MaxRuntime(1.0) | NoLimit()).time_limit(7.0) <= 1.0


def test_local_searches_stop_between_chunks_and_reach_the_same_optimum_without_a_limit():
    from jra_jax.local_search import local_search
    from jra_jax.merge import initial_tour
    from jra_jax.moves import two_opt_tour
    from jra_jax.stop import MaxRuntime, NoLimit

    inst = generate(400, 2)
    start = initial_tour(inst).tour
    for near in (16, 0):  # the kernel's chunks; numpy's full neighbourhood, asked before every move
        whole, moves = two_opt_tour(inst, start, near=near)
        chunked, moves_chunked = two_opt_tour(inst, start, near=near, stop=NoLimit())
        assert np.array_equal(whole.q_I, chunked.q_I) and np.array_equal(whole.q_P, chunked.q_P)
        assert moves > 40  # more than one chunk of 32
        expired = MaxRuntime(0.0)
        expired.start()
        early, k = two_opt_tour(inst, start, near=near, stop=expired)
        assert k <= (32 if near else 0) and early.cost(inst) <= start.cost(inst)  # one chunk at most, then the clock
        assert two_opt_tour(inst, start, near=near, max_moves=1)[1] <= 1  # a cap of one move ends
    typed = generate(120, 2, types=3, carry_factor=1.5)
    t0 = initial_tour(typed).tour
    a, _ = local_search(typed, t0)
    b, _ = local_search(typed, t0, stop=NoLimit(), chunk=3)
    assert np.array_equal(a.q_I, b.q_I) and np.array_equal(a.q_P, b.q_P)


@pytest.mark.slow
@pytest.mark.parametrize("cache", ["cold", "warm"])
def test_time_limit_holds_for_a_one_shot_solve_with_a_cold_and_a_warm_compilation_cache(tmp_path, cache, data_dir):
    import json
    import os
    import subprocess
    import sys

    env = dict(os.environ, JRA_JAX_CACHE=str(tmp_path / "jax-cache"))
    cmd = [sys.executable, "-m", "jra_jax.cli.main", "solve", str(data_dir / "n300_data.csv"), "--time-limit", "1.5",
           "--json", str(tmp_path / "r.json")]
    if cache == "warm":
        subprocess.run(cmd, env=env, capture_output=True, timeout=120, check=True)  # fills the cache
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["seconds"] <= 1.5 * 1.1 + 0.5  # compilation included
    assert len(doc["edges"]) == 2 * 301


def test_short_time_limits_take_the_certify_route_below_the_exact_threshold():
    from jra_jax.options import EXACT_ALWAYS_BELOW_ITEMS, EXACT_BELOW_ITEMS, EXACT_SECONDS_PER_ITEM2
    from jra_jax.solve import _size_route

    n = 100
    need = EXACT_SECONDS_PER_ITEM2 * n * n
    inst = generate(n, 1)
    assert _size_route(inst, None) == "exact"
    assert _size_route(inst, 2 * need) == "exact"
    assert _size_route(inst, need / 2) == "certify"
    assert _size_route(generate(EXACT_ALWAYS_BELOW_ITEMS - 1, 1), 1e-3) == "exact"
    assert _size_route(generate(EXACT_BELOW_ITEMS, 1), None) == "certify"
    res = solve(inst, stop=MaxRuntime(need / 2))
    validate(res.tour, inst)
    assert res.stats["route"] == "certify"
    assert res.lower_bound is None or res.lower_bound <= res.cost * (1 + 1e-9)


def test_auto_gives_jar_merge_a_share_of_the_time_left_and_paper_all_of_it(monkeypatch):
    import jra_jax.ppr as ppr_module
    from jra_jax.options import JAR_MERGE_SHARE

    limits = []
    real = ppr_module.ppr

    def recording(instance, tour, nodes, **kwargs):
        limits.append(kwargs.get("time_limit"))
        return real(instance, tour, nodes, **kwargs)

    monkeypatch.setattr(ppr_module, "ppr", recording)
    inst = generate(60, 3)
    for method, share in (("auto", JAR_MERGE_SHARE), ("paper", 1.0)):
        limits.clear()
        res = solve(inst, method, stop=MaxRuntime(20.0), jar_merge=True, polish_rounds=0,
                    **({"route": "certify"} if method == "auto" else {}))
        validate(res.tour, inst)
        assert "JAR-merge" in [s.name for s in res.stages]
        assert limits and 0 < limits[0] <= share * 20.0 and limits[0] > 0.5 * share * 20.0


def test_auto_skips_a_certification_that_cannot_end_in_time_and_runs_more_lp_ppr_passes(monkeypatch):
    import jra_jax.solve as solve_module
    from jra_jax.lp_ppr import EXTRA_SHIFTS

    # Every pair "costs" an hour to certify: under a limit, certification never fits.
    monkeypatch.setattr(solve_module, "CERTIFY_SECONDS_PER_PAIR", 3600.0)
    inst = generate(200, 5)
    res = solve(inst, "auto", stop=MaxRuntime(60.0), lp_ppr=((4, 50),))
    validate(res.tour, inst)
    names = [s.name for s in res.stages]
    assert "certify" not in names
    extra = [n for n in names if n.startswith("LP-PPR ") and n != "LP-PPR 1"]
    if res.status != "optimal":  # LP-PPR proved nothing: the extra passes ran, each with new grid offsets
        assert extra and len(extra) <= len(EXTRA_SHIFTS)
        shifts = [res.stats[f"lp_ppr_{n.split()[1]}"]["shifts"] for n in extra]
        assert shifts == [list(s) for s in EXTRA_SHIFTS[:len(extra)]]
    costs = [s.cost for s in res.stages]
    assert all(b <= a + 1e-12 for a, b in zip(costs, costs[1:]))
    # Without a limit certification always runs, whatever its expected cost.
    res = solve(inst, "auto", lp_ppr=((4, 50),))
    assert res.status == "optimal"


def test_the_exact_layer_returns_the_hint_when_the_mip_cannot_be_built_in_time(monkeypatch):
    import jra_jax.exact.solver as solver_module
    from jra_jax.ppr import ppr

    inst = generate(60, 2)
    tour = solve(inst, "merge").tour
    monkeypatch.setattr(solver_module, "MIP_BUILD_SECONDS_PER_PAIR", 3600.0)
    res = ppr(inst, tour, np.arange(inst.m + inst.mp), time_limit=30.0)
    validate(res.tour, inst)
    assert res.seconds < 30.0
    assert res.tour.cost(inst) <= tour.cost(inst) + 1e-12
    if res.status != "optimal":  # the LP bound did not already prove the merge tour
        assert res.tour is tour and res.status == "feasible"


def test_the_exact_layer_does_not_start_scip_without_time_for_its_set_up(monkeypatch):
    # SCIP takes MIP_MIN_SECONDS whatever its limit: with less time left the
    # hint comes back and SCIP is never called.
    import jra_jax.exact.lazy as lazy_module
    import jra_jax.exact.solver as solver_module
    from jra_jax.ppr import ppr

    def no_scip(*args, **kwargs):
        raise AssertionError("SCIP started without the time for it")

    inst = generate(60, 2)
    tour = solve(inst, "merge").tour
    monkeypatch.setattr(solver_module, "MIP_MIN_SECONDS", 3600.0)
    monkeypatch.setattr(lazy_module, "solve_lazy", no_scip)
    res = ppr(inst, tour, np.arange(inst.m + inst.mp), time_limit=30.0)
    validate(res.tour, inst)
    assert res.tour.cost(inst) <= tour.cost(inst) + 1e-12
    if res.status != "optimal":
        assert res.tour is tour and res.status == "feasible"


def test_no_race_without_the_time_for_two_runs(monkeypatch):
    # Below RACE_MIN_SECONDS two SCIP runs cost more than they save: one runs.
    import jra_jax.exact.solver as solver_module
    from jra_jax.exact.model import reconnection_problem

    def no_race(*args, **kwargs):
        raise AssertionError("raced without the time for it")

    monkeypatch.setattr(solver_module, "_race", no_race)
    monkeypatch.setattr(solver_module, "RACE_MIN_SECONDS", 3600.0)
    p = reconnection_problem(generate(12, 3))
    res = solver_module.solve_reconnection(p, time_limit=60, race=True)
    assert res.status == "optimal"


def test_cells_queued_past_the_deadline_are_never_started(monkeypatch):
    # A cell whose worker frees up after the deadline comes back unsolved,
    # and a pass whose stop has fired solves no cell at all.
    import time

    import jra_jax.lp_ppr as lp_ppr_module
    from jra_jax.bounds import subtour_bound
    from jra_jax.exact.model import reconnection_problem
    from jra_jax.stop import StoppingCriterion

    p = reconnection_problem(generate(8, 1))
    assert lp_ppr_module._solve_cell(p, None, time.time() - 1e-3, None, "mip", 1) is None
    assert lp_ppr_module._solve_cell(p, None, time.time() + 60, None, "mip", 1).status == "optimal"

    class Fired(StoppingCriterion):
        def __call__(self) -> bool:
            return True

        def remaining(self) -> float:
            return 0.0

    def no_cell(*args, **kwargs):
        raise AssertionError("a cell was solved after the stop")

    inst = generate(60, 2)
    tour = solve(inst, "merge").tour
    rc = subtour_bound(inst, tour, comb_rounds=0).reduced_costs(inst)
    monkeypatch.setattr(lp_ppr_module, "solve_problem", no_cell)
    monkeypatch.setattr(lp_ppr_module, "reconnect_regions", no_cell)
    pool = lp_ppr_module.cell_pool(2, "threads")
    try:
        out, info = lp_ppr_module.lp_ppr_pass(inst, tour, rc, 4, 10, stop=Fired(), pool=pool)
    finally:
        pool.close()
    assert out is tour and info.regions == 0


def test_an_earlier_criterion_keeps_its_seconds_for_a_later_stage():
    """Earlier(inner, s) fires s seconds before inner, and whenever inner fires."""
    from jra_jax.stop import Earlier, Flag

    inner = MaxRuntime(10.0)
    inner.start()
    early = Earlier(inner, 4.0)
    assert 5.5 < early.remaining() <= 6.0 and not early()
    assert Earlier(inner, 11.0)() and Earlier(inner, 11.0).remaining() == 0.0
    flag = Flag()
    stopped = Earlier(flag, 1.0)
    assert not stopped() and stopped.time_limit() is None
    flag.set()
    assert stopped()


def test_the_final_three_opt_runs_only_under_a_limit_with_its_kernel_compiled(monkeypatch):
    """auto keeps time for 3-opt after LP-PPR only when the kernel for the size is compiled already
    (compiling it costs more than it gains), and never without a limit; the tour stays valid."""
    import jra_jax.solve as solve_module
    from jra_jax.kopt import compiled_for, three_opt
    from jra_jax.solve import SolveContext, _polish_reserve
    from jra_jax.stop import NoLimit

    inst = generate(61, 3)
    stop = MaxRuntime(60.0)
    stop.start()
    ctx = SolveContext(stop=stop, options=None)  # type: ignore[arg-type]
    if not compiled_for(inst.m):  # a first solve of the size neither waits nor compiles
        assert _polish_reserve(inst, ctx) == 0.0 and not compiled_for(inst.m)
    three_opt(inst, solve(inst, "merge").tour)  # compiles the descent for m = 62
    assert compiled_for(inst.m) and 0.0 < _polish_reserve(inst, ctx) <= 0.1
    assert _polish_reserve(inst, SolveContext(stop=NoLimit(), options=None)) == 0.0  # type: ignore[arg-type]
    # An LP-PPR that finds nothing leaves the tour to the 3-opt stage.
    monkeypatch.setattr(solve_module, "_lp_ppr_stages", lambda instance, ctx, tour, *a, **k: tour)
    monkeypatch.setattr(solve_module, "LP_ROUNDING", False)  # its tour is this instance's optimum
    res = solve(inst, route="certify", stop=MaxRuntime(2.0))
    validate(res.tour, inst)
    names = [st.name for st in res.stages]
    assert "final 3-opt" in names
    at = names.index("final 3-opt")
    assert res.stages[at].cost <= res.stages[at - 1].cost


def test_two_opt_gives_up_while_its_kernel_compiles_and_finds_the_same_tour_once_compiled():
    """Under a stop criterion the 2-opt kernel is compiled in a thread: a stop that fires first returns
    the tour unchanged (no moves); afterwards the same call equals the plain descent."""
    from jra_jax.moves import two_opt_tour
    from jra_jax.stop import Flag

    inst = generate(83, 2)  # a size no other test compiles the chunked near 2-opt for
    tour = solve(inst, "merge", two_opt=False).tour
    fired = Flag()
    fired.set()
    same, moves = two_opt_tour(inst, tour, near=8, stop=fired)
    assert moves == 0 and same.cost(inst) == tour.cost(inst)
    plain, plain_moves = two_opt_tour(inst, tour, near=8)
    limited, limited_moves = two_opt_tour(inst, tour, near=8, stop=MaxRuntime(60.0))
    validate(limited, inst)
    assert limited_moves == plain_moves > 0
    assert limited.cost(inst) == pytest.approx(plain.cost(inst), abs=1e-9)


def test_auto_skips_the_bound_when_the_limit_comes_while_the_solvers_load(monkeypatch):
    """The exact layer's imports run in a thread that the bound stage waits for under the stop criterion:
    a limit that fires first ends the solve with the local-search tour instead of running past it."""
    from concurrent.futures import Future

    import jra_jax.exact as exact

    never = Future()  # imports that do not finish before the limit
    monkeypatch.setattr(exact, "preload_in_background", lambda: never)
    inst = generate(150, 4)
    res = solve(inst, route="certify", stop=MaxRuntime(5.0))  # time for merge and 2-opt to compile
    validate(res.tour, inst)
    assert [s.name for s in res.stages] == ["merge", "2-opt"]
    assert res.stats["bound_skipped"] and res.status == "feasible"
    assert 5.0 <= res.seconds < 5.0 + 0.5


def test_warm_lps_give_each_solve_its_own_time_limit():
    # HiGHS counts its time limit over every run() of one instance. The warm
    # LPs (the bound's, the exact layer's LP phase) solve again and again
    # with the time left: once their runs added up to more than that, every
    # later solve stopped at once, before this was handled. New costs before
    # each solve make it iterate (an optimal basis returns before any check).
    import highspy

    from jra_jax.bounds import _WarmLP, initial_columns
    from jra_jax.exact.model import reconnection_problem
    from jra_jax.exact.solver import _WarmModel

    inst = generate(60, 2)
    rng = np.random.default_rng(0)
    lp = _WarmLP(inst)
    lp.add_pairs(np.argwhere(initial_columns(inst, None, 8)))
    model = _WarmModel(reconnection_problem(inst), 1)

    def new_costs(h):
        k = h.getNumCol()
        h.changeColsCost(k, np.arange(k, dtype=np.int32), rng.random(k))

    # One solve takes about a millisecond: the limit leaves room for a busy
    # machine (at 0.02 s a stalled solve once failed here), the cap on solves
    # for a slow one.
    limit, solves = 0.1, 0
    while min(lp.h.getRunTime(), model.h.getRunTime()) < 3 * limit and solves < 5000:
        lp.solve(limit)
        assert lp.h.getModelStatus() == highspy.HighsModelStatus.kOptimal
        assert model.solve("glop", limit, 1).bound is not None
        new_costs(lp.h)
        new_costs(model.h)
        solves += 1
    assert min(lp.h.getRunTime(), model.h.getRunTime()) >= 3 * limit  # the runs did add up past the limit


def test_warm_up_compiles_what_short_solves_use_and_checks_its_budget():
    """After warm_up a short solve of the size has the final 3-opt's kernel; the tours stay valid."""
    import jra_jax
    from jra_jax.kopt import compiled_for

    inst = generate(16, 4)
    assert jra_jax.warm_up(inst, 0.2) > 0
    assert compiled_for(inst.m)
    res = solve(generate(16, 5), stop=MaxRuntime(0.2))
    validate(res.tour, generate(16, 5))
    for bad in (0, -1.0, float("nan"), "soon", None):
        with pytest.raises(InputError, match="seconds must be positive"):
            jra_jax.warm_up(inst, bad)


def test_short_solves_do_not_import_jax():
    """A solve under 2 s needs no kernel (numpy merge, 2-opt and or-opt; the 3-opt only once compiled),
    so a fresh process never pays JAX's 1.2 s import for it: symmetric, typed, and a tray."""
    import subprocess
    import sys

    code = ("import sys\n"
            "from jra_jax import generate\n"
            "from jra_jax.instance import generate_tray\n"
            "from jra_jax.solve import solve\n"
            "from jra_jax.stop import MaxRuntime\n"
            "for inst in (generate(60, 1), generate(40, 2, types=3), generate_tray(20, 4, 6, 3)):\n"
            "    solve(inst, stop=MaxRuntime(0.5))\n"
            "print('jax' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "False"


def _items_on_places(n, seed):
    """Items sitting on the placeholders' points (a tray rearranged among its own slots)."""
    rng = np.random.default_rng(seed)
    P = rng.random((n, 2))
    return Instance(P[rng.permutation(n)].copy(), P)


def test_or_opt_moves_pairs_that_two_opt_cannot_and_never_worsens_the_tour():
    from jra_jax.merge import initial_tour
    from jra_jax.moves import two_opt_tour
    from jra_jax.solve import _with_or_opt

    stuck = 0
    for inst in (_items_on_places(40, 1), _items_on_places(40, 2), generate(40, 3), generate(40, 3, metric="chebyshev")):
        start, _ = two_opt_tour(inst, initial_tour(inst).tour)
        tour, two, orr = _with_or_opt(inst, start, 0, NoLimit())
        validate(tour, inst)
        assert tour.cost(inst) <= start.cost(inst) + 1e-12
        assert two_opt_tour(inst, tour)[1] == 0 or orr > 0  # ends at a 2-opt optimum unless the rounds ran out
        stuck += orr > 0 and tour.cost(inst) < start.cost(inst) - 1e-9
    assert stuck >= 1


def test_the_exact_route_hands_an_unproven_mip_to_the_certify_route(monkeypatch):
    S = sys.modules["jra_jax.solve"]  # the module (jra_jax.solve the name is the function)
    monkeypatch.setattr(S, "EXACT_SLICE_MIN_SECONDS", 0.0)
    monkeypatch.setattr(S, "EXACT_SLICE_PER_ITEM2", 0.0)  # the MIP gets no time at all
    inst = generate(5, 4)
    best, _ = brute_force_optimum(inst)
    res = solve(inst, "auto")
    assert res.stats["route"] == "exact" and "exact_slice" in res.stats
    assert "bound" in [s.name for s in res.stages]
    assert res.status == "optimal" and res.cost == pytest.approx(best, rel=1e-9)
    # with the time, the slice changes nothing
    monkeypatch.setattr(S, "EXACT_SLICE_MIN_SECONDS", 2.0)
    monkeypatch.setattr(S, "EXACT_SLICE_PER_ITEM2", 8.0)
    res = solve(inst, "auto")
    assert "exact_slice" not in res.stats and res.status == "optimal"


def test_lp_ppr_widens_its_candidates_only_while_the_tour_is_far_above_the_bound():
    far = _items_on_places(160, 7)
    res = solve(far, stop=MaxRuntime(4.0), route="certify")
    validate(res.tour, far)
    assert res.stats.get("lp_ppr_wide")  # starts about 20 % above its bound
    assert res.lower_bound <= res.cost
    near = generate(160, 7)
    res = solve(near, stop=MaxRuntime(4.0), route="certify")
    assert "lp_ppr_wide" not in res.stats


def test_pair_reversal_deltas_match_the_recomputed_cost_and_the_search_never_worsens():
    from jra_jax.instance import with_carry_factor
    from jra_jax.local_search import pair_reversal_deltas, pair_reversals
    from jra_jax.merge import initial_tour
    from jra_jax.tour import Tour

    rng = np.random.default_rng(0)
    for inst in (generate(9, 1), with_carry_factor(generate(9, 2), 1.5), generate(9, 3, types=3),
                 generate(9, 4, closed=False), _items_on_places(9, 5)):
        m = inst.m
        base = initial_tour(inst).tour
        order = np.concatenate([[0], 1 + rng.permutation(m - 1)])  # pairs shuffled: still type-valid
        I, P = base.q_I[order], base.q_P[order]
        c0 = Tour.from_sequences(I, P).cost(inst)
        D = pair_reversal_deltas(inst.empty, I, P)
        for a in range(m):
            for b in range(m):
                I2, P2 = I.copy(), P.copy()
                I2[a:b + 1], P2[a:b + 1] = I2[a:b + 1][::-1], P2[a:b + 1][::-1]
                if np.isfinite(D[a, b]):
                    assert Tour.from_sequences(I2, P2).cost(inst) - c0 == pytest.approx(D[a, b], abs=1e-9)
                else:
                    assert a < 1 or b <= a
        tour, moves = pair_reversals(inst, Tour.from_sequences(I, P))
        validate(tour, inst)
        assert tour.cost(inst) <= c0 + 1e-12 and (moves == 0 or tour.cost(inst) < c0)


def test_the_certify_route_runs_or_opt_only_where_the_2opt_tour_is_far_above_the_bound():
    inst = _items_on_places(60, 1)
    res = solve(inst, route="certify")
    names = [s.name for s in res.stages]
    assert "or-opt" in names and names.index("or-opt") == names.index("bound") + 1
    at = names.index("or-opt")
    assert res.stages[at].cost < res.stages[at - 1].cost  # 2-opt cannot move the pairs; or-opt can
    validate(res.tour, inst)
    assert res.status == "optimal"
    assert res.cost == pytest.approx(solve(inst, "exact").cost, rel=1e-9)
    uniform = solve(generate(60, 1), route="certify")
    assert "or-opt" not in [s.name for s in uniform.stages]


def test_where_the_2opt_tour_is_far_above_the_bound_combs_raise_the_reported_bound_only():
    inst = _items_on_places(80, 2)
    res = solve(inst, route="certify")
    names = [s.name for s in res.stages]
    assert "bound + combs" in names and names.index("or-opt") < names.index("bound + combs")
    exact = solve(inst, "exact")
    assert exact.status == res.status == "optimal"
    # A stronger bound than the subtour LP's here, and still no tour below it.
    assert res.stats["bound"] < res.stats["comb_bound"] <= exact.cost + 1e-9
    assert res.cost == pytest.approx(exact.cost, rel=1e-9)
