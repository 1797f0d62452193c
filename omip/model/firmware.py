"""The generated C controller's step, in Python: the same numbers as ``omip_control_step``.

:func:`control_step` is what ``generated/c/omip_controller.c`` computes, written over the
generated CasADi functions (``backstepping``, ``yaw_control``, ``world_to_body``,
``wheel_forces``) with the same guard, projection and saturation: a firmware developer can
compute in Python what the microcontroller should output for a logged input, and the tests
hold the two equal. :func:`motor_duty` is ``omip_motor_duty``. The status bits are the C
header's ``OMIP_FAULT_*``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from omip.core import artifacts
from omip.core.params import ParameterError, Params
from omip.model.designs import OuterLoop, designs
from omip.model.layout import LQR_GAINS

__all__ = ["FAULTS", "LAWS", "StepCommand", "StepReference", "StepState", "control_step",
           "motor_duty"]

FAULTS = {"nonfinite": 1, "envelope": 2, "saturated": 4, "params": 8, "null": 16,
          "projected": 32}
"""The status bits of ``omip_control_step`` (``OMIP_FAULT_*`` of ``omip.h``)."""


@dataclass(frozen=True)
class StepState:
    """``omip_state``: what the controller measures, and its estimates.

    Attributes
    ----------
    alpha, alphadot, beta, betadot : float
        The projection angles [rad] and their rates [rad/s], world frame.
    lhat_x, lhat_y : float
        The current estimates of l [m].
    psi, psidot : float
        The heading [rad] and its rate [rad/s].
    x, y, xdot, ydot : float
        The platform's position [m] and velocity [m/s], world frame (read by the LQR and the
        outer loop).
    ref_x, refdot_x, ref_y, refdot_y : float
        The outer loop's reference filter: each plane's angle reference [rad] and its rate
        [rad/s].
    """

    alpha: float
    alphadot: float
    beta: float
    betadot: float
    lhat_x: float
    lhat_y: float
    psi: float = 0.0
    psidot: float = 0.0
    x: float = 0.0
    y: float = 0.0
    xdot: float = 0.0
    ydot: float = 0.0
    ref_x: float = 0.0
    refdot_x: float = 0.0
    ref_y: float = 0.0
    refdot_y: float = 0.0


@dataclass(frozen=True)
class StepReference:
    """``omip_reference``: the angle references (value, rate, acceleration) and the heading.

    Attributes
    ----------
    alpha_r, beta_r : tuple of float
        Reference angle [rad], rate [rad/s] and acceleration [rad/s^2] of each plane.
    psi_r : float
        Reference heading [rad].
    """

    alpha_r: tuple[float, float, float] = (0.0, 0.0, 0.0)
    beta_r: tuple[float, float, float] = (0.0, 0.0, 0.0)
    psi_r: float = 0.0


@dataclass(frozen=True)
class StepCommand:
    """``omip_command`` and the status ``omip_control_step`` returns.

    Attributes
    ----------
    status : int
        A bitwise OR of :data:`FAULTS` (0: OK).
    F_x, F_y : float
        The platform forces [N], world frame.
    N_z : float
        The yaw moment [N m].
    F_w : tuple of float
        The wheel forces [N].
    lhat_x, lhat_y : float
        The updated, projected estimates [m] (held unless the law is adaptive).
    filter : tuple of float
        The outer loop's filter after ``dt``: ``ref_x, refdot_x, ref_y, refdot_y`` (zeros for
        the other laws and after a fault).
    """

    status: int
    F_x: float
    F_y: float
    N_z: float
    F_w: tuple[float, ...] = field(default=())
    lhat_x: float = 0.0
    lhat_y: float = 0.0
    filter: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _safe(params: Params, state: StepState, status: int) -> StepCommand:
    def held(v: float) -> float:
        return min(max(v, params.l_min), params.l_max) if math.isfinite(v) else params.l_min
    return StepCommand(status, 0.0, 0.0, 0.0, (0.0,) * artifacts.wheel_count(),
                       held(state.lhat_x), held(state.lhat_y))


LAWS = ("adaptive", "lqr", "outer")
"""The controllers of ``omip_params.law`` (``OMIP_LAW_ADAPTIVE``, ``_LQR``, ``_OUTER``), the
runtime's ``adaptive``, ``lqr`` and ``backstepping-outer``."""

_PLATFORM = ("x", "y", "xdot", "ydot")
_FILTER = ("ref_x", "refdot_x", "ref_y", "refdot_y")


def _read(law: str) -> tuple[str, ...]:
    """The state's fields the law reads (the C's ``state_ok``)."""
    names = [f for f in StepState.__dataclass_fields__ if f not in (*_PLATFORM, *_FILTER)]
    return (*names, *(_PLATFORM if law != "adaptive" else ()),
            *(_FILTER if law == "outer" else ()))


def _outer_axis(outer: OuterLoop, s: float, v: float, ref: float, refdot: float,
                dt: float) -> tuple[list[float], list[float]]:
    cmd = min(max(-(outer.k_p * s + outer.k_v * v), -outer.limit), outer.limit)
    acc = outer.wn * outer.wn * (cmd - ref) - 2.0 * outer.zeta * outer.wn * refdot
    return [ref, refdot, acc], [ref + dt * refdot, refdot + dt * acc]


