import numpy as np
import pytest

from jra_jax import Instance, Tour, generate, validate
from jra_jax.io import read_dataset
from jra_jax.kernels import merge_deltas, two_opt_deltas
from jra_jax.merge import initial_tour, label_cycles, two_way_assignment
from jra_jax.moves import interleave, two_opt_tour
from jra_jax.solve import solve

from conftest import brute_force_optimum


def test_two_way_assignment_gives_disjoint_cycles():
    inst = generate(40, 1)
    fw, bw = two_way_assignment(inst.costs)
    m = inst.m
    assert fw[m - 1] == m - 1  # the fixed pair is a forward edge
    assert sorted(fw) == list(range(m)) and sorted(bw) == list(range(m))
    forward = set(zip(range(m), fw))
    backward = set(zip(bw, range(m)))
    assert not forward & backward  # no edge used twice, so every cycle has >= 4 nodes
    ei = np.concatenate([np.arange(m), bw])
    ep = np.concatenate([fw, np.arange(m)])
    labels = label_cycles(ei, ep, m)
    # each cycle alternates and uses no edge twice: at least 2 items, so 4 edges
    assert np.bincount(labels)[np.unique(labels)].min() >= 4


def test_merge_deltas_match_direct_exchange():
    inst = generate(8, 4)
    fw, bw = two_way_assignment(inst.costs)
    m = inst.m
    ei = np.concatenate([np.arange(m), bw])
    ep = np.concatenate([fw, np.arange(m)])
    lab = label_cycles(ei, ep, m)
    mov = np.ones(2 * m, bool)
    mov[m - 1] = False
    d = np.asarray(merge_deltas(inst.costs, ei, ep, lab, mov))
    C = inst.costs
    for a in range(2 * m):
        for b in range(2 * m):
            if lab[a] == lab[b] or not (mov[a] and mov[b]):
                assert d[a, b] == np.inf
            else:
                ref = C[ei[a], ep[b]] + C[ei[b], ep[a]] - C[ei[a], ep[a]] - C[ei[b], ep[b]]
                assert d[a, b] == pytest.approx(ref, abs=1e-12)


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("n", [1, 2, 3, 17, 60])
def test_merge_valid_on_random(n, seed):
    inst = generate(n, seed)
    res = initial_tour(inst)
    validate(res.tour, inst)
    assert res.n_clc.min(initial=0) >= 0 and res.n_clc.max(initial=0) <= 2 * n + 1
    if res.n_cycles == 1:
        assert len(res.n_clc) == 0


def test_merge_valid_on_dataset(data_dir):
    for inst in list(read_dataset(data_dir / "n10_data.csv").values()) + list(
            read_dataset(data_dir / "n100_data.csv").values()):
        res = solve(inst, "merge")
        validate(res.tour, inst)
        assert res.stages[-1].cost <= res.stages[0].cost + 1e-12
        assert res.cost == pytest.approx(res.tour.cost(inst))


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_merge_is_feasible_and_no_better_than_exhaustive(n):
    for seed in range(3 if n == 5 else 6):
        inst = generate(n, 100 + seed)
        best, _ = brute_force_optimum(inst)
        for two_opt in (False, True):
            res = solve(inst, "merge", two_opt=two_opt)
            validate(res.tour, inst)
            assert res.cost >= best - 1e-9


def test_two_opt_deltas_are_true_cost_changes():
    inst = generate(9, 7)
    res = initial_tour(inst)
    seq = interleave(res.tour)
    d = np.asarray(two_opt_deltas(inst.costs, seq))
    base = res.tour.cost(inst)
    from jra_jax.tour import Tour
    L = len(seq)
    checked = 0
    for a in range(L):
        for b in range(L):
            if np.isfinite(d[a, b]):
                new = seq.copy()
                new[a + 1:b + 1] = seq[a + 1:b + 1][::-1]
                t = Tour.from_sequences(new[0::2], new[1::2])
                assert t.cost(inst) - base == pytest.approx(d[a, b], abs=1e-12)
                checked += 1
    assert checked > 0


def test_two_opt_never_worsens():
    for seed in range(5):
        inst = generate(30, seed)
        res = initial_tour(inst)
        tour, moves = two_opt_tour(inst, res.tour)
        validate(tour, inst)
        assert tour.cost(inst) <= res.tour.cost(inst) + 1e-12


