"""``auto`` under a time limit on a large generated instance, with its proven gap and LKH-3.

Prints every stage (cost, seconds, the process's peak RSS when it ended),
the final cost, the lower bound and the gap between them; ``--progress``
prints each stage on stderr as it ends. Because the bound is below every tour, the gap is also an
upper limit on how much better LKH-3's tour — or any tour — can be::

    python benchmarks/bench_large.py --n 2000 --seed 1 --time-limit 290
    python benchmarks/bench_large.py --n 1000 --seed 1 --time-limit 600 --peers lkh
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))


def main(argv=None) -> int:
    from jra_jax import generate
    from jra_jax.solve import progress_line, solve
    from jra_jax.stop import MaxRuntime
    from bench_methods import parse_option

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--time-limit", type=float, default=290.0)
    ap.add_argument("--peers", default="", help="lkh to run LKH-3 (elkai) afterwards on the same instance")
    ap.add_argument("-o", "--option", action="append", default=[], metavar="KEY=VALUE", help="auto option")
    ap.add_argument("--progress", action="store_true", help="each stage on stderr as it ends")
    args = ap.parse_args(argv)
    options = dict(parse_option(o, ap) for o in args.option)
    inst = generate(args.n, args.seed)
    solve(generate(min(args.n, 600), args.seed + 1000), "merge")  # compile the kernels outside the clock
    peaks = []  # the process's peak RSS (MiB) when each stage ended: which stage set the peak

    def progress(stage, elapsed):
        peaks.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
        if args.progress:
            print(progress_line(stage, elapsed), file=sys.stderr, flush=True)

    res = solve(inst, "auto", stop=MaxRuntime(args.time_limit), progress=progress, **options)
    print(f"auto on generated n={args.n} seed {args.seed}, time limit {args.time_limit:g} s\n")
    print("| stage | cost | % above final bound | seconds | peak RSS MiB |")
    print("|---|---|---|---|---|")
    for st, peak in zip(res.stages, peaks):
        print(f"| {st.name} | {st.cost:.6f} | {100 * (st.cost - res.lower_bound) / st.cost:.4f} | {st.seconds:.1f} "
              f"| {peak:.0f} |")
    print(f"\nfinal: cost {res.cost:.6f}, lower bound {res.lower_bound:.6f}, gap {100 * res.gap:.4f} %, "
          f"status {res.status}, {res.seconds:.1f} s, peak RSS "
          f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    print(f"no tour (LKH-3's included) is cheaper than {res.lower_bound:.6f}: this tour is at most "
          f"{100 * res.gap:.4f} % above any of them")
    if "lkh" in args.peers.split(","):
        from peers import lkh

        t = time.perf_counter()
        tour = lkh(inst)
        secs = time.perf_counter() - t
        c = tour.cost(inst)
        print(f"LKH-3: cost {c:.6f} in {secs:.1f} s; ours {100 * (res.cost - c) / c:+.4f} % against it")
    return 0


if __name__ == "__main__":
    sys.exit(main())
