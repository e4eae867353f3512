"""Pictures for docs/results.md from JSON results written by the benchmarks.

``--timeline FILE.json ...``: the tour's cost and the best proven bound
against time, stage by stage (one panel per result), with the proven gap on a
second axis. ``--scaling FILE.md``: seconds per stage against n from the table
``bench_scale.py`` prints, log-log. Example::

    python benchmarks/plot_results.py --timeline /tmp/jra-bench/general/typed1000_*.json -o docs/img/typed1000.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def timeline(paths: list[Path], out: Path) -> None:
    docs = [json.loads(p.read_text()) for p in paths]
    fig, axes = plt.subplots(1, len(docs), figsize=(6.5 * len(docs), 4.2), squeeze=False)
    for ax, doc in zip(axes[0], docs):
        t, costs, bounds, names = 0.0, [], [], []
        for st in doc["stages"]:
            t += st["seconds"]
            costs.append((t, st["cost"]))
            if st.get("bound") is not None:
                bounds.append((t, st["bound"]))
            names.append((t, st["name"]))
        final = doc["lower_bound"] or min(c for _, c in costs)
        ax.step([x for x, _ in costs], [100 * (c / final - 1) for _, c in costs], where="post",
                label="tour, % above the final bound", color="tab:blue")
        if bounds:
            ax.step([x for x, _ in bounds], [100 * (b / final - 1) for _, b in bounds], where="post",
                    label="best bound, % vs the final bound", color="tab:green")
        for x, name in names:
            ax.axvline(x, color="0.85", lw=0.6, zorder=0)
            ax.annotate(name, (x, 0), xytext=(2, 4), textcoords="offset points", rotation=90, fontsize=7, color="0.4")
        ax.set_yscale("symlog", linthresh=0.01)
        ax.set_xlabel("seconds")
        ax.set_ylabel("% relative to the final bound")
        inst = doc["instance"]
        ax.set_title(f"{Path(inst['source']).name} n={inst['n']}: {doc['status']}, gap {100 * (doc['gap'] or 0):.4f} %",
                     fontsize=9)
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def scaling(table: Path, out: Path) -> None:
    rows = [line.strip().strip("|").split("|") for line in table.read_text().splitlines() if line.startswith("|")]
    head = [h.strip() for h in rows[0]]
    data = [[c.strip() for c in r] for r in rows[2:]]
    n = [float(r[0]) for r in data]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for k, name in enumerate(head[1:], start=1):
        if not name.endswith(" s"):
            continue
        ax.loglog(n, [float(r[k]) for r in data], marker="o", label=name[:-2])
    ax.set_xlabel("n (items)")
    ax.set_ylabel("seconds")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", color="0.9")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timeline", nargs="+", type=Path)
    ap.add_argument("--scaling", type=Path)
    ap.add_argument("-o", "--out", type=Path, required=True)
    args = ap.parse_args()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if args.timeline:
        timeline(args.timeline, args.out)
    elif args.scaling:
        scaling(args.scaling, args.out)
    else:
        ap.error("give --timeline or --scaling")


if __name__ == "__main__":
    main()
