"""Performance measures of a simulation: settling, peaks, energy, drift.

All functions return plain floats (or ``None`` where a quantity does not exist, e.g. a run
that never settles) so the results serialize to JSON without NaN.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import trapezoid

from omip.run.simulation import Simulation

__all__ = ["run_metrics", "settling_time", "summary_after"]

SETTLE_ANGLE = 1e-3
"""|alpha|, |beta| below this [rad] counts as settled (the comparison's definition)."""
SETTLE_RATE = 1e-3
"""|e_b| below this [rad/s] counts as settled."""


def settling_time(t: np.ndarray, y: np.ndarray, tol: float) -> float | None:
    """Time after which ``|y| < tol`` for the rest of the run.

    The last exit from the band is interpolated linearly between the grid points around it.

    Parameters
    ----------
    t : numpy.ndarray
        Times [s].
    y : numpy.ndarray
        Values on ``t``.
    tol : float
        Half-width of the band.

    Returns
    -------
    float or None
        The settling time [s]; None if ``y`` never settles.
    """
    outside = np.flatnonzero(np.abs(y) >= tol)
    if outside.size == 0:
        return float(t[0])
    i = int(outside[-1])
    if i == len(t) - 1:
        return None
    # the exit crossing of the segment between the last point outside and the next (inside),
    # interpolated linearly: independent of the (adaptive) grid. The segment leaves the band
    # through the edge on the outside point's side, also when it crosses zero on the way in:
    # |y0| >= tol > |y1|, so y0 - y1 has y0's sign and is at least |y0| - |y1| > 0
    y0, y1 = float(y[i]), float(y[i + 1])
    edge = math.copysign(tol, y0)
    frac = (y0 - edge) / (y0 - y1)
    return float(t[i] + min(max(frac, 0.0), 1.0) * (t[i + 1] - t[i]))


def summary_after(sim: Simulation, names: tuple[str, ...], t0: float) -> float | None:
    """The largest |signal or state| over ``t >= t0`` across ``names``.

    Parameters
    ----------
    sim : Simulation
        A run.
    names : tuple of str
        States or signals of the run.
    t0 : float
        Start of the window [s].

    Returns
    -------
    float or None
        The maximum; None if the run ends before ``t0``.
    """
    mask = sim.t >= t0
    if not mask.any():
        return None
    data = {**sim.x, **sim.s}
    return float(max(np.max(np.abs(data[n][mask])) for n in names))


def _latest(values: list[float | None]) -> float | None:
    return None if any(v is None for v in values) else max(values)


def run_metrics(sim: Simulation) -> dict:
    """Settling times, peaks, control energy, platform drift and final estimates of a run.

    Parameters
    ----------
    sim : Simulation
        A run.

    Returns
    -------
    dict
        JSON-ready numbers (no NaN: a quantity that cannot be measured is None).
    """
    t, x, s = sim.t, sim.x, sim.s
    wheels = np.vstack([s[n] for n in sim.wheels])
    planes = {}
    for plane, (angle, pos, vel, est, eb) in {
        "xz": ("alpha", "x", "xdot", "lhat_x", "e_b_x"),
        "yz": ("beta", "y", "ydot", "lhat_y", "e_b_y"),
    }.items():
        a0 = abs(float(x[angle][0]))
        # how far the angle swings past zero, opposite to its initial side
        overshoot = float(max(0.0, -np.min(np.sign(x[angle][0]) * x[angle])))
        planes[plane] = {
            "settling_time_angle": settling_time(t, x[angle], SETTLE_ANGLE),
            "settling_time_e_b": settling_time(t, s[eb], SETTLE_RATE),
            "overshoot": overshoot,
            "overshoot_fraction": overshoot / a0 if a0 > 0 else None,
            "peak_angle": float(np.max(np.abs(x[angle]))),
            "peak_force": float(np.max(np.abs(s["F_" + plane[0]]))),
            "final_position": float(x[pos][-1]),
            "final_velocity": float(x[vel][-1]),
            "final_lhat": float(x[est][-1]),
        }
    settle = _latest([planes[p]["settling_time_angle"] for p in planes])
    return {
        "planes": planes,
        "settling_time": settle,
        "peak_wheel_force": float(np.max(np.abs(wheels))),
        # trapezoid: the adaptive grid is not uniform
        "control_energy": float(trapezoid(np.sum(wheels**2, axis=0), t)) if len(t) > 1 else 0.0,
        "platform_displacement": float(np.hypot(x["x"][-1] - x["x"][0],
                                                x["y"][-1] - x["y"][0])),
        "final_speed": float(np.hypot(x["xdot"][-1], x["ydot"][-1])),
        "duration": float(t[-1]),
        "event": None if sim.event is None else {
            "t": sim.event.t, "kind": sim.event.kind, "state": sim.event.state,
            "description": sim.event.describe()},
    }
