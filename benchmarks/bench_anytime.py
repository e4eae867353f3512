"""Deviation from the known optimum against the time budget: jra-jax ``auto`` and LKH-3 side by side.

For each budget T and instance, ``solve(..., stop=MaxRuntime(T))`` (in this
process, after warm-up solves so that JIT compilation and the solvers'
imports are not charged to the first budget: a merge, then an ``auto`` solve
of a generated instance of the same size through bound and LP-PPR, with the
shortest budget or 1 s, whichever is longer; the persistent compilation
cache does the same for a one-shot CLI) and LKH-3 with ``TIME_LIMIT = T``
and ``RUNS = 1`` (``--lkh-limit total``: ``TOTAL_TIME_LIMIT = T``, the same
wall time; ``TIME_LIMIT`` leaves LKH-3's candidate set out, 0.4-0.8 s of
wall at n=300). Prints a
table of mean and max deviation per budget and, with ``--plot``, draws the
mean deviation against the budget. Example::

    python benchmarks/bench_anytime.py --n 300 --first 1000 --last 1004 --budgets 1,2,3,5,10 --plot docs/img/anytime_n300.png

With ``--seeds`` the instances are generated (``jra_jax.generate(n, seed)``)
and the reference is jra-jax's own certified optimum, solved once without a
limit and cached under ``--cache``; a reference that could not be certified
within ``--reference-limit`` is that solve's tour, printed as "not proven",
and a cheaper tour found later shows as a negative deviation::

    python benchmarks/bench_anytime.py --n 1000 --seeds 1,2,3 --budgets 10,60 --plot docs/img/anytime_n1000.png

``-o KEY=VALUE`` passes an ``auto`` option to the timed solves (``-o workers=2``:
LP-PPR cells in two processes).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_methods import add_dataset_args, dev, parse_option  # noqa: E402
from jra_jax import generate  # noqa: E402
from jra_jax import kopt  # noqa: E402
from jra_jax.io import read_dataset, read_optimal  # noqa: E402
from jra_jax.solve import solve  # noqa: E402
from jra_jax.stop import MaxRuntime  # noqa: E402
from jra_jax.tour import validate  # noqa: E402


@dataclass
class _Ref:
    cost: float
    proven: bool


def _reference(inst, path: Path, limit: float) -> _Ref:
    """The instance's certified optimum (or best tour) from one unlimited ``auto`` solve, cached as JSON."""
    if path.exists():
        d = json.loads(path.read_text())
        return _Ref(d["cost"], d["proven"])
    t = time.perf_counter()
    res = solve(inst, stop=MaxRuntime(limit))
    validate(res.tour, inst)
    ref = _Ref(float(res.cost), res.status == "optimal")
    print(f"  reference solve {inst.label()}: {res.status} {res.cost:.6f} in {time.perf_counter() - t:.1f} s", flush=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"cost": ref.cost, "proven": ref.proven}))
    return ref


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_dataset_args(ap)
    ap.add_argument("--budgets", default="1,2,3,5,10")
    ap.add_argument("--peers", default="lkh")
    ap.add_argument("--lkh-limit", choices=("time", "total"), default="time",
                    help="LKH-3's budget as TIME_LIMIT (its search; the candidate set before it is not "
                         "counted) or TOTAL_TIME_LIMIT (from its start: the same wall time as jra-jax's)")
    ap.add_argument("--plot", type=Path)
    ap.add_argument("--seeds", help="generated instances of size --n with these seeds, instead of the dataset")
    ap.add_argument("--reference-limit", type=float, default=900.0,
                    help="time limit of the certifying solve that gives a generated instance's reference")
    ap.add_argument("--cache", type=Path, default=Path("/tmp/jra-bench/anytime"))
    ap.add_argument("-o", "--option", action="append", default=[], metavar="KEY=VALUE",
                    help="an auto option for the timed solves (not the reference's), e.g. workers=2")
    args = ap.parse_args()
    options = dict(parse_option(o, ap) for o in args.option)
    from peers import lkh

    budgets = [float(b) for b in args.budgets.split(",")]
    if args.seeds:
        exps = [int(s) for s in args.seeds.split(",")]
        data = {s: generate(args.n, s) for s in exps}
        solve(generate(min(args.n, 300), exps[0] + 1000), "merge")  # warm-up outside the clock
        optima = {s: _reference(data[s], args.cache / f"n{args.n}_seed{s}.json", args.reference_limit) for s in exps}
        label = f"generated n={args.n}, seeds {args.seeds}"
    else:
        data = read_dataset(args.data / f"experimental_n_{args.n}_data.csv")
        optima = {e: _Ref(o.cost, True) for e, o in read_optimal(args.data / f"experimental_n_{args.n}_optimal.csv").items()}
        exps = [e for e in range(args.first, args.last + 1) if e in data and e in optima]
        solve(data[exps[0]], "merge")  # warm-up: compile the kernels once
        label = f"n={args.n}, experiments {exps[0]}-{exps[-1]}"
    # The timed solves are second calls: a solve of another instance of the
    # size through bound and LP-PPR (the route the budgets take) imports the
    # solvers and compiles what a merge does not reach (OR-Tools' modules
    # alone take 0.14 s, three times a 0.05 s budget).
    solve(generate(args.n, 10_000), stop=MaxRuntime(max(1.0, min(budgets))), **{"route": "certify", **options})
    # ...and the final 3-opt's kernel, which a solve compiles in the background
    # from its second call at a size (jra_jax.kopt.ready_for), is compiled here.
    kopt.prepare(args.n + 1).result()
    for e in exps:
        print(f"reference {e}: {optima[e].cost:.6f} ({'certified optimal' if optima[e].proven else 'best known, not proven'})",
              flush=True)
    rows = {}
    for T in budgets:
        for e in exps:
            inst, opt = data[e], optima[e].cost
            t = time.perf_counter()
            res = solve(inst, stop=MaxRuntime(T), **options)
            jra_wall = time.perf_counter() - t
            validate(res.tour, inst)
            row = {"jra": dev(res.cost, opt), "jra_s": jra_wall}
            if res.cost < opt - 1e-9 and not optima[e].proven:
                print(f"  exp {e}: a tour below the unproven reference ({res.cost:.6f}): its deviation is negative")
            if "lkh" in args.peers:
                t = time.perf_counter()
                try:
                    tour = lkh(inst, time_limit=T, total=args.lkh_limit == "total")
                    validate(tour, inst)
                    row["lkh"] = dev(tour.cost(inst), opt)
                except ValueError:
                    row["lkh"] = float("inf")
                row["lkh_s"] = time.perf_counter() - t
            rows[(T, e)] = row
            print(f"T={T:g} exp {e}: jra {row['jra']:+.4f} % ({row['jra_s']:.2f} s)"
                  + (f", lkh {row['lkh']:+.4f} % ({row['lkh_s']:.2f} s)" if "lkh" in row else ""), flush=True)
    print()
    print("| budget s | jra mean dev % | jra max dev % | jra mean wall s | LKH-3 mean dev % | LKH-3 max dev % | LKH-3 mean wall s |")
    print("|---|---|---|---|---|---|---|")
    means = {"jra": [], "lkh": []}
    walls = {"jra": [], "lkh": []}
    for T in budgets:
        r = [rows[(T, e)] for e in exps]
        cells = [f"{T:g}"]
        for who in ("jra", "lkh"):
            if who not in r[0]:
                cells += ["", "", ""]
                continue
            vals = [x[who] for x in r]
            means[who].append(statistics.mean(vals))
            walls[who].append(statistics.mean(x[who + "_s"] for x in r))
            cells += [f"{means[who][-1]:+.4f}", f"{max(vals):+.4f}", f"{walls[who][-1]:.2f}"]
        print("| " + " | ".join(cells) + " |")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        # Each point at its mean wall time, not its budget: LKH-3's
        # TIME_LIMIT leaves its candidate set out (n=300: 1 s took 1.6 s).
        fig, ax = plt.subplots(figsize=(6.5, 4.2))
        ax.plot(walls["jra"], means["jra"], marker="o", label="jra-jax auto (MaxRuntime)")
        if means["lkh"]:
            clock = "TOTAL_TIME_LIMIT" if args.lkh_limit == "total" else "TIME_LIMIT"
            ax.plot(walls["lkh"], means["lkh"], marker="s", label=f"LKH-3 (elkai, {clock})")
        ax.set_xscale("log")
        ax.set_yscale("symlog", linthresh=0.001)
        ax.set_ylim(bottom=0)
        ax.set_xlabel("mean wall time per instance, s (one point per budget)")
        ax.set_ylabel("mean deviation from the optimum, %")
        ax.set_title(label, fontsize=10)
        ax.grid(True, which="both", color="0.92")
        ax.legend(fontsize=8)
        fig.tight_layout()
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.plot, dpi=110)


if __name__ == "__main__":
    main()