def test_numpy_two_opt_makes_the_kernels_moves():
    """moves.two_opt_full (numpy, two (m, m) blocks) against kernels.two_opt ((2m)² deltas): the same
    tours and move counts, from merged and from random starts, Euclidean, Chebyshev and Manhattan."""
    import jax.numpy as jnp
    from jra_jax.kernels import two_opt
    from jra_jax.moves import two_opt_full

    rng = np.random.default_rng(7)
    cases = [generate(n, s) for n, s in ((3, 1), (4, 2), (12, 3), (57, 4), (130, 5))]
    cases += [generate(40, 6, metric="chebyshev"), generate(36, 7, metric="manhattan")]
    for inst in cases:
        starts = [initial_tour(inst).tour]
        n = inst.m - 1
        starts.append(Tour.from_sequences(np.append(n, rng.permutation(n)), np.append(n, rng.permutation(n))))
        for start in starts:
            seq = interleave(start)
            want, k = two_opt(jnp.asarray(inst.costs), jnp.asarray(seq))
            got, moves = two_opt_full(inst.costs, seq)
            assert np.array_equal(np.asarray(want), got)
            assert moves == int(k)
            tour = Tour.from_sequences(got[0::2], got[1::2])
            validate(tour, inst)
            assert tour.cost(inst) <= start.cost(inst) + 1e-12


def test_near_two_opt_deltas_equal_full_deltas():
    import jax.numpy as jnp
    from jra_jax.kernels import neighbour_lists, two_opt_near_deltas

    inst = generate(12, 3)
    seq = interleave(initial_tour(inst).tour)
    full = np.asarray(two_opt_deltas(inst.costs, seq))
    m = inst.m
    pos = np.zeros(2 * m, np.int64)
    pos[seq + m * (np.arange(2 * m) % 2)] = np.arange(2 * m)
    d, lo, hi = (np.asarray(a) for a in two_opt_near_deltas(
        inst.costs, jnp.asarray(seq), jnp.asarray(pos), neighbour_lists(jnp.asarray(inst.costs), m)))
    ok = np.isfinite(d)
    assert ok.any()
    assert np.allclose(d[ok], full[lo[ok], hi[ok]], atol=1e-12)
    # With every node as a neighbour, each valid full move appears (degenerate hi = lo + 1 aside).
    seen = set(zip(lo[ok].tolist(), hi[ok].tolist()))
    want = {(a, b) for a, b in zip(*np.nonzero(np.isfinite(full))) if b > a + 1}
    assert want <= seen


def test_near_two_opt_is_valid_and_with_all_neighbours_a_full_local_optimum():
    for seed in range(4):
        inst = generate(25, seed)
        start = initial_tour(inst).tour
        near, _ = two_opt_tour(inst, start, near=5)
        validate(near, inst)
        assert near.cost(inst) <= start.cost(inst) + 1e-12
        every, _ = two_opt_tour(inst, start, near=inst.m)
        d = np.asarray(two_opt_deltas(inst.costs, interleave(every)))
        assert d.min() >= -1e-9


def test_degenerate_geometry():
    pts = np.zeros((4, 2))
    for inst in (Instance(pts, pts), Instance(np.c_[np.arange(5.0), np.zeros(5)], np.c_[np.arange(5.0), np.zeros(5)])):
        res = solve(inst)
        validate(res.tour, inst)
    assert solve(Instance(pts, pts)).cost == 0.0


def test_near_merge_is_valid_and_equals_exact_with_all_neighbours():
    from jra_jax.merge import initial_tour

    for seed in range(3):
        inst = generate(30, seed)
        exact = initial_tour(inst, near=0)
        allnb = initial_tour(inst, near=2 * inst.m - 1)
        few = initial_tour(inst, near=4)
        validate(few.tour, inst)
        validate(allnb.tour, inst)
        assert allnb.tour.cost(inst) == pytest.approx(exact.tour.cost(inst), rel=1e-12)
        assert few.n_cycles == exact.n_cycles


