import itertools

import numpy as np
import pytest

from jra_jax import generate, validate
from jra_jax.exact.model import expand, large_alpha_min_kept, reconnection_problem
from jra_jax.exact.solver import OPTIMAL, solve_problem
from jra_jax.io import check_optimum, read_dataset, read_optimal
from jra_jax.solve import solve
from jra_jax.tour import Tour

from conftest import brute_force_optimum


def all_tours(m):
    n = m - 1
    for qi in itertools.permutations(range(n)):
        for qp in itertools.permutations(range(n)):
            yield Tour.from_sequences([n, *qi], [n, *qp])


def edge_set(t):
    return {tuple(e) for e in t.edges()}


def constrained_optimum(inst, tour, free, alpha=None):
    """Cheapest tour keeping every tour edge not incident to `free` (and the fixed pair)."""
    m = inst.m
    is_free = np.zeros(2 * m, bool)
    is_free[free] = True
    keep = {(i, p) for i, p in tour.edges() if not (is_free[i] or is_free[p + m])} | {(m - 1, m - 1)}
    cur = edge_set(tour)
    need = large_alpha_min_kept(m, alpha) if alpha is not None else 0
    best = np.inf
    for t in all_tours(m):
        es = edge_set(t)
        if keep <= es and len(es & cur) >= need:
            best = min(best, t.cost(inst))
    return best


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_whole_instance_equals_exhaustive(n):
    for seed in range(2 if n == 5 else 4):
        inst = generate(n, 10 + seed)
        best, _ = brute_force_optimum(inst)
        res = solve(inst, "exact")
        validate(res.tour, inst)
        assert res.status == "optimal"
        assert res.cost == pytest.approx(best, rel=1e-9, abs=1e-12)
        assert res.lower_bound <= res.cost + 1e-12
        assert res.lower_bound == pytest.approx(best, rel=1e-7, abs=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["mip", "mip-highs", "cpsat"])
def test_contraction_equals_constrained_exhaustive(backend):
    rng = np.random.default_rng(0)
    link_kinds = set()
    cases = 0
    for trial in range(40):
        n = int(rng.integers(3, 6))
        inst = generate(n, 200 + trial)
        m = inst.m
        start = solve(inst, "merge", two_opt=False).tour
        k = int(rng.integers(1, 2 * m - 1))
        free = rng.choice(2 * m, size=k, replace=False)
        alpha = [None, 0.3, 0.6][trial % 3]
        prob = reconnection_problem(inst, start, free, alpha=alpha)
        for a, b in prob.links:
            link_kinds.add(("same" if (a < prob.n_items) == (b < prob.n_items) else "mixed"))
        res = solve_problem(prob, time_limit=30, backend=backend)
        ref = constrained_optimum(inst, start, free, alpha)
        assert res.status == OPTIMAL
        tour = expand(prob, res.chosen, m)
        validate(tour, inst)
        assert tour.cost(inst) == pytest.approx(ref, rel=1e-9, abs=1e-12)
        assert prob.base_cost + res.bound <= tour.cost(inst) + 1e-9
        assert tour.cost(inst) <= start.cost(inst) + 1e-12
        kept = {tuple(e) for e in prob.kept_edges}
        assert kept <= edge_set(tour)
        if alpha is not None:
            assert len(edge_set(tour) & edge_set(start)) >= large_alpha_min_kept(m, alpha)
        cases += 1
    assert link_kinds == {"same", "mixed"} and cases == 40


def test_exact_reproduces_known_optima(data_dir):
    data = read_dataset(data_dir / "n100_data.csv")
    for exp, known in read_optimal(data_dir / "n100_optimal.csv").items():
        check_optimum(data[exp], known)
        res = solve(data[exp], "exact")
        assert res.status == "optimal"
        assert res.cost == pytest.approx(known.cost, rel=1e-6)
        assert res.lower_bound <= known.cost * (1 + 1e-9)


def test_large_alpha_count():
    assert large_alpha_min_kept(301, 0.0) == 602
    assert large_alpha_min_kept(301, 0.015) == int(np.ceil(602 * 0.985))


