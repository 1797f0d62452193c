"""The paper's simulation and experiment claims (Section 5) and their verdicts.

Each claim is data: the paper's statement, its figure, its number, and the criterion this
project applies. :func:`evaluate` measures the runs and gives each claim a verdict with the
numbers. The criteria are fixed here, before any run; nothing is tuned to make a claim pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from omip.model.controllers import estimates_l
from omip.run.metrics import SETTLE_ANGLE, SETTLE_RATE, settling_time, summary_after
from omip.run.simulation import Simulation

__all__ = ["CLAIMS", "Claim", "Finding", "evaluate", "experiment_caveat", "lhat0_for"]

PRINTED_SETTLING = 4.0
"""The paper's 'about 4 s' [s]."""
CONVERGE_BY = 5.0
"""'about 4 s' is read as: settled no later than 4 s + 25 %. One-sided: a run that settles
much faster also passes, so the verdict states the ratio to the printed 4 s."""
SATURATED_FRACTION = 0.05
"""A virtual experiment whose wheels sit at ``force_max`` for more than this fraction of
the samples after ``CONVERGE_BY`` is saturated: it is no evidence for or against a claim."""
RUNAWAY_SPEED = 0.5
"""A virtual experiment whose platform ends faster than this [m/s] is running away: no
evidence either."""
LHAT_TOL = 0.05
"""Tolerance on a final estimate l^ [m] for the simulation claims."""
EXPERIMENT_LHAT_TOL = 0.1
"""Tolerance on a final estimate l^ [m] for the experiment's 'about' values."""


@dataclass(frozen=True)
class Claim:
    """One statement of the paper's Section 5.

    Attributes
    ----------
    key : str
        Its identifier in reports and ``metrics.json``.
    figure : str
        Where the paper shows it.
    text : str
        The claim, as the paper makes it.
    criterion : str
        What is measured to decide it.
    kind : str
        ``"simulation"`` or ``"experiment"`` (compared with the virtual experiment).
    """

    key: str
    figure: str
    text: str
    criterion: str
    kind: str = "simulation"  # or "experiment" (compared with the virtual experiment)


CLAIMS = (
    Claim("e_b_to_zero", "Fig. 11", "the tracking errors e_b in both planes go to zero from "
          "about 4 s", f"|e_b| < {SETTLE_RATE:g} rad/s in both planes from t <= {CONVERGE_BY:g} s "
          "(one-sided: settling faster than 4 s also passes; the verdict gives the ratio)"),
    Claim("angles_to_zero", "Figs. 12, 13", "the projection angles converge to zero after "
          "about 4 s", f"|alpha|, |beta| < {SETTLE_ANGLE:g} rad from t <= {CONVERGE_BY:g} s "
          "(one-sided: settling faster than 4 s also passes; the verdict gives the ratio)"),
    Claim("forces_to_zero", "Fig. 14", "the wheel forces become zero once the angle errors "
          "are zero", f"max |F_i| < 1e-3 N for t >= {CONVERGE_BY:g} s"),
    Claim("lhat_simulation", "Fig. 16", "the estimate l^ converges to 0.57 m (x-z) and "
          "0.18 m (y-z); the true l is 0.3 m",
          f"final l^ within {LHAT_TOL:g} m of 0.57 (x-z) and 0.18 (y-z)"),
    Claim("experiment_angles", "Figs. 12, 13", "the experiment stays within +-0.025 rad of "
          "the simulation", f"virtual experiment within 0.025 rad of the simulation for "
          f"t >= {CONVERGE_BY:g} s; a run saturated (wheels at force_max more than "
          f"{SATURATED_FRACTION:.0%} of the time) or running away (final speed > "
          f"{RUNAWAY_SPEED:g} m/s) is inconclusive", "experiment"),
    Claim("experiment_forces", "Fig. 15", "in the experiment the wheel forces stay within "
          "+-0.04 (printed unit N m)", f"virtual experiment: max |F_i| <= 0.04 N for "
          f"t >= {CONVERGE_BY:g} s", "experiment"),
    Claim("experiment_lhat", "Fig. 16", "in the experiment l^ converges to about 0.68 m "
          "(x-z) and 0.3 m (y-z)", f"virtual experiment: final l^ within "
          f"{EXPERIMENT_LHAT_TOL:g} m of 0.68 and 0.3", "experiment"),
)