def control_step(params: Params, state: StepState, reference: StepReference | None = None,
                 dt: float = 0.01, law: str = "adaptive",
                 lqr: tuple[float, ...] | None = None,
                 outer: OuterLoop | None = None) -> StepCommand:
    """One control period, as ``omip_control_step`` computes it.

    Parameters
    ----------
    params : Params
        The controller's parameters (``omip_params``; validated on construction, so
        ``OMIP_FAULT_PARAMS`` cannot occur). The outer loop's known l is ``params.l``.
    state : StepState
        The measurements and estimates.
    reference : StepReference, optional
        The references (default: upright, heading 0); the LQR and the outer loop read
        ``psi_r`` only.
    dt : float, optional
        The period [s] of the l^ and filter updates, finite and >= 0.
    law : str, optional
        One of :data:`LAWS`.
    lqr : tuple of float, optional
        The LQR's ``k_s, k_angle, k_v, k_rate`` (default: the tree's design, the firmware's
        ``OMIP_ROBOT_DEFAULTS``).
    outer : OuterLoop, optional
        The outer loop's gains (default :class:`omip.model.designs.OuterLoop`).

    Returns
    -------
    StepCommand
        The status and the command.
    """
    if law not in LAWS:
        raise ParameterError(f"law = {law!r} is not one of {', '.join(LAWS)}")
    ref = reference or StepReference()
    inputs = (*(getattr(state, f) for f in _read(law)), *ref.alpha_r,
              *ref.beta_r, ref.psi_r, dt)
    if not _finite(*inputs) or dt < 0:
        return _safe(params, state, FAULTS["nonfinite"])
    if abs(state.alpha) > params.angle_limit or abs(state.beta) > params.angle_limit:
        return _safe(params, state, FAULTS["envelope"])
    status = 0
    lo, hi = params.l_min, params.l_max
    if law == "adaptive" and not (lo <= state.lhat_x <= hi and lo <= state.lhat_y <= hi):
        status |= FAULTS["projected"]
    lx, ly = min(max(state.lhat_x, lo), hi), min(max(state.lhat_y, lo), hi)
    backstepping, p = artifacts.function("backstepping"), params.port_vector("backstepping")
    axes = ((state.x, state.alpha, state.xdot, state.alphadot, lx, ref.alpha_r, state.ref_x,
             state.refdot_x),
            (state.y, state.beta, state.ydot, state.betadot, ly, ref.beta_r, state.ref_y,
             state.refdot_y))
    force, rates, nxt = np.zeros(2), [0.0, 0.0], [0.0] * 4
    g = (designs()["lqr"]["gain"] if lqr is None else dict(zip(LQR_GAINS, lqr, strict=True))
         ) if law == "lqr" else None
    loop = (outer or OuterLoop()) if law == "outer" else None
    for k, (s, a, v, rate, lh, r, fr, frd) in enumerate(axes):
        if g is not None:
            force[k] = -(g["k_s"] * s + g["k_angle"] * a + g["k_v"] * v + g["k_rate"] * rate)
            continue
        est, angles_r = lh, r
        if loop is not None:
            angles_r, nxt[2 * k:2 * k + 2] = _outer_axis(loop, s, v, fr, frd, dt)
            est = params.l
        out = backstepping([a, rate, est], list(angles_r), p)
        force[k] = float(out[0])
        rates[k] = float(out[1]) if law == "adaptive" else 0.0
    nz = float(artifacts.function("yaw_control")([state.psi, state.psidot], ref.psi_r,
                                                  params.port_vector("yaw_control")))
    body = np.asarray(artifacts.function("world_to_body")(force, state.psi)).ravel()
    fw = np.asarray(artifacts.function("wheel_forces")([*body, nz], params.L)).ravel()
    if not _finite(*force, nz, *fw, *rates, *nxt):
        return _safe(params, state, status | FAULTS["nonfinite"])
    worst = float(np.max(np.abs(fw)))
    if worst > params.force_max:  # the force and the moment scaled: their direction kept
        k = params.force_max / worst
        force, nz = force * k, nz * k
        fw = np.clip(fw * k, -params.force_max, params.force_max)
        status |= FAULTS["saturated"]
    new = [min(max(lh + dt * r, lo), hi) for lh, r in ((lx, rates[0]), (ly, rates[1]))]
    if not _finite(*new):
        return _safe(params, state, status | FAULTS["nonfinite"])
    return StepCommand(status, float(force[0]), float(force[1]), nz, tuple(map(float, fw)),
                       new[0], new[1], tuple(float(v) for v in nxt))


def motor_duty(params: Params, velocity: tuple[float, float], psi: float, psidot: float,
               wheel_forces: tuple[float, ...]) -> tuple[int, tuple[float, ...]]:
    """The motors' duty cycles, as ``omip_motor_duty`` computes them.

    Parameters
    ----------
    params : Params
        The robot (its motor constants and ``L``).
    velocity : tuple of float
        The platform velocity ``(xdot, ydot)`` [m/s], world frame.
    psi, psidot : float
        The heading [rad] and its rate [rad/s].
    wheel_forces : tuple of float
        The wheel forces wanted [N] (a command's ``F_w``).

    Returns
    -------
    status : int
        0, ``FAULTS["saturated"]`` (a duty cycle was clipped) or ``FAULTS["nonfinite"]``.
    duty : tuple of float
        The duty cycles, in [-1, 1] (zeros for a non-finite input).
    """
    n = artifacts.wheel_count()
    if not _finite(*velocity, psi, psidot, *wheel_forces):
        return FAULTS["nonfinite"], (0.0,) * n
    duty, sat = artifacts.function("motor_command")(list(wheel_forces), list(velocity), psi,
                                                    psidot, params.port_vector("motor_command"))
    return (FAULTS["saturated"] if float(sat) > 0 else 0,
            tuple(float(d) for d in np.asarray(duty).ravel()))
