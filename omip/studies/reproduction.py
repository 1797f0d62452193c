"""``omip reproduce``: the paper's Tables 1-2 scenario, its figures and claim verdicts.

:func:`reproduce` runs the paper's simulation (decoupled plant, adaptive backstepping by
default), a sweep over the unknown initial estimate l^(0), and the virtual experiment; it
writes the figures, ``metrics.json`` and ``report.md`` into the output directory.
"""

from __future__ import annotations

import json
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from omip.core import artifacts
from omip.core.params import Initial, ParameterError, Params, nominal_label
from omip.model.controllers import ALL_CONTROLLERS, NMPC, estimates_l
from omip.model.layout import wheel_names
from omip.run import sampled
from omip.run.experiment import Hardware, run_experiment
from omip.run.metrics import run_metrics
from omip.run.simulation import Simulation, simulate
from omip.show import animation
from omip.show.figures import write_figures
from omip.show.report import Progress, nmpc_lines, quiet
from omip.studies.claims import evaluate

"""``progress(stage, fraction)``: how far a stage of :func:`reproduce` is, in [0, 1]."""

__all__ = ["SWEEP", "reproduce"]

SWEEP = (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0)
"""Values of l^(0) [m] of the sweep."""


def _sweep(params: Params, initial: Initial, plant: str, duration: float,
           progress: Progress) -> list[dict]:
    rows = []
    for k, lhat0 in enumerate(SWEEP):
        progress("l^(0) sweep", k / len(SWEEP))
        sim = simulate(params, replace(initial, lhat0=lhat0), plant=plant,
                       controller="adaptive", duration=duration)
        rows.append({"lhat0": lhat0, "final_lhat_xz": float(sim.x["lhat_x"][-1]),
                     "final_lhat_yz": float(sim.x["lhat_y"][-1]),
                     "event": None if sim.event is None else sim.event.describe()})
    return rows


HEADING_ERROR = 0.05
"""The torque error of the heading study: wheel 1 pushes this fraction more than commanded."""


def heading_study(params: Params, initial: Initial, controller: str,
                  duration: float) -> list[dict]:
    """The paper's controller with one wheel's torque off by 5 %, with and without the heading loop.

    The plant is the coupled 3-D rod with its heading and saturated wheels; wheel 1 pushes
    :data:`HEADING_ERROR` more than commanded. Without the heading loop (the paper's
    controller) the error turns the platform, and every commanded force with it.

    Parameters
    ----------
    params : Params
        The robot.
    initial : Initial
        The initial state.
    controller : str
        One of :data:`omip.model.controllers.CONTROLLERS`.
    duration : float
        Simulated time [s].

    Returns
    -------
    list of dict
        One row per case: ``case``, ``yaw_hold``, ``event`` (None, or when and why the run
        stopped), ``t_end``, ``max_heading`` [rad], ``final_heading`` [rad],
        ``max_angle`` [rad].
    """
    gains = (1.0 + HEADING_ERROR, *(1.0,) * (len(wheel_names()) - 1))
    rows = []
    for case, hold in (("paper's controller (heading free)", False),
                       ("with the heading loop", True)):
        run = simulate(params, initial, plant="coupled", controller=controller,
                       duration=duration, saturate=True, yaw_hold=hold, wheel_gain=gains)
        rows.append({"case": case, "yaw_hold": hold,
                     "event": None if run.event is None else run.event.describe(),
                     "t_end": float(run.t[-1]),
                     "max_heading": float(np.max(np.abs(run.x["psi"]))),
                     "final_heading": float(run.x["psi"][-1]),
                     "max_angle": float(max(np.max(np.abs(run.x["alpha"])),
                                            np.max(np.abs(run.x["beta"]))))})
    return rows


