"""``omip compare``: the controllers side by side on the same scenarios.

Nominal runs (continuous control, the paper's plant) of every controller of
:data:`omip.model.controllers.CONTROLLERS` on a few scenarios, with the metrics of
:func:`omip.run.metrics.run_metrics`, and the NMPC sampled at 100 Hz on the same plant with the
true state (:mod:`omip.run.sampled`); then the robustness study of :mod:`omip.studies.robustness`
(Monte Carlo, region of attraction, disk margins). Writes figures, ``metrics.json`` and
``report.md``.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from matplotlib.figure import Figure

from omip.core import artifacts
from omip.core.params import Initial, Params, check_range, nominal_label
from omip.model.controllers import CONTROLLERS, NMPC, estimates_l
from omip.model.designs import LqrWeights, OuterLoop
from omip.run import montecarlo, sampled
from omip.run.experiment import Hardware
from omip.run.metrics import run_metrics
from omip.run.simulation import Simulation, simulate
from omip.show.figures import plot_finite
from omip.show.report import nmpc_lines
from omip.studies import robustness

__all__ = ["SCENARIOS", "WRONG_L", "compare", "scenarios"]

SCENARIOS = ("table2", "large", "wrong_l")
"""The nominal scenarios (:func:`scenarios`)."""

WRONG_L = 1.5
"""The wrong-l scenario's model: ``l`` this many times the true one."""


def scenarios(params: Params) -> dict[str, tuple[str, dict, dict]]:
    """The nominal scenarios for the robot ``params``, as ratios of its own values.

    Parameters
    ----------
    params : Params
        The robot (its ``l`` and ``angle_limit`` set the scenarios).

    Returns
    -------
    dict
        Name (:data:`SCENARIOS`) to ``(description, Initial overrides, controller-model
        overrides)``: Table 2's start; a large start at half and a third of the envelope;
        the controller's model with ``l`` :data:`WRONG_L` times the true one (and the adaptive
        laws starting there).
    """
    ini = Initial.paper()
    big = {"alpha0": params.angle_limit / 2, "beta0": -params.angle_limit / 3}
    wrong = WRONG_L * params.l
    return {
        "table2": (f"Table 2: alpha0 = {ini.alpha0:g}, beta0 = {ini.beta0:g} rad", {}, {}),
        "large": ((f"large start: alpha0 = {big['alpha0']:.3g}, beta0 = {big['beta0']:.3g} "
                   "rad (half and a third of the envelope)"), big, {}),
        "wrong_l": ((f"wrong l: the controller's model has l = {wrong:.3g} m (true "
                     f"{params.l:.3g} m); adaptive laws start from l^(0) = {wrong:.3g} m"),
                    {"lhat0": wrong}, {"l": wrong}),
    }

COLUMNS = (
    ("settling_time", "settling [s]", ".3g"),
    ("overshoot", "overshoot [rad]", ".3g"),
    ("peak_wheel_force", "peak wheel force [N]", ".3g"),
    ("control_energy", "energy [N^2 s]", ".3g"),
    ("platform_displacement", "platform displacement [m]", ".3g"),
    ("final_speed", "final speed [m/s]", ".3g"),
    ("final_lhat", "final l^ x / y [m]", ""),
)


def _row(controller: str, sim: Simulation) -> dict:
    m = run_metrics(sim)
    planes = m["planes"]
    return {
        "controller": controller,
        "settling_time": m["settling_time"],
        "overshoot": max(planes["xz"]["overshoot"], planes["yz"]["overshoot"]),
        "peak_wheel_force": m["peak_wheel_force"],
        "control_energy": m["control_energy"],
        "platform_displacement": m["platform_displacement"],
        "final_speed": m["final_speed"],
        "final_lhat": ([planes["xz"]["final_lhat"], planes["yz"]["final_lhat"]]
                       if estimates_l(controller) else None),
        "event": m["event"],
    }


def _cell(row: dict, key: str, fmt: str) -> str:
    v = row[key]
    if v is None:
        return "never" if key == "settling_time" else "-"
    if key == "final_lhat":
        return f"{v[0]:.3f} / {v[1]:.3f}"
    return format(v, fmt)


def _figure(out: Path, name: str, title: str, runs: dict[str, Simulation]) -> str:
    fig = Figure(figsize=(7.0, 5.2))
    ax1, ax2 = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    for controller, sim in runs.items():
        plot_finite(ax1, sim.t, sim.x["alpha"], label=controller, lw=1)
        plot_finite(ax2, sim.t, sim.x["x"], label=controller, lw=1)
    ax1.set_title(title, fontsize=10)
    ax1.set_ylabel("alpha [rad]")
    ax2.set_ylabel("platform x [m]")
    ax2.set_xlabel("t [s]")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    ax1.legend(fontsize=7)
    fig.tight_layout()
    path = out / f"compare_{name}.png"
    fig.savefig(path, dpi=110)
    return path.name


