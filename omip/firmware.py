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

from omip import artifacts
from omip.params import Params

__all__ = ["FAULTS", "StepCommand", "StepReference", "StepState", "control_step",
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
    """

    alpha: float
    alphadot: float
    beta: float
    betadot: float
    lhat_x: float
    lhat_y: float
    psi: float = 0.0
    psidot: float = 0.0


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
        The updated, projected estimates [m].
    """

    status: int
    F_x: float
    F_y: float
    N_z: float
    F_w: tuple[float, ...] = field(default=())
    lhat_x: float = 0.0
    lhat_y: float = 0.0


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _safe(params: Params, state: StepState, status: int) -> StepCommand:
    def held(v: float) -> float:
        return min(max(v, params.l_min), params.l_max) if math.isfinite(v) else params.l_min
    return StepCommand(status, 0.0, 0.0, 0.0, (0.0,) * artifacts.wheel_count(),
                       held(state.lhat_x), held(state.lhat_y))


def control_step(params: Params, state: StepState, reference: StepReference | None = None,
                 dt: float = 0.01) -> StepCommand:
    """One control period, as ``omip_control_step`` computes it.

    Parameters
    ----------
    params : Params
        The controller's parameters (``omip_params``; validated on construction, so
        ``OMIP_FAULT_PARAMS`` cannot occur).
    state : StepState
        The measurements and estimates.
    reference : StepReference, optional
        The references (default: upright, heading 0).
    dt : float, optional
        The period [s] of the l^ update, finite and >= 0.

    Returns
    -------
    StepCommand
        The status and the command.
    """
    ref = reference or StepReference()
    inputs = (*(getattr(state, f) for f in StepState.__dataclass_fields__), *ref.alpha_r,
              *ref.beta_r, ref.psi_r, dt)
    if not _finite(*inputs) or dt < 0:
        return _safe(params, state, FAULTS["nonfinite"])
    if abs(state.alpha) > params.angle_limit or abs(state.beta) > params.angle_limit:
        return _safe(params, state, FAULTS["envelope"])
    status = 0
    lo, hi = params.l_min, params.l_max
    if not (lo <= state.lhat_x <= hi and lo <= state.lhat_y <= hi):
        status |= FAULTS["projected"]
    lx, ly = min(max(state.lhat_x, lo), hi), min(max(state.lhat_y, lo), hi)
    law, p = artifacts.function("backstepping"), params.port_vector("backstepping")
    plane = [law([a, rate, lh], list(r), p) for a, rate, lh, r in (
        (state.alpha, state.alphadot, lx, ref.alpha_r),
        (state.beta, state.betadot, ly, ref.beta_r))]
    force = np.array([float(out[0]) for out in plane])
    rates = [float(out[1]) for out in plane]
    nz = float(artifacts.function("yaw_control")([state.psi, state.psidot], ref.psi_r,
                                                  params.port_vector("yaw_control")))
    body = np.asarray(artifacts.function("world_to_body")(force, state.psi)).ravel()
    fw = np.asarray(artifacts.function("wheel_forces")([*body, nz], params.L)).ravel()
    if not _finite(*force, nz, *fw, *rates):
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
                       new[0], new[1])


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