def test_gomory_hu_separation_finds_the_global_min_cut():
    from jra_jax.exact.cuts import cut_coefficients, violated_cuts

    rng = np.random.default_rng(3)
    n_nodes = 8
    no_links = np.zeros((0, 2), np.int64)
    checked = 0
    for _ in range(40):
        pairs = np.array([(a, b) for a in range(n_nodes) for b in range(a + 1, n_nodes)])
        pick = rng.random(len(pairs)) < 0.4
        # weights below 1: shrinking edges at 1 presumes degree-2 rows, which a random graph lacks
        edges, weight = pairs[pick], np.round(rng.random(pick.sum()) * 0.99, 3)
        # Brute force: the value of every proper subset containing node 0.
        best = np.inf
        for mask in range(0, 2 ** (n_nodes - 1)):
            S = np.array([0] + [v for v in range(1, n_nodes) if mask >> (v - 1) & 1])
            if len(S) == n_nodes:
                continue
            cross, _ = cut_coefficients(S, n_nodes, edges, no_links)
            best = min(best, weight[cross].sum())
        found = violated_cuts(n_nodes, edges, weight, no_links)
        values = [weight[cut_coefficients(S, n_nodes, edges, no_links)[0]].sum() for S in found]
        assert all(v < 2 for v in values)
        if best < 2 - 1e-3:
            assert found and min(values) == pytest.approx(best, abs=1e-6)
            checked += 1
    assert checked > 10


def test_gomory_hu_tree_holds_the_minimum_cut_of_every_pair_of_terminals():
    from itertools import combinations

    from scipy.sparse import csr_matrix

    from jra_jax.exact.cuts import gusfield

    rng = np.random.default_rng(5)
    k = 7
    for trial in range(30):
        pairs = np.array(list(combinations(range(k - 1), 2)))  # node k-1 has no edge
        pick = rng.random(len(pairs)) < 0.5
        a, b = pairs[pick, 0], pairs[pick, 1]
        w = rng.integers(1, 20, pick.sum())
        graph = csr_matrix((np.r_[w, w], (np.r_[a, b], np.r_[b, a])), shape=(k, k))
        dense = graph.toarray()

        def cut(S):
            return dense[S][:, ~S].sum()

        def min_cut(s, t):  # brute force over every set holding s and not t
            best = np.inf
            for mask in range(2 ** k):
                S = np.array([(mask >> v) & 1 for v in range(k)], bool)
                if S[s] and not S[t]:
                    best = min(best, cut(S))
            return best

        terminals = np.arange(k) if trial % 2 == 0 else np.sort(rng.choice(k, 4, replace=False))
        tree = []
        for i, (value, side) in zip(terminals[1:], gusfield(graph, terminals)):
            assert side[i] and cut(side) == value  # a cut of the value it claims, on i's side
            tree.append((value, side))
        # Gomory-Hu: the minimum s-t cut is the lightest tree cut separating s and t.
        for s, t in combinations(terminals, 2):
            separating = [v for v, side in tree if side[s] != side[t]]
            assert separating and min(separating) == min_cut(s, t)


def test_auto_certifies_a_known_n300_optimum(data_dir):
    # The mid-size auto route (LP-PPR, then certification on the surviving
    # pairs) must prove the dataset's optimum of experiment 1001 (n=300).
    data = read_dataset(data_dir / "n300_data.csv")
    known = read_optimal(data_dir / "n300_optimal.csv")[1001]
    check_optimum(data[1001], known)
    res = solve(data[1001], "auto")
    assert res.status == "optimal"
    assert [s.name for s in res.stages][-1] == "certify"
    # Gurobi stopped within its 1e-4 gap: ours may be cheaper, never dearer.
    assert known.cost * (1 - 1e-4) <= res.cost <= known.cost * (1 + 1e-9)
    assert res.lower_bound == pytest.approx(res.cost, rel=1e-9)


