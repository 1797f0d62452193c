"""Command line: ``omip reproduce``, ``compare``, ``track``, ``sweep``, ``animate``, ``identify``.

Every input is checked before any work starts, against the one table of allowed ranges the
generator writes into the manifest (the same the C header states). Exit status: 0 done; 2 a
usage error or a value out of range (one line on stderr naming the option and its range);
3 a problem with the generated artifacts (missing, edited, not matching their hashes: one
line). Never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from omip.core import artifacts
from omip.core.artifacts import ArtifactError
from omip.core.params import Initial, ParameterError, Params, check_named, check_range, range_text
from omip.model.controllers import ALL_CONTROLLERS, CONTROLLERS, NMPC, PLANTS
from omip.model.paths import PATHS
from omip.run.batch import KERNELS
from omip.studies.design import CRITERIA, SENSORS, design, verdict_words, write_design
from omip.studies.identify import WINDOW, check_robot_file, identify

__all__ = ["main"]

EXIT_USAGE = 2
EXIT_ARTIFACTS = 3
PROGRESS_FROM = 100.0
"""Runs at least this long [s simulated] report their progress on stderr."""
GENERATED_HELP = ("a generated tree for a robot of your own (python -m derive generate --robot "
                  "FILE --out DIR); default: the paper's robot")
NUMERIC = ("--alpha0", "--beta0", "--lhat0", "--duration", "--runs", "--seed", "--random",
           "--chunk", "--fps", "--frames", "--size", "--speed", "--nmpc-runs", "--off-path",
           "--horizon", "--window", "--substeps")
TRACKERS = ("backstepping-outer", "lqr", NMPC)
"""The controllers of ``omip track`` (:data:`omip.studies.tracking.TRACKERS`; a test holds them
equal)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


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


def _axis(text: str) -> tuple[str, float, float, int]:
    parts = text.split(":")
    if len(parts) != 4:
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME:LOW:HIGH:POINTS")
    try:
        return parts[0].strip(), float(parts[1]), float(parts[2]), int(parts[3])
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME:LOW:HIGH:POINTS") from None


HARDWARE_HELP = ("override the virtual robot's test hardware (the robot file's [sensor] and "
                 "[virtual]: an omip.Hardware field, e.g. --hardware noise_v=0.01, "
                 "--hardware delay=1; repeatable, each in its range)")


def _hardware(pairs: list[tuple[str, float]]):
    """The :class:`omip.Hardware` of ``--hardware`` assignments (None: none given)."""
    from dataclasses import fields  # noqa: PLC0415

    from omip.run.experiment import Hardware  # noqa: PLC0415 - keep `omip --help` fast

    if not pairs:
        return None
    names = [f.name for f in fields(Hardware)]
    given = {}
    for name, value in pairs:
        if name not in names:
            raise ParameterError(f"--hardware {name}: not a hardware field; the fields: "
                                 + ", ".join(names))
        if name in WHOLE_HARDWARE and value != int(value):
            raise ParameterError(f"--hardware {name} = {value!r} is not a whole number")
        if name == "motors" and value not in (0, 1):
            raise ParameterError(f"--hardware motors = {value!r} is not 0 or 1")
        given[name] = (bool(value) if name == "motors" else
                       int(value) if name in WHOLE_HARDWARE else value)
    return Hardware(**given)


WHOLE_HARDWARE = ("substeps", "adc_bits", "delay", "seed", "motors")
"""The :class:`omip.Hardware` fields that take whole numbers (``motors``: 0 or 1)."""


_MONTE_CARLO_WHY = ("the Monte Carlo draws the noise, bias and delay per run and takes every "
                    "other hardware value from the robot file ([sensor], [virtual]); change "
                    "them there, or use omip reproduce or omip track")
MONTE_CARLO_HARDWARE = f"refused: {_MONTE_CARLO_WHY}"


def _refuse_hardware(args: argparse.Namespace, command: str) -> None:
    """One line and exit 2 for ``--hardware`` where the study cannot honour it."""
    if args.hardware:
        raise ParameterError(f"--hardware: omip {command} cannot honour it: {_MONTE_CARLO_WHY}")


