"""Subtour-LP lower bounds against the dataset's optima, per LP solver.

For every experiment with a known optimum: the bound's gap below the optimum,
LP solves, pairs priced in, cuts and seconds; a bound above the optimum (by
more than Gurobi's own 1e-4 gap could explain) is reported as a violation::

    python benchmarks/bench_bounds.py --n 300 --first 1000 --last 1009 --solvers HIGHS-WARM,HIGHS,CLARABEL
    python benchmarks/bench_bounds.py --n 100 --first 1000 --last 1049 --summary
"""

from __future__ import annotations

import argparse
import statistics
import sys

from bench_methods import add_dataset_args

from jra_jax.bounds import subtour_bound
from jra_jax.io import read_dataset, read_optimal
from jra_jax.solve import solve


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_dataset_args(ap)
    ap.add_argument("--solvers", default="HIGHS-WARM")
    ap.add_argument("--k", type=int, default=8)
    ap.add_argument("--summary", action="store_true", help="print only the summary line per solver")
    args = ap.parse_args(argv)
    data = read_dataset(args.data / f"experimental_n_{args.n}_data.csv")
    optima = read_optimal(args.data / f"experimental_n_{args.n}_optimal.csv")
    exps = [e for e in range(args.first, args.last + 1) if e in data and e in optima]
    solvers = args.solvers.split(",")
    subtour_bound(data[exps[0]], solver=solvers[0])  # compile the pricing kernel once
    results = {s: [] for s in solvers}
    for e in exps:
        inst = data[e]
        tour = solve(inst, "merge").tour
        for s in solvers:
            b = subtour_bound(inst, tour, solver=s, k=args.k)
            results[s].append((e, optima[e].cost, b))
    for s in solvers:
        rows = results[s]
        if not args.summary:
            print(f"\nLP solver {s}, n={args.n}\n")
            print("| Exp | optimal | bound | gap % | LP solves | priced | cuts | LP pairs | s |")
            print("|---|---|---|---|---|---|---|---|---|")
            for e, opt, b in rows:
                print(f"| {e} | {opt:.6f} | {b.value:.6f} | {100 * (opt - b.value) / opt:.4f} | {b.rounds} | "
                      f"{b.priced} | {b.stats['cuts']} | {b.stats['edges']} | {b.seconds:.2f} |")
        gaps = [100 * (opt - b.value) / opt for _, opt, b in rows]
        over = [e for e, opt, b in rows if b.value > opt * (1 + 1e-4)]
        above = [e for e, opt, b in rows if b.value > opt]
        secs = [b.seconds for _, _, b in rows]
        print(f"\n{s}, n={args.n}, {len(rows)} experiments: mean gap {statistics.mean(gaps):.4f}%, "
              f"max {max(gaps):.4f}%, min {min(gaps):.5f}%; median {statistics.median(secs):.2f} s, "
              f"max {max(secs):.2f} s; bound above the dataset optimum: {len(above)} "
              f"(beyond Gurobi's 1e-4 gap: {len(over)}{' ' + str(over) if over else ''})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
