"""Reference paths for the platform: a point-to-point move, a circle, a figure-eight.

Every path starts at the origin at rest. Its phase ``phi(t)`` speeds up smoothly over
``ramp`` seconds (the smoothstep ``3u^2 - 2u^3`` of the phase rate), so the reference has a
continuous velocity and a bounded acceleration from ``t = 0``:

- ``point``: to ``(size, 0)`` along a minimum-jerk profile whose peak speed is ``speed``;
- ``circle``: radius ``size`` at ``speed``, ``p = size (sin phi, 1 - cos phi)``;
- ``figure8``: Gerono's lemniscate ``p = size (sin phi, sin phi cos phi)``, ``speed`` at
  the crossing.

:meth:`ReferencePath.reference` gives what a controller tracks at given times: the 3-D
state with the steady lean of the reference acceleration and the feed-forward force, from the
controller's model linearized about upright (``linearization_3d``): with the rod's rates zero, the
accelerations of rows ``x'', y'', alpha'', beta''`` are ``(a_x, a_y, 0, 0)``, four linear
equations in ``alpha, beta, F_x, F_y``. :meth:`ReferencePath.check` refuses a path whose
feed-forward needs more wheel force than ``force_max`` or more lean than the bound, naming
when and by how much.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from omip.core import artifacts
from omip.core.params import ParameterError, Params, check_range

__all__ = ["PATHS", "ReferencePath"]

PATHS = ("point", "circle", "figure8")
"""The path names."""


@dataclass(frozen=True)
class ReferencePath:
    """A reference path (module docstring).

    Attributes
    ----------
    name : str
        One of :data:`PATHS`.
    size : float
        The move's length, the circle's radius or the figure-eight's half width [m], in
        (0, 20].
    speed : float
        The peak speed of the move, the circle's speed, the figure-eight's speed at its
        crossing [m/s], in (0, 3].
    ramp : float
        Time over which the phase rate comes up to speed [s], in [0.1, 20].
    """

    name: str = "circle"
    size: float = 0.5
    speed: float = 0.2
    ramp: float = 2.0

    def __post_init__(self) -> None:
        if self.name not in PATHS:
            raise ParameterError(f"path = {self.name!r} is not one of {', '.join(PATHS)}")
        check_range("size", self.size, 0.0, 20.0, high_open=False)
        check_range("speed", self.speed, 0.0, 3.0, high_open=False)
        check_range("ramp", self.ramp, 0.1, 20.0, low_open=False, high_open=False)

    def describe(self) -> str:
        """One line for reports.

        Returns
        -------
        str
            The path and its options.
        """
        what = {"point": f"a move of {self.size:g} m along x, peak speed {self.speed:g} m/s",
                "circle": f"a circle of radius {self.size:g} m at {self.speed:g} m/s",
                "figure8": (f"a figure-eight {2 * self.size:g} m wide, {self.speed:g} m/s at "
                            "its crossing")}[self.name]
        return f"{what} (speed ramped up over {self.ramp:g} s)"

    def _phase(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``phi, phi', phi''`` with the phase rate ``rate`` ramped by the smoothstep."""
        # the phase rate at full speed: |dp/dphi| is size on the circle, size sqrt(2) at the
        # figure-eight's crossing
        rate = self.speed / (self.size * (math.sqrt(2) if self.name == "figure8" else 1.0))
        if self.name == "point":  # minimum jerk over T, peak speed 1.875 size / T
            T = 1.875 * self.size / self.speed
            u = np.clip(t / T, 0.0, 1.0)
            inside = (t > 0) & (t < T)
            phi = 10 * u**3 - 15 * u**4 + 6 * u**5
            dphi = np.where(inside, (30 * u**2 - 60 * u**3 + 30 * u**4) / T, 0.0)
            ddphi = np.where(inside, (60 * u - 180 * u**2 + 120 * u**3) / T**2, 0.0)
            return phi, dphi, ddphi
        r = self.ramp
        u = np.clip(t / r, 0.0, 1.0)
        ramping = t < r
        phi = np.where(ramping, rate * r * (u**3 - u**4 / 2), rate * (t - r / 2))
        dphi = rate * np.where(ramping, 3 * u**2 - 2 * u**3, 1.0)
        ddphi = np.where(ramping, rate * (6 * u - 6 * u**2) / r, 0.0)
        return phi, dphi, ddphi

    def motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration of the reference.

        Parameters
        ----------
        t : numpy.ndarray
            Times [s], ``>= 0``.

        Returns
        -------
        p, v, a : numpy.ndarray
            Each ``(len(t), 2)``, world frame [m, m/s, m/s^2].
        """
        t = np.asarray(t, float)
        phi, dphi, ddphi = self._phase(t)
        s, c = np.sin(phi), np.cos(phi)
        if self.name == "point":
            shape = (np.stack([phi, 0 * phi], -1), np.stack([1 + 0 * phi, 0 * phi], -1),
                     np.zeros((t.size, 2)))
        elif self.name == "circle":
            shape = (np.stack([s, 1 - c], -1), np.stack([c, s], -1), np.stack([-s, c], -1))
        else:
            shape = (np.stack([s, s * c], -1), np.stack([c, c * c - s * s], -1),
                     np.stack([-s, -4 * s * c], -1))
        f, df, ddf = (self.size * a for a in shape)
        return f, df * dphi[:, None], ddf * dphi[:, None] ** 2 + df * ddphi[:, None]

    def reference(self, t: np.ndarray, params: Params) -> tuple[np.ndarray, np.ndarray]:
        """The state and the feed-forward force to track at times ``t``.

        Parameters
        ----------
        t : numpy.ndarray
            Times [s].
        params : Params
            The controller's model (the lean and force of an acceleration).

        Returns
        -------
        states : numpy.ndarray
            ``(len(t), 8)`` in ``state_order('omip')``: the path's position and velocity,
            the steady lean, zero rates.
        forces : numpy.ndarray
            ``(len(t), 2)``: the feed-forward ``(F_x, F_y)`` [N].
        """
        p, v, a = self.motion(t)
        lean, force = _steady(params, v, a)
        columns = {"x": p[:, 0], "y": p[:, 1], "alpha": lean[:, 0], "beta": lean[:, 1],
                   "xdot": v[:, 0], "ydot": v[:, 1]}  # the rod's rates are zero
        zero = np.zeros(p.shape[0])
        return np.stack([columns.get(n, zero) for n in artifacts.state_order("omip")], 1), force

    def check(self, params: Params, duration: float, angle_bound: float) -> None:
        """Refuse a path the robot cannot follow within its wheel forces and lean.

        Parameters
        ----------
        params : Params
            The controller's model, with the wheels' ``force_max``.
        duration : float
            How long the path is followed [s].
        angle_bound : float
            The largest lean allowed [rad].

        Raises
        ------
        ParameterError
            Naming the path, when its feed-forward first exceeds a limit and by how much.
        """
        t = np.linspace(0.0, duration, max(2, math.ceil(duration * 100) + 1))
        states, force = self.reference(t, params)
        fw = _wheel_forces(force, params.L)
        peak = np.abs(fw).max(axis=1)
        lean = np.abs(states[:, 2:4]).max(axis=1)
        for value, limit, what, fix in ((peak, params.force_max, "wheel force", "N"),
                                        (lean, angle_bound, "lean", "rad")):
            over = np.flatnonzero(value > limit)
            if over.size:
                k = int(over[0])
                raise ParameterError(
                    f"path {self.name} (size {self.size:g} m, speed {self.speed:g} m/s) needs "
                    f"a {what} of {value.max():.3g} {fix} (first over {limit:g} {fix} at "
                    f"t = {t[k]:.2f} s); the robot allows {limit:g} {fix}: lower the speed "
                    "or raise the size")


def _steady(params: Params, v: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lean ``(alpha, beta)`` and force ``(F_x, F_y)`` that give acceleration ``a`` at ``v``."""
    A, B = (np.asarray(m) for m in artifacts.function("linearization_3d")(
        params.port_vector("linearization_3d")))
    order = artifacts.state_order("omip")
    acc = [order.index(n) for n in ("xdot", "ydot", "alphadot", "betadot")]
    cols = [order.index(n) for n in ("alpha", "beta")]
    vel = [order.index(n) for n in ("xdot", "ydot")]
    M = np.hstack([A[np.ix_(acc, cols)], B[acc]])
    rhs = np.hstack([a, np.zeros_like(a)]) - v @ A[np.ix_(acc, vel)].T
    sol = np.linalg.solve(M, rhs.T).T
    return sol[:, :2], sol[:, 2:]


def _wheel_forces(force: np.ndarray, L: float) -> np.ndarray:
    """The allocated wheel forces of world-frame forces at heading zero, no yaw moment."""
    fun = artifacts.function("wheel_forces")
    out = fun(np.vstack([force.T, np.zeros(force.shape[0])]), L)
    return np.asarray(out).T