SCHEDULER_HELP = ("a Dask scheduler's address (e.g. tcp://10.0.0.5:8786): run the batches as "
                  "tasks on that cluster; default: this machine")


def _track_parser(sub) -> None:
    """``omip track``'s options."""
    r = range_text
    trk = sub.add_parser("track", help="follow a path (point, circle, figure8) while the rod "
                         "balances: outer loop, LQR and NMPC on the virtual robot")
    trk.add_argument("--path", choices=PATHS, default="circle")
    trk.add_argument("--size", type=_number, default=0.5, help="the move's length, the "
                     "circle's radius, the figure-eight's half width [m], in (0, 20] "
                     "(default 0.5)")
    trk.add_argument("--speed", type=_number, default=0.2, help="peak or cruising speed "
                     "[m/s], in (0, 3] (default 0.2)")
    trk.add_argument("--controller", choices=TRACKERS, action="append",
                     help="a controller (repeatable; default: all three)")
    trk.add_argument("--duration", type=_number, default=20.0,
                     help=f"simulated time [s], in {r('duration')} (default 20)")
    trk.add_argument("--off-path", type=_number, default=1.0, help="end a run this far from "
                     "the path [m], > 0 (default 1)")
    trk.add_argument("--horizon", type=_count, default=30, help="the NMPC's horizon in "
                     "control periods, in [5, 200] (default 30)")
    trk.add_argument("--out", default="omip-track", help="output directory (default: "
                     "./omip-track)")
    trk.add_argument("--animate", action="store_true", help="also write animation.gif (and "
                     ".mp4 with ffmpeg) and filmstrip.png of the last controller's run")
    trk.add_argument("--hardware", type=_assignment, action="append", default=[],
                     metavar="NAME=VALUE", help=HARDWARE_HELP)
    trk.add_argument("--generated", metavar="DIR", help=GENERATED_HELP)
    trk.add_argument("--json", action="store_true", help="print metrics.json to stdout")


def _pil_parser(sub) -> None:
    r = range_text
    pil_ = sub.add_parser("pil", help="the reference firmware on the simulated ATmega328P "
                          "(processor in the loop) beside the same code on this computer")
    pil_.add_argument("--duration", type=_number, default=20.0,
                      help=f"simulated time [s], in {r('duration')} (default 20)")
    pil_.add_argument("--alpha0", type=_number, help=f"initial alpha [rad], in {r('alpha0')} "
                      "(Table 2: 0.2)")
    pil_.add_argument("--beta0", type=_number, help=f"initial beta [rad], in {r('beta0')} "
                      "(Table 2: 0.1)")
    pil_.add_argument("--variant", choices=("fixed", "float"), default="fixed",
                      help="the firmware's controller (default fixed)")
    pil_.add_argument("--law", choices=("lqr", "outer", "adaptive"), default="lqr",
                      help="the firmware's law (default lqr)")
    pil_.add_argument("--out", default="omip-pil", help="output directory (default: ./omip-pil)")
    pil_.add_argument("--generated", metavar="DIR", help=GENERATED_HELP)
    pil_.add_argument("--json", action="store_true", help="print metrics.json to stdout")


