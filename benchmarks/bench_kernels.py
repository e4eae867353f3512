"""Batched (vmapped) JAX kernels against a per-instance loop on the same work.

For B same-size instances: distance matrices, SLPPR circle membership for
every waypoint, and all parity-aware 2-opt deltas of a tour, each computed
once as one jitted vmapped call and once as a Python loop of jitted
single-instance calls (both after compilation). Prints seconds and the ratio.

``--mixed`` adds a batch of B instances of different sizes (n/2 .. n): full
2-opt to a local optimum, once through :func:`jra_jax.moves.two_opt_batch`
(padded to power-of-two buckets, one vmapped call and one compilation per
bucket) and once as a loop of :func:`jra_jax.moves.two_opt_tour` (one
compilation per distinct size), first call (compilation included) and warm::

    python benchmarks/bench_kernels.py --batch 64 --n 100
    python benchmarks/bench_kernels.py --batch 32 --n 100 --mixed
"""

from __future__ import annotations

import argparse
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from jra_jax.kernels import (batch_circle_members, batch_distance_matrix, circle_members, distance_matrix,
                             two_opt_deltas)

batch_two_opt_deltas = jax.jit(jax.vmap(two_opt_deltas))
single_two_opt_deltas = jax.jit(two_opt_deltas)


def best_of(fn, repeats: int) -> float:
    fn()  # compile / warm
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mixed", action="store_true", help="also time 2-opt on a batch of mixed sizes")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    B, m = args.batch, args.n + 1
    items = jnp.asarray(rng.random((B, m, 2)))
    places = jnp.asarray(rng.random((B, m, 2)))
    points = jnp.concatenate([items, places], axis=1)
    centres = items[:, ::3]
    radius = jnp.full(B, 0.2)
    costs = batch_distance_matrix(items, places)
    seq = jnp.asarray(np.stack([np.stack([rng.permutation(m), rng.permutation(m)], 1).ravel() for _ in range(B)]))

    cases = {
        "distance matrix": (lambda: batch_distance_matrix(items, places).block_until_ready(),
                            lambda: [distance_matrix(items[b], places[b]).block_until_ready() for b in range(B)]),
        "circle membership": (lambda: batch_circle_members(centres, points, radius).block_until_ready(),
                              lambda: [circle_members(centres[b], points[b], radius[b]).block_until_ready()
                                       for b in range(B)]),
        "2-opt deltas": (lambda: batch_two_opt_deltas(costs, seq).block_until_ready(),
                         lambda: [single_two_opt_deltas(costs[b], seq[b]).block_until_ready() for b in range(B)]),
    }
    print(f"B={B} instances of n={args.n}, best of {args.repeats}\n")
    print("| kernel | batched (vmap) s | loop s | loop / batched |")
    print("|---|---|---|---|")
    for name, (batched, loop) in cases.items():
        tb, tl = best_of(batched, args.repeats), best_of(loop, args.repeats)
        print(f"| {name} | {tb:.4f} | {tl:.4f} | {tl / tb:.1f}x |")
    if args.mixed:
        mixed(B, args.n, args.seed)
    return 0


def mixed(B: int, n: int, seed: int) -> None:
    from jra_jax import generate
    from jra_jax.merge import initial_tour
    from jra_jax.moves import bucket, two_opt_batch, two_opt_tour

    rng = np.random.default_rng(seed)
    sizes = rng.integers(n // 2, n + 1, size=B)
    insts = [generate(int(k), seed + j) for j, k in enumerate(sizes)]
    tours = [initial_tour(x).tour for x in insts]
    rows = {}
    for name, fn in (("bucketed batch", lambda: two_opt_batch(insts, tours)),
                     ("loop", lambda: [two_opt_tour(x, t, near=0) for x, t in zip(insts, tours)])):
        t = time.perf_counter()
        res = fn()
        first = time.perf_counter() - t
        t = time.perf_counter()
        fn()
        rows[name] = (first, time.perf_counter() - t, sum(r[0].cost(x) for r, x in zip(res, insts)))
    buckets = sorted({bucket(x.m) for x in insts})
    print(f"\nB={B} instances of n={sizes.min()}..{sizes.max()} ({len(set(sizes.tolist()))} sizes, "
          f"buckets {buckets}): full 2-opt to a local optimum\n")
    print("| run | first call s (compiles) | warm s | sum of costs |")
    print("|---|---|---|---|")
    for name, (first, warm, total) in rows.items():
        print(f"| {name} | {first:.2f} | {warm:.2f} | {total:.6f} |")


if __name__ == "__main__":
    sys.exit(main())