def test_bucketed_batch_two_opt_equals_single_runs():
    from jra_jax.moves import bucket, two_opt_batch

    assert [bucket(m) for m in (1, 16, 17, 33, 64, 65)] == [16, 16, 32, 64, 64, 128]
    insts = [generate(n, 50 + n) for n in (3, 9, 14, 15, 22, 40)]
    tours = [initial_tour(x).tour for x in insts]
    for x, t, (got, moves) in zip(insts, tours, two_opt_batch(insts, tours)):
        validate(got, x)
        single, _ = two_opt_tour(x, t, near=0)
        assert got.cost(x) == pytest.approx(single.cost(x), abs=1e-9)
        assert got.cost(x) <= t.cost(x) + 1e-12


def test_padded_instance_keeps_the_tour_cost():
    from jra_jax.moves import _padded, _unpadded

    inst = generate(10, 3)
    tour = initial_tour(inst).tour
    costs, seq = _padded(inst, tour, 16)
    L = len(seq)
    cost = sum(costs[seq[p], seq[(p + 1) % L]] if p % 2 == 0 else costs[seq[(p + 1) % L], seq[p]] for p in range(L))
    assert cost == pytest.approx(tour.cost(inst), abs=1e-12)
    back = _unpadded(seq, inst.m)
    assert np.array_equal(back.q_I, tour.q_I) and np.array_equal(back.q_P, tour.q_P)
    # m=2 padded to 3: a lone dummy between p0 and p1 leaves two placeholders adjacent.
    assert _unpadded(np.array([0, 0, 2, 1, 1, 2]), 2) is None
    ok = _unpadded(np.array([0, 0, 1, 2, 2, 1]), 2)
    assert list(ok.q_I) == [0, 1] or list(ok.q_I) == [1, 0]


# The paper's Table "Results for n = 300", column L_merge, rows 1-3 (= experiments 1000-1002),
# printed to four decimals.
PAPER_L_MERGE = {1000: 42.4578, 1001: 33.7769, 1002: 34.8066}


@pytest.mark.parametrize("experiment", sorted(PAPER_L_MERGE))
def test_merge_reproduces_the_papers_merge_costs(data_dir, experiment):
    inst = read_dataset(data_dir / "n300_data.csv")[experiment]
    res = initial_tour(inst, near=0)
    validate(res.tour, inst)
    # Half a unit in the fourth decimal, plus room for the last bit of the paper's rounding.
    assert abs(res.tour.cost(inst) - PAPER_L_MERGE[experiment]) <= 5.5e-5


@pytest.mark.parametrize("near", [0, 16])
def test_the_numpy_merge_makes_the_kernels_exchanges(near):
    """greedy_merge_numpy (used while a kernel compiles under a clock) gives the JAX kernels' cycle and log."""
    import jax.numpy as jnp

    from jra_jax.kernels import greedy_merge, greedy_merge_near
    from jra_jax.merge import near_slots, greedy_merge_numpy, label_cycles, two_way_assignment

    for seed in range(4):
        inst = generate(40 + 7 * seed, seed)
        m, costs = inst.m, np.asarray(inst.costs)
        forward, backward = two_way_assignment(costs)
        ei = np.concatenate([np.arange(m), backward])
        ep = np.concatenate([forward, np.arange(m)])
        label = label_cycles(ei, ep, m)
        movable = np.ones(2 * m, bool)
        movable[m - 1] = False
        args = (costs, ei, ep, label, movable)
        if near:
            nb = np.asarray(near_slots(inst, ei, ep, near), np.int64)
            want = greedy_merge_near(*(jnp.asarray(a) for a in args), jnp.asarray(nb))
            got = greedy_merge_numpy(*args, near=nb)
        else:
            want = greedy_merge(*(jnp.asarray(a) for a in args))
            got = greedy_merge_numpy(*args)
        assert int(got[3]) == int(want[3])
        for a, b in zip(got[:3], want[:3]):
            assert np.array_equal(np.asarray(a), np.asarray(b))