def _reproduce_parser(sub) -> None:
    r = range_text
    rep = sub.add_parser("reproduce", help="run the paper's scenario and report claim by claim")
    rep.add_argument("--out", default="omip-reproduce",
                     help="output directory (default: ./omip-reproduce)")
    rep.add_argument("--alpha0", type=_number, help=f"initial alpha [rad], in {r('alpha0')} "
                     "(Table 2: 0.2)")
    rep.add_argument("--beta0", type=_number, help=f"initial beta [rad], in {r('beta0')} "
                     "(Table 2: 0.1)")
    rep.add_argument("--lhat0", type=_number, help=f"initial estimate l^(0) [m], in "
                     f"{r('lhat0')} (not in the paper; default 0.5)")
    rep.add_argument("--duration", type=_number, default=20.0,
                     help=f"simulated time [s], in {r('duration')} (default 20)")
    rep.add_argument("--plant", choices=PLANTS, default="decoupled")
    rep.add_argument("--controller", choices=ALL_CONTROLLERS, default="adaptive")
    rep.add_argument("--set", type=_assignment, action="append", default=[],
                     metavar="NAME=VALUE", help="override a parameter of Table 1 or a limit, "
                     "e.g. --set l=0.35 (repeatable; each in its range, e.g. M in "
                     f"{r('M')} kg)")
    rep.add_argument("--no-experiment", action="store_true",
                     help="skip the virtual experiment")
    rep.add_argument("--hardware", type=_assignment, action="append", default=[],
                     metavar="NAME=VALUE", help=HARDWARE_HELP + "; for the virtual experiment")
    rep.add_argument("--generated", metavar="DIR", help=GENERATED_HELP)
    rep.add_argument("--animate", action="store_true", help="also write animation.gif (and "
                     ".mp4 with ffmpeg) and filmstrip.png")
    rep.add_argument("--json", action="store_true", help="print metrics.json to stdout")


def _parser() -> argparse.ArgumentParser:
    r = range_text
    top = _Parser(prog="omip", description="Viet et al. 2012 OM-IP: verified, generated, "
                  "runnable.")
    sub = top.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _pil_parser(sub)
    _reproduce_parser(sub)
    cmp_ = sub.add_parser("compare", help="backstepping, adaptive, outer loop and LQR: nominal "
                          "runs, Monte Carlo, region of attraction, disk margins")
    cmp_.add_argument("--out", default="omip-compare",
                      help="output directory (default: ./omip-compare)")
    cmp_.add_argument("--runs", type=_count, default=3000,
                      help=f"Monte Carlo runs per controller, in {r('runs')} (default 3000)")
    cmp_.add_argument("--seed", type=_count, default=1,
                      help=f"Monte Carlo seed, in {r('seed')} (default 1)")
    cmp_.add_argument("--duration", type=_number, default=20.0,
                      help=f"nominal runs' simulated time [s], in {r('duration')} (default 20)")
    cmp_.add_argument("--nmpc-runs", type=_count, default=None,
                      help="the NMPC's Monte Carlo runs, the first of the same draws, in "
                      "[0, 100000] (0: leave the NMPC out; default: all the runs)")
    cmp_.add_argument("--kernel", choices=KERNELS, default=None,
                      help="the Monte Carlo's batch kernel: CasADi's C one run at a time (the "
                      "reference), or several runs per instruction (omip.run.simd); default: "
                      "the fastest this CPU runs")
    cmp_.add_argument("--no-progress", action="store_true", help="no progress bar")
    cmp_.add_argument("--hardware", type=_assignment, action="append", default=[],
                      metavar="NAME=VALUE", help=MONTE_CARLO_HARDWARE)
    cmp_.add_argument("--generated", metavar="DIR", help=GENERATED_HELP)
    cmp_.add_argument("--scheduler", metavar="ADDRESS", help=SCHEDULER_HELP)
    cmp_.add_argument("--json", action="store_true", help="print metrics.json to stdout")
    for add in (_track_parser, _identify_parser):
        add(sub)
    swp = sub.add_parser("sweep", help="a grid (region of attraction) or a random study of "
                         "many runs, chunk by chunk into Parquet, locally or on Dask")
    swp.add_argument("--out", default="omip-sweep", help="output directory (default: "
                     "./omip-sweep)")
    kind = swp.add_mutually_exclusive_group(required=True)
    kind.add_argument("--grid", type=_axis, nargs=2, metavar="NAME:LOW:HIGH:POINTS",
                      help="two axes, each an initial condition (alpha0, beta0, alphadot0, "
                      "betadot0) or a plant parameter (l, M, m), e.g. alpha0:-0.6:0.6:41")
    kind.add_argument("--random", type=_count, metavar="RUNS",
                      help="random scenarios per controller (the Monte Carlo mix of "
                      "omip compare)")
    swp.add_argument("--controller", choices=CONTROLLERS, action="append",
                     help="a controller (repeatable; default: every one)")
    swp.add_argument("--seed", type=_count, default=1, help=f"seed of --random, in {r('seed')}")
    swp.add_argument("--chunk", type=_count, default=250, help="runs per task and file, in "
                     "[1, 100000] (default 250)")
    swp.add_argument("--kernel", choices=KERNELS, default=None,
                     help="the batch kernel (casadi: the reference; simd: several runs per "
                     "instruction; default: the fastest this CPU runs)")
    swp.add_argument("--scheduler", metavar="ADDRESS", help=SCHEDULER_HELP)
    swp.add_argument("--resume", action="store_true",
                     help="finish the sweep in --out: run only the missing chunks")
    swp.add_argument("--no-progress", action="store_true", help="no progress bar")
    swp.add_argument("--hardware", type=_assignment, action="append", default=[],
                     metavar="NAME=VALUE", help=MONTE_CARLO_HARDWARE)
    swp.add_argument("--generated", metavar="DIR", help=GENERATED_HELP)
    ani = sub.add_parser("animate", help="a stored simulation (simulation.npz of omip "
                         "reproduce) as an animated GIF and a filmstrip")
    ani.add_argument("simulation", help="the .npz file")
    ani.add_argument("--out", default=None, help="output directory (default: the file's)")
    ani.add_argument("--fps", type=_number, default=10.0, help="frames per simulated second, "
                     "in [1, 60] (default 10)")
    ani.add_argument("--frames", type=_count, default=5, help="pictures in the filmstrip, in "
                     "[2, 12] (default 5)")
    ani.set_defaults(generated=None)
    return top


