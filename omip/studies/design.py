"""Experiment design: which run of the robot would make the chosen parameters identifiable.

Before recording a log, ask which experiment to record. Each candidate excitation
(:class:`Excitation`, a parametrised family: the rod let go from a tilt, a turn while
balancing, or a reference path of :mod:`omip.model.paths` at a size and a speed) is run on the
*assumed* robot (the robot file's values, no noise or bias, its motors and wheel-force limit,
LQR in the loop). What its sensors would log there gives the Fisher information a fit of that
log would have (:func:`omip.studies.identify.information`, the same profiled Gauss-Newton
information the fit reports), each sensor weighted by its noise: the angles by the
potentiometer's voltage noise and the ADC's step, the gyro and the encoders by the fit's floor
(:data:`omip.studies.identify.RATE_FLOOR`).

The design is the feasible candidate that maximises the criterion:

- ``"eigenvalue"`` (E-optimal): the smallest eigenvalue of the information, the parameters
  scaled by their sizes, so the direction the log fixes least is fixed as well as it can be;
- ``"determinant"`` (D-optimal): the log-determinant, the volume of the confidence region.

A candidate is feasible when its run stays within the robot's limits: it runs its whole
duration (no fall, no envelope exit), no wheel reaches the force limit, no motor runs out of
voltage, and the path's feed-forward is within the limits (:meth:`ReferencePath.check`).

The verdict, per parameter: the 95 % half-width the design predicts (a fraction of the
parameter's size; identifiable at most :data:`omip.studies.identify.IDENTIFIABLE_WITHIN`), and
whether any candidate makes it identifiable. One that none does cannot be made identifiable
from these sensors by the excitations tried; where the information is rank-deficient in every
candidate, the outputs do not depend on a combination of the parameters at all in any of them
(the weakest direction names it). The prediction is local: at the assumed values, as the
fit's own intervals are at its estimate.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from omip.core import artifacts
from omip.core.params import ParameterError, Params, check_range
from omip.model.paths import PATHS, ReferencePath
from omip.run import sampled
from omip.run.experiment import Hardware, Initial, travel
from omip.run.logs import Log, log_table, write_log
from omip.run.simulation import Simulation
from omip.studies.identify import (
    DEFAULT_ESTIMATE,
    ESTIMABLE,
    IDENTIFIABLE_WITHIN,
    RATE_FLOOR,
    STATE,
    IdentifyError,
    Information,
    check_estimate,
    information,
)

__all__ = ["CRITERIA", "SENSORS", "Candidate", "Design", "Excitation", "candidates", "design",
           "verdict_words", "write_design"]

CRITERIA = ("eigenvalue", "determinant")
"""The design criteria (the module docstring)."""

SENSORS = ("angles", "gyro", "encoders")
"""The sensors a robot may have; the angles are always there."""

KINDS = ("release", "turn", *PATHS)
"""The families of excitation: the rod let go from a tilt, a turn while balancing, a path."""


@dataclass(frozen=True)
class Excitation:
    """One candidate experiment.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    tilt : float
        ``release`` and ``turn``: the rod's tilt when let go [rad] (``alpha0 = tilt``,
        ``beta0 = tilt / 2``, so both planes move).
    heading : float
        ``turn``: the heading the robot turns to while it balances [rad].
    size, speed : float
        A path's size [m] and speed [m/s] (:class:`omip.model.paths.ReferencePath`).
    """

    kind: str
    tilt: float = 0.0
    heading: float = 0.0
    size: float = 0.0
    speed: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ParameterError(f"excitation {self.kind!r} is unknown; the kinds: "
                                 + ", ".join(KINDS))

    def describe(self) -> str:
        """One line: what the robot is made to do.

        Returns
        -------
        str
            E.g. ``"circle of 0.5 m at 0.4 m/s"``.
        """
        if self.kind == "release":
            return f"let go from a tilt of {self.tilt:g} rad (beta {self.tilt / 2:g} rad)"
        if self.kind == "turn":
            return (f"let go from a tilt of {self.tilt:g} rad and turn to a heading of "
                    f"{self.heading:g} rad")
        return f"{self.kind} of {self.size:g} m at {self.speed:g} m/s"

    def path(self) -> ReferencePath | None:
        """The reference path, for the path kinds.

        Returns
        -------
        ReferencePath or None
            The path, or None (``release``, ``turn``).
        """
        return ReferencePath(self.kind, self.size, self.speed) if self.kind in PATHS else None

    def run(self, params: Params, hardware: Hardware, duration: float,
            plant: Params | None = None) -> Simulation:
        """The experiment with ``hardware``, LQR designed on ``params`` in the loop.

        Parameters
        ----------
        params : Params
            The robot as assumed (the controller's model).
        hardware : Hardware
            Its sensors, motors and limits.
        duration : float
            The log's length [s].
        plant : Params, optional
            The robot as it is (default: ``params``).

        Returns
        -------
        Simulation
            The run.
        """
        initial = Initial.paper(alpha0=self.tilt, beta0=self.tilt / 2, lhat0=params.l)
        return sampled.run("lqr", plant or params, initial, hardware=hardware,
                           controller_params=params, duration=duration, path=self.path(),
                           psi_ref=self.heading)


def candidates() -> tuple[Excitation, ...]:
    """The excitations the design chooses from.

    Returns
    -------
    tuple of Excitation
        Releases from 0.05, 0.1 and 0.2 rad; turns to 0.25 and 0.5 rad from 0.1 rad (the
        paper's motors run out of voltage turning to 1 rad); each path at 0.5 and 1 m and
        0.2, 0.5 and 1 m/s.
    """
    out = [Excitation("release", tilt=t) for t in (0.05, 0.1, 0.2)]
    out += [Excitation("turn", tilt=0.1, heading=h) for h in (0.25, 0.5)]
    out += [Excitation(k, size=s, speed=v) for k in PATHS for s in (0.5, 1.0)
            for v in (0.2, 0.5, 1.0)]
    return tuple(out)


@dataclass
class Candidate:
    """A candidate's outcome.

    Attributes
    ----------
    excitation : Excitation
        The experiment.
    feasible : bool
        Whether it stays within the robot's limits.
    reason : str
        Why it is not feasible ("" when it is).
    information : Information or None
        What a fit of its log would know (None when not feasible).
    score : float
        The criterion (-inf when not feasible).
    """

    excitation: Excitation
    feasible: bool
    reason: str
    information: Information | None
    score: float


@dataclass
class Design:
    """The result of :func:`design`.

    Attributes
    ----------
    names : tuple of str
        The parameters to identify.
    sensors : tuple of str
        The robot's sensors.
    duration : float
        The log's length [s].
    criterion : str
        One of :data:`CRITERIA`.
    candidates : list of Candidate
        Every candidate, in the order tried.
    best : int
        The chosen candidate's index.
    noise : numpy.ndarray
        Each logged output's noise the information is weighted by.
    hardware : Hardware
        The robot's hardware (its noise, motors and limits).
    """

    names: tuple[str, ...]
    sensors: tuple[str, ...]
    duration: float
    criterion: str
    candidates: list
    best: int
    noise: np.ndarray
    hardware: Hardware

    @property
    def chosen(self) -> Candidate:
        """The chosen candidate."""
        return self.candidates[self.best]

    def reachable(self) -> tuple[bool, ...]:
        """Per parameter, whether some feasible candidate makes it identifiable.

        Returns
        -------
        tuple of bool
            One per name.
        """
        feasible = [c.information for c in self.candidates if c.feasible]
        return tuple(any(i.identifiable[j] for i in feasible) for j in range(len(self.names)))

    def structural(self) -> bool:
        """Whether the information is rank-deficient in every feasible candidate.

        Returns
        -------
        bool
            True when no candidate's outputs depend on every combination of the parameters.
        """
        return all(c.information.rank < len(self.names) for c in self.candidates if c.feasible)


def _angle_noise(hw: Hardware) -> float:
    """The angles' noise [rad]: the voltage noise through Eq. 46, and the ADC's step."""
    return math.hypot(hw.noise_v * travel() / (hw.v_max - hw.v_min),
                      hw.resolution() / math.sqrt(12))


def _log(sim: Simulation, sensors: tuple[str, ...], name: str) -> tuple[Log, np.ndarray]:
    """What the sensors would log of a noise-free run, and its states."""
    header, rows = log_table(sim)
    col = {h.split(" ")[0]: rows[:, j] for j, h in enumerate(header)}
    n = artifacts.wheel_count()
    log = Log(name, "", sim.t, np.column_stack([sim.x["alpha"], sim.x["beta"]]),
              col["psidot"] if "gyro" in sensors else None,
              np.column_stack([col[f"F{i + 1}"] for i in range(n)]), "force", col["V_s"],
              np.column_stack([col[f"omega{i + 1}"] for i in range(n)])
              if "encoders" in sensors else None)
    return log, np.array([sim.x[s] for s in STATE])


def _feasible(sim: Simulation, duration: float, force_max: float) -> str:
    """Why a run is beyond the robot's limits ("" when it is within them)."""
    if sim.event is not None:
        return f"the run ends early: {sim.event.kind} at t = {sim.event.t:.2f} s"
    if sim.t[-1] < duration - 1.5 * (sim.t[1] - sim.t[0]):
        return f"the run ends early, at t = {sim.t[-1]:.2f} s"
    peak = max(float(np.max(np.abs(sim.s[w]))) for w in sim.wheels)
    if peak >= force_max * (1 - 1e-9):
        return f"a wheel reaches the force limit ({force_max:g} N)"
    if np.any(np.asarray(sim.s["motor_saturated"]) > 0.5):
        return "a motor runs out of supply voltage (back-EMF)"
    return ""


def _score(info: Information, criterion: str) -> float:
    if criterion == "eigenvalue":
        return float(info.eigenvalues[0])
    with np.errstate(divide="ignore"):
        return float(np.sum(np.log(info.eigenvalues)))


def design(params: Params | None = None, estimate: tuple[str, ...] | None = None, *,
           sensors: tuple[str, ...] = SENSORS, duration: float = 10.0,
           criterion: str = "eigenvalue", hardware: Hardware | None = None,
           excitations: tuple[Excitation, ...] | None = None) -> Design:
    """Choose the experiment that best fixes ``estimate`` (the module docstring).

    Parameters
    ----------
    params : Params, optional
        The robot as assumed (default: the paper's): the runs, and the parameters' values.
    estimate : tuple of str, optional
        The parameters to identify (default
        :data:`omip.studies.identify.DEFAULT_ESTIMATE`).
    sensors : tuple of str, optional
        The robot's sensors, from :data:`SENSORS` (``angles`` required).
    duration : float, optional
        The log's length [s], in [1, 120].
    criterion : str, optional
        One of :data:`CRITERIA`.
    hardware : Hardware, optional
        The robot's sensors' noise, ADC, motors and limits (default: the robot's,
        :class:`omip.run.experiment.Hardware`); the runs are noise-free.
    excitations : tuple of Excitation, optional
        The candidates (default :func:`candidates`).

    Returns
    -------
    Design
        Every candidate's outcome and the chosen one.

    Raises
    ------
    ParameterError
        An unknown sensor, criterion or parameter, a duration out of range, or no feasible
        candidate.
    """
    params = params or Params.paper()
    names = tuple(DEFAULT_ESTIMATE if estimate is None else estimate)
    sensors = tuple(sensors)
    for s in sensors:
        if s not in SENSORS:
            raise ParameterError(f"sensor {s!r} is unknown; the sensors: " + ", ".join(SENSORS))
    if "angles" not in sensors:
        raise ParameterError("sensors must include angles (the potentiometers)")
    if criterion not in CRITERIA:
        raise ParameterError(f"criterion {criterion!r} is unknown; the criteria: "
                             + ", ".join(CRITERIA))
    check_range("duration", duration, 1.0, 120.0, low_open=False, high_open=False)
    if "gyro_offset" in names and "gyro" not in sensors:
        raise IdentifyError("gyro_offset: the robot has no gyro (add gyro to the sensors)")
    check_estimate(names)
    base = (hardware or Hardware()).resolved(params)
    hw = replace(base, noise_v=0.0, bias=0.0, adc_bits=16)  # the robot's loop, noise-free
    noise = np.array([max(_angle_noise(base), 1e-9)] * 2
                     + [RATE_FLOOR] * (("gyro" in sensors)
                                       + artifacts.wheel_count() * ("encoders" in sensors)))
    tried = []
    for ex in excitations or candidates():
        tried.append(_candidate(ex, params, hw, duration, names, sensors, noise, criterion))
    feasible = [k for k, c in enumerate(tried) if c.feasible]
    if not feasible:
        raise ParameterError("no candidate excitation stays within the robot's limits: "
                             + "; ".join(f"{c.excitation.describe()}: {c.reason}"
                                         for c in tried))
    best = max(feasible, key=lambda k: tried[k].score)
    return Design(names, sensors, float(duration), criterion, tried, best, noise, base)


def _candidate(ex: Excitation, params: Params, hw: Hardware, duration: float,
               names: tuple[str, ...], sensors: tuple[str, ...], noise: np.ndarray,
               criterion: str) -> Candidate:
    path = ex.path()
    if path is not None:
        try:
            path.check(params.with_(force_max=hw.force_max), duration, params.angle_limit)
        except ParameterError as err:
            return Candidate(ex, False, str(err), None, -math.inf)
    sim = ex.run(params, hw, duration)
    reason = _feasible(sim, duration, hw.force_max)
    if reason:
        return Candidate(ex, False, reason, None, -math.inf)
    log, states = _log(sim, sensors, ex.describe())
    info = information(log, states, params, names, noise=noise)
    return Candidate(ex, True, "", info, _score(info, criterion))


def _figure(d: Design, path: Path) -> Path:
    """Each feasible candidate's criterion, and the chosen one's predicted half-widths."""
    fig = Figure(figsize=(10, 4.5))
    ax, bx = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    rows = [(k, c) for k, c in enumerate(d.candidates) if c.feasible]
    worst = min(c.score for _, c in rows if math.isfinite(c.score)) if any(
        math.isfinite(c.score) for _, c in rows) else 0.0
    scores = [c.score if math.isfinite(c.score) else worst for _, c in rows]
    colors = ["tab:red" if k == d.best else "tab:blue" for k, _ in rows]
    ax.barh(range(len(rows)), scores, color=colors)
    ax.set_yticks(range(len(rows)), [c.excitation.describe() for _, c in rows], fontsize=6)
    ax.set_xlabel("smallest eigenvalue" if d.criterion == "eigenvalue" else "log det",
                  fontsize=8)
    if d.criterion == "eigenvalue" and min(scores) > 0:
        ax.set_xscale("log")
    ax.set_title("Fisher information per candidate", fontsize=9)
    half = d.chosen.information.half_width
    finite = half[np.isfinite(half)]
    cap = 10 * max(float(finite.max()) if finite.size else 1.0, 1.0)  # an unbounded one
    shown = np.where(np.isfinite(half), half, cap)
    bars = bx.bar(range(len(d.names)), 100 * shown,
                  color=["tab:green" if ok else "tab:gray"
                         for ok in d.chosen.information.identifiable])
    for bar, h in zip(bars, half, strict=True):
        if not np.isfinite(h):
            bar.set_hatch("//")
            bx.annotate("unbounded", (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                        ha="center", va="bottom", fontsize=6)
    bx.axhline(100 * IDENTIFIABLE_WITHIN, color="k", lw=0.8, ls="--")
    bx.set_xticks(range(len(d.names)), d.names, fontsize=7, rotation=30)
    bx.set_ylabel("predicted 95 % half-width [% of size]", fontsize=8)
    bx.set_yscale("log")
    bx.set_title("The chosen excitation", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def _half(h: float) -> float | None:
    return float(h) if math.isfinite(h) else None


def _metrics(d: Design) -> dict:
    reach = d.reachable()
    rows = []
    for c in d.candidates:
        row = {"excitation": asdict(c.excitation), "description": c.excitation.describe(),
               "feasible": c.feasible, "reason": c.reason,
               "score": c.score if math.isfinite(c.score) else None}
        if c.information is not None:
            row["rank"] = c.information.rank
            row["half_width"] = {n: _half(h) for n, h in zip(d.names,
                                                                 c.information.half_width,
                                                                 strict=True)}
        rows.append(row)
    info = d.chosen.information
    return {"parameters": list(d.names), "sensors": list(d.sensors), "duration": d.duration,
            "criterion": d.criterion, "robot": artifacts.robot_line(),
            "noise": [float(v) for v in d.noise],
            "chosen": {"index": d.best, "excitation": asdict(d.chosen.excitation),
                       "description": d.chosen.excitation.describe(), "rank": info.rank,
                       "weakest_direction": {n: float(v) for n, v in zip(d.names, info.weakest,
                                                                          strict=True)}},
            "verdict": [{"name": n, "unit": ESTIMABLE[n].unit,
                         "half_width": _half(info.half_width[j]),
                         "identifiable": info.identifiable[j], "reachable": reach[j]}
                        for j, n in enumerate(d.names)],
            "structural": d.structural(), "candidates": rows}


def verdict_words(v: dict) -> str:
    """A parameter's verdict in words.

    Parameters
    ----------
    v : dict
        Its entry of ``design.json``'s ``verdict`` (``identifiable``, ``reachable``).

    Returns
    -------
    str
        Whether the chosen run makes it identifiable, another candidate does, or none.
    """
    if v["identifiable"]:
        return "identifiable from this run"
    if v["reachable"]:
        return "not from this run; another candidate makes it identifiable"
    return "cannot be made identifiable from these sensors by any candidate tried"


def _report(m: dict) -> str:
    chosen = m["chosen"]
    feasible = sum(c["feasible"] for c in m["candidates"])
    what = "smallest eigenvalue" if m["criterion"] == "eigenvalue" else "log-determinant"
    intro = (f"Parameters: {', '.join(m['parameters'])}. Sensors: {', '.join(m['sensors'])}. "
             f"A log of {m['duration']:g} s. Criterion: the information's {what} over "
             f"{feasible} feasible of {len(m['candidates'])} candidates.")
    lines = ["# Experiment design", "", intro, "",
             f"**Record: {chosen['description']}** (LQR balancing).", "",
             "| parameter | predicted 95 % half-width | verdict |", "|---|---|---|"]
    for v in m["verdict"]:
        h = v["half_width"]
        span = "unbounded" if h is None else f"{100 * h:.3g} % of its size"
        lines.append(f"| {v['name']} | {span} | {verdict_words(v)} |")
    weak = ", ".join(f"{k} {w:+.2f}" for k, w in chosen["weakest_direction"].items()
                     if abs(w) >= 0.05)
    lines += ["", (f"Fisher information of the chosen run: rank {chosen['rank']} of "
                   f"{len(m['parameters'])}; the direction it fixes least (each parameter "
                   f"scaled by its size): {weak}.")]
    if m["structural"]:
        lines += ["", ("In every feasible candidate the information is rank-deficient: the "
                       "sensors' outputs do not depend on some combination of these "
                       "parameters in any run tried (the weakest direction above). Fix one of "
                       "them (weigh it, measure it) or add a sensor.")]
    lines += ["", "| candidate | feasible | criterion | rank |", "|---|---|---|---|"]
    for c in m["candidates"]:
        score = "-" if c["score"] is None else f"{c['score']:.4g}"
        ok = "yes" if c["feasible"] else f"no: {c['reason']}"
        lines.append(f"| {c['description']} | {ok} | {score} | {c.get('rank', '-')} |")
    lines += ["", "![design](design.png)", "",
              ("The prediction is local (at the assumed values); `design-log.csv` is the "
               "chosen run on the virtual robot, noise on, as the robot would log it."), ""]
    return "\n".join(lines)


def write_design(out: Path, d: Design, params: Params | None = None) -> dict:
    """Write ``design.json``, ``design.md``, ``design.png`` and ``design-log.csv`` in ``out``.

    Parameters
    ----------
    out : Path
        The directory (made if missing).
    d : Design
        The design.
    params : Params, optional
        The robot as assumed (default: the paper's), for the chosen run's log on the virtual
        robot (its ``[virtual]`` rod and frictions, the design's hardware, noise on).

    Returns
    -------
    dict
        The metrics (``design.json``).
    """
    params = params or Params.paper()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    metrics = _metrics(d)
    _figure(d, out / "design.png")
    hw = d.hardware
    sim = d.chosen.excitation.run(params, hw, d.duration, plant=hw.plant(params))
    write_log(sim, out / "design-log.csv")
    metrics["figure"], metrics["log"] = "design.png", "design-log.csv"
    (out / "design.json").write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n")
    (out / "design.md").write_text(_report(metrics))
    return metrics
