"""The local searches alone, from the merge tour: 2-opt, then sequential 3-opt, then 3-opt with kicks.

Deviation from the dataset's known optimum (or from ``auto``'s certified
optimum for typed files) and wall time of each step, in this process after
one warm-up (compilation not charged). Example::

    python benchmarks/bench_local.py --n 300 --first 1000 --last 1009 --kick-seconds 1,3
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_methods import add_dataset_args, dev  # noqa: E402
from jra_jax.io import read_dataset, read_optimal  # noqa: E402
from jra_jax.kopt import three_opt  # noqa: E402
from jra_jax.local_search import local_search  # noqa: E402
from jra_jax.merge import initial_tour  # noqa: E402
from jra_jax.moves import two_opt_tour  # noqa: E402
from jra_jax.solve import solve  # noqa: E402
from jra_jax.stop import MaxRuntime  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_dataset_args(ap)
    ap.add_argument("--file", type=Path, help="a dataset CSV instead of experimental_n_N (optima from auto)")
    ap.add_argument("--kick-seconds", default="1,3", help="budgets of the kicked runs, comma list")
    args = ap.parse_args()
    budgets = [float(b) for b in args.kick_seconds.split(",") if b]
    path = args.file or args.data / f"experimental_n_{args.n}_data.csv"
    data = read_dataset(path)
    exps = [e for e in range(args.first, args.last + 1) if e in data]
    if args.file is None:
        known = read_optimal(args.data / f"experimental_n_{args.n}_optimal.csv")
        optima = {e: known[e].cost for e in exps}
    else:
        optima = {e: solve(data[e]).cost for e in exps}
    first = data[exps[0]]
    warm = initial_tour(first).tour
    three_opt(first, warm)
    three_opt(first, warm, stop=MaxRuntime(0.2), ils=True)
    columns = ["merge", "2-opt / or-opt", "+ 3-opt"] + [f"+ kicks {b:g} s" for b in budgets]
    rows: dict[str, list[tuple[float, float]]] = {c: [] for c in columns}
    for e in exps:
        inst, opt = data[e], optima[e]
        t = time.perf_counter()
        tour = initial_tour(inst).tour
        rows["merge"].append((dev(tour.cost(inst), opt), time.perf_counter() - t))
        t = time.perf_counter()
        tour = (local_search(inst, tour) if inst.is_directed else two_opt_tour(inst, tour))[0]
        rows["2-opt / or-opt"].append((dev(tour.cost(inst), opt), time.perf_counter() - t))
        t = time.perf_counter()
        local, info = three_opt(inst, tour)
        rows["+ 3-opt"].append((dev(local.cost(inst), opt), time.perf_counter() - t))
        line = [f"exp {e}: 3-opt {dev(local.cost(inst), opt):+.4f} % ({info['moves']} steps)"]
        for b, col in zip(budgets, columns[3:]):
            t = time.perf_counter()
            kicked, info = three_opt(inst, local, stop=MaxRuntime(b), ils=True)
            rows[col].append((dev(kicked.cost(inst), opt), time.perf_counter() - t))
            line.append(f"{col}: {dev(kicked.cost(inst), opt):+.4f} % ({info['kicks']} kicks, {info['improved']} better)")
        print("; ".join(line), flush=True)
    print()
    print("| step | mean dev % | max dev % | mean s |")
    print("|---|---|---|---|")
    for col in columns:
        d = [r[0] for r in rows[col]]
        print(f"| {col} | {statistics.mean(d):+.4f} | {max(d):+.4f} | {statistics.mean(r[1] for r in rows[col]):.3f} |")


if __name__ == "__main__":
    main()