def _identify_parser(sub) -> None:
    """``omip identify``'s options."""
    idf = sub.add_parser("identify", help="estimate the robot's parameters from its logs, "
                         "with 95 %% intervals and an identifiability verdict")
    idf.add_argument("--log", action="append", metavar="FILE",
                     help="a log (.csv or .parquet; docs/identify.rst gives the format); "
                     "repeatable; required unless --design")
    idf.add_argument("--design", action="store_true",
                     help="no fit: propose the experiment to record (a tilt to let go from or "
                     "a reference path) that makes the parameters identifiable; --out is then "
                     "a directory")
    idf.add_argument("--sensors", default=",".join(SENSORS), metavar="LIST",
                     help="--design: the robot's sensors, comma-separated from "
                     f"{', '.join(SENSORS)} (default: all)")
    idf.add_argument("--duration", type=_number, default=10.0,
                     help="--design: the log's length [s], in [1, 120] (default 10)")
    idf.add_argument("--criterion", choices=CRITERIA, default=CRITERIA[0],
                     help="--design: maximise the Fisher information's smallest eigenvalue "
                     "(default) or its determinant")
    idf.add_argument("--robot", required=True, metavar="FILE",
                     help="the robot file the generated tree was made from")
    idf.add_argument("--out", required=True, metavar="FILE",
                     help="the identified robot file to write (.toml); the report, the "
                     "metrics and the residuals' figure go beside it (--design: a directory)")
    idf.add_argument("--estimate", action="append", metavar="NAME",
                     help="a parameter to estimate (repeatable; default: l, I, c, k, "
                     "bias_alpha, bias_beta)")
    idf.add_argument("--window", type=_count, default=WINDOW, help="periods per window (the "
                     f"rod's states start afresh in each), in [1, 10000] (default {WINDOW})")
    idf.add_argument("--substeps", type=_count, default=2, help="RK4 steps per period, in "
                     "[1, 100] (default 2)")
    idf.add_argument("--generated", metavar="DIR", help=GENERATED_HELP)
    idf.add_argument("--json", action="store_true", help="print the metrics to stdout")


def _negative_numbers(argv: list[str]) -> list[str]:
    """``--alpha0 -1e-3`` as ``--alpha0=-1e-3``: argparse reads '-1e-3' as an option."""
    out, i = [], 0
    while i < len(argv):
        if argv[i] in NUMERIC and i + 1 < len(argv) and argv[i + 1].startswith("-"):
            try:
                float(argv[i + 1])
            except ValueError:
                pass
            else:
                out.append(f"{argv[i]}={argv[i + 1]}")
                i += 2
                continue
        out.append(argv[i])
        i += 1
    return out


