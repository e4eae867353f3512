import numpy as np
import pytest

from jra_jax import generate, validate
from jra_jax.io import read_dataset
from jra_jax.kernels import circle_members, nearest_candidates
from jra_jax.large_alpha import large_alpha
from jra_jax.merge import initial_tour
from jra_jax.polish import adaptive_radius, circles, slppr_pass, waypoints
from jra_jax.ppr import jar_merge, ppr
from jra_jax.solve import solve

from conftest import brute_force_optimum


def _directed_tours(load, empty):
    """Every tour of a directed instance as (cost, set of (kind, item, column) arcs), by enumeration."""
    import itertools

    n = load.shape[0] - 1
    for qi in itertools.permutations(range(n)):
        for qp in itertools.permutations(range(n)):
            arcs = {(0, n, n), (1, qi[0], n), (1, n, qp[-1])}
            arcs |= {(0, i, p) for i, p in zip(qi, qp)}
            arcs |= {(1, qi[k + 1], qp[k]) for k in range(n - 1)}
            cost = sum(load[i, p] if k == 0 else empty[p, i] for k, i, p in arcs)
            yield cost, arcs


def test_ppr_never_worse_and_valid_for_random_free_sets():
    rng = np.random.default_rng(1)
    inst = generate(30, 5)
    tour = initial_tour(inst).tour
    start_goal_seen = False
    for trial in range(25):
        k = int(rng.integers(1, 25))
        free = rng.choice(2 * inst.m, size=k, replace=False)
        if trial % 5 == 0:  # force the start/goal pair into V_S
            free = np.unique(np.concatenate([free, [inst.n, 2 * inst.m - 1]]))
        start_goal_seen |= inst.n in free and 2 * inst.m - 1 in free
        res = ppr(inst, tour, free, time_limit=30)
        validate(res.tour, inst)
        assert res.tour.cost(inst) <= tour.cost(inst) + 1e-12
        assert res.improved == (res.tour.cost(inst) < tour.cost(inst) - 1e-9 * tour.cost(inst))
        assert res.lower_bound <= res.tour.cost(inst) + 1e-9
        # The fixed pair survives every reconnection.
        assert (inst.n, inst.n) in {tuple(e) for e in res.tour.edges()}
        tour = res.tour
    assert start_goal_seen


@pytest.mark.parametrize("n", [3, 4, 5])
def test_ppr_on_all_nodes_equals_exhaustive(n):
    inst = generate(n, 40 + n)
    best, _ = brute_force_optimum(inst)
    start = initial_tour(inst).tour
    res = ppr(inst, start, np.arange(2 * inst.m))
    assert res.status == "optimal"
    assert res.tour.cost(inst) == pytest.approx(best, rel=1e-9, abs=1e-12)


def test_jar_merge_and_polish_improve_monotonically():
    inst = generate(60, 3)
    merged = initial_tour(inst)
    jar = jar_merge(inst, merged)
    validate(jar.tour, inst)
    assert jar.tour.cost(inst) <= merged.tour.cost(inst) + 1e-12
    tour, info = slppr_pass(inst, jar.tour, radius=adaptive_radius(inst.n, 8), step=3)
    validate(tour, inst)
    assert tour.cost(inst) <= jar.tour.cost(inst) + 1e-12
    assert info.regions == len(waypoints(jar.tour, 3))
    assert info.cost == pytest.approx(tour.cost(inst))


def test_circle_members_match_numpy():
    inst = generate(40, 9)
    tour = initial_tour(inst).tour
    centres = inst.item_xy[waypoints(tour, 4)]
    got = circles(inst, centres, 0.2)
    pts = np.concatenate([inst.item_xy, inst.place_xy])
    for c, members in zip(centres, got):
        ref = np.flatnonzero(np.linalg.norm(pts - c, axis=1) <= 0.2)
        assert np.array_equal(members, ref)
    assert np.asarray(circle_members(centres, pts, 0.0)).sum() >= len(centres)  # each centre is an item


