"""Robustness of the controllers: Monte Carlo, region of attraction, disk margins.

Monte Carlo: the sampled "robot" of :mod:`omip.run.experiment` on the robot's model plant
(decoupled, Table 2 start, 10 s, at the robot's control period), each run with the plant's
``l, M, m`` drawn uniformly within +-50 % of the robot's while the controller keeps the
nominal model, potentiometer noise (0-2 steps of the robot's ADC), an angle bias (+-0.01
rad), a one-sample command delay in half of the runs, wheel forces saturated at the robot's
``force_max`` and driven through its DC motors (the force a motor can give falls with the
wheel's speed: its supply voltage against the back-EMF). Each run's noise
comes from its own random stream (seeded by the study's seed and the run's index), so
results do not depend on batching or threads. Runs
are evaluated in compiled batches (:mod:`omip.run.batch`) on every core. Every run is
classified:

- ``fall``: |alpha| or |beta| reached ``angle_limit``;
- ``guard trip``: the controller's command was not finite (the C library's guard);
- ``divergence``: a non-finite state, or the run ended unsettled (|angle| > 0.05 rad or
  |l^| > 100 m at the end);
- ``qp failure``: the NMPC's QP was not solved (its hard bounds may have no solution, or
  the solver stopped short).

The NMPC (:mod:`omip.model.nmpc`) runs the same robot sample by sample through
:func:`omip.run.sampled.nmpc_loop`, on the first runs of the same draws (fewer: each sample
solves a QP); the region of attraction and the disk margins are not computed for it (the
first would take hours of QPs, the second is defined for a linear loop).

Region of attraction: the same robot without noise, bias and delay, nominal plant, over a
grid of (alpha0, alpha0') with beta0 = 0: angles within 11/12 of the envelope
``angle_limit``, rates within that angle times the rod's own rate ``sqrt(g / l)``. Disk
margins: python-control's ``disk_margins`` of the loop broken at the wheel-force input,
linearized about upright.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import control
import numpy as np
from matplotlib.figure import Figure

from omip.core import artifacts
from omip.core.params import Initial, ParameterError, Params, nominal_label
from omip.model.controllers import CONTROLLERS, NMPC
from omip.model.designs import gains_for
from omip.model.iosys import controller_iosys, plant_iosys
from omip.model.layout import param_vector
from omip.model.nmpc import NmpcOptions
from omip.run import batch, sampled
from omip.run.experiment import Hardware, sample_state, travel
from omip.run.montecarlo import (
    BATCH,
    CLASSES,
    DURATION,
    NMPC_BATCH,
    NMPC_RUNS,
    classes,
    draw_scenarios,
    evaluate,
    failure_interval,
    hardware_vector,
    inputs,
    monte_carlo_chunk,
    nmpc_chunk,
    progress_bar,
    sample_time,
)

__all__ = ["ClusterError", "Study", "disk_margins", "monte_carlo", "region_of_attraction",
           "roa_extent", "study"]

class ClusterError(RuntimeError):
    """A batch that failed on a Dask cluster (one line: which, and why)."""


def _on_cluster(client, controller: str, runs: int, seed: int, progress: str | None,
                count: int | None = None,
                kernel: str = "casadi") -> tuple[np.ndarray, np.ndarray]:
    end = runs if count is None else count
    size = NMPC_BATCH if controller == NMPC else BATCH  # an NMPC run: a thousand QPs
    spans = [(a, min(a + size, end)) for a in range(0, end, size)]
    tree = artifacts.tree()
    futures = [client.submit(monte_carlo_chunk, controller, runs, seed, a, b, tree, kernel,
                             pure=False, retries=3) for a, b in spans]
    if progress:
        print(f"{progress:<26} on {client.scheduler.address}", file=sys.stderr, flush=True)
    try:  # through this client: distributed.wait would look for a default one
        parts = client.gather(futures)
    except Exception as err:  # whatever failed there, one line here
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ClusterError(f"Monte Carlo {controller} failed on the cluster: {reason}") from None
    return (np.concatenate([p[0] for p in parts], axis=1),
            np.concatenate([p[1] for p in parts], axis=1))


def monte_carlo(controller: str, runs: int = 3000, seed: int = 1,
                progress: bool = False, client=None, first: int | None = None,
                kernel: str | None = None) -> dict:
    """Failure statistics of ``controller`` over ``runs`` random scenarios.

    Parameters
    ----------
    controller : str
        One of :data:`omip.model.controllers.CONTROLLERS`.
    runs : int, optional
        The number of runs.
    seed : int, optional
        The study's seed.
    progress : bool, optional
        Show a progress bar on stderr.
    client : distributed.Client, optional
        Run the batches as tasks on this Dask cluster (the same numbers as locally).
    first : int, optional
        Evaluate only the study's first runs (its draws stay those of ``runs``), in
        [1, runs]; the NMPC's way to a shorter study paired with the others'.
    kernel : str, optional
        The batch kernel (:data:`omip.run.batch.KERNELS`; the NMPC ignores it); None: the
        fastest on this CPU (:func:`omip.run.batch.fastest_kernel`).

    Returns
    -------
    dict
        Failure rate with its 95 % interval, failures by cause (the first 20 in detail, every
        failed run's index in ``failed_runs``), peak forces.
    """
    kernel = batch.kernel_or_fastest(kernel)
    draws = draw_scenarios(runs, seed)
    factors, delay = draws.factors, draws.delay
    study_runs, runs = runs, runs if first is None else first
    if not 1 <= runs <= study_runs:
        raise ParameterError(f"first = {first!r} is not in [1, runs = {study_runs}]")
    label = f"Monte Carlo {controller}" if progress else None
    if client is not None:
        finals, info = _on_cluster(client, controller, study_runs, seed, label, runs, kernel)
    elif controller == NMPC:
        finals, info = nmpc_chunk(study_runs, seed, 0, runs, progress_bar(label, runs))
        if label:
            print(file=sys.stderr)
    else:
        w0, P, H, sensed = inputs(controller, study_runs, seed, 0, runs)
        finals, info = evaluate(controller, w0, P, H, sensed, label, kernel)
    found = [CLASSES[c] for c in classes(finals, info[0])]
    counts = {c: found.count(c) for c in CLASSES}
    failures = runs - counts["ok"]
    low, high = failure_interval(failures, runs)
    i = {n: j for j, n in enumerate(artifacts.state_order("closed_loop"))}
    worst = [{"run": k, "class": found[k], "t": float(info[1, k]),
              "final_alpha": float(finals[i["alpha"], k]),
              "final_beta": float(finals[i["beta"], k]),
              "l_factor": float(factors[k, 0]), "M_factor": float(factors[k, 1]),
              "m_factor": float(factors[k, 2]), "delay": int(delay[k])}
             for k in range(runs) if found[k] != "ok"][:20]
    how = ({"kernel": None, "engine": sampled.engine(NmpcOptions())} if controller == NMPC
           else {"kernel": kernel})  # the NMPC has no batch kernel
    return {"controller": controller, "runs": runs, **how, "counts": counts,
            "failure_rate": failures / runs, "interval95": [low, high],
            "failures": worst, "failed_runs": [k for k in range(runs) if found[k] != "ok"],
            "median_peak_force": float(np.median(info[2]))}


def roa_extent(params: Params) -> tuple[float, float]:
    """The region of attraction's grid: ``|alpha0| <= angle``, ``|alpha0'| <= rate``.

    Parameters
    ----------
    params : Params
        The robot.

    Returns
    -------
    tuple of float
        ``angle = 11/12 angle_limit`` [rad] and ``rate = angle sqrt(g / l)`` [rad/s].
    """
    angle = params.angle_limit * 11 / 12
    return angle, angle * math.sqrt(params.g / params.l)


def region_of_attraction(controller: str, n: int = 25, kernel: str | None = None) -> dict:
    """Recovered or not, over a grid of (alpha0 [rad], alpha0' [rad/s]).

    Parameters
    ----------
    controller : str
        One of :data:`omip.model.controllers.CONTROLLERS`.
    n : int, optional
        Grid points per axis.
    kernel : str, optional
        One of :data:`omip.run.batch.KERNELS`; None: the fastest on this CPU.

    Returns
    -------
    dict
        The grid and a recovered flag per point.
    """
    kernel = batch.kernel_or_fastest(kernel)
    nominal = Params.paper()
    angle, rate = roa_extent(nominal)
    alphas, rates = np.linspace(-angle, angle, n), np.linspace(-rate, rate, n)
    runs = n * n
    w0 = np.empty((len(sample_state(Initial.paper())), runs))
    for k, (a, r) in enumerate((a, r) for a in alphas for r in rates):
        w0[:, k] = sample_state(Initial.paper(alpha0=a, alphadot0=r, beta0=0.0,
                                            lhat0=nominal.l))
    P = np.repeat(np.array(param_vector(nominal, saturate=True, controller=controller,
                                        lqr=gains_for(controller, nominal)))[:, None],
                  runs, axis=1)
    H = np.repeat(np.array(hardware_vector(0.0, 0))[:, None], runs, axis=1)
    quiet = np.zeros((2, runs * round(DURATION / sample_time())))
    finals, info = evaluate(controller, w0, P, H, quiet, None, kernel)
    ok = classes(finals, info[0]) == CLASSES.index("ok")
    return {"alpha0": alphas.tolist(), "alphadot0": rates.tolist(),
            "recovered": ok.reshape(n, n).tolist(), "fraction": float(ok.mean())}


def disk_margins(controller: str) -> dict:
    """Disk margins at the wheel-force input, loop at a time (balanced, skew 0).

    Parameters
    ----------
    controller : str
        One of :data:`omip.model.controllers.CONTROLLERS`.

    Returns
    -------
    dict
        Disk margin and the gain and phase margins it guarantees, per input.
    """
    x0 = np.zeros(8)
    P = control.linearize(plant_iosys(), x0, np.zeros(2))
    names = artifacts.state_order("controller")
    lhat = Params.paper().l  # the adaptive laws about l^ = l (the force scales with l^)
    xc0 = np.array([lhat if n.startswith("lhat") else 0.0 for n in names])
    C = control.linearize(controller_iosys(controller=controller), xc0, x0)
    L = -C * P  # loop at the plant input, negative-feedback convention
    omega = np.logspace(-2, 3, 2000)
    out = {}
    for k, axis in enumerate(("F_x", "F_y")):
        dm, dgm, dpm = control.disk_margins(L[k, k], omega)
        # python-control gives the disk-based gain margin in dB already (mag2db)
        out[axis] = {"disk_margin": float(dm), "gain_margin_db": float(dgm),
                     "phase_margin_deg": float(dpm)}
    return out  # MIMO disk margins need slycot, which is not a dependency


@dataclass
class Study:
    """Monte Carlo, region of attraction and margins of every controller.

    Attributes
    ----------
    mc : dict
        Controller to :func:`monte_carlo`'s result.
    roa : dict
        Controller to :func:`region_of_attraction`'s result.
    margins : dict
        Controller to :func:`disk_margins`'s result.
    """

    mc: dict[str, dict] = field(default_factory=dict)
    roa: dict[str, dict] = field(default_factory=dict)
    margins: dict[str, dict] = field(default_factory=dict)

    def summary(self) -> dict:
        """JSON-ready results.

        Returns
        -------
        dict
            The three studies and their setup.
        """
        return {"monte_carlo": self.mc, "region_of_attraction": self.roa,
                "disk_margins": self.margins,
                "setup": {"sample_time": sample_time(), "duration": DURATION,
                          "force_max": Params.paper().force_max,
                          "mismatch": f"l, M, m uniform in [0.5, 1.5] x {nominal_label()}",
                          "noise": (f"0-2 LSB ({Hardware().adc_bits}-bit ADC over "
                                    f"{math.degrees(travel()):g} deg)"),
                          "bias": "+-0.01 rad", "delay": "one sample in half the runs"}}

    def markdown(self) -> list[str]:
        """The report's section on robustness.

        Returns
        -------
        list of str
            Markdown lines.
        """
        nominal, label = Params.paper(), nominal_label()
        angle, rate = roa_extent(nominal)
        lines = ["## Robustness (Monte Carlo)", "",
                 (f"Sampled control at {1 / sample_time():g} Hz, {DURATION:g} s, DC motors (the "
                  "robot's constants; the force falls with the wheel's speed), wheel forces "
                  f"saturated at {nominal.force_max:g} N; plant l, M, m each uniform within "
                  f"+-50 % of {label} (the controller keeps {label}), potentiometer noise 0-2 "
                  "LSB, bias +-0.01 rad, a one-sample delay in half the runs."), "",
                 ("| controller | runs | failure rate | 95 % interval | fall | guard trip | "
                 "divergence | QP failure |"), "|---|---|---|---|---|---|---|---|"]
        for c, r in self.mc.items():
            lo, hi = r["interval95"]
            k = r["counts"]
            lines.append(f"| {c} | {r['runs']} | {r['failure_rate']:.2%} | "
                         f"[{lo:.2%}, {hi:.2%}] | {k['fall']} | {k['guard trip']} | "
                         f"{k['divergence']} | {k['qp failure']} |")
        if NMPC in self.mc:
            n = self.mc[NMPC]["runs"]
            paired = ", ".join(f"{c} {sum(k < n for k in r['failed_runs'])}"
                               for c, r in self.mc.items() if c != NMPC)
            engine = self.mc[NMPC].get("engine", "python")
            share = ("all" if n == max(r["runs"] for r in self.mc.values())
                     else f"the first {n}")
            lines += ["", (f"The NMPC ran {share} of the same draws (a QP per sample, "
                           f"{'compiled' if engine == 'compiled' else 'solved in Python'}); "
                           f"on those {n} runs the others failed: {paired}. "
                           "Its region of attraction and disk margins are not computed.")]
        lines += ["", "## Region of attraction", "",
                  ("Nominal robot, no noise or delay, saturated wheels; share of the grid "
                   f"alpha0 in [-{angle:.3g}, {angle:.3g}] rad x alpha0' in [-{rate:.3g}, "
                   f"{rate:.3g}] rad/s that recovers (see `roa.png`):"), ""]
        lines += [f"- {c}: {r['fraction']:.1%}" for c, r in self.roa.items()]
        lines += ["", "## Disk margins at the wheel-force input", "",
                  "| controller | axis | disk margin | gain margin [dB] | phase margin [deg] |",
                  "|---|---|---|---|---|"]
        for c, r in self.margins.items():
            for axis, m in r.items():
                lines.append(f"| {c} | {axis} | {m['disk_margin']:.3f} | "
                             f"{m['gain_margin_db']:.2f} | {m['phase_margin_deg']:.1f} |")
        return [*lines, ""]

    def figures(self, out: Path) -> list[str]:
        """The region-of-attraction figure.

        Parameters
        ----------
        out : pathlib.Path
            The directory.

        Returns
        -------
        list of str
            The file names written.
        """
        if not self.roa:
            return []
        fig = Figure(figsize=(3.0 * len(self.roa), 3.2))
        for k, (c, r) in enumerate(self.roa.items()):
            ax = fig.add_subplot(1, len(self.roa), k + 1)
            grid = np.array(r["recovered"], dtype=float).T
            ax.imshow(grid, origin="lower", aspect="auto", cmap="Greens", vmin=0, vmax=1,
                      extent=(r["alpha0"][0], r["alpha0"][-1], r["alphadot0"][0],
                              r["alphadot0"][-1]))
            ax.set_title(c, fontsize=8)
            ax.set_xlabel("alpha0 [rad]", fontsize=8)
            if k == 0:
                ax.set_ylabel("alpha0' [rad/s]", fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "roa.png", dpi=110)
        return ["roa.png"]


def study(runs: int = 3000, seed: int = 1, progress: bool = True,
          controllers: tuple[str, ...] = CONTROLLERS, client=None,
          nmpc_runs: int | None = NMPC_RUNS, kernel: str | None = None) -> Study:
    """Monte Carlo, region of attraction and disk margins of ``controllers``.

    Parameters
    ----------
    runs : int, optional
        Monte Carlo runs per controller.
    seed : int, optional
        The seed.
    progress : bool, optional
        Show progress on stderr.
    controllers : tuple of str, optional
        Which controllers.
    client : distributed.Client, optional
        Run the Monte Carlo batches on this Dask cluster.
    nmpc_runs : int, optional
        The NMPC's runs (at most ``runs``): the first of the same draws; None: all of them.
    kernel : str, optional
        The batch kernel of the Monte Carlo and the region of attraction
        (:data:`omip.run.batch.KERNELS`); None: the fastest on this CPU.

    Returns
    -------
    Study
        The results.
    """
    result = Study()
    for c in controllers:
        if c == NMPC:
            first = runs if nmpc_runs is None else min(runs, nmpc_runs)
            result.mc[c] = monte_carlo(c, runs, seed, progress, client=client, first=first)
            continue
        result.mc[c] = monte_carlo(c, runs, seed, progress, client=client, kernel=kernel)
        result.roa[c] = region_of_attraction(c, kernel=kernel)
        result.margins[c] = disk_margins(c)
    return result