def _output_dir(text: str) -> Path:
    """The output directory, created and probed for writing before any work starts."""
    if not text.strip():
        raise ParameterError("--out is empty; give a directory")
    out = Path(text)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise ParameterError(f"--out {text}: cannot write there ({exc.strerror or exc})"
                             ) from None
    return out


class _Progress:
    """``stage: NN %`` on stderr, at most every two seconds (a line each off a terminal)."""

    def __init__(self) -> None:
        self.last = 0.0
        self.tty = sys.stderr.isatty()

    def __call__(self, stage: str, fraction: float) -> None:
        now = time.monotonic()
        if now - self.last < 2.0:
            return
        self.last = now
        end = "\r" if self.tty else "\n"
        print(f"omip: {stage}: {100 * min(max(fraction, 0.0), 1.0):3.0f} %", end=end,
              file=sys.stderr, flush=True)


def _reproduce(args: argparse.Namespace) -> int:
    from omip.show.report import quiet  # noqa: PLC0415 - keep `omip --help` fast
    from omip.studies.reproduction import reproduce  # noqa: PLC0415 - keep `omip --help` fast

    params = Params.paper(**dict(args.set))
    given = {k: getattr(args, k) for k in ("alpha0", "beta0", "lhat0")
             if getattr(args, k) is not None}
    initial = Initial.paper(**given)
    duration = check_named("duration", args.duration)
    hardware = _hardware(args.hardware)
    if hardware is not None and args.no_experiment:
        raise ParameterError("--hardware: reproduce --no-experiment runs no virtual "
                             "experiment, the only study that uses the hardware")
    out = _output_dir(args.out)
    progress = _Progress() if duration >= PROGRESS_FROM else quiet
    metrics = reproduce(out, params, initial, plant=args.plant, controller=args.controller,
                        duration=duration, experiment=not args.no_experiment,
                        progress=progress, animate=args.animate, hardware=hardware)
    if args.json:
        print(json.dumps(metrics, indent=2, allow_nan=False))
        return 0
    event = metrics["simulation"]["event"]
    if event is not None:
        print(f"omip reproduce: {event['description']}")
    width = max(len(c["verdict"]) for c in metrics["claims"])
    for claim in metrics["claims"]:
        print(f"{claim['verdict']:>{width}}  {claim['figure']:<13} {claim['claim']}")
    extra = "".join(f", {name}" for name in metrics["animation"])
    print(f"wrote {out / 'report.md'}, metrics.json, simulation.npz{extra} and "
          f"{len(metrics['figures'])} figures")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from omip.studies.comparison import compare  # noqa: PLC0415 - keep `omip --help` fast
    from omip.studies.robustness import ClusterError  # noqa: PLC0415

    _refuse_hardware(args, "compare")
    runs = int(check_named("runs", args.runs))
    seed = int(check_named("seed", args.seed))
    duration = check_named("duration", args.duration)
    out = _output_dir(args.out)
    client = _connect(args.scheduler)
    try:
        metrics = compare(out, duration=duration, runs=runs, seed=seed,
                          progress=not args.no_progress, client=client,
                          nmpc_runs=args.nmpc_runs, kernel=args.kernel)
    except ClusterError as err:
        raise ParameterError(str(err)) from None
    finally:
        if client is not None:
            client.close()
    if args.json:
        print(json.dumps(metrics, indent=2, allow_nan=False))
        return 0
    for c, r in metrics["robustness"]["monte_carlo"].items():
        lo, hi = r["interval95"]
        print(f"{c:>20}: failure rate {r['failure_rate']:6.2%} [{lo:.2%}, {hi:.2%}] over "
              f"{r['runs']} runs")
    print(f"wrote {out / 'report.md'}, metrics.json and {len(metrics['figures'])} figures")
    return 0


