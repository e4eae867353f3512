import numpy as np

from jra_jax import generate
from jra_jax.kernels import batch_distance_matrix, distance_matrix


def test_batch_distances_equal_per_instance():
    insts = [generate(12, s) for s in range(4)]
    A = np.stack([i.item_xy for i in insts])
    B = np.stack([i.place_xy for i in insts])
    batch = np.asarray(batch_distance_matrix(A, B))
    for k, inst in enumerate(insts):
        # An independent reference: the same distances by explicit loops.
        ref = np.array([[np.hypot(*(a - b)) for b in inst.place_xy] for a in inst.item_xy])
        assert np.allclose(batch[k], ref, rtol=0, atol=1e-14)
        assert np.allclose(np.asarray(distance_matrix(inst.item_xy, inst.place_xy)), ref, rtol=0, atol=1e-14)
        assert np.allclose(inst.costs, ref, rtol=0, atol=1e-14)
    assert batch.dtype == np.float64


def test_metric_matrices_equal_loops():
    from jra_jax.kernels import metric_matrix

    inst = generate(9, 2)
    A, B = inst.item_xy, inst.place_xy
    man = np.array([[abs(a - b).sum() for b in B] for a in A])
    che = np.array([[abs(a - b).max() for b in B] for a in A])
    assert np.allclose(np.asarray(metric_matrix(A, B, "manhattan")), man, rtol=0, atol=1e-14)
    assert np.allclose(np.asarray(metric_matrix(A, B, "chebyshev")), che, rtol=0, atol=1e-14)
    assert np.allclose(generate(9, 2, metric="chebyshev").costs, che, rtol=0, atol=1e-14)


def test_instance_distances_equal_the_jax_kernels():
    """Instances compute their costs in numpy (instance.metric_distances); the batch kernels in JAX."""
    from jra_jax.instance import metric_distances
    from jra_jax.kernels import metric_matrix

    rng = np.random.default_rng(3)
    for p, q in ((1, 1), (7, 9), (101, 101), (230, 260)):
        A, B = rng.random((p, 2)) * 10 - 3, rng.random((q, 2))
        for metric in ("manhattan", "chebyshev"):
            assert np.array_equal(metric_distances(A, B, metric), np.asarray(metric_matrix(A, B, metric)))
        # XLA may fuse the Euclidean multiply-add, which rounds once less: an ulp at most.
        for got in (metric_distances(A, B), metric_distances(A, B, "euclidean")):
            assert np.allclose(got, np.asarray(distance_matrix(A, B)), rtol=2.3e-16, atol=0)


def test_numpy_nearest_sets_equal_the_jitted_kernels():
    # nearest_pairs and nearest_lists (argpartition, in blocks) replace
    # lax.top_k outside jit; without ties they must pick the same pairs,
    # and forbidden (inf) pairs never.
    import jax.numpy as jnp

    from jra_jax import nearest
    from jra_jax.kernels import nearest_candidates, neighbour_lists
    from jra_jax.nearest import nearest_lists, nearest_pairs

    rng = np.random.default_rng(7)
    for m, k in ((1, 1), (5, 3), (40, 8), (40, 40)):
        c = rng.random((m, m))
        assert np.array_equal(nearest_pairs(c, k)[0], np.asarray(nearest_candidates(jnp.asarray(c), k)))
        assert np.array_equal(nearest_lists(c, k), np.asarray(neighbour_lists(jnp.asarray(c), k)))
    nearest._BLOCK, old = 37, nearest._BLOCK  # several row blocks
    try:
        c = rng.random((2, 30, 34))
        c[rng.random(c.shape) < 0.3] = np.inf
        got = nearest_pairs(c, 4)
        assert not got[~np.isfinite(c)].any()
        for kind in range(2):
            for i in range(30):
                row = np.argsort(c[kind, i])[:4]
                assert got[kind, i, row[np.isfinite(c[kind, i, row])]].all()
            for j in range(34):
                col = np.argsort(c[kind, :, j])[:4]
                assert got[kind, col[np.isfinite(c[kind, col, j])], j].all()
            assert got[kind].sum() <= 4 * (30 + 34)
    finally:
        nearest._BLOCK = old
