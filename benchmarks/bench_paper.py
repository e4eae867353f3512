"""The paper's pipeline stage by stage, next to the paper's own figures and LKH-3.

For each experiment: the deviation from the dataset's optimum after every
stage of ``--method paper`` (or ``auto``), the seconds of each stage, N_d (the
number of the final tour's edges that are not in the dataset's optimal tour,
as in the paper's Tables 5-6), and LKH-3 (elkai) in the same run::

    python benchmarks/bench_paper.py --n 300 --first 1000 --last 1009 --peers lkh
    python benchmarks/bench_paper.py --n 300 -o alpha=0.015,0.15 -o n_in=30
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from bench_methods import add_dataset_args, parse_option

from jra_jax.io import check_optimum, read_dataset, read_optimal
from jra_jax.solve import solve
from jra_jax.stop import MaxRuntime
from jra_jax.tour import tour_from_global_edges, validate

# Paper (n=300, experiments 1000-1009, Gurobi on 22 cores): mean deviation %, seconds per instance,
# as printed in its tables' "Average" rows.
PAPER_300 = {"merge": (1.118, 2.0), "JAR-merge": (0.689, 7.8), "polish 1": (0.094, 6.5),
             "polish 2": (0.071, 6.2), "large α=0.015": (0.063, 17.4), "large α=0.15": (0.00, 46.4)}

# The same tables' per-instance tour costs (rows 1-10 = experiments 1000-1009). The printed merge
# average (+1.118 %) is not the mean of its own rows (+1.218 %), so stages are compared row by row.
PAPER_300_ROWS = {
    "merge": (42.4578, 33.7769, 34.8066, 35.6473, 34.2057, 37.8155, 34.5650, 40.9081, 37.1410, 38.9472),
    "JAR-merge": (42.2880, 33.3882, 34.6356, 35.5088, 34.1478, 37.6872, 34.1743, 40.7847, 36.9246, 38.8468),
    "polish 1": (42.0131, 33.2001, 34.4001, 35.2156, 33.8693, 37.4785, 34.0142, 40.6921, 36.6857, 38.6609),
    "polish 2": (42.0116, 33.1873, 34.3476, 35.2156, 33.8656, 37.4785, 34.0142, 40.6926, 36.6766, 38.6609),
    "large α=0.015": (42.0116, 33.1789, 34.3378, 35.2156, 33.8656, 37.4785, 34.0142, 40.6834, 36.6766, 38.6586),
    "large α=0.15": (42.0024, 33.1289, 34.3309, 35.1968, 33.8118, 37.4785, 33.9530, 40.6684, 36.6766, 38.6581),
}


def n_diff(tour, opt_tour) -> int:
    """N_d: edges of ``tour`` not in ``opt_tour``."""
    a = {tuple(e) for e in tour.edges()}
    b = {tuple(e) for e in opt_tour.edges()}
    return len(a - b)


def paper_rows(rows: list[dict]) -> None:
    """Each stage against the paper's own row for the same experiment.

    Prints the mean of the paper's rows (its deviation from the dataset optimum),
    ours on the same experiments, how many experiments we are at or below the
    paper's tour, and the largest |ours - paper| (for merge, a reproduction check:
    the paper prints four decimals).
    """
    print("\nstage by stage against the paper's rows (same experiments):")
    print("| stage | paper rows mean dev% | paper printed average | ours mean dev% | ours <= paper | max abs(ours - paper) |")
    print("|---|---|---|---|---|---|")
    for k, costs in PAPER_300_ROWS.items():
        have = [(r, {s.name: s for s in r["res"].stages}.get(k), costs[r["exp"] - 1000]) for r in rows
                if 1000 <= r["exp"] <= 1009]
        have = [(r, s, p) for r, s, p in have if s is not None]
        if not have:
            continue
        paper = sum(100.0 * (p - r["opt"]) / r["opt"] for r, _, p in have) / len(have)
        ours = sum(100.0 * (s.cost - r["opt"]) / r["opt"] for r, s, _ in have) / len(have)
        le = sum(s.cost <= p + 5e-5 for _, s, p in have)
        worst = max(abs(s.cost - p) for _, s, p in have)
        print(f"| {k} | {paper:+.4f} | {PAPER_300[k][0]:+.3f} | {ours:+.4f} | {le}/{len(have)} | {worst:.5f} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_dataset_args(ap)
    ap.add_argument("--method", default="paper", choices=["paper", "auto"])
    ap.add_argument("--time-limit", type=float, default=None)
    ap.add_argument("--peers", default="", help="lkh to run LKH-3 (elkai) in the same run")
    ap.add_argument("--lkh-runs", type=int, default=1)
    ap.add_argument("-o", "--option", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args(argv)
    options = dict(parse_option(o, ap) for o in args.option)
    data = read_dataset(args.data / f"experimental_n_{args.n}_data.csv")
    optima = read_optimal(args.data / f"experimental_n_{args.n}_optimal.csv")
    exps = [e for e in range(args.first, args.last + 1) if e in data and e in optima]
    if not exps:
        ap.error("no experiments with known optima in that range")
    lkh = "lkh" in args.peers.split(",")
    if lkh:
        from peers import lkh as run_lkh

    solve(data[exps[0]], "merge")  # compile the JAX kernels once
    rows, names = [], None
    for e in exps:
        inst, known = data[e], optima[e]
        check_optimum(inst, known)
        opt_tour = tour_from_global_edges(inst, known.edges)
        stop = MaxRuntime(args.time_limit) if args.time_limit else None
        res = solve(inst, args.method, stop=stop, **options)
        names = names if names is not None else []
        names += [s.name for s in res.stages if s.name not in names]
        row = {"exp": e, "opt": known.cost, "res": res,
               "nd": n_diff(res.tour, opt_tour),
               "stage_nd": {s.name: n_diff(s.tour, opt_tour) for s in res.stages if s.tour is not None}}
        if lkh:
            t = time.perf_counter()
            tour = run_lkh(inst, args.lkh_runs)
            validate(tour, inst)
            row["lkh"] = (tour.cost(inst), time.perf_counter() - t, n_diff(tour, opt_tour))
        rows.append(row)
        print(f"  done {e}: {res.cost:.6f} ({res.status}) in {res.seconds:.1f} s", file=sys.stderr, flush=True)

    dev = lambda c, o: 100.0 * (c - o) / o  # noqa: E731
    opts = "".join(f" {k}={v}" for k, v in options.items())
    print(f"\nmethod `{args.method}`{opts}, n={args.n}, experiments {exps[0]}-{exps[-1]}\n")
    head = ["Exp"] + [f"{s} dev% (s)" for s in names] + ["N_d", "status", "total s"]
    if lkh:
        head += ["LKH dev%", "LKH N_d", "LKH s"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        res = r["res"]
        by = {s.name: s for s in res.stages}
        cells = [str(r["exp"])] + [f"{dev(by[k].cost, r['opt']):+.4f} ({by[k].seconds:.1f})" if k in by else "-"
                                   for k in names]
        cells += [str(r["nd"]), res.status, f"{res.seconds:.1f}"]
        if lkh:
            c, s, nd = r["lkh"]
            cells += [f"{dev(c, r['opt']):+.4f}", str(nd), f"{s:.1f}"]
        print("| " + " | ".join(cells) + " |")
    mean = lambda xs: sum(xs) / len(xs)  # noqa: E731
    cells = ["mean"]
    for k in names:
        have = [(r, {s.name: s for s in r["res"].stages}[k]) for r in rows if k in {s.name for s in r["res"].stages}]
        cells.append(f"{mean([dev(s.cost, r['opt']) for r, s in have]):+.4f} ({mean([s.seconds for _, s in have]):.1f})"
                     + ("" if len(have) == len(rows) else f" [{len(have)}/{len(rows)}]"))
    cells += [f"{mean([r['nd'] for r in rows]):.1f}", f"{sum(r['res'].status == 'optimal' for r in rows)} optimal",
              f"{statistics.median([r['res'].seconds for r in rows]):.1f} (median)"]
    if lkh:
        cells += [f"{mean([dev(r['lkh'][0], r['opt']) for r in rows]):+.4f}", f"{mean([r['lkh'][2] for r in rows]):.1f}",
                  f"{statistics.median([r['lkh'][1] for r in rows]):.1f} (median)"]
    print("| " + " | ".join(cells) + " |")
    if args.n == 300:
        print("\nPaper (n=300, 1000-1009, 22 cores): " + ", ".join(
            f"{k} {d:+.3f}% {s:.1f} s" for k, (d, s) in PAPER_300.items()))
        paper_rows(rows)
    at_opt = sum(r["res"].cost <= r["opt"] * (1 + 1e-6) for r in rows)
    print(f"\n{args.method}: {at_opt}/{len(rows)} within 1e-6 of (or below) the dataset optimum; "
          f"mean final deviation {mean([dev(r['res'].cost, r['opt']) for r in rows]):+.5f}%")
    print("stage N_d (mean): " + ", ".join(
        f"{k} {mean([r['stage_nd'][k] for r in rows]):.1f}" for k in names
        if all(k in r["stage_nd"] for r in rows)))
    if lkh:
        k = sum(r["lkh"][0] <= r["opt"] * (1 + 1e-6) for r in rows)
        print(f"LKH-3: {k}/{len(rows)} within 1e-6 of (or below) the optimum")
    return 0


if __name__ == "__main__":
    sys.exit(main())