def _track(args: argparse.Namespace) -> int:
    from omip.model.nmpc import NmpcOptions  # noqa: PLC0415 - keep `omip --help` fast
    from omip.model.paths import ReferencePath  # noqa: PLC0415
    from omip.studies.tracking import track  # noqa: PLC0415

    route = ReferencePath(args.path, size=args.size, speed=args.speed)
    duration = check_named("duration", args.duration)
    controllers = tuple(dict.fromkeys(args.controller or TRACKERS))
    options = NmpcOptions(horizon=args.horizon)
    hardware = _hardware(args.hardware)
    check_range("off_path", args.off_path, 0.0)  # before the output directory exists
    out = _output_dir(args.out)
    metrics = track(out, route, controllers=controllers, duration=duration,
                    off_path=args.off_path, nmpc=options, animate=args.animate,
                    progress=_Progress(), hardware=hardware)
    if args.json:
        print(json.dumps(metrics, indent=2, allow_nan=False))
        return 0
    for c, m in metrics["controllers"].items():
        end = "" if m["completed"] else f"; {m['event']}"
        print(f"{c:>20}: RMS error {m['rms_error']:.3g} m, peak {m['peak_error']:.3g} m, "
              f"peak wheel force {m['peak_wheel_force']:.3g} N{end}")
    extra = "".join(f", {name}" for name in metrics["animation"])
    print(f"wrote {out / 'report.md'}, metrics.json, simulation.npz{extra} and "
          f"{len(metrics['figures'])} figures")
    return 0


def _connect(address: str | None):
    """A Dask client of ``address`` (None: none), or one line and exit 2."""
    if address is None:
        return None
    from omip.studies.sweeps import SweepError, connect  # noqa: PLC0415

    try:
        return connect(address)
    except SweepError as err:
        raise ParameterError(str(err)) from None


def _sweep(args: argparse.Namespace) -> int:
    from omip.studies import sweeps as S  # noqa: PLC0415 - keep `omip --help` fast

    _refuse_hardware(args, "sweep")
    controllers = tuple(dict.fromkeys(args.controller or CONTROLLERS))
    grid = args.grid or (None, None)
    spec = S.SweepSpec(controllers=controllers, x=grid[0], y=grid[1],
                       runs=args.random or 0, seed=args.seed, chunk=args.chunk,
                       **({"kernel": args.kernel} if args.kernel else {}))
    try:
        spec.check()
        out = _output_dir(args.out)
        client = _connect(args.scheduler)
        try:
            done = S.sweep(spec, out, client=client, resume=args.resume,
                           progress=not args.no_progress)
        finally:
            if client is not None:
                client.close()
        _, results = S.load(out)
        written = S.figures(out) if spec.grid else []
    except S.SweepError as err:
        raise ParameterError(str(err)) from None
    for c, cols in results.items():
        ok = float((cols["class"] == S.CLASSES.index("ok")).mean())
        print(f"{c:>20}: {ok:6.1%} of {len(cols['run'])} runs recovered")
    print(f"wrote {out}: {done['computed']} of {done['chunks']} chunks computed now"
          + (f", {', '.join(written)}" if written else ""))
    return 0


def _animate(args: argparse.Namespace) -> int:
    from omip.show import animation as A  # noqa: PLC0415 - keep `omip --help` fast

    try:
        run = A.load(Path(args.simulation))
        A.frame_times(run, args.fps)  # every option checked before anything is drawn
        A.check_frames(args.frames)
        out = _output_dir(args.out if args.out is not None
                          else str(Path(args.simulation).parent))
        written = A.animate(run, out / "animation.gif", fps=args.fps)
        written.append(A.filmstrip(run, out / "filmstrip.png", frames=args.frames))
    except A.AnimationError as err:
        raise ParameterError(str(err)) from None
    print(f"wrote {', '.join(str(p) for p in written)}")
    return 0