@dataclass(frozen=True)
class Finding:
    """A claim's measured numbers and verdict.

    Attributes
    ----------
    claim : Claim
        The claim.
    holds : bool or None
        Whether it holds; None when it could not be measured (e.g. the run stopped early).
    measured : str
        The numbers, in words.
    values : dict
        The numbers.
    qualifier : str
        What the verdict word alone would overstate.
    inconclusive : bool
        The run is no evidence (saturated, running away).
    """

    claim: Claim
    holds: bool | None  # None: could not be measured (e.g. the run stopped early)
    measured: str
    values: dict
    qualifier: str = ""  # what the verdict word alone would overstate
    inconclusive: bool = False  # the run is no evidence (saturated, running away)

    @property
    def verdict(self) -> str:
        """The verdict, e.g. 'reproduced (one-sided: 0.46x the printed 4 s)'.

        'reproduced' / 'not reproduced' (simulation), 'consistent' / 'not consistent'
        (experiment, against the virtual experiment), 'inconclusive' (the virtual experiment
        is saturated or running away, so its numbers say nothing about the claim), or
        'not measurable'; a qualifier in parentheses where the word alone claims more.
        """
        if self.holds is None:
            word = "not measurable"
        elif self.inconclusive:
            word = "inconclusive"
        elif self.claim.kind == "experiment":
            word = "consistent" if self.holds else "not consistent"
        else:
            word = "reproduced" if self.holds else "not reproduced"
        return f"{word} ({self.qualifier})" if self.qualifier else word

    def as_dict(self) -> dict:
        """JSON-ready form.

        Returns
        -------
        dict
            The claim's fields, the verdict and the numbers.
        """
        return {"key": self.claim.key, "figure": self.claim.figure, "claim": self.claim.text,
                "criterion": self.claim.criterion, "kind": self.claim.kind,
                "verdict": self.verdict, "measured": self.measured, "values": self.values}


def _fmt(v: float | None, unit: str = "s", never: str = "never") -> str:
    return never if v is None else f"{v:.3g} {unit}"


def _settle_claim(claim: Claim, sim: Simulation, names: tuple[str, str], tol: float,
                  unit: str) -> Finding:
    data = {**sim.x, **sim.s}
    times = [settling_time(sim.t, data[n], tol) for n in names]
    holds = all(t is not None and t <= CONVERGE_BY for t in times)
    if sim.event is not None:
        holds = False
    ratios = [None if t is None else t / PRINTED_SETTLING for t in times]
    shown = " and ".join(f"{r:.2f}x" for r in ratios if r is not None)
    measured = (f"settled ({unit}) at {_fmt(times[0])} (x-z) and {_fmt(times[1])} (y-z)"
                + (f": {shown} the printed {PRINTED_SETTLING:g} s" if shown else ""))
    qualifier = (f"one-sided: {shown} the printed {PRINTED_SETTLING:g} s"
                 if holds and shown else "")
    return Finding(claim, holds, measured,
                   {"settling_time": dict(zip(("xz", "yz"), times, strict=True)),
                    "ratio_to_printed": dict(zip(("xz", "yz"), ratios, strict=True))},
                   qualifier)


def _final_lhat(sim: Simulation) -> tuple[float, float]:
    return float(sim.x["lhat_x"][-1]), float(sim.x["lhat_y"][-1])


def lhat0_for(sweep: list[dict], plane: str, target: float) -> float | None:
    """l^(0) giving the final ``target`` in ``plane``, interpolated in the sweep.

    Parameters
    ----------
    sweep : list of dict
        Runs over l^(0), each with ``lhat0`` and the final estimates.
    plane : str
        ``"xz"`` or ``"yz"``.
    target : float
        The final estimate wanted [m].

    Returns
    -------
    float or None
        The l^(0); None when the sweep's range does not reach it or the map is not monotone.
    """
    x = np.array([row["lhat0"] for row in sweep])
    y = np.array([row[f"final_lhat_{plane}"] for row in sweep])
    if len(y) < 2 or not np.all(np.diff(y) > 0) or not y[0] <= target <= y[-1]:
        return None
    return float(np.interp(target, y, x))


