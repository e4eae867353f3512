"""``jra``: a thin command line over :func:`jra_jax.solve.solve`.

Exit status: 0 on success, 2 on bad input (one line on stderr naming file,
row and field, or an output path that cannot be written), 3 when the
instance is proven to have no tour, 1 on an internal error or (``jra
batch``) when any row is an error, 130 / 143 when ``jra batch`` is stopped by
SIGINT / SIGTERM (finished rows are kept). ``--debug`` shows tracebacks.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import traceback

from ..errors import InputError, JRAError
from ..instance import METRICS
from ..options import BACKENDS, COMB_ROUNDS, COMBS_FROM_ITEMS, LP_SOLVERS, PARALLEL, PATH_ROUNDS, ROUTES
from ..status import ERROR, INFEASIBLE, OPTIMAL


class _Terminated(BaseException):  # like KeyboardInterrupt: no "except Exception" may swallow it
    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = int(signum)


def _memory(text: str) -> int:
    """``4G``, ``512M``, ``1500000000``: bytes."""
    units = {"K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}
    t = text.strip().upper().removesuffix("B")
    try:
        value = float(t[:-1]) * units[t[-1]] if t and t[-1] in units else float(t)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a size such as 4G or 512M") from None
    if value < 2**26:
        raise argparse.ArgumentTypeError(f"{text!r} is under 64M, too little for a worker")
    return int(value)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number >= 0")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="jra", description="Joint Routing-Assignment solver")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("solve", help="solve one instance")
    p.add_argument("instance", nargs="?", help="dataset CSV or JSON instance (default: the built-in demo)")
    p.add_argument("--experiment", type=int, help="Experiment value in a dataset CSV (default: the first)")
    p.add_argument("--metric", choices=METRICS, help="distance on the coordinates (default euclidean, or the JSON's)")
    p.add_argument("--open", action="store_true", help="open tour: the arm stays at the last placeholder")
    from ..solve import METHODS

    p.add_argument("--method", default="auto", choices=sorted(METHODS), help="solution method (default auto)")
    p.add_argument("--no-two-opt", action="store_true",
                   help="skip the local search after the merge (with --method paper: the paper as published)")
    p.add_argument("--three-opt", action="store_true", help="sequential 3-opt after the merge's local search")
    p.add_argument("--ils", action="store_true",
                   help="then double-bridge kicks until the time limit (needs --time-limit)")
    p.add_argument("--json", metavar="PATH", help="write the result object as JSON")
    p.add_argument("--plot", metavar="PATH", help="write a PNG of the tour")
    p.add_argument("--time-limit", type=_positive_float, metavar="S", help="wall-time limit in seconds")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="one line on stderr as each stage ends: time, cost, bound, gap (default: when stderr is a terminal)")
    g = p.add_argument_group("paper method (--method paper)")
    r = g.add_mutually_exclusive_group()
    r.add_argument("--radius", type=_positive_float, help="SLPPR circle radius r_r (default 0.2)")
    r.add_argument("--n-in", type=_positive_float, help="adaptive radius for about N_IN items per circle (eq. 7)")
    g.add_argument("--step", type=int, help="n_stp: pairs between waypoints (default 3)")
    g.add_argument("--polish-rounds", type=int, help="SLPPR passes (default 2)")
    g.add_argument("--alpha", help="Large-α fraction(s), comma list run in turn (default 0.15; 'none' skips)")
    p.add_argument("--route", choices=ROUTES,
                   help="auto method: 'size' (default: exact below 150 items, else certify), 'exact' or 'certify'")
    p.add_argument("--lp-solver", choices=LP_SOLVERS, help="LP of the bound (default HIGHS-WARM)")
    p.add_argument("--comb-rounds", type=int, metavar="N",
                   help=f"rounds of comb separation in the bound (default {COMB_ROUNDS} from {COMBS_FROM_ITEMS} "
                        "items on, else 0; 0: the subtour LP alone)")
    g.add_argument("--k", type=int, help="candidate neighbours per node for Large-α (default 10)")
    p.add_argument("--lp-ppr", metavar="K@CELL,...",
                   help="auto method: LP-PPR passes, e.g. 4@250,6@600 (default 4@50,4@100,4@300 below 500 items, "
                        "4@250,6@600,8@1000 from 500; 'none' skips)")
    p.add_argument("--workers", type=int,
                   help="auto method: LP-PPR cells solved side by side (default: the cores this process may use, "
                        "at most 2; 1 solves them in turn). n=1000 at 10 s: +0.22 %% with 1, +0.07 %% with 2")
    p.add_argument("--parallel", choices=PARALLEL,
                   help="auto method, with --workers > 1: cells in threads (default; no start-up) or in spawned "
                        "processes (about 1.5 s to start; a native crash loses one cell, not the solve)")
    p.add_argument("--backend", choices=BACKENDS, help="exact-layer backend (default mip)")
    p.add_argument("--threads", type=int, help="threads for the exact layer (default 1)")
    p.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)

    bt = sub.add_parser("batch", help="solve many instances, one output row each")
    bt.add_argument("input", help="dataset CSV (every experiment) or a folder of CSV/JSON instance files")
    bt.add_argument("--method", default="auto", choices=sorted(METHODS), help="solution method (default auto)")
    bt.add_argument("--metric", choices=METRICS, help="distance on every instance's coordinates")
    bt.add_argument("--open", action="store_true", help="open tours: the arm stays at the last placeholder")
    bt.add_argument("--time-limit", type=_positive_float, metavar="S", help="wall-time limit per instance")
    bt.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    bt.add_argument("--out", default="results.csv", help="output .csv or .jsonl (default results.csv)")
    bt.add_argument("--resume", action="store_true", help="skip instances already in --out")
    bt.add_argument("--optimal", metavar="FILE", help="optimal CSV: adds the known optimum and deviation")
    bt.add_argument("--dask", metavar="ADDRESS", help="send the batch to a dask.distributed scheduler")
    bt.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    bt.add_argument("--max-memory", type=_memory, metavar="SIZE",
                    help="address space per worker, e.g. 4G (with --workers > 1; default: RAM / workers)")
    bt.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)

    b = sub.add_parser("bound", help="print the subtour-LP lower bound of one instance")
    b.add_argument("instance", nargs="?", help="dataset CSV or JSON instance (default: the built-in demo)")
    b.add_argument("--experiment", type=int, help="Experiment value in a dataset CSV (default: the first)")
    b.add_argument("--metric", choices=METRICS, help="distance on the coordinates (default euclidean, or the JSON's)")
    b.add_argument("--open", action="store_true", help="open tour: the arm stays at the last placeholder")
    b.add_argument("--lp-solver", default="HIGHS-WARM", choices=LP_SOLVERS,
                   help="HIGHS-WARM: warm-started highspy (default); HIGHS, CLARABEL: the cvxpy model")
    b.add_argument("--k", type=int, default=8, help="nearest neighbours in the initial LP edge set")
    b.add_argument("--comb-rounds", type=int, default=COMB_ROUNDS, metavar="N",
                   help=f"rounds of comb separation after the subtour LP (default {COMB_ROUNDS}; 0: none)")
    b.add_argument("--path-rounds", type=int, default=PATH_ROUNDS, metavar="N",
                   help=f"rounds of path-cover rows (default {PATH_ROUNDS}; 0: none)")
    b.add_argument("--time-limit", type=_positive_float, metavar="S", help="stop separating/pricing after S seconds")
    b.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)
    return parser


def _load(args: argparse.Namespace):
    from ..io import demo_instance, read_instance, with_overrides

    closed = False if args.open else None
    if args.instance is None:
        if args.experiment is not None:
            raise InputError("--experiment needs an INSTANCE file")
        return with_overrides(demo_instance(), metric=args.metric, closed=closed)
    return read_instance(args.instance, args.experiment, args.metric, closed)


def _cmd_bound(args: argparse.Namespace) -> int:
    from ..bounds import subtour_bound

    instance = _load(args)
    for flag, value in (("--comb-rounds", args.comb_rounds), ("--path-rounds", args.path_rounds)):
        if value < 0:
            raise InputError(f"{flag} must be >= 0, got {value}")
    b = subtour_bound(instance, k=args.k, solver=args.lp_solver, time_limit=args.time_limit,
                      comb_rounds=args.comb_rounds, path_rounds=args.path_rounds)
    print(f"instance     {instance.label()} (n={instance.n})")
    print(f"lower bound  {b.value:.9f}")
    print(f"LP value     {b.lp_value:.9f} ({b.solver}, {b.rounds} LP solves, {b.stats['cuts']} cuts, "
          f"{b.priced} pairs priced in, {b.stats['edges']} pairs in the LP, {b.stats['combs']} combs, "
          f"{b.stats['path_rows']} path rows)")
    print(f"seconds      {b.seconds:.3f}")
    return 0


def _cmd_batch(args: argparse.Namespace) -> int:
    from ..batch import run_batch, tasks_from
    from ..io import read_optimal

    tasks = tasks_from(args.input, args.metric, False if args.open else None)
    optima = read_optimal(args.optimal) if args.optimal else None
    max_memory = args.max_memory
    if max_memory is None and args.workers > 1:
        from ..instance import physical_memory

        ram = physical_memory()
        max_memory = int(0.9 * ram / args.workers) if ram else None
    # SIGTERM (kill, a job scheduler) stops the batch like Ctrl-C does.
    def on_term(signum, frame):
        raise _Terminated(signum)

    old = signal.signal(signal.SIGTERM, on_term)
    try:
        rows = run_batch(tasks, args.out, method=args.method, time_limit=args.time_limit, workers=args.workers,
                         optima=optima, resume=args.resume, dask_address=args.dask,
                         progress=not args.no_progress, max_memory=max_memory)
    except (KeyboardInterrupt, _Terminated) as exc:
        code = 128 + (exc.signum if isinstance(exc, _Terminated) else signal.SIGINT)
        print(f"\njra: interrupted; finished rows are in {args.out} (rerun with --resume)", file=sys.stderr)
        return code
    finally:
        signal.signal(signal.SIGTERM, old)
    solved = [r for r in rows if r["status"] != ERROR]
    n_opt = sum(r["status"] == OPTIMAL for r in rows)
    print(f"{len(rows)} solved now ({len(tasks) - len(rows)} already in {args.out}), {n_opt} optimal, "
          f"{len(rows) - len(solved)} errors; rows in {args.out}")
    if solved and any(r["deviation"] is not None for r in solved):
        devs = [r["deviation"] for r in solved if r["deviation"] is not None]
        print(f"mean deviation from the known optima {100 * sum(devs) / len(devs):+.5f}%")
    return 1 if len(solved) < len(rows) else 0


#: ``jra solve`` flags that become method options (attribute of the parsed args -> option name).
#: Which method takes which is decided by :func:`jra_jax.options.options_for`, not here.
OPTION_FLAGS = {"radius": "radius", "n_in": "n_in", "step": "step", "polish_rounds": "polish_rounds",
                "k": "k", "backend": "backend", "threads": "threads", "lp_ppr": "lp_ppr",
                "workers": "workers", "parallel": "parallel", "route": "route", "alpha": "alpha", "lp_solver": "lp_solver",
                "comb_rounds": "comb_rounds"}


def solve_options(args: argparse.Namespace) -> dict:
    """The method options given on the command line (only the flags actually set)."""
    options = {name: getattr(args, attr) for attr, name in OPTION_FLAGS.items() if getattr(args, attr) is not None}
    if args.no_two_opt:
        options["two_opt"] = False
    for flag in ("three_opt", "ils"):
        if getattr(args, flag, False):
            options[flag] = True
    return options


@contextlib.contextmanager
def _first_sigint_stops(flag):
    """First Ctrl-C: stop at the solver's next check and report the best tour; second: exit at once."""
    def handler(signum, frame):
        if flag.raised:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            raise KeyboardInterrupt
        flag.set()
        print("\njra: stopping at the next check (Ctrl-C again to quit now)", file=sys.stderr, flush=True)

    try:
        old = signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread (e.g. called from a test runner thread): no handler
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _print_progress(stage, elapsed: float) -> None:
    from ..solve import progress_line

    print(progress_line(stage, elapsed), file=sys.stderr, flush=True)