def _identify(args: argparse.Namespace) -> int:
    if args.design:
        if args.log:
            raise ParameterError("--log: --design proposes an experiment before any log; "
                                 "give one or the other")
        check_robot_file(Path(args.robot))
        return _design(args)
    if not args.log:
        raise ParameterError("--log is required (or --design, to plan the experiment)")
    out = Path(args.out)
    if not args.out.strip() or out.suffix != ".toml":
        raise ParameterError(f"--out {args.out!r}: the identified robot file must end in .toml")
    _output_dir(str(out.parent) if str(out.parent) else ".")
    metrics = identify(out, [Path(p) for p in args.log], Path(args.robot),
                       estimate=None if args.estimate is None else tuple(args.estimate),
                       substeps=args.substeps, window=args.window)
    if args.json:
        print(json.dumps(metrics, indent=2, allow_nan=False))
        return 0
    for p in metrics["parameters"]:
        lo, hi = p["interval95"]
        span = f"[{lo:.4g}, {hi:.4g}]" if lo is not None else "[unbounded]"
        verdict = ("at its bound" if p["at_bound"] else
                   "identifiable" if p["identifiable"] else "not identifiable")
        print(f"{p['name']:>12}: {p['estimate']:.5g} {span} {p['unit']}  {verdict}")
    stem = out.with_suffix("")
    print(f"wrote {out}, {stem}-report.md, {stem}-identify.json and {stem}-residuals.png")
    return 0


def _design(args: argparse.Namespace) -> int:
    sensors = tuple(x.strip() for x in args.sensors.split(","))
    estimate = None if args.estimate is None else tuple(args.estimate)
    out = _output_dir(args.out)
    d = design(Params.paper(), estimate, sensors=sensors, duration=args.duration,
               criterion=args.criterion)
    metrics = write_design(out, d)
    if args.json:
        print(json.dumps(metrics, indent=2, allow_nan=False))
        return 0
    print(f"record: {metrics['chosen']['description']}")
    for v in metrics["verdict"]:
        h = v["half_width"]
        span = "unbounded" if h is None else f"+-{100 * h:.3g} % of its size"
        print(f"{v['name']:>12}: predicted 95 % half-width {span}; {verdict_words(v)}")
    print(f"wrote {out / 'design.md'}, design.json, design.png and design-log.csv")
    return 0


def _pil(args: argparse.Namespace) -> int:
    from omip.studies.processor import processor_in_the_loop  # noqa: PLC0415 - fast --help

    given = {k: getattr(args, k) for k in ("alpha0", "beta0") if getattr(args, k) is not None}
    initial = Initial.paper(**given)
    duration = check_named("duration", args.duration)
    out = _output_dir(args.out)
    metrics = processor_in_the_loop(out, duration=duration, initial=initial,
                                    variant=args.variant, law=args.law)
    if args.json:
        print(json.dumps(metrics, indent=2, allow_nan=False))
        return 0
    t = metrics["timing"]
    verdict = "agree" if metrics["back_to_back"]["ok"] else "DISAGREE"
    print(f"omip pil: {metrics['periods']} periods at {metrics['rate_hz']} Hz, tilt within "
          f"{metrics['settled_tilt']:.3g} rad, step max {t.get('step_cycles', {}).get('max')} "
          f"cycles, back to back {verdict}")
    print(f"wrote {out / 'report.md'}, metrics.json, " + " and ".join(metrics["figures"]))
    return 0 if metrics["completed"] and metrics["back_to_back"]["ok"] else 1


COMMANDS = {"reproduce": _reproduce, "pil": _pil, "compare": _compare, "track": _track,
            "sweep": _sweep, "animate": _animate, "identify": _identify}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``omip`` console script.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status: 0, 2 (bad input) or 3 (a problem with the generated artifacts).
    """
    argv = _negative_numbers(list(sys.argv[1:] if argv is None else argv))
    command = f"omip {argv[0]}" if argv and argv[0] in COMMANDS else "omip"
    try:
        args = _parser().parse_args(argv)
        command = f"omip {args.command}"
        if args.generated is not None:
            try:
                artifacts.use(args.generated)
            except ArtifactError as err:
                raise ParameterError(f"--generated {args.generated}: {err}") from None
        return COMMANDS[args.command](args)
    except ParameterError as err:
        print(f"{command}: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except ArtifactError as err:
        print(f"{command}: generated artifacts: {err}", file=sys.stderr)
        return EXIT_ARTIFACTS
    finally:
        artifacts.use(None)  # the next call (in this process) starts from the default tree
