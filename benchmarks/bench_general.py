"""The general model side by side with LKH-3 (ATSP) and OR-Tools routing: types, metrics, matrices.

Families (``--family``, comma list):

========== ==================================================================
chess      ``typed/chess_n_32_typed_data.csv``: chess set-ups, 12 piece types
typed100   ``typed/random_n_100_k5_typed_data.csv``: uniform points, 5 types
typed300   ``typed/random_n_300_k3_typed_data.csv``: uniform points, 3 types
cheb300    ``experimental_n_300_data.csv`` under the Chebyshev metric (XY gantry)
carry200   ``experimental_n_200_data.csv`` as matrices, carry moves 1.5× the empty move
typed1000  generated n=1000 with 4 types (``--seed``), under ``--time-limit``
tray40     ``typed/tray_n_40_p_48/``: 40 uniform items, a 6×8 grid of slots (JSON v2)
tray60     ``typed/tray_n_60_p_72_k3/``: 60 items, 72 slots, 3 types
tray200    generated trays (``--seed``): 200 items, a 12×20 grid (:func:`~jra_jax.instance.generate_tray`)
open300    ``experimental_n_300_data.csv`` as open tours (no return to rest)
========== ==================================================================

Peer ``exact`` is jra-jax's own ``exact`` method (merge, then the whole
instance on the MIP), the reference for trays, where LKH-3 and OR-Tools
routing do not apply (they cannot leave a slot out); for open tours LKH-3
gets the same transform with a zero-cost return arc.

Per instance: jra-jax ``auto`` (cost, status, proven gap, seconds), LKH-3
through elkai (default parameters, ``RUNS = 1``) and OR-Tools routing
(guided local search for ``--ortools-seconds``), every tour validated and
costed by jra-jax. ``--write DIR`` also writes the built instances as JSON v2.
Example::

    python benchmarks/bench_general.py --family chess,typed100,typed300,cheb300,carry200 --count 10 --peers lkh
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

from jra_jax import Instance, generate  # noqa: E402
from jra_jax.instance import generate_tray, with_carry_factor  # noqa: E402
from jra_jax.io import read_dataset, read_json, with_overrides, write_json  # noqa: E402
from jra_jax.solve import solve  # noqa: E402
from jra_jax.stop import MaxRuntime  # noqa: E402
from jra_jax.tour import validate  # noqa: E402

DEFAULT_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
CARRY_FACTOR = 1.5


def carry_matrices(inst: Instance, factor: float = CARRY_FACTOR) -> Instance:
    """The instance as explicit matrices, carrying ``factor`` times slower than moving empty."""
    return with_carry_factor(inst, factor)


def family(name: str, data: Path, count: int, seeds: list[int]) -> list[Instance]:
    typed = data / "typed"
    if name == "chess":
        return list(read_dataset(typed / "chess_n_32_typed_data.csv").values())[:count]
    if name == "typed100":
        return list(read_dataset(typed / "random_n_100_k5_typed_data.csv").values())[:count]
    if name == "typed300":
        return list(read_dataset(typed / "random_n_300_k3_typed_data.csv").values())[:count]
    if name == "cheb300":
        return list(read_dataset(data / "experimental_n_300_data.csv", metric="chebyshev").values())[:count]
    if name == "carry200":
        return [carry_matrices(i) for i in list(read_dataset(data / "experimental_n_200_data.csv").values())[:count]]
    if name == "typed1000":
        return [generate(1000, s, types=4) for s in seeds]
    if name in ("tray40", "tray60"):
        folder = typed / ("tray_n_40_p_48" if name == "tray40" else "tray_n_60_p_72_k3")
        return [read_json(f) for f in sorted(folder.glob("*.json"))[:count]]
    if name == "tray200":
        return [generate_tray(200, 12, 20, seed=s) for s in seeds]
    if name == "open300":
        return [with_overrides(i, closed=False)
                for i in list(read_dataset(data / "experimental_n_300_data.csv").values())[:count]]
    raise SystemExit(f"unknown family {name!r}")


def table_head(columns: list[str], per_peer: list[list[str]]) -> None:
    """Print a markdown table header: the fixed columns, then each peer's."""
    cols = columns + [c for group in per_peer for c in group]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--family", default="chess,typed100,typed300,cheb300,carry200")
    ap.add_argument("--count", type=int, default=10, help="instances per dataset family")
    ap.add_argument("--seed", default="1", help="seeds of the generated family (comma list)")
    ap.add_argument("--time-limit", type=float, default=None, help="seconds per jra-jax solve")
    ap.add_argument("--peers", default="lkh", help="comma list of lkh, ortools, exact, or none")
    ap.add_argument("--ortools-seconds", type=float, default=10.0)
    ap.add_argument("--lkh-time-limit", type=float, default=None,
                    help="LKH-3 TIME_LIMIT in seconds (default none: its own stopping rules)")
    ap.add_argument("--workers", type=int, default=None,
                    help="auto's workers (default: its own, the cores this process may use, at most two)")
    ap.add_argument("--write", type=Path, help="write every built instance as JSON v2 into this folder")
    ap.add_argument("--json-dir", type=Path, default=Path("/tmp/jra-bench/general"),
                    help="write every jra-jax result as JSON here (stages with their bounds, for plot_results.py)")
    args = ap.parse_args()
    from peers import lkh, ortools_routing

    peers = [p for p in args.peers.split(",") if p and p != "none"]
    seeds = [int(s) for s in args.seed.split(",")]
    summary = []
    for fam in args.family.split(","):
        rows = []
        print(f"\n### {fam}\n")
        table_head(["instance", "n", "p", "K", "jra cost", "status", "gap %", "seconds"],
                   [[f"{p} cost", f"{p} s", f"jra − {p} %"] for p in peers])
        for inst in family(fam, args.data, args.count, seeds):
            if args.write:
                args.write.mkdir(parents=True, exist_ok=True)
                write_json(args.write / f"{fam}_{inst.experiment or 0}.json", inst)
            stop = MaxRuntime(args.time_limit) if args.time_limit else None
            opts = {"workers": args.workers} if args.workers is not None else {}
            res = solve(inst, "auto", stop=stop, **opts)
            validate(res.tour, inst)
            if args.json_dir:
                args.json_dir.mkdir(parents=True, exist_ok=True)
                tag = inst.experiment if inst.experiment is not None else re.sub(r"[^0-9a-z]+", "_", inst.source.lower())
                res.write_json(args.json_dir / f"{fam}_{tag}.json")
            row = {"res": res, "peers": {}}
            line = (f"| {inst.experiment if inst.experiment is not None else inst.source} | {inst.n} | {inst.p} | {inst.kinds} "
                    f"| {res.cost:.6f} | {res.status} | {100 * (res.gap or 0):.4f} | {res.seconds:.2f} |")
            for p in peers:
                t = time.perf_counter()
                try:
                    if p == "exact":
                        ref = solve(inst, "exact", stop=MaxRuntime(args.time_limit) if args.time_limit else None)
                        tour = ref.tour
                    elif inst.spares:
                        raise ValueError("spare placeholders: a TSP tour cannot leave a slot out")
                    else:
                        tour = lkh(inst, time_limit=args.lkh_time_limit) if p == "lkh" else \
                            ortools_routing(inst, args.ortools_seconds)
                    validate(tour, inst)
                    cost = tour.cost(inst)
                except (ValueError, RuntimeError) as exc:  # e.g. a time-limited LKH tour through a penalty edge
                    tour, cost = None, float("inf")
                    print(f"<!-- {p} on {inst.label()}: no valid tour ({exc}) -->")
                secs = time.perf_counter() - t
                row["peers"][p] = (cost, secs)
                line += f" {cost:.6f} | {secs:.2f} | {100 * (res.cost / cost - 1):+.4f} |"
            print(line, flush=True)
            rows.append(row)
        secs = [r["res"].seconds for r in rows]
        certified = sum(r["res"].status == "optimal" for r in rows)
        cells = [fam, str(len(rows)), f"{certified}/{len(rows)}", f"{statistics.median(secs):.2f}",
                 f"{max(secs):.2f}", f"{100 * max(r['res'].gap or 0 for r in rows):.4f}"]
        for p in peers:
            le = sum(r["res"].cost <= r["peers"][p][0] * (1 + 1e-9) for r in rows)
            valid = [r for r in rows if np.isfinite(r["peers"][p][0])]
            excess = np.mean([100 * (r["peers"][p][0] / r["res"].cost - 1) for r in valid]) if valid else np.nan
            cells += [f"{le}/{len(rows)}", f"{statistics.median(r['peers'][p][1] for r in rows):.2f}",
                      f"{excess:+.4f} ({len(rows) - len(valid)} invalid)"]
        summary.append(cells)
    print("\n### summary\n")
    table_head(["family", "instances", "certified", "median s", "max s", "max gap %"],
               [[f"jra ≤ {p}", f"{p} median s", f"{p} mean excess %"] for p in peers])
    for cells in summary:
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