def test_two_threads_still_prove_optimality_on_every_backend():
    # SCIP rejects rows added from a callback when it runs two threads; the
    # lazy solve therefore keeps one, and threads=2 reaches HiGHS and CP-SAT.
    inst = generate(25, 3)
    one = solve(inst, "exact")
    for backend in ("mip", "mip-highs", "cpsat"):
        two = solve(inst, "exact", threads=2, backend=backend)
        assert two.status == "optimal" and "error" not in two.stats
        assert two.cost == pytest.approx(one.cost, rel=1e-9)


def test_kept_path_ends_pair_the_ends_of_every_path_in_travel_order():
    from jra_jax.exact.model import _kept_path_ends

    def walk(kept, m, K):  # reference: follow each path from its smaller end
        adj = {}
        for k, i, p in kept:
            adj.setdefault(int(i), []).append((int(p) + m, int(k)))
            adj.setdefault(int(p) + m, []).append((int(i), int(k)))
        out, seen = [], set()
        for start in sorted(v for v, nb in adj.items() if len(nb) == 1):
            if start in seen:
                continue
            prev, cur = -1, start
            while True:
                seen.add(cur)
                nxt = [v for v, _ in adj[cur] if v != prev]
                if not nxt:
                    break
                prev, cur = cur, nxt[0]
            leaves = K == 1 or (adj[start][0][1] == 0) == (start < m)
            out.append((start, cur) if leaves else (cur, start))
        return out

    rng = np.random.default_rng(11)
    for _ in range(200):
        m = int(rng.integers(3, 30))
        items, places = rng.permutation(m), rng.permutation(m)
        # carry item → placeholder (kind 0), then empty placeholder → next item (kind 1)
        tour = [(0, items[t], places[t]) for t in range(m)] + [(1, items[(t + 1) % m], places[t]) for t in range(m)]
        tour = np.array(tour)
        keep = rng.random(len(tour)) < rng.uniform(0.3, 0.95)
        keep[rng.integers(len(keep))] = False  # at least one edge broken: paths, not the cycle
        for K in (1, 2):
            assert _kept_path_ends(tour[keep], m, K) == walk(tour[keep], m, K)
    assert _kept_path_ends(np.zeros((0, 3), np.int64), 5, 2) == []


def test_support_components_match_scipy_on_random_graphs_with_links():
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from jra_jax.exact.cuts import components

    rng = np.random.default_rng(2)
    for _ in range(200):
        n, E = int(rng.integers(2, 60)), int(rng.integers(0, 80))
        edges, w = rng.integers(0, n, (E, 2)), rng.random(E) * (rng.random(E) < 0.7)
        links = rng.integers(0, n, (int(rng.integers(0, 4)), 2))
        k, comp = components(n, edges, w, links)
        on = w > 1e-6
        a, b = np.r_[edges[on, 0], links[:, 0]], np.r_[edges[on, 1], links[:, 1]]
        k_ref, comp_ref = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n)), directed=False)
        assert k == k_ref and np.array_equal(comp, comp_ref)


@pytest.mark.parametrize("light, branching", [(False, None), (True, None), (True, "pscost"), (True, "inference")])
def test_scip_phase_built_from_arrays_equals_constrained_exhaustive(light, branching):
    """The MIP phase alone (no LP phase to end early), its model built as a proto, with and without
    SCIP's presolve and heuristics, with other branching rules (a race's partners),
    with Large-α rows, links and seed subtour rows."""
    from jra_jax.exact.cuts import component_cuts
    from jra_jax.exact.lazy import solve_lazy

    rng = np.random.default_rng(1)
    lazy = 0
    for trial in range(12):
        inst = generate(int(rng.integers(3, 6)), 300 + trial)
        m = inst.m
        start = solve(inst, "merge", two_opt=False).tour
        free = rng.choice(2 * m, size=int(rng.integers(2, 2 * m - 1)), replace=False)
        alpha = [None, 0.5][trial % 2]
        prob = reconnection_problem(inst, start, free, alpha=alpha)
        # Seed rows on odd trials: the subtours of the start tour's own edges among the candidates.
        seeds = component_cuts(prob.n_nodes, prob.edges, prob.hint.astype(float) * (trial % 2), prob.links,
                               prob.mandatory) if prob.hint is not None else []
        out = solve_lazy(prob, list(seeds), 30.0, light=light, branching=branching)
        lazy += out.lazy
        assert out.reason == OPTIMAL
        tour = expand(prob, out.x, m)
        validate(tour, inst)
        ref = constrained_optimum(inst, start, free, alpha)
        assert prob.base_cost + out.objective == pytest.approx(ref, rel=1e-9, abs=1e-12)
        assert tour.cost(inst) == pytest.approx(ref, rel=1e-9, abs=1e-12)
    assert lazy > 0  # the callback's rows (from the sparse solution dict) were exercised


