import numpy as np

from jra_jax import generate
from jra_jax.kernels import batch_distance_matrix, distance_matrix


def test_batch_distances_equal_per_instance():
    insts = [generate(12, s) for s in range(4)]
    A = np.stack([i.item_xy for i in insts])
    B = np.stack([i.place_xy for i in insts])
    batch = np.asarray(batch_distance_matrix(A, B))
    for k, inst in enumerate(insts):
        assert np.allclose(batch[k], inst.costs, atol=1e-14)
        assert np.allclose(np.asarray(distance_matrix(inst.item_xy, inst.place_xy)), inst.costs)
    assert batch.dtype == np.float64
