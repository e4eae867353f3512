"""Solve times of contracted PPR sub-problems cut from n=300 tours.

For each size k, V_S is the k items and k placeholders nearest to a random
centre; the sub-problem is G_PPR(merge tour, V_S) on the exact layer. Prints
a markdown table of node counts, edges and seconds (median, max)::

    python benchmarks/bench_subproblems.py --sizes 20,40,80 --per-size 10
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from jra_jax.exact.model import expand, reconnection_problem
from jra_jax.exact.solver import solve_problem
from jra_jax.io import read_dataset
from jra_jax.solve import solve

DEFAULT_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--n", type=int, default=300)
    ap.add_argument("--experiments", default="1000,1001,1002")
    ap.add_argument("--sizes", default="20,40,80")
    ap.add_argument("--per-size", type=int, default=10, help="sub-problems per size (spread over the experiments)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--backends", default="mip", help="comma list of exact backends: mip, cpsat")
    ap.add_argument("--threads", type=int, default=1, help="threads / CP-SAT workers")
    ap.add_argument("--time-limit", type=float, default=60.0)
    args = ap.parse_args(argv)
    data = read_dataset(args.data / f"experimental_n_{args.n}_data.csv")
    exps = [int(e) for e in args.experiments.split(",")]
    tours = {e: solve(data[e], "merge").tour for e in exps}
    rng = np.random.default_rng(args.seed)
    backends = args.backends.split(",")
    print("| pairs | backend | sub-problems | nodes (mean) | edges (mean) | optimal | gain (mean) | median s | max s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for k in [int(s) for s in args.sizes.split(",")]:
        cases = []
        for j in range(args.per_size):
            e = exps[j % len(exps)]
            inst = data[e]
            c = rng.random(2)
            items = np.argsort(np.linalg.norm(inst.items - c, axis=1))[:k]
            places = np.argsort(np.linalg.norm(inst.placeholders - c, axis=1))[:k]
            cases.append((e, np.concatenate([items, places + inst.m])))
        for backend in backends:  # the same sub-problems for every backend
            secs, nodes, edges, n_opt, gains = [], [], [], 0, []
            for e, free in cases:
                inst, tour = data[e], tours[e]
                t0 = time.perf_counter()
                prob = reconnection_problem(inst, tour, free)
                res = solve_problem(prob, time_limit=args.time_limit, backend=backend, threads=args.threads)
                new = expand(prob, res.chosen, inst.m) if res.chosen is not None else tour
                secs.append(time.perf_counter() - t0)
                nodes.append(prob.n_nodes)
                edges.append(len(prob.edges))
                n_opt += res.status == "optimal"
                gains.append(tour.cost(inst) - new.cost(inst))
            print(f"| {k} | {backend} | {len(secs)} | {np.mean(nodes):.0f} | {np.mean(edges):.0f} | "
                  f"{n_opt}/{len(secs)} | {np.mean(gains):.4f} | {statistics.median(secs):.3f} | {max(secs):.3f} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