def motor_study(params: Params, initial: Initial, controller: str,
                duration: float, hardware: Hardware | None = None) -> list[dict]:
    """The paper's loop with the robot's DC motors: when they run out of voltage, what follows.

    Parameters
    ----------
    params : Params
        The robot (its motor constants, most of them assumed for the paper's robot).
    initial : Initial
        The initial state.
    controller : str
        One of :data:`omip.model.controllers.CONTROLLERS`.
    duration : float
        Simulated time [s].
    hardware : Hardware, optional
        The virtual experiment's hardware (default :class:`Hardware`; its motors on).

    Returns
    -------
    list of dict
        One row per case (the paper's simulation on the coupled plant, the virtual
        experiment): ``case``, ``first_saturation`` [s] (None: never), ``saturated_fraction``
        (of the run's samples), ``speed_at_saturation`` [m/s], ``event``, ``t_end``.
    """
    no_load = params.V_s * params.r_w / (params.K_t * params.N_g)
    runs = (("the paper's loop, coupled plant", simulate(
                params, initial, plant="coupled", controller=controller, duration=duration,
                saturate=True, motors=True)),
            ("virtual experiment", run_experiment(
                params, initial, hardware=replace(hardware or Hardware(), motors=True),
                controller=controller, duration=duration)))
    rows = []
    for case, run in runs:
        sat = np.asarray(run.s["motor_saturated"]) > 0
        first = int(np.argmax(sat)) if sat.any() else None
        speed = np.hypot(run.x["xdot"], run.x["ydot"])
        rows.append({"case": case, "first_saturation": None if first is None
                     else float(run.t[first]),
                     "saturated_fraction": float(np.mean(sat)),
                     "speed_at_saturation": None if first is None else float(speed[first]),
                     "no_load_rim_speed": float(no_load),
                     "event": None if run.event is None else run.event.describe(),
                     "t_end": float(run.t[-1])})
    return rows


def reproduce(out: Path | None = None, params: Params | None = None,
              initial: Initial | None = None, *, plant: str = "decoupled",
              controller: str = "adaptive", duration: float = 20.0,
              experiment: bool = True, progress: Progress = quiet,
              animate: bool = False, hardware: Hardware | None = None) -> dict:
    """Run the paper's scenario; write figures, ``metrics.json`` and ``report.md`` to ``out``.

    ``out`` also gets ``simulation.npz``, the run for ``omip animate``.

    Parameters
    ----------
    out : pathlib.Path, optional
        The directory; with None nothing is written.
    params : Params, optional
        The robot (default Table 1).
    initial : Initial, optional
        The initial state (default Table 2 and the documented l^(0)).
    plant : str, optional
        ``"decoupled"`` or ``"coupled"``.
    controller : str, optional
        One of :data:`omip.model.controllers.ALL_CONTROLLERS` (the NMPC runs sampled: on its
        own model with the true state, and in the virtual experiment).
    duration : float, optional
        Simulated time [s].
    experiment : bool, optional
        Also run the virtual experiment.
    progress : callable, optional
        ``progress(stage, fraction)`` is told how far each stage is (for long runs).
    animate : bool, optional
        Also write ``animation.gif`` (and ``.mp4`` with ffmpeg) and ``filmstrip.png``.
    hardware : Hardware, optional
        The virtual experiment's hardware (default: the robot file's, :class:`Hardware`);
        its ablation and motor study start from it.

    Returns
    -------
    dict
        The metrics (the content of ``metrics.json``), claim by claim.

    Raises
    ------
    ParameterError
        For a ``hardware`` without the virtual experiment (``experiment=False``): nothing
        would use it.
    """
    params = params or Params.paper()
    initial = initial or Initial.paper()
    if controller not in ALL_CONTROLLERS:
        raise ParameterError(f"controller = {controller!r} is not one of "
                             + ", ".join(ALL_CONTROLLERS))
    nmpc = controller == NMPC
    if hardware is not None and not experiment:
        raise ParameterError("hardware is given without the virtual experiment, which alone "
                             "uses it: drop --no-experiment or the hardware")
    base = hardware or Hardware()
    if experiment:
        progress("virtual experiment", 0.0)
    if nmpc:  # sampled: on its own model with the true state, then on the virtual robot
        progress("simulation", 0.0)
        sim = sampled.run(NMPC, params, initial, hardware=Hardware.ideal(params.force_max),
                          plant=plant, sensing="true", saturate=False, duration=duration)
        exp = (sampled.run(NMPC, base.plant(params), initial, controller_params=params,
                           hardware=base, duration=duration) if experiment else None)
    else:
        sim = simulate(params, initial, plant=plant, controller=controller, duration=duration,
                       progress=lambda t: progress("simulation", t / duration))
        exp = (run_experiment(params, initial, hardware=base, controller=controller,
                              duration=duration) if experiment else None)
    adaptive = estimates_l(controller)
    sweep = _sweep(params, initial, plant, duration, progress) if adaptive else []
    findings = evaluate(sim, exp, sweep)
    progress("heading study", 0.0)
    robot = artifacts.robot()
    studies = experiment and not nmpc
    metrics = {
        "robot": {"name": robot["name"], "wheels": robot["wheels"],
                  "generated": str(artifacts.generated_dir()), "line": artifacts.robot_line()},
        "heading": [] if nmpc else heading_study(params, initial, controller, duration),
        "motors": (motor_study(params, initial, controller, duration, base) if studies
                   else []),
        "nmpc": None if not nmpc else {
            "simulation": sampled.nmpc_summary(sim),
            "experiment": None if exp is None else sampled.nmpc_summary(exp)},
        "config": {"plant": plant, "controller": controller, "duration": duration,
                   "integrator": _integrator(sim.meta), "params": params.as_dict(),
                   "initial": asdict(initial),
                   "lhat0_source": _lhat0_source(initial)},
        "simulation": run_metrics(sim),
        "claims": [f.as_dict() for f in findings],
        "lhat0_sweep": sweep,
        "experiment": None if exp is None else {
            "hardware": exp.meta["hardware"], "metrics": run_metrics(exp),
            "ablation": [] if nmpc else _ablation(exp, params, initial, controller,
                                                  duration, base)},
    }
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        figures = write_figures(out, sim, exp, sweep)
        metrics["figures"] = [p.name for p in figures]
        if animate:
            progress("animation", 0.0)
        metrics["animation"] = animation.write(sim, out, animate)  # and simulation.npz
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n")
        (out / "report.md").write_text(_report_markdown(metrics, sim, exp))
    return metrics


