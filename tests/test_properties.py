"""Property tests (hypothesis): small random instances and random file damage."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jra_jax import Instance, JRAError, validate
from jra_jax.bounds import subtour_bound
from jra_jax.io import read_dataset, read_json, read_optimal
from jra_jax.result import result_from_dict
from jra_jax.solve import solve

from conftest import brute_force_optimum

coord = st.floats(min_value=0.0, max_value=1.0, allow_nan=False, allow_infinity=False)


@st.composite
def small_instances(draw, max_n=4):
    n = draw(st.integers(min_value=1, max_value=max_n))
    pts = draw(st.lists(st.tuples(coord, coord), min_size=2 * n, max_size=2 * n))
    # Snap some points onto a grid so duplicates and collinear points occur.
    pts = np.array(pts)
    if draw(st.booleans()):
        pts = np.round(pts * 2) / 2
    return Instance(pts[:n], pts[n:])


SLOW = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SLOW
@given(small_instances())
def test_exact_equals_exhaustive_and_bounds_sandwich(inst):
    best, _ = brute_force_optimum(inst)
    exact = solve(inst, "exact")
    validate(exact.tour, inst)
    assert exact.status == "optimal"
    assert exact.cost == pytest.approx(best, rel=1e-9, abs=1e-9)
    heur = solve(inst, "merge")
    assert heur.cost >= best - 1e-9
    assert subtour_bound(inst).value <= best + 1e-9
    auto = solve(inst, "auto")
    assert auto.status == "optimal" and auto.cost == pytest.approx(best, rel=1e-9, abs=1e-9)
    assert auto.lower_bound <= auto.cost + 1e-12


@SLOW
@given(small_instances(max_n=6), st.sampled_from(["merge", "paper", "auto"]))
def test_results_round_trip_through_json(inst, method):
    res = solve(inst, method)
    doc = json.loads(json.dumps(res.to_dict()))
    back = result_from_dict(doc, inst)
    assert back.cost == pytest.approx(res.cost)
    assert back.status == res.status
    assert [s.name for s in back.stages] == [s.name for s in res.stages]
    assert back.tour.cost(inst) == pytest.approx(res.cost)


GOOD_CSV = ("Experiment,Egg_ID,pX,pY,tX,tY\n"
            "1000,0,0.1,0.2,0.3,0.4\n1000,1,0.5,0.6,0.7,0.8\n1001,0,0.9,0.1,0.2,0.3\n")


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=300))
def test_loaders_never_crash_on_random_bytes(tmp_path_factory, blob):
    path = tmp_path_factory.mktemp("bytes") / "x.csv"
    path.write_bytes(blob)
    for reader in (read_dataset, read_optimal, read_json):
        try:
            reader(path)
        except JRAError:
            pass


@settings(max_examples=300, deadline=None)
@given(st.integers(min_value=0, max_value=len(GOOD_CSV) - 1), st.integers(min_value=0, max_value=4),
       st.text(alphabet=",\n.-0123456789eEnaifx\"", max_size=4))
def test_loaders_survive_csv_mutations(tmp_path_factory, pos, cut, insert):
    text = GOOD_CSV[:pos] + insert + GOOD_CSV[pos + cut:]
    path = tmp_path_factory.mktemp("mut") / "m.csv"
    path.write_text(text)
    try:
        data = read_dataset(path)
    except JRAError:
        return
    for inst in data.values():  # whatever loads is a valid instance
        assert inst.n >= 1 and np.isfinite(inst.items).all() and np.isfinite(inst.placeholders).all()


@st.composite
def general_instances(draw, max_n=6):
    """Typed, asymmetric (carry ≠ empty) or open instances, from coordinates or matrices."""
    n = draw(st.integers(min_value=2, max_value=max_n))
    seed = draw(st.integers(min_value=0, max_value=10_000))
    kind = draw(st.sampled_from(["typed", "carry", "open-typed", "random-matrices"]))
    from jra_jax import generate

    if kind == "typed":
        return generate(n, seed, types=draw(st.integers(2, 3)))
    if kind == "carry":
        return generate(n, seed, carry_factor=draw(st.floats(1.1, 3.0)))
    if kind == "open-typed":
        return generate(n, seed, types=2, closed=False)
    rng = np.random.default_rng(seed)
    return Instance.from_matrices(rng.random((n + 1, n + 1)), rng.random((n + 1, n + 1)))


def _merged_and_shuffled(inst, seed):
    """The merged tour, and a random valid start: a random order of its pairs."""
    from jra_jax.merge import initial_tour
    from jra_jax.tour import Tour

    start = initial_tour(inst).tour
    order = np.concatenate([[0], 1 + np.random.default_rng(seed).permutation(inst.n)])
    return start, Tour.from_sequences(start.q_I[order], start.q_P[order])


@SLOW
@given(general_instances(), st.integers(min_value=0, max_value=2**31 - 1))
def test_local_search_keeps_tours_valid_and_never_worse(inst, seed):
    from jra_jax.local_search import local_search

    for tour in _merged_and_shuffled(inst, seed):
        better, _ = local_search(inst, tour)
        validate(better, inst)
        assert better.cost(inst) <= tour.cost(inst) + 1e-12


@SLOW
@given(general_instances(), st.integers(min_value=0, max_value=2**31 - 1))
def test_numpy_oriented_search_makes_the_kernels_moves(inst, seed):
    """local_search runs oriented_search_numpy; the jitted oriented_search must make the same moves."""
    import jax.numpy as jnp

    from jra_jax.kernels import oriented_search
    from jra_jax.local_search import oriented_search_numpy

    for tour in _merged_and_shuffled(inst, seed):
        I, P, k = oriented_search(jnp.asarray(inst.load), jnp.asarray(inst.empty), jnp.asarray(tour.q_I),
                                  jnp.asarray(tour.q_P))
        I2, P2, k2 = oriented_search_numpy(inst.load, inst.empty, tour.q_I, tour.q_P)
        assert np.array_equal(np.asarray(I), I2) and np.array_equal(np.asarray(P), P2) and int(k) == k2