def test_nearest_candidates_match_numpy():
    inst = generate(25, 2)
    C = inst.costs
    got = np.asarray(nearest_candidates(C, 4))
    ref = np.zeros_like(got)
    for i in range(inst.m):
        ref[i, np.argsort(C[i])[:4]] = True
        ref[np.argsort(C[:, i])[:4], i] = True
    assert np.array_equal(got, ref)


def test_large_alpha_keeps_enough_edges():
    inst = generate(40, 11)
    tour = solve(inst, "merge").tour
    for alpha in (0.05, 0.2):
        res = large_alpha(inst, tour, alpha, k=6, time_limit=60)
        validate(res.tour, inst)
        shared = {tuple(e) for e in res.tour.edges()} & {tuple(e) for e in tour.edges()}
        assert len(shared) >= int(np.ceil(2 * inst.m * (1 - alpha) - 1e-9))
        assert res.tour.cost(inst) <= tour.cost(inst) + 1e-12


def test_paper_method_stages_and_validity(data_dir):
    inst = read_dataset(data_dir / "n100_data.csv")[1000]
    res = solve(inst, "paper", polish_rounds=1, alpha=0.05)
    names = [s.name for s in res.stages]
    assert names == ["merge", "2-opt", "JAR-merge", "polish 1", "bound", "large α=0.05"]
    costs = [s.cost for s in res.stages]
    assert all(b <= a + 1e-12 for a, b in zip(costs, costs[1:]))
    assert res.cost == pytest.approx(costs[-1])


def test_paper_method_rejects_unknown_option():
    from jra_jax.errors import InputError

    with pytest.raises(InputError, match="unknown option"):
        solve(generate(5, 0), "paper", radiuss=0.3)


@pytest.mark.parametrize("family", ["carry", "typed", "matrices"])
def test_directed_ppr_reverses_kept_paths_exactly(family):
    """PPR on a directed instance keeps the pairs outside V_S, but may travel a kept path backwards.

    With reversible paths (``reversible=True``) its optimum is the cheapest tour holding
    every kept pair in either kind; one-way paths give the cheapest holding
    them in their own kinds. Both by enumeration, on both exact backends.
    """
    from jra_jax import Instance, Tour
    from jra_jax.instance import with_carry_factor

    rng = np.random.default_rng({"carry": 3, "typed": 4, "matrices": 5}[family])
    n = 4
    reversed_better = 0
    for trial in range(6):
        if family == "carry":
            inst = with_carry_factor(generate(n, 60 + trial), 1.5)
        elif family == "typed":
            inst = generate(n, 60 + trial, types=2)
            if inst.kinds == 1:  # both types drew the same side: an untyped instance
                continue
        else:
            inst = Instance.from_matrices(rng.uniform(0.1, 1, (n + 1, n + 1)), rng.uniform(0.1, 1, (n + 1, n + 1)))
        arc = np.asarray(inst.arc_costs)  # local columns, as the tour's
        tours = list(_directed_tours(arc[0], arc[1].T))
        feasible = [(c, a) for c, a in tours if np.isfinite(c)]
        start = max(feasible, key=lambda t: t[0])[1]  # the dearest tour: much to gain
        tour = Tour.from_edges(inst.m, np.array(sorted((i, p) for _, i, p in start)))
        free = rng.choice(2 * inst.m, size=3, replace=False)
        kept = {(k, i, p) for k, i, p in tour.kind_edges(2).tolist()
                if not ({i, p + inst.m} & set(free.tolist())) or (i, p) == (n, n)}
        best_pairs = min(c for c, a in feasible if {(i, p) for _, i, p in kept} <= {(i, p) for _, i, p in a})
        best_kinds = min(c for c, a in feasible if kept <= a)
        for backend in ("mip", "cpsat"):
            for flag, want in ((True, best_pairs), (False, best_kinds)):
                res = ppr(inst, tour, free, backend=backend, reversible=flag)
                validate(res.tour, inst)
                assert res.status == "optimal"
                assert res.tour.cost(inst) == pytest.approx(min(want, tour.cost(inst)), rel=1e-9)
        reversed_better += best_pairs < best_kinds - 1e-9
    assert reversed_better  # the test sees reversals that pay