def _integrator(meta: dict) -> str:
    if "nmpc" in meta:
        hw = meta["hardware"]
        return (f"sampled at {1 / hw['sample_time']:g} Hz ({hw['substeps']} RK4 substeps), "
                "NMPC by real-time iteration on the true state")
    if meta["method"] == "rk4":
        return f"fixed-step RK4, h = {meta['dt']:g} s"
    return (f"adaptive Dormand-Prince 5(4), rtol {meta['rtol']:g}, atol {meta['atol']:g}, "
            f"step <= {meta['h_max']:g} s")


def _lhat0_source(initial: Initial) -> str:
    default = artifacts.scenario()["choices"]["lhat0"]["value"]
    if initial.lhat0 == default:
        return "this project's default; the paper does not give l^(0)"
    return "set by the user; the paper does not give l^(0)"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _num(v: float | None, fmt: str = ".4g") -> str:
    return "-" if v is None else format(v, fmt)


def _report_markdown(metrics: dict, sim: Simulation, exp: Simulation | None) -> str:
    """The claim-by-claim report."""
    cfg, m = metrics["config"], metrics["simulation"]
    lines = [
        "# Reproduction of Viet et al. 2012, Section 5 (Figs. 11-16)", "", metrics["robot"]["line"],
        "",
        (f"Plant `{cfg['plant']}`, controller `{cfg['controller']}`, {cfg['duration']:g} s, "
        f"{cfg['integrator']}, {nominal_label()} parameters, Table 2 initial values "
        f"(alpha0 = {cfg['initial']['alpha0']:g} rad, beta0 = {cfg['initial']['beta0']:g} rad)."),
        f"**l^(0) = {cfg['initial']['lhat0']:g} m** ({cfg['lhat0_source']}).", "",
    ]
    if sim.event is not None:
        lines += [f"**The run stopped early**: {sim.event.describe()}.", ""]
    lines += ["## Claims", "", "| claim | figure | criterion | measured | verdict |",
              "|---|---|---|---|---|"]
    for c in metrics["claims"]:
        cells = (c["claim"], c["figure"], c["criterion"], c["measured"], f"**{c['verdict']}**")
        lines.append("| " + " | ".join(_cell(x) for x in cells) + " |")
    lines += ["", ("Experiment claims are compared with the virtual experiment (a model of the "
              "hardware, not the robot): *consistent* means the model's numbers fall inside "
              "the paper's reported bounds; *inconclusive* means they do, but the run is "
              "saturated or running away, which is no evidence of consistency."), ""]
    lines += _sweep_section(metrics["lhat0_sweep"])
    lines += ["## Measured", "", "| quantity | x-z | y-z |", "|---|---|---|"]
    for key, label in (("settling_time_angle", "settling time |angle| < 1e-3 rad [s]"),
                       ("settling_time_e_b", "settling time |e_b| < 1e-3 rad/s [s]"),
                       ("overshoot", "overshoot past zero [rad]"),
                       ("peak_force", "peak platform force [N]"),
                       ("final_position", "platform position at the end [m]"),
                       ("final_velocity", "platform velocity at the end [m/s]"),
                       ("final_lhat", "final l^ [m]")):
        lines.append(f"| {_cell(label)} | {_num(m['planes']['xz'][key])} | "
                     f"{_num(m['planes']['yz'][key])} |")
    moving = (f"the platform is still moving at {m['final_speed']:.3g} m/s at the end"
              if m["final_speed"] > 1e-3 else "the platform comes to rest")
    lines += ["", (f"Peak wheel force {m['peak_wheel_force']:.4g} N; control energy "
              f"(sum of F_i^2 dt) {m['control_energy']:.4g} N^2 s; {moving} (see "
              "`platform_path.png`)."), ""]
    if exp is not None:
        lines += _experiment_section(metrics["experiment"], exp)
    if metrics["nmpc"] is not None:
        lines += ["## NMPC", "", ("On its own model (true state, wheels not clipped, so a "
                  "broken bound would show):"), "", *nmpc_lines(metrics["nmpc"]["simulation"])]
        if metrics["nmpc"]["experiment"] is not None:
            lines += ["On the virtual robot:", "", *nmpc_lines(metrics["nmpc"]["experiment"])]
        lines += [("The heading and motor studies and the experiment's ablation are run for "
                   "the paper's laws only."), ""]
    lines += _heading_section(metrics["heading"])
    lines += _motor_section(metrics["motors"])
    lines += ["## Figures", ""] + [f"- `{name}`" for name in metrics.get("figures", [])]
    return "\n".join(lines) + "\n"