def test_a_merge_under_a_clock_gives_the_same_tour_while_its_kernel_compiles():
    from jra_jax.compiled import wait_all
    from jra_jax.merge import initial_tour
    from jra_jax.stop import MaxRuntime

    inst = generate(57, 8)  # a size no other test compiles
    ref = initial_tour(inst, near=16)
    stop = MaxRuntime(60.0)
    stop.start()
    for _ in range(2):  # the numpy merge first, then (once compiled) the kernel
        res = initial_tour(inst, near=16, stop=stop)
        assert np.array_equal(res.tour.q_I, ref.tour.q_I) and np.array_equal(res.tour.q_P, ref.tour.q_P)
        assert np.array_equal(res.n_clc, ref.n_clc) and res.n_cycles == ref.n_cycles
        wait_all()


def _directed_merge_reference(instance):
    """directed_initial_tour's greedy with every change matrix recomputed whole each step: (tour, touched)."""
    from jra_jax.merge import _cycle_labels, assign

    m, n = instance.m, instance.n
    L, E = instance.load, instance.empty
    forward = assign(L, "carry")
    sigma = assign(E, "empty")[forward]
    label = _cycle_labels(sigma)
    same = instance.compatible[:, forward]
    movable = np.ones(m, bool)
    movable[n] = False
    touched = []
    for _ in range(int(label.max())):
        f, s_ = forward, sigma
        own_e = E[f, s_]
        d_empty = E[f[:, None], s_[None, :]] + E[f[None, :], s_[:, None]] - own_e[:, None] - own_e[None, :]
        own_l = L[np.arange(m), f]
        d_carry = L[np.arange(m)[:, None], f[None, :]] + L[np.arange(m)[None, :], f[:, None]] \
            - own_l[:, None] - own_l[None, :]
        d_carry = np.where(same & same.T & movable[:, None] & movable[None, :], d_carry, np.inf)
        delta = np.minimum(d_empty, d_carry)
        delta[label[:, None] == label[None, :]] = np.inf
        a, b = np.unravel_index(int(np.argmin(delta)), delta.shape)
        if d_carry[a, b] < d_empty[a, b]:
            forward = forward.copy()
            forward[a], forward[b] = forward[b], forward[a]
        touched.append(np.array([a, b, s_[a], s_[b], m + f[a], m + f[b]]))
        sigma = sigma.copy()
        sigma[a], sigma[b] = sigma[b], sigma[a]
        label[label == label[b]] = label[a]
    q_I = np.empty(m, np.int64)
    q_I[0] = n
    for k in range(1, m):
        q_I[k] = sigma[q_I[k - 1]]
    return Tour.from_sequences(q_I, forward[q_I]), np.unique(np.concatenate(touched)) if touched else np.zeros(0)


def test_directed_merge_updates_equal_whole_recomputation():
    """The directed merge updates its change matrices in the two rows and columns a step touches; the
    greedy must stay the one that recomputes them whole: the same tour and the same touched nodes."""
    rng = np.random.default_rng(11)
    cases = [generate(n, s, types=k) for n, s, k in ((6, 1, 2), (40, 2, 3), (120, 3, 5), (200, 4, 4))]
    cases += [generate(n, s, carry_factor=c) for n, s, c in ((30, 5, 1.5), (150, 6, 2.0))]
    cases += [generate(60, 7, types=2, closed=False)]
    cases += [Instance.from_matrices(rng.random((n + 1, n + 1)), rng.random((n + 1, n + 1))) for n in (9, 70)]
    for inst in cases:
        got = initial_tour(inst)
        want, touched = _directed_merge_reference(inst)
        assert np.array_equal(got.tour.q_I, want.q_I) and np.array_equal(got.tour.q_P, want.q_P)
        assert np.array_equal(got.n_clc, touched)
        validate(got.tour, inst)



@pytest.mark.parametrize("kw", [dict(), dict(types=3), dict(carry_factor=1.5)])
def test_assignments_side_by_side_give_the_same_merge(monkeypatch, kw):
    """threads=2 runs the independent assignments in a thread: the same tour and bound as one thread."""
    import jra_jax.merge as merge

    monkeypatch.setattr(merge, "PARALLEL_ASSIGN_FROM_PAIRS", 1)
    inst = generate(25, 3, **kw)
    one, two = initial_tour(inst, threads=1), initial_tour(inst, threads=2)
    validate(two.tour, inst)
    assert np.array_equal(one.tour.q_I, two.tour.q_I) and np.array_equal(one.tour.q_P, two.tour.q_P)
    assert one.lower_bound == two.lower_bound
