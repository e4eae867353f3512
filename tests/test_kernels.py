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
