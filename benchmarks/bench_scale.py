"""Time and memory of each stage against n, with the fitted growth exponent.

Each n runs in a fresh process (so peak memory is its own) on a generated
instance (uniform in the unit square, seeded): cost matrix, merge, 2-opt,
subtour-LP bound, one LP-PPR pass (k=4, ~250 items per cell) and one SLPPR
pass with the adaptive radius (n_in items per circle), both from the 2-opt
tour. Prints a markdown table and, per stage, the slope of log(seconds)
against log(n)::

    python benchmarks/bench_scale.py --sizes 500,1000,2000
    python benchmarks/bench_scale.py --sizes 1000,2000,5000 --stages costs,merge,2-opt,bound,lp-ppr
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

import numpy as np

STAGES = ("costs", "merge", "2-opt", "bound", "lp-ppr", "polish")


def one(n: int, seed: int, stages: list[str], n_in: float) -> dict:
    from jra_jax import generate
    from jra_jax.bounds import subtour_bound
    from jra_jax.lp_ppr import lp_ppr_pass
    from jra_jax.merge import initial_tour
    from jra_jax.moves import two_opt_tour
    from jra_jax.polish import adaptive_radius, slppr_pass

    inst = generate(n, seed)
    out = {"n": n}
    t = time.perf_counter()
    inst.costs
    out["costs"] = time.perf_counter() - t
    t = time.perf_counter()
    tour = initial_tour(inst).tour
    out["merge"] = time.perf_counter() - t
    t = time.perf_counter()
    tour, _ = two_opt_tour(inst, tour)
    out["2-opt"] = time.perf_counter() - t
    out["cost"] = tour.cost(inst)
    if "bound" in stages:
        t = time.perf_counter()
        b = subtour_bound(inst, tour)
        out["bound"] = time.perf_counter() - t
        out["bound gap %"] = 100 * (tour.cost(inst) - b.value) / tour.cost(inst)
    base = tour
    if "lp-ppr" in stages and "bound" in stages:
        t = time.perf_counter()
        better, _ = lp_ppr_pass(inst, base, b.reduced_costs(inst), 4, 250, cuts=b.cuts)
        out["lp-ppr"] = time.perf_counter() - t
        out["lp-ppr gap %"] = 100 * (better.cost(inst) - b.value) / better.cost(inst)
    if "polish" in stages:
        t = time.perf_counter()
        polished, _ = slppr_pass(inst, base, adaptive_radius(n, n_in), 3)
        out["polish"] = time.perf_counter() - t
        if "bound" in stages:
            out["polish gap %"] = 100 * (polished.cost(inst) - b.value) / polished.cost(inst)
    out["peak MiB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="500,1000,2000")
    ap.add_argument("--stages", default=",".join(STAGES))
    ap.add_argument("--n-in", type=float, default=38)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    stages = args.stages.split(",")
    if args.one:
        print(json.dumps(one(args.one, args.seed, stages, args.n_in)))
        return 0
    rows = []
    for n in [int(s) for s in args.sizes.split(",")]:
        cmd = [sys.executable, __file__, "--one", str(n), "--stages", args.stages, "--seed", str(args.seed),
               "--n-in", str(args.n_in)]
        res = subprocess.run(cmd, capture_output=True, text=True, check=True)
        rows.append(json.loads(res.stdout.strip().splitlines()[-1]))
        print(f"  n={n} done", file=sys.stderr, flush=True)
    cols = [s for s in STAGES if (s in stages or s in ("costs", "merge", "2-opt")) and all(s in r for r in rows)]
    gaps = [g for g in ("bound gap %", "lp-ppr gap %", "polish gap %") if any(g in r for r in rows)]
    names = {"bound gap %": "2-opt tour", "lp-ppr gap %": "after LP-PPR", "polish gap %": "after SLPPR"}
    print("| n | " + " | ".join(f"{c} s" for c in cols) + "".join(f" | {names[g]} % above bound" for g in gaps)
          + " | peak MiB |")
    print("|---|" + "---|" * (len(cols) + len(gaps) + 1))
    for r in rows:
        cells = "".join(f" | {r[g]:.4f}" if g in r else " | -" for g in gaps)
        print(f"| {r['n']} | " + " | ".join(f"{r[c]:.2f}" for c in cols) + cells + f" | {r['peak MiB']:.0f} |")
    if len(rows) > 1:
        ns = np.log([r["n"] for r in rows])
        fits = [f"{c} {np.polyfit(ns, np.log([max(r[c], 1e-4) for r in rows]), 1)[0]:.2f}" for c in cols]
        mem = np.polyfit(ns, np.log([r["peak MiB"] for r in rows]), 1)[0]
        print("\nfitted exponent (seconds ~ n^k): " + ", ".join(fits) + f"; peak memory {mem:.2f}")
    print("(first-call JIT compilation is inside merge and 2-opt: each n is a fresh process)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
