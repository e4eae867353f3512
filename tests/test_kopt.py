"""Sequential 3-opt and the kicks of jra_jax.kopt: exact gains, valid tours, optima on tiny instances."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import brute_force_general, brute_force_optimum, matrices_of
from jra_jax import kopt
from jra_jax.errors import InputError
from jra_jax.instance import generate
from jra_jax.solve import solve
from jra_jax.stop import MaxRuntime
from jra_jax.tour import Tour, validate

FAMILIES = {
    "euclidean": dict(),
    "typed": dict(types=3),
    "carry 1.5x": dict(carry_factor=1.5),
    "open": dict(closed=False),
    "chebyshev typed": dict(metric="chebyshev", types=2),
}


APPLY_ALL = jax.jit(jax.vmap(kopt.apply_move, in_axes=(None, None, 0, None, None)), static_argnums=(3, 4))


def random_tour(instance, rng) -> Tour:
    """A uniformly shuffled tour that respects the types (the fixed pair leading)."""
    n = instance.n
    q_I = np.concatenate([[n], rng.permutation(n)])
    types = np.asarray(instance.item_types) if instance.item_types is not None else np.zeros(n, int)
    ptypes = np.asarray(instance.placeholder_types) if instance.placeholder_types is not None else np.zeros(n, int)
    free = {t: list(rng.permutation(np.flatnonzero(ptypes == t))) for t in np.unique(ptypes)}
    q_P = np.concatenate([[n], [free[types[i]].pop() for i in q_I[1:]]])
    return Tour.from_sequences(q_I, q_P)


def arrays(instance):
    L, E = kopt.arc_matrices(instance)
    return jnp.asarray(L), jnp.asarray(E), kopt.candidate_lists(L, E, 4), instance.n, instance.m + instance.n


@pytest.mark.parametrize("family", FAMILIES)
def test_every_move_gives_a_valid_tour_and_its_gain_is_exact(family):
    rng = np.random.default_rng(1)
    inst = generate(9, seed=3, **FAMILIES[family])
    L, E, cand, goal, start = arrays(inst)
    checked = 0
    for _ in range(3):
        tour = random_tour(inst, rng)
        s = jnp.asarray(kopt.interleaved(tour))
        D = np.asarray(kopt.move_deltas(L, E, cand, s, goal, start))
        assert not np.isnan(D).any()
        valid = np.flatnonzero(np.isfinite(D))
        # Every index at once (one compiled shape for all families), the valid ones checked.
        news, ends = APPLY_ALL(s, cand, jnp.arange(D.size), goal, start)
        for idx, new, end in zip(valid, np.asarray(news)[valid], np.asarray(ends)[valid]):
            after = kopt.from_interleaved(new)
            validate(after, inst)
            assert after.cost(inst) - tour.cost(inst) == pytest.approx(D.ravel()[idx], abs=1e-9)
            assert set(end[end >= 0]) <= set(range(2 * inst.m))
            checked += 1
    assert checked > 50  # the test saw moves of every kind, not an empty neighbourhood
    kinds = {np.unravel_index(i, D.shape)[3] for i in np.flatnonzero(np.isfinite(D))}
    assert 3 in kinds  # the reversal-free segment exchange exists on every family


@pytest.mark.parametrize("family", ["euclidean", "open"])
def test_the_symmetric_kernels_give_the_directed_kernels_deltas_and_tours(family):
    """``directed=False`` skips the reversal costs, which are zero when ``E == L.T``: same deltas, same descent."""
    rng = np.random.default_rng(5)
    inst = generate(12, seed=6, **FAMILIES[family])
    assert not inst.is_directed
    L, E, cand, goal, start = arrays(inst)
    for _ in range(3):
        s = jnp.asarray(kopt.interleaved(random_tour(inst, rng)))
        both = [np.asarray(kopt.move_deltas(L, E, cand, s, goal, start, directed=d)) for d in (True, False)]
        assert np.array_equal(np.isfinite(both[0]), np.isfinite(both[1]))
        assert np.isfinite(both[0]).sum() > 50
        fin = np.isfinite(both[0])
        assert np.allclose(both[0][fin], both[1][fin], atol=1e-12)
        ends = [np.asarray(kopt.local_optimum(L, E, cand, s, jnp.ones(2 * inst.m, bool), goal, start, directed=d)[0])
                for d in (True, False)]
        assert np.array_equal(ends[0], ends[1])


@pytest.mark.parametrize("family", FAMILIES)
def test_local_search_and_kicks_never_worsen_and_keep_tours_valid(family):
    rng = np.random.default_rng(2)
    inst = generate(30, seed=4, **FAMILIES[family])
    L, E, cand, goal, start = arrays(inst)
    for _ in range(3):
        tour = random_tour(inst, rng)
        s0 = jnp.asarray(kopt.interleaved(tour))
        s, mask, steps = kopt.local_optimum(L, E, cand, s0, jnp.ones(2 * inst.m, bool), goal, start)
        local = kopt.from_interleaved(np.asarray(s))
        validate(local, inst)
        assert not bool(mask.any()) and int(steps) > 0
        assert local.cost(inst) <= tour.cost(inst) + 1e-9
        s2, cost, _, _ = kopt.iterated(L, E, cand, s, jax.random.PRNGKey(0), goal, start, kicks=40)
        kicked = kopt.from_interleaved(np.asarray(s2))
        validate(kicked, inst)
        assert kicked.cost(inst) == pytest.approx(float(cost))
        assert kicked.cost(inst) <= local.cost(inst) + 1e-9


def test_the_time_limit_holds_while_the_kernels_compile():
    # The limit must fire while the 3-opt's kernels compile. In a fresh
    # process with the compilation cache off, so that they do compile: in
    # the suite's own process a compile left running by an earlier test once
    # held the interpreter and the solve took 0.502 s (alone: 0.21 s).
    # (merge and 2-opt compile first, outside the timed solve.)
    import json
    import os
    import subprocess
    import sys

    code = (
        "import json\n"
        "from jra_jax.instance import generate\n"
        "from jra_jax.solve import solve\n"
        "from jra_jax.stop import MaxRuntime\n"
        "from jra_jax.tour import validate\n"
        "inst = generate(77, seed=5)\n"
        "base = solve(inst, 'merge')\n"
        "res = solve(inst, 'merge', ils=True, stop=MaxRuntime(0.2))\n"
        "validate(res.tour, inst)\n"
        "print(json.dumps([res.seconds, res.cost, base.cost]))\n"
    )
    env = dict(os.environ, JRA_JAX_CACHE="off")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr
    seconds, cost, base = json.loads(out.stdout.strip().splitlines()[-1])
    assert seconds < 0.2 + 0.3
    assert cost <= base + 1e-9


def test_double_bridge_keeps_every_carry_arc():
    inst = generate(40, seed=1, types=2)
    tour = random_tour(inst, np.random.default_rng(0))
    s = jnp.asarray(kopt.interleaved(tour))
    for seed in range(20):
        new, touched = kopt._double_bridge(s, jax.random.PRNGKey(seed), 10, jnp.bool_(False))
        after = kopt.from_interleaved(np.asarray(new))
        validate(after, inst)
        assert set(zip(after.q_I, after.q_P)) == set(zip(tour.q_I, tour.q_P))
        assert len(set(np.asarray(touched).tolist())) >= 6


def test_odd_double_bridge_reassigns_items_and_keeps_the_fixed_pair():
    inst = generate(40, seed=1)
    tour = random_tour(inst, np.random.default_rng(0))
    s = jnp.asarray(kopt.interleaved(tour))
    changed = 0
    for seed in range(20):
        new, _ = kopt._double_bridge(s, jax.random.PRNGKey(seed), 10, jnp.bool_(True))
        after = kopt.from_interleaved(np.asarray(kopt.canonical(new, inst.n, inst.m + inst.n)))
        validate(after, inst)
        changed += len(set(zip(after.q_I, after.q_P)) - set(zip(tour.q_I, tour.q_P)))
    assert changed > 0


@pytest.mark.parametrize("family", ["euclidean", "typed", "carry 1.5x", "open"])
def test_kicks_reach_the_brute_force_optimum_on_tiny_instances(family):
    for seed in range(3):
        inst = generate(4, seed=seed, **FAMILIES[family])
        if family == "euclidean":
            best, _ = brute_force_optimum(inst)
        else:
            load, empty = matrices_of(inst)
            load, empty = np.array(load, float), np.array(empty, float)
            if family == "open":
                empty[:-1, -1] = 0.0  # nothing to pay for the way back
            if family == "carry 1.5x":
                load[:-1, :-1] *= 1.5  # loaded moves between items and placeholders are slower
            best, _ = brute_force_general(load, empty)
        L, E, cand, goal, start = arrays(inst)
        tour = random_tour(inst, np.random.default_rng(seed))
        s, _, _ = kopt.local_optimum(L, E, cand, jnp.asarray(kopt.interleaved(tour)), jnp.ones(2 * inst.m, bool),
                                     goal, start)
        s, cost, _, _ = kopt.iterated(L, E, cand, s, jax.random.PRNGKey(seed), goal, start, kicks=200)
        assert float(cost) == pytest.approx(best, rel=1e-9)


def test_solve_options_three_opt_and_ils():
    inst = generate(60, seed=2)
    base = solve(inst, "merge")
    three = solve(inst, "merge", three_opt=True)
    assert three.cost <= base.cost + 1e-9
    assert [st.name for st in three.stages][-1] == "3-opt"
    kicked = solve(inst, "merge", ils=True, stop=MaxRuntime(3.0))
    validate(kicked.tour, inst)
    info = kicked.stats["three_opt"]
    # The kernels compile in a thread: a limit that comes first returns the 2-opt tour.
    assert info["kicks"] > 0 or info["compiling"]
    assert kicked.cost <= (three.cost if info["moves"] else base.cost) + 1e-9
    typed = generate(40, seed=2, types=3)
    assert solve(typed, "merge", three_opt=True).cost <= solve(typed, "merge").cost + 1e-9
    with pytest.raises(InputError, match="time limit"):
        solve(inst, "merge", ils=True)
    with pytest.raises(InputError, match="three_opt"):
        solve(inst, "merge", three_opt="yes")


def test_the_descent_is_compiled_in_the_background_from_the_second_request_of_a_size():
    """ready_for: never on the first request (a one-shot solve), in a thread from the second on."""
    import time

    m = 23  # a size no other test compiles
    assert not kopt.ready_for(m) and not kopt.compiled_for(m)
    time.sleep(0.05)
    assert not kopt.compiled_for(m)
    assert not kopt.ready_for(m)  # second request: compiling now
    kopt.prepare(m).result(timeout=120)  # the same future, not a second compilation
    assert kopt.ready_for(m)


def test_a_short_solve_never_starts_the_descents_compilation():
    """ready_for(start=False), as a solve under a short limit asks: counted, never compiled."""
    import time

    m = 19  # a size no other test compiles
    for _ in range(3):
        assert not kopt.ready_for(m, start=False)
    time.sleep(0.05)
    assert not kopt.compiled_for(m)
    assert not kopt.ready_for(m)  # a longer solve, past its first request, starts it
    kopt.prepare(m).result(timeout=120)
    assert kopt.ready_for(m, start=False)
