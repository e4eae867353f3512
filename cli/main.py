"""``jra``: a thin command line over :func:`jra_jax.solve.solve`.

Exit status: 0 on success, 2 on bad input (one line on stderr naming file,
row and field), 1 on an internal error. ``--debug`` shows tracebacks.
"""

from __future__ import annotations

import argparse
import sys
import traceback

from ..errors import InputError, JRAError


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
    from ..solve import METHODS

    p.add_argument("--method", default="merge", choices=sorted(METHODS), help="solution method")
    p.add_argument("--no-two-opt", action="store_true", help="merge method: skip the 2-opt clean-up")
    p.add_argument("--json", metavar="PATH", help="write the result object as JSON")
    p.add_argument("--plot", metavar="PATH", help="write a PNG of the tour")
    p.add_argument("--time-limit", type=_positive_float, metavar="S", help="wall-time limit in seconds")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)
    return parser


def _cmd_solve(args: argparse.Namespace) -> int:
    from ..io import demo_instance, read_instance
    from ..solve import solve
    from ..stop import MaxRuntime

    if args.instance is None:
        if args.experiment is not None:
            raise InputError("--experiment needs an INSTANCE file")
        instance = demo_instance()
    else:
        instance = read_instance(args.instance, args.experiment)
    stop = MaxRuntime(args.time_limit) if args.time_limit is not None else None
    options = {"two_opt": not args.no_two_opt}
    result = solve(instance, method=args.method, stop=stop, seed=args.seed, **options)
    print(result.summary())
    if args.json:
        result.write_json(args.json)
    if args.plot:
        from ..plotting import save_tour_plot

        save_tour_plot(args.plot, instance, result.tour,
                       title=f"{instance.label()}: {args.method}, cost {result.cost:.4f}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return {"solve": _cmd_solve}[args.command](args)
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


if __name__ == "__main__":
    sys.exit(main())
