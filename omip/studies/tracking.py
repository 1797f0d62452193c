"""``omip track``: the platform follows a path while the rod balances.

Each controller of :data:`TRACKERS` drives the virtual robot of :mod:`omip.run.experiment`
(coupled 3-D rod, uniform rod, frictions, 10-bit potentiometers, 100 Hz, DC motors, wheels
saturated at 2 N) along a :class:`omip.model.paths.ReferencePath` from upright at rest:

- ``backstepping-outer``: the outer platform loop acts on the position and velocity errors
  from the path, without feed-forward (it was designed as a regulator);
- ``lqr``: ``F = F_ff - K (s - s_ref)``, the reference state with its steady lean and the
  feed-forward force (:meth:`omip.model.paths.ReferencePath.reference`);
- ``nmpc``: the reference over its horizon in the cost (:mod:`omip.model.nmpc`).

A path whose feed-forward needs more wheel force or lean than the robot allows is refused
before any run (:meth:`omip.model.paths.ReferencePath.check`); a run farther than ``off_path`` from
the path ends with the event ``"off the path"``. Metrics per controller: RMS and peak distance from
the reference, peak angle, peak wheel force, time with a motor saturated (its supply voltage
short of the force asked). Writes figures, ``metrics.json``, ``report.md``, the animated run's
``simulation.npz``, each run as a log (``log-<controller>.csv``, :mod:`omip.run.logs`, for
``omip identify``) and, with ``animate``, the animation and a filmstrip.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from omip.core import artifacts
from omip.core.params import Initial, ParameterError, Params, check_range
from omip.model.controllers import NMPC
from omip.model.nmpc import NmpcOptions
from omip.model.paths import ReferencePath
from omip.run import sampled
from omip.run.experiment import TRACKING, Hardware
from omip.run.logs import write_log
from omip.run.simulation import Simulation
from omip.show import animation
from omip.show.figures import plot_finite
from omip.show.report import nmpc_lines, quiet

__all__ = ["TRACKERS", "track", "tracking_metrics"]

TRACKERS = (*TRACKING, NMPC)
"""The controllers that can follow a path."""

OFF_PATH = 1.0
"""The default distance from the reference that ends a run [m]."""


def tracking_metrics(sim: Simulation) -> dict:
    """How well a run followed its path.

    Parameters
    ----------
    sim : Simulation
        A run of :func:`omip.run.sampled.run` with a path (signals ``x_ref``, ``y_ref``).

    Returns
    -------
    dict
        ``rms_error``, ``peak_error`` [m], ``peak_angle`` [rad], ``peak_wheel_force`` [N],
        ``motor_saturation_time`` [s], ``completed`` and the event's description.
    """
    err = np.hypot(sim.x["x"] - sim.s["x_ref"], sim.x["y"] - sim.s["y_ref"])
    ts = sim.meta["hardware"]["sample_time"]
    wheels = np.vstack([sim.s[n] for n in sim.wheels])
    return {"rms_error": float(np.sqrt(np.mean(err**2))), "peak_error": float(err.max()),
            "peak_angle": float(max(np.abs(sim.x["alpha"]).max(), np.abs(sim.x["beta"]).max())),
            "peak_wheel_force": float(np.abs(wheels).max()),
            "motor_saturation_time": float(np.sum(sim.s["motor_saturated"] > 0) * ts),
            "completed": sim.event is None, "duration": float(sim.t[-1]),
            "event": None if sim.event is None else sim.event.describe()}


def _figures(out: Path, path: ReferencePath, runs: dict[str, Simulation]) -> list[str]:
    fig = Figure(figsize=(5.0, 4.6))
    ax = fig.add_subplot()
    longest = max(runs.values(), key=lambda s: s.t[-1])
    ref, _, _ = path.motion(np.linspace(0.0, longest.t[-1], 2001))
    plot_finite(ax, ref[:, 0], ref[:, 1], color="0.5", ls="--", lw=1, label="reference")
    for c, sim in runs.items():
        plot_finite(ax, sim.x["x"], sim.x["y"], lw=1, label=c)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(path.describe(), fontsize=8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "track_path.png", dpi=110)
    fig = Figure(figsize=(7.0, 6.0))
    axes = [fig.add_subplot(3, 1, k + 1) for k in range(3)]
    for c, sim in runs.items():
        err = np.hypot(sim.x["x"] - sim.s["x_ref"], sim.x["y"] - sim.s["y_ref"])
        plot_finite(axes[0], sim.t, err, lw=1, label=c)
        plot_finite(axes[1], sim.t, np.maximum(np.abs(sim.x["alpha"]), np.abs(sim.x["beta"])),
                    lw=1, label=c)
        peak = np.abs(np.vstack([sim.s[n] for n in sim.wheels])).max(axis=0)
        plot_finite(axes[2], sim.t, peak, lw=1, label=c)
    for ax, label in zip(axes, ("distance from the path [m]", "max |angle| [rad]",
                                "max |wheel force| [N]"), strict=True):
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[2].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(out / "track_error.png", dpi=110)
    return ["track_path.png", "track_error.png"]


def track(out: Path | None = None, path: ReferencePath | None = None, *,
          controllers: tuple[str, ...] = TRACKERS, duration: float = 20.0,
          params: Params | None = None, hardware: Hardware | None = None,
          off_path: float = OFF_PATH, nmpc: NmpcOptions | None = None,
          animate: bool = False, progress: Callable[[str, float], None] = quiet) -> dict:
    """Follow ``path`` with each controller; write figures, logs, ``metrics.json``, ``report.md``.

    Parameters
    ----------
    out : pathlib.Path, optional
        The directory; with None nothing is written.
    path : ReferencePath, optional
        The path (default :class:`omip.model.paths.ReferencePath`: the circle).
    controllers : tuple of str, optional
        Some of :data:`TRACKERS`.
    duration : float, optional
        Simulated time [s].
    params : Params, optional
        The nominal robot (default Table 1); the plant is ``hardware.plant(params)``.
    hardware : Hardware, optional
        The virtual robot's hardware (default :class:`omip.run.experiment.Hardware`).
    off_path : float, optional
        A run this far from the reference [m] ends (event ``"off the path"``), > 0.
    nmpc : NmpcOptions, optional
        The NMPC's options.
    animate : bool, optional
        Also write ``animation.gif`` (and ``.mp4`` with ffmpeg) and ``filmstrip.png`` of the
        last controller's run.
    progress : callable, optional
        ``progress(stage, fraction)``.

    Returns
    -------
    dict
        The metrics (the content of ``metrics.json``).

    Raises
    ------
    ParameterError
        A controller that cannot follow a path, or a path beyond the robot's limits.
    """
    path = path or ReferencePath()
    params = params or Params.paper()
    hw = (hardware or Hardware()).resolved(params)
    check_range("off_path", off_path, 0.0)
    if not controllers:
        raise ParameterError("controllers is empty; choose from " + ", ".join(TRACKERS))
    for c in controllers:
        if c not in TRACKERS:
            raise ParameterError(f"controller {c!r} cannot follow a path; those that can: "
                                 + ", ".join(TRACKERS))
    options = nmpc or NmpcOptions()
    model = params.with_(force_max=hw.force_max)
    path.check(model, duration, options.angle_bound if NMPC in controllers else model.angle_limit)
    initial = Initial.paper(alpha0=0.0, beta0=0.0, lhat0=params.l)
    runs = {}
    for k, c in enumerate(controllers):
        progress(f"track {c}", k / len(controllers))

        def within(fraction: float, k: int = k, c: str = c) -> None:  # along one run
            progress(f"track {c}", (k + fraction) / len(controllers))

        runs[c] = sampled.run(c, hw.plant(params), initial, hardware=hw,
                              controller_params=params, duration=duration, path=path,
                              nmpc=options, off_path=off_path, progress=within)
    metrics = {"path": {**asdict(path), "description": path.describe()},
               "duration": duration, "off_path": off_path, "hardware": asdict(hw),
               "robot": artifacts.robot_line(),
               "controllers": {c: tracking_metrics(sim) for c, sim in runs.items()}}
    if NMPC in runs:
        metrics["nmpc"] = sampled.nmpc_summary(runs[NMPC])
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        metrics["figures"] = _figures(out, path, runs)
        metrics["animated"] = controllers[-1]
        if animate:
            progress("animation", 0.0)
        metrics["animation"] = animation.write(runs[controllers[-1]], out, animate)
        metrics["logs"] = [write_log(sim, out / f"log-{c}.csv").name for c, sim in runs.items()]
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n")
        (out / "report.md").write_text(_report(metrics))
    return metrics


def _report(metrics: dict) -> str:
    hw = metrics["hardware"]
    lines = ["# Following a path", "", metrics["robot"], "",
             (f"Path: {metrics['path']['description']}; {metrics['duration']:g} s from upright "
              f"at rest. The virtual robot: coupled 3-D rod, {hw['adc_bits']}-bit "
              f"potentiometers, {1 / hw['sample_time']:g} Hz control, "
              f"{'DC motors, ' if hw['motors'] else ''}wheels saturated at "
              f"{hw['force_max']:g} N. A run ends {metrics['off_path']:g} m off the path."), "",
             ("The outer loop acts on the errors from the path without feed-forward; LQR "
              "tracks the reference state with its steady lean and the feed-forward force; the "
              "NMPC has the reference over its horizon."), "",
             ("| controller | RMS error [m] | peak error [m] | peak angle [rad] | "
              "peak wheel force [N] | motor saturated [s] | completed |"),
             "|---|---|---|---|---|---|---|"]
    for c, m in metrics["controllers"].items():
        lines.append(f"| {c} | {m['rms_error']:.3g} | {m['peak_error']:.4g} | "
                     f"{m['peak_angle']:.3g} | {m['peak_wheel_force']:.3g} | "
                     f"{m['motor_saturation_time']:.3g} | "
                     f"{'yes' if m['completed'] else 'no'} |")
    lines.append("")
    lines += [f"- {c}: {m['event']}" for c, m in metrics["controllers"].items() if m["event"]]
    if any(m["event"] for m in metrics["controllers"].values()):
        lines.append("")
    if "nmpc" in metrics:
        lines += nmpc_lines(metrics["nmpc"])
    lines += ["## Figures", ""] + [f"- `{f}`" for f in metrics.get("figures", [])]
    lines += [f"- `{f}` ({metrics['animated']})" for f in metrics.get("animation", [])]
    return "\n".join(lines) + "\n"