def nominal(duration: float = 20.0, nmpc: bool = True) -> dict[str, dict[str, Simulation]]:
    """Every controller on every scenario of :func:`scenarios`.

    Parameters
    ----------
    duration : float, optional
        Simulated time [s].
    nmpc : bool, optional
        Also the NMPC (sampled at the robot's rate, the true state, wheels not clipped).

    Returns
    -------
    dict
        Scenario name to controller name to :class:`omip.run.simulation.Simulation`.
    """
    params = Params.paper()
    runs = {}
    for name, (_, ini, model) in scenarios(params).items():
        initial = Initial.paper(**ini)
        cparams = params.with_(**model) if model else None
        runs[name] = {c: simulate(params, initial, controller=c, duration=duration,
                                  controller_params=cparams) for c in CONTROLLERS}
        if nmpc:
            runs[name][NMPC] = sampled.run(
                NMPC, params, initial, hardware=Hardware.ideal(),
                controller_params=cparams, duration=duration, plant="decoupled",
                sensing="true", saturate=False)
    return runs


def compare(out: Path | None = None, *, duration: float = 20.0, runs: int = 3000,
            seed: int = 1, progress: bool = True, client=None,
            nmpc_runs: int | None = montecarlo.NMPC_RUNS, kernel: str | None = None) -> dict:
    """Run the comparison; write figures, ``metrics.json`` and ``report.md`` to ``out``.

    Parameters
    ----------
    out : pathlib.Path, optional
        The directory; with None nothing is written.
    duration : float, optional
        Simulated time of the nominal scenarios [s].
    runs : int, optional
        Monte Carlo runs per controller.
    seed : int, optional
        The Monte Carlo seed.
    progress : bool, optional
        Show progress on stderr.
    client : distributed.Client, optional
        Run the Monte Carlo batches as tasks on this Dask cluster (the same numbers).
    nmpc_runs : int, optional
        The NMPC's Monte Carlo runs (the first of the same draws, at most ``runs``); None:
        all of them; 0 leaves the NMPC out of the comparison.
    kernel : str, optional
        The Monte Carlo's batch kernel (:data:`omip.run.batch.KERNELS`); None: the fastest on
        this CPU (:func:`omip.run.batch.fastest_kernel`).

    Returns
    -------
    dict
        The metrics (the content of ``metrics.json``).
    """
    nmpc_runs = runs if nmpc_runs is None else nmpc_runs
    nmpc_runs = int(check_range("nmpc_runs", nmpc_runs, 0, 100000, low_open=False,
                                high_open=False))
    with_nmpc = nmpc_runs > 0
    sims = nominal(duration, with_nmpc)
    table = {name: [_row(c, sim) for c, sim in by.items()] for name, by in sims.items()}
    controllers = (*CONTROLLERS, NMPC) if with_nmpc else CONTROLLERS
    study = robustness.study(runs=runs, seed=seed, progress=progress, client=client,
                             controllers=controllers, nmpc_runs=max(nmpc_runs, 1),
                             kernel=kernel)
    described = scenarios(Params.paper())
    metrics = {"duration": duration, "scenarios": {k: v[0] for k, v in described.items()},
               "nominal": table, "robustness": study.summary(),
               "nmpc": ({name: sampled.nmpc_summary(by[NMPC]) for name, by in sims.items()}
                        if with_nmpc else None),
               "lqr_weights": asdict(LqrWeights()),
               "outer_loop": asdict(OuterLoop()), "robot": artifacts.robot_line()}
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        figures = [_figure(out, name, described[name][0], by) for name, by in sims.items()]
        figures += study.figures(out)
        metrics["figures"] = figures
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n")
        (out / "report.md").write_text(_report(metrics, study))
    return metrics


def _report(metrics: dict, study: robustness.Study) -> str:
    title = "backstepping, adaptive, outer loop, LQR" + (", NMPC" if metrics["nmpc"] else "")
    lines = [f"# Controllers compared: {title}", "",
             metrics["robot"], "",
             (f"Nominal runs: the model plant (decoupled, {nominal_label()}), continuous control "
             f"(the NMPC: sampled at {1 / Hardware().sample_time:g} Hz, the true state, its QP "
             "solved each sample), "
             f"{metrics['duration']:g} s. Settling: |alpha|, |beta| < 1e-3 rad for good; "
             "overshoot: swing past zero; energy: sum of F_i^2 dt over the wheels."), "",
             "LQR weights (Bryson's rule): " + ", ".join(
                 f"{k} = {v:g}" for k, v in metrics["lqr_weights"].items())
             + ". Outer loop: " + ", ".join(f"{k} = {v:g}"
                                            for k, v in metrics["outer_loop"].items()) + ".",
             ""]
    for name, rows in metrics["nominal"].items():
        lines += [f"## {metrics['scenarios'][name]}", "",
                  "| controller | " + " | ".join(h for _, h, _ in COLUMNS) + " |",
                  "|---" * (len(COLUMNS) + 1) + "|"]
        for row in rows:
            cells = [_cell(row, k, f) for k, _, f in COLUMNS]
            lines.append(f"| {row['controller']} | " + " | ".join(cells) + " |")
            if row["event"]:
                lines.append(f"| | {row['event']['description']} |")
        lines.append("")
        if metrics["nmpc"]:
            lines += nmpc_lines(metrics["nmpc"][name])
    lines += study.markdown()
    lines += ["## Figures", ""] + [f"- `{f}`" for f in metrics.get("figures", [])]
    return "\n".join(lines) + "\n"
