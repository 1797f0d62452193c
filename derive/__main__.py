"""Command line of the derivation: ``python -m derive {verify,generate,check}``.

* ``verify``: print the verdict table; exit 1 when a self-consistency check fails or a
  verdict's method errors out.
* ``generate [--robot FILE] [--out DIR]``: run every check first; when one fails, write
  nothing and exit 1 with one line per failed check; else write the generated tree for the
  robot described in FILE (default: ``robots/viet2012.toml``, the paper's) into DIR
  (default: ``generated/``). A robot file that is not valid: one line, exit 2.
* ``check``: exit 1 when ``generated/`` is not what the generator writes now.

A printed equation that does not hold is a result (its verdict says so), not a failure.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _table(verdicts: dict, consistency: list) -> str:
    from derive.verify.report import verdict_rows  # noqa: PLC0415 - keep --help fast

    lines = [f"{'Eq.':<11} {'verdict':<58} how checked", "-" * 110]
    for r in verdict_rows(verdicts):
        method = r["method"] if len(r["method"]) < 80 else r["method"][:77] + "..."
        lines.append(f"{r['equation']:<11} {r['label'][:58]:<58} {method}")
        if r["counterexample"]:
            lines.append(f"{'':<11} counterexample: {r['counterexample']}")
    lines.append("")
    lines += [f"[{'ok' if c.ok else 'FAILED'}] {c.name}" for c in consistency]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m derive`` (``verify``, ``generate``, ``check``).

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status: 0; 1 when the gate stops the generator or ``check`` finds
        ``generated/`` stale; 2 for a robot file that is not valid.
    """
    ap = argparse.ArgumentParser(prog="python -m derive", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("verify", help="print the verdict table")
    gen = sub.add_parser("generate", help="write generated/ (or DIR, for a robot of your own)")
    gen.add_argument("--robot", type=Path, help="robot description (TOML; default: the "
                     "paper's, robots/viet2012.toml)")
    gen.add_argument("--out", type=Path, default=None, help="output directory (default: "
                     "generated/ for the paper's robot; required with --robot)")
    gen.add_argument("--no-fixed-point", action="store_true", help="leave out the fixed-point "
                     "controller (c/omip_fixed.*): the float controller only")
    sub.add_parser("check", help="compare generated/ with a fresh generation")
    args = ap.parse_args(argv)

    from derive import generate  # noqa: PLC0415 - sympy import only when needed
    from derive.model import robot as R  # noqa: PLC0415

    robot = None
    if args.cmd == "generate":
        if args.robot is not None and args.out is None:
            ap.exit(2, "python -m derive generate: error: --robot needs --out DIR (generated/ "
                    "stays the paper's robot)\n")
        try:
            robot = R.load(args.robot) if args.robot is not None else None
        except R.RobotError as err:
            ap.exit(2, f"python -m derive generate: error: {err}\n")
        if (robot is not None and robot != R.paper()
                and (args.out.resolve() == (ROOT / "generated").resolve())):
            ap.exit(2, "python -m derive generate: error: generated/ is the paper's robot; "
                    "write another robot's tree elsewhere with --out DIR\n")
        paper_tree = (ROOT / "generated").resolve()
        if args.out is not None and paper_tree in args.out.resolve().parents:
            ap.exit(2, f"python -m derive generate: error: --out {args.out} is inside "
                    "generated/ (the paper's tree); choose a directory outside it\n")
        try:
            generate.check_output(args.out or ROOT / "generated")
        except generate.OutputError as err:
            ap.exit(2, f"python -m derive generate: error: {err}\n")

    if args.cmd == "verify":
        verdicts, consistency = generate.run_checks()
        print(_table(verdicts, consistency))
        return 1 if generate.gate_problems(consistency) else 0
    try:
        if args.cmd == "generate":
            out = args.out or ROOT / "generated"
            written = generate.generate(out, robot, not args.no_fixed_point,
                                        say=lambda line: print(line, flush=True))
            print(f"wrote {len(written)} files to {out}")
            return 0
        expected = generate.render()
    except generate.GateError as err:
        for line in err.problems:  # one line per failed check; nothing was written
            print(line, file=sys.stderr)
        return 1
    problems = generate.compare_directory(expected, ROOT / "generated")
    for p in problems:
        print(p)
    if problems:
        print(f"generated/ is stale; update it with: {generate.UPDATE_COMMAND}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
