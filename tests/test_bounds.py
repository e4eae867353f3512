import numpy as np
import pytest

from jra_jax import generate
from jra_jax.bounds import subtour_bound
from jra_jax.kernels import reduced_costs
from jra_jax.errors import InputError
from jra_jax.io import check_optimum, read_dataset, read_optimal
from jra_jax.solve import solve
from jra_jax.tour import tour_from_global_edges

from conftest import brute_force_optimum


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_bound_below_exhaustive_optimum(n):
    for seed in range(3):
        inst = generate(n, 70 + seed)
        best, _ = brute_force_optimum(inst)
        b = subtour_bound(inst, k=2)
        assert b.value <= best + 1e-9
        assert b.value > 0


@pytest.mark.parametrize("solver", ["HIGHS-WARM", "HIGHS", "CLARABEL"])
def test_bound_below_known_optimum_and_fixing_keeps_optimal_edges(data_dir, solver):
    data = read_dataset(data_dir / "n100_data.csv")
    for exp, known in read_optimal(data_dir / "n100_optimal.csv").items():
        inst = data[exp]
        check_optimum(inst, known)
        heur = solve(inst, "merge").tour
        b = subtour_bound(inst, heur, solver=solver)
        assert b.value <= known.cost * (1 + 1e-9)
        # Within 0.5 % on these instances: a loose check that the LP is the subtour LP.
        assert b.value >= known.cost * 0.995
        opt = tour_from_global_edges(inst, known.edges)
        survivors = b.surviving_edges(inst, heur.cost(inst))
        e = opt.edges()
        assert survivors[0, e[:, 0], e[:, 1]].all()
        assert survivors.sum() < 0.5 * inst.m ** 2  # fixing removes most pairs


def test_warm_lp_equals_cvxpy_lp():
    # Same LP, same separation: the warm-started highspy model and the cvxpy
    # rebuild must reach the same optimum (their duals may differ).
    for seed in range(3):
        inst = generate(40, 200 + seed)
        tour = solve(inst, "merge").tour
        warm = subtour_bound(inst, tour, solver="HIGHS-WARM", comb_rounds=0, path_rounds=0)
        cold = subtour_bound(inst, tour, solver="HIGHS")
        assert warm.value == pytest.approx(cold.value, rel=1e-8)
        assert warm.lp_value == pytest.approx(warm.value, rel=1e-8)
        # Combs only add rows: never a weaker bound, never above the optimum.
        with_combs = subtour_bound(inst, tour)
        assert with_combs.value >= warm.value - 1e-9


def test_bound_time_limit_still_valid():
    inst = generate(150, 4)
    tour = solve(inst, "merge").tour
    b = subtour_bound(inst, tour, time_limit=1e-3)
    assert b.rounds == 1
    assert b.value <= subtour_bound(inst, tour).value + 1e-9


def test_reduced_costs_match_direct_formula():
    rng = np.random.default_rng(0)
    m = 7
    c = rng.random((m, m))
    yi, yp = rng.normal(size=m), rng.normal(size=m)
    S = rng.random((3, 2 * m)) < 0.5
    w = rng.random(3)
    got = np.asarray(reduced_costs(c, yi, yp, S[:, :m], S[:, m:], w))
    ref = c - yi[:, None] - yp[None, :]
    for s in range(3):
        ref -= w[s] * (S[s, :m][:, None] != S[s, m:][None, :])
    assert np.allclose(got, ref)


def test_sparse_pricing_equals_the_dense_kernel():
    # _priced splits the cut term into dense node weights and a sparse
    # both-ends product; it must give the kernel's matrix, zero duals included.
    from jra_jax.bounds import _priced

    rng = np.random.default_rng(1)
    for m, s in ((9, 5), (30, 40), (12, 0)):
        c = rng.random((m, m))
        yi, yp = rng.normal(size=m), rng.normal(size=m)
        S = rng.random((s, 2 * m)) < rng.random((s, 1))
        w = np.where(rng.random(s) < 0.3, 0.0, rng.random(s))
        ref = np.asarray(reduced_costs(c, yi, yp, S[:, :m], S[:, m:], w)) if s else c - yi[:, None] - yp[None, :]
        assert np.allclose(_priced(c[None], yi[None], yp[None], S, w)[0], ref, atol=1e-12)