def _heading_section(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    out = ["## Heading (not in the paper)", "",
           (f"The paper leaves the heading free. Coupled plant with its heading, saturated "
            f"wheels, wheel 1 pushing {HEADING_ERROR:.0%} more than commanded:"), "",
           "| case | outcome | max heading [rad] | final heading [rad] | max angle [rad] |",
           "|---|---|---|---|---|"]
    for r in rows:
        outcome = r["event"] or f"balanced to t = {r['t_end']:g} s"
        out.append(f"| {r['case']} | {_cell(outcome)} | {r['max_heading']:.4g} | "
                   f"{r['final_heading']:.4g} | {r['max_angle']:.4g} |")
    return [*out, ""]


def _motor_section(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    out = ["## DC motors (not in the paper)", "",
           (f"The wheels driven through the robot's DC motors (constants from the robot file, "
            f"most assumed for the paper's robot): the back-EMF uses up the supply at a rim "
            f"speed of {rows[0]['no_load_rim_speed']:.3g} m/s with no load."), "",
           ("| case | first motor out of voltage [s] | platform speed then [m/s] | "
           "samples out of voltage | outcome |"), "|---|---|---|---|---|"]
    for r in rows:
        outcome = r["event"] or f"balanced to t = {r['t_end']:g} s"
        out.append(f"| {r['case']} | {_num(r['first_saturation'], '.3g')} | "
                   f"{_num(r['speed_at_saturation'], '.3g')} | {r['saturated_fraction']:.0%} | "
                   f"{_cell(outcome)} |")
    return [*out, ""]


def _sweep_section(sweep: list[dict]) -> list[str]:
    if not sweep:
        return []
    out = ["## Dependence on l^(0)", "",
           ("The paper does not give l^(0); the final estimates depend on it (the adaptive "
           "law only needs the angle errors to vanish, not l^ -> l)."), "",
           "| l^(0) [m] | final l^ x-z [m] | final l^ y-z [m] | note |", "|---|---|---|---|"]
    for r in sweep:
        out.append(f"| {r['lhat0']:g} | {r['final_lhat_xz']:.4f} | {r['final_lhat_yz']:.4f} "
                   f"| {r['event'] or ''} |")
    return [*out, ""]


ABLATION = (("assumed hardware", {}), ("no platform friction", {"platform_friction": 0.0}),
            ("no sensor noise", {"noise_v": 0.0}),
            ("neither", {"platform_friction": 0.0, "noise_v": 0.0}),
            ("ideal force sources (no motors)", {"motors": False}))
"""The virtual experiment with one assumed effect removed at a time (same seed)."""


def _ablation(exp: Simulation, params: Params, initial: Initial, controller: str,
              duration: float, base: Hardware) -> list:
    rows = []
    for label, change in ABLATION:
        run = exp if not change else run_experiment(
            params, initial, hardware=replace(base, **change), controller=controller,
            duration=duration)
        f = run.final()
        late = run.t >= min(5.0, run.t[-1])
        rows.append({"case": label, "final_lhat_xz": f["lhat_x"], "final_lhat_yz": f["lhat_y"],
                     "max_angle_late": float(max(np.max(np.abs(run.x["alpha"][late])),
                                                 np.max(np.abs(run.x["beta"][late])))),
                     "final_speed": float(np.hypot(f["xdot"], f["ydot"])),
                     "event": None if run.event is None else run.event.describe()})
    return rows


def _experiment_section(data: dict, exp: Simulation) -> list[str]:
    hw, m = data["hardware"], data["metrics"]
    out = ["## Virtual experiment", "",
           "Assumed hardware (not from the paper): " + ", ".join(
               f"{k} = {v:g}" for k, v in hw.items()) + f"; uniform rod I = {exp.params.I:.4g} "
           "kg m^2; coupled 3-D plant; wheel forces saturated.", ""]
    if exp.event is not None:
        out += [f"The virtual experiment stopped early: {exp.event.describe()}.", ""]
    xz, yz = m["planes"]["xz"], m["planes"]["yz"]
    out += [(f"Final l^: {xz['final_lhat']:.3f} m (x-z), {yz['final_lhat']:.3f} m (y-z); "
            f"platform speed at the end {m['final_speed']:.3g} m/s; peak wheel force "
            f"{m['peak_wheel_force']:.3g} N."), "",
            ("What drives it (one assumed effect removed at a time, same noise seed; the "
            "paper's update law has no projection or leakage, so a steady tracking error, "
            "e.g. the tilt that platform friction needs, is integrated into l^):"), "",
            ("| case | final l^ x-z [m] | final l^ y-z [m] | max angle after 5 s [rad] | "
            "final speed [m/s] |"), "|---|---|---|---|---|"]
    if not data["ablation"]:
        return out[:-4]  # the ablation is not run
    for r in data["ablation"]:
        out.append(f"| {r['case']} | {r['final_lhat_xz']:.3f} | {r['final_lhat_yz']:.3f} | "
                   f"{r['max_angle_late']:.4f} | {r['final_speed']:.3g} |")
    return [*out, ""]

