"""Run a method over a dataset file and print a markdown table like the paper's.

Per experiment: the known optimum, the cost and deviation after every stage
of the method, its seconds, and the peers (LKH-3 via elkai, OR-Tools routing)
in the same run. Example::

    python benchmarks/bench_methods.py --n 300 --first 1000 --last 1009 --peers lkh,ortools
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from jra_jax.io import check_optimum, read_dataset, read_optimal  # noqa: E402
from jra_jax.solve import METHODS, solve  # noqa: E402
from jra_jax.stop import MaxRuntime  # noqa: E402
from jra_jax.tour import validate  # noqa: E402

DEFAULT_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def dev(cost: float, opt: float) -> float:
    return 100.0 * (cost / opt - 1.0)


def add_dataset_args(ap: argparse.ArgumentParser) -> None:
    """--data, --n, --first, --last: which dataset file and experiment range to run."""
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help="folder with experimental_n_*_{data,optimal}.csv")
    ap.add_argument("--n", type=int, default=300)
    ap.add_argument("--first", type=int, default=1000)
    ap.add_argument("--last", type=int, default=1009)


def stage_costs(row: dict, names: list[str]) -> list[float]:
    """The row's cost after each named stage; a skipped stage keeps the previous cost."""
    out, last = [], None
    for name in names:
        last = row["stages"].get(name, last)
        out.append(last if last is not None else row["cost"])
    return out


def parse_option(text: str, ap: argparse.ArgumentParser) -> tuple[str, object]:
    """``key=value`` with the value read as int, float, bool or else str."""
    if "=" not in text:
        ap.error(f"option {text!r} is not KEY=VALUE")
    key, raw = text.split("=", 1)
    for cast in (int, float):
        try:
            return key, cast(raw)
        except ValueError:
            pass
    return key, {"true": True, "false": False}.get(raw.lower(), raw)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_dataset_args(ap)
    ap.add_argument("--method", default="merge", choices=sorted(METHODS))
    ap.add_argument("--time-limit", type=float, default=None)
    ap.add_argument("--peers", default="", help="comma list of: lkh, ortools")
    ap.add_argument("--ortools-seconds", type=float, default=30.0)
    ap.add_argument("--lkh-runs", type=int, default=1)
    ap.add_argument("-o", "--option", action="append", default=[], metavar="KEY=VALUE",
                    help="method option passed to solve(), e.g. -o backend=cpsat -o threads=2")
    args = ap.parse_args(argv)
    options = dict(parse_option(o, ap) for o in args.option)

    data = read_dataset(args.data / f"experimental_n_{args.n}_data.csv")
    opt_path = args.data / f"experimental_n_{args.n}_optimal.csv"
    optima = read_optimal(opt_path) if opt_path.exists() else {}
    peers = [p for p in args.peers.split(",") if p]
    if peers:
        from peers import PEERS
        unknown = set(peers) - set(PEERS)
        if unknown:
            ap.error(f"unknown peer(s): {', '.join(sorted(unknown))}")
    exps = [e for e in range(args.first, args.last + 1) if e in data]
    if not exps:
        ap.error(f"no experiments {args.first}..{args.last} in the n={args.n} file")

    # One merge solve before timing compiles the JAX kernels every method
    # starts from; its time (JIT included) is reported apart.
    t0 = time.perf_counter()
    solve(data[exps[0]], "merge")
    one_shot = time.perf_counter() - t0

    rows, stage_names = [], None
    for e in exps:
        inst = data[e]
        stop = MaxRuntime(args.time_limit) if args.time_limit else None
        res = solve(inst, args.method, stop=stop, **options)
        # Methods may skip stages (auto stops at the bound when it proves the
        # tour): align by name, carrying the last cost forward.
        for s in res.stages:
            if stage_names is None:
                stage_names = []
            if s.name not in stage_names:
                stage_names.append(s.name)
        opt = optima[e].cost if e in optima else None
        if e in optima:
            check_optimum(inst, optima[e])
        row = {"exp": e, "opt": opt, "stages": {s.name: s.cost for s in res.stages}, "cost": res.cost,
               "seconds": res.seconds, "status": res.status, "bound": res.lower_bound, "peers": {}}
        for p in peers:
            t = time.perf_counter()
            tour = PEERS[p](inst, args.ortools_seconds) if p == "ortools" else PEERS[p](inst, args.lkh_runs)
            secs = time.perf_counter() - t
            validate(tour, inst)
            row["peers"][p] = (tour.cost(inst), secs)
        rows.append(row)
        print(f"  done {e}: {res.cost:.6f} in {res.seconds:.2f} s", file=sys.stderr, flush=True)

    have_opt = all(r["opt"] is not None for r in rows)
    head = ["Exp", "optimal"] + [f"{s} dev%" for s in stage_names] + ["cost", "status", "bound gap%", "s"]
    for p in peers:
        head += [f"{p} dev%", f"{p} s"]
    opts = "".join(f" {k}={v}" for k, v in options.items())
    print(f"\nmethod `{args.method}`{opts}, n={args.n}, experiments {exps[0]}-{exps[-1]}"
          f" (warm-up merge solve incl. JIT: {one_shot:.2f} s)\n")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        ref = r["opt"] if have_opt else None
        cells = [str(r["exp"]), f"{r['opt']:.6f}" if r["opt"] else "-"]
        costs = stage_costs(r, stage_names)
        cells += [f"{dev(c, ref):+.3f}" if ref else f"{c:.6f}" for c in costs]
        gap = "-" if r["bound"] is None else f"{100 * (r['cost'] - r['bound']) / r['cost']:.2e}"
        cells += [f"{r['cost']:.6f}", r["status"], gap, f"{r['seconds']:.2f}"]
        for p in peers:
            c, s = r["peers"][p]
            cells += [f"{dev(c, ref):+.4f}" if ref else f"{c:.6f}", f"{s:.1f}"]
        print("| " + " | ".join(cells) + " |")
    if have_opt:
        mean = lambda xs: sum(xs) / len(xs)  # noqa: E731
        cells = ["mean", ""]
        cells += [f"{mean([dev(stage_costs(r, stage_names)[k], r['opt']) for r in rows]):+.3f}"
                  for k in range(len(stage_names))]
        cells += ["", f"{sum(r['status'] == 'optimal' for r in rows)} optimal", "",
                  f"{mean([r['seconds'] for r in rows]):.2f}"]
        for p in peers:
            cells += [f"{mean([dev(r['peers'][p][0], r['opt']) for r in rows]):+.4f}",
                      f"{statistics.median([r['peers'][p][1] for r in rows]):.1f} (median)"]
        print("| " + " | ".join(cells) + " |")
        n_opt = sum(abs(r["cost"] - r["opt"]) <= 1e-6 * r["opt"] for r in rows)
        print(f"\n{args.method}: {n_opt}/{len(rows)} within 1e-6 of the optimum; "
              f"median {statistics.median([r['seconds'] for r in rows]):.3f} s per instance after warm-up")
        for p in peers:
            k = sum(abs(r["peers"][p][0] - r["opt"]) <= 1e-6 * r["opt"] for r in rows)
            print(f"{p}: {k}/{len(rows)} within 1e-6 of the optimum")
    return 0


if __name__ == "__main__":
    sys.exit(main())