@pytest.mark.parametrize("pscost_up_to", [0, 400])
def test_raced_scip_runs_give_the_same_optimum(monkeypatch, pscost_up_to):
    # Two SCIP settings side by side, the first proof stopping the other: the
    # optimum and a bound that holds, as from a single run. The second run
    # has the cuts flipped, or (up to RACE_PSCOST_UP_TO nodes) cuts on and
    # pseudo-cost branching.
    from jra_jax import generate
    from jra_jax.exact import solver as solver_module
    from jra_jax.exact.model import reconnection_problem
    monkeypatch.setattr(solver_module, "RACE_PSCOST_UP_TO", pscost_up_to)
    seen, real = _spy_on_scip(monkeypatch)
    for seed in (3, 8):
        p = reconnection_problem(generate(12, seed))  # the whole instance, no hint: SCIP has work
        seen_runs = _race_against_one_run(p, seen, real, scip_cuts=False)
        runs = sorted(((kw.get("scip_cuts"), kw.get("branching")) for kw in seen_runs), key=str)
        assert runs == [(False, None), (True, "pscost" if p.n_nodes <= pscost_up_to else None)]


def test_both_runs_of_a_race_share_one_clock_and_keep_its_margin(monkeypatch):
    # The main thread's run starts after it has started the other's: both
    # count their seconds from the race's start, less RACE_END_SECONDS.
    from jra_jax import generate
    from jra_jax.exact import lazy as lazy_module
    from jra_jax.exact.model import reconnection_problem
    from jra_jax.exact.solver import RACE_END_SECONDS, _race

    calls = []
    real = lazy_module.solve_lazy

    def spy(p, cuts, seconds, *args, **kwargs):
        calls.append((seconds, kwargs["started"]))
        return real(p, cuts, seconds, *args, **kwargs)

    monkeypatch.setattr(lazy_module, "solve_lazy", spy)
    p = reconnection_problem(generate(12, 3))
    _race(p, [], 30.0, 1, {"light": True, "scip_cuts": False})
    assert len(calls) == 2 and calls[0][1] == calls[1][1]
    assert [seconds for seconds, _ in calls] == [pytest.approx(30.0 - RACE_END_SECONDS)] * 2


def test_raced_runs_on_a_tray_differ_in_seed_and_give_the_same_optimum(monkeypatch):
    # With optional nodes both runs keep SCIP's cuts and the second gets
    # another seed (exact.solver.SLOT_RACE_SEED): the same optimum as one run.
    from jra_jax.exact.model import reconnection_problem
    from jra_jax.exact.solver import SLOT_RACE_SEED
    from jra_jax.instance import generate_tray

    seen, real = _spy_on_scip(monkeypatch)
    for seed in (1, 2):
        p = reconnection_problem(generate_tray(10, 3, 4, seed))
        assert p.optional is not None
        runs = [(kw.get("scip_cuts"), kw.get("random_seed")) for kw in _race_against_one_run(p, seen, real)]
        assert sorted(runs, key=str) == sorted([(True, None), (True, SLOT_RACE_SEED)], key=str)