def _cmd_solve(args: argparse.Namespace) -> int:
    from ..io import check_writable
    from ..options import options_for
    from ..solve import solve
    from ..stop import Flag, MaxRuntime

    preloaded = None
    if args.method != "merge":
        from ..exact import preload_in_background

        # OR-Tools' and HiGHS's modules (0.25 s) are a library's import, like
        # JAX's, not the solve's time: imported beside the instance's reading.
        # n=300 at --time-limit 1, 1000-1009 twice, interleaved: mean deviation
        # +0.0938 % imported in the solve, +0.0276 % here; wall - seconds
        # 0.97 → 1.16 s (max 1.43 s).
        preloaded = preload_in_background()
    options = solve_options(args)
    options_for(args.method, options)  # bad or misplaced options fail before the instance is even read
    instance = _load(args)
    if preloaded is not None:
        preloaded.result()
    if args.plot and not instance.has_coordinates:
        raise InputError(f"--plot: {instance.label()} has no coordinates (cost matrices only), so there is nothing to draw")
    for flag in ("json", "plot"):
        if getattr(args, flag):
            check_writable(getattr(args, flag), f"--{flag}")
    interrupt = Flag()
    stop = interrupt if args.time_limit is None else MaxRuntime(args.time_limit) | interrupt
    show = sys.stderr.isatty() if args.progress is None else args.progress
    with _first_sigint_stops(interrupt):
        result = solve(instance, method=args.method, stop=stop, progress=_print_progress if show else None, **options)
    print(result.summary())
    if interrupt.raised:
        print("jra: interrupted; this is the best tour found so far", file=sys.stderr)
    if args.json:
        result.write_json(args.json)
    if result.tour is None:
        print(f"jra: no tour: {result.status}", file=sys.stderr)
        return 3 if result.status == INFEASIBLE else 1
    if args.plot:
        from ..plotting import save_tour_plot

        save_tour_plot(args.plot, instance, result.tour,
                       title=f"{instance.label()}: {args.method}, cost {result.cost:.4f}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return {"solve": _cmd_solve, "bound": _cmd_bound, "batch": _cmd_batch}[args.command](args)
    except JRAError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"jra: error: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, InputError) else 1
    except OSError as exc:  # unwritable --json/--plot paths and the like
        if args.debug:
            traceback.print_exc()
        print(f"jra: error: {exc}", file=sys.stderr)
        return 2


def entry() -> None:
    """The ``jra`` console script: :func:`main`, then a quick exit when nothing is left to wait for.

    The interpreter's teardown after a one-shot solve (modules, the native
    solvers' libraries) took 0.25-0.35 s of its wall time. With every output
    written and flushed, and no thread left that an ordinary exit would join
    (a compile or process pool keeps one: then the exit is the ordinary one),
    there is nothing to lose by leaving at once. One-shot runs alternated
    with an ordinary exit, 20 each: wall − ``seconds`` n=100 at 0.1 s 1.47 →
    1.34 s, n=300 at 1 s 1.28 → 1.15 s (means).
    """
    import os
    import threading

    code = main()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (``jra solve ... | head``): nothing more can reach it
            pass
    if all(t is threading.main_thread() or t.daemon for t in threading.enumerate()):
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
