import numpy as np
import pytest

from jra_jax import TourError, Tour, generate, validate
from jra_jax.tour import tour_from_global_edges


def random_tour(m, rng):
    q_I = np.concatenate([[m - 1], rng.permutation(m - 1)])
    q_P = np.concatenate([[m - 1], rng.permutation(m - 1)])
    return Tour.from_sequences(q_I, q_P)


def test_edges_round_trip_through_cyclepath():
    rng = np.random.default_rng(0)
    for m in (2, 3, 5, 12):
        t = random_tour(m, rng)
        e = t.edges()
        back = Tour.from_edges(m, e[rng.permutation(len(e))])
        assert np.array_equal(back.q_I, t.q_I) and np.array_equal(back.q_P, t.q_P)


def test_rotation_and_reversal_canonicalise():
    rng = np.random.default_rng(1)
    t = random_tour(6, rng)
    rolled = Tour.from_sequences(np.roll(t.q_I, 2), np.roll(t.q_P, 2))
    assert np.array_equal(rolled.q_I, t.q_I) and np.array_equal(rolled.q_P, t.q_P)
    rev = Tour.from_sequences(t.q_I[::-1], np.roll(t.q_P[::-1], -1))
    assert np.array_equal(rev.q_I, t.q_I) and np.array_equal(rev.q_P, t.q_P)


def test_cost_and_sequence_agree():
    inst = generate(6, 2)
    t = random_tour(inst.m, np.random.default_rng(2))
    seq = t.sequence()
    assert seq[0] == 2 * inst.n + 1 and seq[-1] == inst.n and len(seq) == 2 * inst.m
    xy = np.vstack([inst.item_xy, inst.place_xy])
    pts = xy[seq]
    walk = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum() + np.linalg.norm(pts[-1] - pts[0])
    assert t.cost(inst) == pytest.approx(walk, rel=1e-12)
    assert {tuple(e) for e in t.global_edges()} >= {(inst.n, 2 * inst.n + 1)}


def test_checker_rejects_broken_tours():
    m = 5
    t = random_tour(m, np.random.default_rng(3))
    e = t.edges()
    with pytest.raises(TourError, match="edges"):
        Tour.from_edges(m, e[:-1])
    bad = e.copy()
    bad[3, 1] = bad[4, 1] if bad[4, 1] != bad[3, 1] else (bad[3, 1] + 1) % m
    with pytest.raises(TourError):
        Tour.from_edges(m, bad)
    # two subtours: 0-0-1-1-0 and 2-2-3-3-4-4-2 cannot hold the fixed pair (4, 4) in one cycle
    sub = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [2, 2], [3, 2], [3, 3], [4, 3], [4, 4], [2, 4]])
    with pytest.raises(TourError, match="subtour"):
        Tour.from_edges(m, sub)
    with pytest.raises(TourError, match="permutation"):
        Tour.from_sequences([4, 0, 0, 1, 2], [4, 0, 1, 2, 3])
    with pytest.raises(TourError, match="fixed"):
        Tour.from_sequences([4, 0, 1, 2, 3], [0, 1, 4, 2, 3])
    inst = generate(4, 0)
    with pytest.raises(TourError, match="pairs"):
        validate(random_tour(6, np.random.default_rng(0)), inst)


def test_global_edges_validation():
    inst = generate(3, 0)
    t = random_tour(inst.m, np.random.default_rng(4))
    assert np.array_equal(tour_from_global_edges(inst, t.global_edges()).q_P, t.q_P)
    bad = t.global_edges().copy()
    bad[0, 1] = 0
    with pytest.raises(TourError, match="placeholder ids"):
        tour_from_global_edges(inst, bad)