def test_raced_runs_on_a_large_problem_both_keep_scips_cuts_and_differ_in_seed(monkeypatch):
    # Above exact.solver.CUT_RACE_SEED_ABOVE nodes (0 here) both runs have
    # SCIP's cuts and the second another seed: the same optimum as one run.
    from jra_jax import generate
    from jra_jax.exact import solver as solver_module
    from jra_jax.exact.model import reconnection_problem
    from jra_jax.exact.solver import CUT_RACE_SEED

    monkeypatch.setattr(solver_module, "CUT_RACE_SEED_ABOVE", 0)
    monkeypatch.setattr(solver_module, "RACE_PSCOST_UP_TO", 0)
    seen, real = _spy_on_scip(monkeypatch)
    for seed in (3, 8):
        p = reconnection_problem(generate(12, seed))
        runs = [(kw.get("scip_cuts"), kw.get("random_seed")) for kw in _race_against_one_run(p, seen, real)]
        assert sorted(runs, key=str) == sorted([(True, None), (True, CUT_RACE_SEED)], key=str)


def test_a_single_scip_run_keeps_its_cuts_on_large_problems_with_optional_nodes(monkeypatch):
    # Without a race, SCIP's own cuts are on for problems with spare slots
    # above exact.solver.SLOT_SCIP_CUTS_ABOVE nodes (off below, as without
    # slots below SCIP_CUTS_ABOVE); either way the optimum is the same.
    from jra_jax.exact import solver as solver_module
    from jra_jax.exact.model import reconnection_problem
    from jra_jax.exact.solver import solve_problem
    from jra_jax.instance import generate_tray

    seen, _ = _spy_on_scip(monkeypatch)
    monkeypatch.setattr(solver_module, "INTEGRAL_LP_EXIT", False)  # the MIP always runs
    for seed in (1, 2):
        p = reconnection_problem(generate_tray(10, 3, 4, seed))
        assert p.optional is not None
        costs = []
        for above, expect in ((p.n_nodes - 1, True), (p.n_nodes, False)):
            monkeypatch.setattr(solver_module, "SLOT_SCIP_CUTS_ABOVE", above)
            seen.clear()
            res = solve_problem(p, time_limit=60, race=False)
            assert [kw.get("scip_cuts") for kw in seen] == [expect]
            assert res.status == "optimal"
            costs.append(res.objective)
        assert costs[0] == pytest.approx(costs[1], abs=1e-9)