def evaluate(sim: Simulation, experiment: Simulation | None,
             sweep: list[dict]) -> list[Finding]:
    """Verdicts of :data:`CLAIMS` on the paper run, the virtual experiment and the sweep.

    Parameters
    ----------
    sim : Simulation
        The paper's scenario.
    experiment : Simulation or None
        The virtual experiment (None: its claims are not measurable).
    sweep : list of dict
        The l^(0) sweep.

    Returns
    -------
    list of Finding
        One per claim.
    """
    by = {c.key: c for c in CLAIMS}
    out = [
        _settle_claim(by["e_b_to_zero"], sim, ("e_b_x", "e_b_y"), SETTLE_RATE, "|e_b| < 1e-3"),
        _settle_claim(by["angles_to_zero"], sim, ("alpha", "beta"), SETTLE_ANGLE,
                      "|angle| < 1e-3"),
    ]
    late = summary_after(sim, sim.wheels, CONVERGE_BY)
    # a run that stopped at an event is no evidence, however small its forces were till then
    out.append(Finding(by["forces_to_zero"],
                       None if late is None else late < 1e-3 and sim.event is None,
                       f"max |F_i| for t >= {CONVERGE_BY:g} s: {_fmt(late, 'N')}"
                       + ("" if sim.event is None else f" (until the run stopped at "
                          f"{sim.event.t:.3g} s: {sim.event.kind})"),
                       {"max_wheel_force_late": late}))
    lx, ly = _final_lhat(sim)
    if not estimates_l(sim.controller):
        out.append(Finding(by["lhat_simulation"], None,
                           f"{sim.controller} has no estimate l^", {}))
        return out + _experiment_findings(by, sim, experiment)
    need = {"xz": lhat0_for(sweep, "xz", 0.57), "yz": lhat0_for(sweep, "yz", 0.18)}
    ok = abs(lx - 0.57) <= LHAT_TOL and abs(ly - 0.18) <= LHAT_TOL
    span = f"no l^(0) in [{sweep[0]['lhat0']:g}, {sweep[-1]['lhat0']:g}] m" if sweep else "-"
    text = (f"with l^(0) = {sim.initial.lhat0:g} m: {lx:.3f} m (x-z), {ly:.3f} m (y-z); "
            f"0.57 (x-z) needs l^(0) = {_fmt(need['xz'], 'm', span)}, 0.18 (y-z) needs "
            f"{_fmt(need['yz'], 'm', span)}")
    out.append(Finding(by["lhat_simulation"], ok and sim.event is None, text,
                       {"final_lhat": {"xz": lx, "yz": ly}, "lhat0_needed": need}))
    out += _experiment_findings(by, sim, experiment)
    return out


def experiment_caveat(exp: Simulation) -> str:
    """Why the virtual experiment is no evidence: its wheels saturate or its platform runs away.

    Parameters
    ----------
    exp : Simulation
        The virtual experiment.

    Returns
    -------
    str
        The reason, or ``""`` when the run is evidence.
    """
    late = exp.t >= CONVERGE_BY
    reasons = []
    if exp.event is not None:
        reasons.append(f"it stopped at t = {exp.event.t:.3g} s ({exp.event.kind})")
    if late.any():
        wheels = np.max(np.abs(np.vstack([exp.s[n] for n in exp.wheels])), axis=0)
        at_limit = float(np.mean(wheels[late] >= exp.params.force_max * (1 - 1e-9)))
        if at_limit > SATURATED_FRACTION:
            reasons.append(f"wheels at their {exp.params.force_max:g} N limit {at_limit:.0%} "
                           f"of the time after {CONVERGE_BY:g} s")
    speed = float(np.hypot(exp.x["xdot"][-1], exp.x["ydot"][-1]))
    travel = float(np.hypot(exp.x["x"][-1], exp.x["y"][-1]))
    if speed > RUNAWAY_SPEED:
        reasons.append(f"platform running away ({speed:.3g} m/s at the end, {travel:.3g} m "
                       "from the start)")
    return "; ".join(reasons)


def _experiment_findings(by: dict, sim: Simulation,
                         exp: Simulation | None) -> list[Finding]:
    keys = ("experiment_angles", "experiment_forces", "experiment_lhat")
    if exp is None:
        return [Finding(by[k], None, "virtual experiment not run", {}) for k in keys]
    mask = exp.t >= CONVERGE_BY
    devs = {}
    for name in ("alpha", "beta"):
        ref = np.interp(exp.t, sim.t, sim.x[name])
        devs[name] = float(np.max(np.abs(exp.x[name] - ref)[mask])) if mask.any() else None
    dev_ok = None if None in devs.values() else max(devs.values()) <= 0.025
    late = summary_after(exp, exp.wheels, CONVERGE_BY)
    lx, ly = _final_lhat(exp)
    lhat_ok = abs(lx - 0.68) <= EXPERIMENT_LHAT_TOL and abs(ly - 0.3) <= EXPERIMENT_LHAT_TOL
    alive = exp.event is None
    caveat = experiment_caveat(exp)
    extra = f"; no evidence: {caveat}" if caveat else ""
    early = (None if mask.any() else
             f"the run ended at t = {exp.t[-1]:.3g} s, before {CONVERGE_BY:g} s")
    found = [
        (by["experiment_angles"], dev_ok if alive else False,
         early or (f"max deviation {_fmt(devs['alpha'], 'rad')} (alpha), "
                   f"{_fmt(devs['beta'], 'rad')} (beta)"), {"max_deviation": devs}),
        (by["experiment_forces"], None if late is None else late <= 0.04 and alive,
         early or f"max |F_i| for t >= {CONVERGE_BY:g} s: {_fmt(late, 'N')}",
         {"max_wheel_force_late": late}),
        (by["experiment_lhat"], lhat_ok and alive,
         f"final l^ {lx:.3f} m (x-z), {ly:.3f} m (y-z)", {"final_lhat": {"xz": lx, "yz": ly}}),
    ]
    # a saturated or runaway run cannot support a claim; one that fails it still fails
    return [Finding(claim, holds, measured + extra, {**values, "caveat": caveat},
                    inconclusive=bool(caveat) and bool(holds))
            for claim, holds, measured, values in found]
