"""Batched (vmapped) JAX kernels against a per-instance loop on the same work.

For B same-size instances: distance matrices, SLPPR circle membership for
every waypoint, and all parity-aware 2-opt deltas of a tour, each computed
once as one jitted vmapped call and once as a Python loop of jitted
single-instance calls (both after compilation). Prints seconds and the ratio::

    python benchmarks/bench_kernels.py --batch 64 --n 100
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