def _spy_on_scip(monkeypatch):
    """Record the keyword arguments of every SCIP run (exact.lazy.solve_lazy); returns (calls, the real function)."""
    from jra_jax.exact import lazy as lazy_module

    seen: list[dict] = []
    real = lazy_module.solve_lazy

    def spy(*args, **kwargs):
        seen.append(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(lazy_module, "solve_lazy", spy)
    return seen, real


def _race_against_one_run(p, seen, real, scip_cuts: bool = True) -> list[dict]:
    """Race ``p`` (settings: light, SCIP's cuts off) and solve it in one run (light, ``scip_cuts``) with ``real``;
    assert the two agree and return the keyword arguments of the race's runs (from ``seen``, :func:`_spy_on_scip`)."""
    from jra_jax.exact.solver import _race

    one = real(p, [], 60, light=True, scip_cuts=scip_cuts)
    seen.clear()
    two = _race(p, [], 60, 1, {"light": True, "scip_cuts": False})
    _assert_race_matches_one_run(p, one, two)
    return list(seen)


def _assert_race_matches_one_run(p, one, two):
    assert one.reason == two.reason == "optimal"
    assert two.objective == pytest.approx(one.objective, abs=1e-9)
    assert two.bound <= two.objective + 1e-9
    assert not _subtours_of(p, two.x)


def _subtours_of(p, x):
    from jra_jax.exact.solver import _subtours

    return _subtours(p, x.astype(float))


def test_an_integral_lp_point_is_returned_without_the_mip(monkeypatch):
    """When the LP phase ends on an integral tour it is optimal: no SCIP run, the same optimum as with one."""
    import jra_jax.exact.solver as solver_module

    mip_runs, _ = _spy_on_scip(monkeypatch)
    skipped = 0
    for seed in range(12):
        inst = generate(int(3 + seed % 3), 300 + seed)  # 3-5 items: the brute force stays quick
        start = solve(inst, "merge", two_opt=False).tour
        prob = reconnection_problem(inst, start, np.arange(2 * inst.m))
        results = {}
        for exit_on in (True, False):
            monkeypatch.setattr(solver_module, "INTEGRAL_LP_EXIT", exit_on)
            before = len(mip_runs)
            res = solve_problem(prob, time_limit=30)
            assert res.status == OPTIMAL
            tour = expand(prob, res.chosen, inst.m)
            validate(tour, inst)
            results[exit_on] = (tour.cost(inst), len(mip_runs) - before)
        assert results[True][0] == pytest.approx(results[False][0], rel=1e-12)
        assert results[True][0] == pytest.approx(brute_force_optimum(inst)[0], rel=1e-9)
        skipped += results[True][1] < results[False][1]
    assert skipped > 0


def _lp_phase_cases():
    from jra_jax import Instance
    from jra_jax.instance import generate_tray

    rng = np.random.default_rng(7)
    load, empty = rng.random((9, 9)) * 2, rng.random((9, 9))
    load[8, 8] = 0.1
    return [generate(12, 3), generate(10, 4, types=2), Instance.from_matrices(load, empty),
            generate_tray(9, 3, 4, 5), generate_tray(8, 3, 4, 6, types=2)]


@pytest.mark.parametrize("case", range(5))
def test_warm_lp_phase_matches_the_cold_one(case, monkeypatch):
    # exact.solver._WarmModel (one HiGHS LP, rows appended) against _Model
    # (a fresh GLOP each round): the same LP bound on the whole instance, and
    # the exact method's optimum unchanged with every LP phase warm.
    from jra_jax.exact import solver as solver_module

    inst = _lp_phase_cases()[case]
    p = reconnection_problem(inst)
    monkeypatch.setattr(solver_module, "WARM_LP_NEEDS_SLOTS", False)  # every kind, not only trays
    bounds = []
    for warm_from in (10**9, 0):
        monkeypatch.setattr(solver_module, "WARM_LP_FROM_COLUMNS", warm_from)
        out = solver_module._lp_phase(p, [], lambda: 60.0, 1, "glop", 50)
        assert not out.infeasible and out.rc is not None and len(out.rc) == len(p.edges)
        bounds.append(out.bound)
    assert bounds[1] == pytest.approx(bounds[0], rel=1e-7)
    cold = solve(inst, "exact")
    monkeypatch.setattr(solver_module, "WARM_LP_FROM_COLUMNS", 0)
    warm = solve(inst, "exact")
    validate(warm.tour, inst)
    assert warm.status == cold.status == "optimal"
    assert warm.cost == pytest.approx(cold.cost, rel=1e-9)


def test_the_lp_phase_ends_once_its_bound_meets_the_hint():
    """All costs 0: the first LP's bound meets any tour, so no round cuts subtours off zero-cost points."""
    from jra_jax import Instance
    from jra_jax.exact import solver as solver_module
    from jra_jax.merge import initial_tour

    n = 40
    inst = Instance.from_matrices(np.zeros((n + 1, n + 1)), np.zeros((n + 1, n + 1)))
    p = reconnection_problem(inst, initial_tour(inst).tour, free=np.arange(2 * inst.m))
    out = solver_module._lp_phase(p, [], lambda: 60.0, 1, "glop", 50, enough=0.0)
    assert out.rounds == 1 and out.bound == pytest.approx(0.0, abs=1e-12)
    res = solve_problem(p, time_limit=60)
    assert res.status == OPTIMAL and res.objective == pytest.approx(0.0, abs=1e-12)
    g = generate(12, 2)  # a tour above the bound: the rounds run to the end as before
    q = reconnection_problem(g)
    full = solver_module._lp_phase(q, [], lambda: 60.0, 1, "glop", 50)
    capped = solver_module._lp_phase(q, [], lambda: 60.0, 1, "glop", 50, enough=full.bound * 0.5)
    assert capped.rounds <= full.rounds and capped.bound <= full.bound + 1e-9
