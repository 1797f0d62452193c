"""Command line: ``omip reproduce`` and ``omip compare``.

Usage errors and out-of-range values exit with status 2 and one line on stderr that names
the option and its allowed range; no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from omip.loop import CONTROLLERS, PLANTS
from omip.params import Initial, ParameterError, Params, check_range

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def _count(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None


def _assignment(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=VALUE")
    return name.strip(), _number(value)


def _parser() -> argparse.ArgumentParser:
    top = _Parser(prog="omip", description="Viet et al. 2012 OM-IP: verified, generated, "
                  "runnable.")
    sub = top.add_subparsers(dest="command", required=True, parser_class=_Parser)
    rep = sub.add_parser("reproduce", help="run the paper's scenario and report claim by claim")
    rep.add_argument("--out", type=Path, default=Path("omip-reproduce"),
                     help="output directory (default: ./omip-reproduce)")
    rep.add_argument("--alpha0", type=_number, help="initial alpha [rad], |alpha0| < pi/2 "
                     "(Table 2: 0.2)")
    rep.add_argument("--beta0", type=_number, help="initial beta [rad], |beta0| < pi/2 "
                     "(Table 2: 0.1)")
    rep.add_argument("--lhat0", type=_number, help="initial estimate l^(0) [m], > 0 "
                     "(not in the paper; default 0.5)")
    rep.add_argument("--duration", type=_number, default=20.0,
                     help="simulated time [s], in [0.001, 3600] (default 20)")
    rep.add_argument("--plant", choices=PLANTS, default="decoupled")
    rep.add_argument("--controller", choices=CONTROLLERS, default="adaptive")
    rep.add_argument("--set", type=_assignment, action="append", default=[],
                     metavar="NAME=VALUE", help="override a parameter of Table 1 or a limit, "
                     "e.g. --set l=0.35 (repeatable)")
    rep.add_argument("--no-experiment", action="store_true",
                     help="skip the virtual experiment")
    rep.add_argument("--json", action="store_true", help="print metrics.json to stdout")
    cmp_ = sub.add_parser("compare", help="backstepping, adaptive, outer loop and LQR: nominal "
                          "runs, Monte Carlo, region of attraction, disk margins")
    cmp_.add_argument("--out", type=Path, default=Path("omip-compare"),
                      help="output directory (default: ./omip-compare)")
    cmp_.add_argument("--runs", type=_count, default=3000,
                      help="Monte Carlo runs per controller, in [10, 100000] (default 3000)")
    cmp_.add_argument("--seed", type=_count, default=1, help="Monte Carlo seed (default 1)")
    cmp_.add_argument("--duration", type=_number, default=20.0,
                      help="nominal runs' simulated time [s], in (0, 3600] (default 20)")
    cmp_.add_argument("--no-progress", action="store_true", help="no progress bar")
    cmp_.add_argument("--json", action="store_true", help="print metrics.json to stdout")
    return top


def _reproduce(args: argparse.Namespace) -> int:
    from omip.reproduce import reproduce  # noqa: PLC0415 - keep `omip --help` fast

    params = Params.paper(**dict(args.set))
    given = {k: getattr(args, k) for k in ("alpha0", "beta0", "lhat0")
             if getattr(args, k) is not None}
    initial = Initial.paper(**given)
    metrics = reproduce(args.out, params, initial, plant=args.plant,
                        controller=args.controller, duration=args.duration,
                        experiment=not args.no_experiment)
    if args.json:
        print(json.dumps(metrics, indent=2, allow_nan=False))
        return 0
    event = metrics["simulation"]["event"]
    if event is not None:
        print(f"omip reproduce: {event['description']}")
    for claim in metrics["claims"]:
        print(f"{claim['verdict']:>16}  {claim['figure']:<13} {claim['claim']}")
    print(f"wrote {args.out / 'report.md'}, metrics.json and {len(metrics['figures'])} "
          "figures")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from omip.compare import compare  # noqa: PLC0415 - keep `omip --help` fast

    check_range("runs", args.runs, 10, 100_000, low_open=False, high_open=False)
    check_range("duration", args.duration, 0.0, 3600.0, high_open=False)
    metrics = compare(args.out, duration=args.duration, runs=args.runs, seed=args.seed,
                      progress=not args.no_progress)
    if args.json:
        print(json.dumps(metrics, indent=2, allow_nan=False))
        return 0
    for c, r in metrics["robustness"]["monte_carlo"].items():
        lo, hi = r["interval95"]
        print(f"{c:>20}: failure rate {r['failure_rate']:6.2%} [{lo:.2%}, {hi:.2%}] over "
              f"{r['runs']} runs")
    print(f"wrote {args.out / 'report.md'}, metrics.json and {len(metrics['figures'])} figures")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``omip`` console script."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return _compare(args) if args.command == "compare" else _reproduce(args)
    except ParameterError as err:
        print(f"omip {args.command}: error: {err}", file=sys.stderr)
        return 2