@pytest.mark.parametrize("kinds", [1, 2])
def test_blockwise_pricing_equals_the_dense_path(monkeypatch, kinds):
    # _price_blocks must give _lagrangian's value and the same new pairs as
    # the dense reduced costs, with cuts, combs, path-cover rows, forbidden
    # arcs and blocks that split the items.
    from jra_jax import bounds
    from jra_jax.combs import Comb

    monkeypatch.setattr(bounds, "PRICE_BLOCK", 7 * kinds * 31)
    rng = np.random.default_rng(3 + kinds)
    m = mp = 31
    N = m + mp
    c = rng.random((kinds, m, mp))
    c[rng.random(c.shape) < 0.1] = np.inf
    yi, yp = rng.normal(size=(kinds, m)) * 0.3, rng.normal(size=(kinds, mp)) * 0.3
    S = rng.random((6, N)) < rng.random((6, 1))
    w = np.where(rng.random(6) < 0.3, 0.0, rng.random(6))
    combs = [Comb(rng.random(N) < 0.3, tuple(rng.random(N) < 0.1 for _ in range(3))) for _ in range(2)]
    sets = np.concatenate([cb.sets() for cb in combs])
    row = np.repeat(np.arange(2), [len(cb.sets()) for cb in combs])
    comb_rows = (sets, row, np.array([cb.rhs for cb in combs]), -rng.random(2))
    cand = rng.random(c.shape) < 0.2
    cand[0, m - 1, mp - 1] = True
    fixed = (0, m - 1, mp - 1)
    # Path-cover rows: pairs of one kind each, several rows sharing a pair.
    on = np.argwhere(np.isfinite(c))
    path_pairs = on[rng.choice(len(on), 40)]
    path_rows = (path_pairs, np.repeat(np.arange(8), 5), rng.random(40), -rng.random(8))
    for rows, paths in ((None, None), (comb_rows, None), (None, path_rows), (comb_rows, path_rows)):
        rc = bounds._with_paths(bounds._with_combs(bounds._priced(c, yi, yp, S, w), rows), paths)
        want = bounds._lagrangian(rc, yi, yp, w, fixed, combs=rows, paths=paths)
        got, pairs = bounds._price_blocks(c, yi, yp, S, w, rows, cand, -0.05, fixed, paths)
        assert got == pytest.approx(want, rel=1e-12, abs=1e-12)
        assert np.array_equal(pairs, np.argwhere((rc < -0.05) & ~cand))


def test_bound_is_valid_for_arbitrary_duals():
    # L(y, w) bounds every tour for any y and w >= 0: check on a tiny instance.
    from jra_jax.bounds import _lagrangian

    inst = generate(4, 3)
    best, _ = brute_force_optimum(inst)
    rng = np.random.default_rng(5)
    m = inst.m
    for _ in range(20):
        yi, yp = rng.normal(size=m), rng.normal(size=m)
        S = rng.random((2, 2 * m)) < 0.5
        w = rng.random(2)
        rc = np.asarray(reduced_costs(inst.costs, yi, yp, S[:, :m], S[:, m:], w))
        assert _lagrangian(rc[None], yi, yp, w, (0, m - 1, m - 1)) <= best + 1e-9


def test_unknown_lp_solver():
    with pytest.raises(InputError, match="LP solver"):
        subtour_bound(generate(3, 0), solver="NOPE")


@pytest.mark.parametrize("n", [2, 4, 5])
def test_auto_certifies_exhaustive_optimum(n):
    inst = generate(n, 90 + n)
    best, _ = brute_force_optimum(inst)
    res = solve(inst, "auto")
    assert res.status == "optimal"
    assert res.cost == pytest.approx(best, rel=1e-9, abs=1e-12)
    assert res.lower_bound == pytest.approx(res.cost)
    assert res.gap == pytest.approx(0.0, abs=1e-9)
    routed = solve(inst, "auto", route="certify")  # the bound-then-certify route
    assert routed.status == "optimal"
    assert routed.cost == pytest.approx(best, rel=1e-9, abs=1e-12)


def test_auto_certifies_known_optimum(data_dir):
    data = read_dataset(data_dir / "n100_data.csv")
    known = read_optimal(data_dir / "n100_optimal.csv")[1000]
    res = solve(data[1000], "auto")
    assert res.status == "optimal"
    assert res.cost == pytest.approx(known.cost, rel=1e-6)
    assert res.lower_bound <= known.cost * (1 + 1e-9)
    # The bound-then-certify route, which auto takes from 150 pairs up.
    routed = solve(data[1000], "auto", route="certify", polish_rounds=1, jar_merge=True)
    assert routed.status == "optimal" and routed.cost == pytest.approx(known.cost, rel=1e-6)
    assert "bound" in [s.name for s in routed.stages] and "certify" in [s.name for s in routed.stages]


def test_both_ends_dense_and_sparse_agree(monkeypatch):
    """The pairs with both ends in weighted node sets: the dense product (small sizes) equals the sparse one."""
    import jra_jax.bounds as bounds_module

    rng = np.random.default_rng(7)
    for m, mp in ((6, 6), (9, 13)):  # square, and more placeholder columns than items (spares)
        sets = rng.random((5, m + mp)) < 0.4
        weight = rng.normal(size=5)
        out = {}
        for name, limit in (("dense", 1 << 30), ("sparse", 0)):
            monkeypatch.setattr(bounds_module, "BOTH_ENDS_DENSE_UP_TO", limit)
            both = bounds_module._both_ends(sets, weight, m, mp)
            M = np.zeros((m, mp))
            np.add.at(M, (both.row, both.col), both.data)
            out[name] = M
        expected = np.einsum("r,ri,rj->ij", weight, sets[:, :m].astype(float), sets[:, m:].astype(float))
        assert np.allclose(out["dense"], expected) and np.allclose(out["sparse"], expected)
