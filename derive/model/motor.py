r"""DC motors from the wheel force down to the PWM duty cycle.

Each omni-wheel is driven by a DC motor through a gearbox. For a wheel whose drive force is
``f`` (along its drive direction) and whose rim moves at ``s`` along the same direction::

    wheel torque     tau_w = f r_w                      (radius r_w)
    motor torque     tau_m = tau_w / (eta N_g)           (gear ratio N_g, efficiency eta)
    current          i     = tau_m / K_t                 (torque constant K_t)
    motor speed      w_m   = N_g s / r_w
    voltage          v     = R_a i + K_t w_m             (winding resistance, back-EMF)
    duty cycle       d     = v / V_s, clipped to [-1, 1] (supply V_s)

The rim speed comes from the omni-wheel kinematics: the contact point of a wheel at
``r_i = L (cos phi_i, sin phi_i)`` moves at ``v_b + psi' z x r_i`` (body-frame platform
velocity ``v_b``, heading rate ``psi'``); along the drive direction ``u_i`` (the
counter-clockwise tangent, ``z x r_i = L u_i``) that is ``s_i = u_i . v_b + L psi'``, i.e.
``s = B^T (v_bx, v_by, L psi')`` with the wheels' balance ``B``: the same matrix maps wheel
forces to the wheels' wrench and the platform's twist to the wheels' speeds (virtual work).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derive.model import symbols as S
from derive.model.wheels import WheelLayout, drive_direction


@dataclass(frozen=True)
class MotorChain:
    """One wheel's motor, every quantity in terms of its force ``f`` and rim speed ``s``.

    Attributes
    ----------
    force, speed : sympy.Symbol
        The wheel's drive force [N] and rim speed along its drive direction [m/s].
    wheel_torque, motor_torque, current, motor_speed, voltage, duty : sympy.Expr
        The chain, in order; ``duty`` before saturation.
    """

    force: sp.Symbol
    speed: sp.Symbol
    wheel_torque: sp.Expr
    motor_torque: sp.Expr
    current: sp.Expr
    motor_speed: sp.Expr
    voltage: sp.Expr
    duty: sp.Expr

    def force_at(self, duty: sp.Expr) -> sp.Expr:
        """The force a duty cycle gives at the rim speed ``speed`` (the chain inverted)."""
        return sp.solve(sp.Eq(self.duty, duty), self.force)[0]


def chain() -> MotorChain:
    """The motor chain of one wheel, from its force and rim speed.

    Returns
    -------
    MotorChain
        Wheel torque, motor torque, current, motor speed, voltage and duty cycle.
    """
    f, s = sp.symbols("f s", real=True)
    tau_w = f * S.r_w
    tau_m = tau_w / (S.eta * S.N_g)
    current = tau_m / S.K_t
    w_m = S.N_g * s / S.r_w
    voltage = S.R_a * current + S.K_t * w_m
    return MotorChain(force=f, speed=s, wheel_torque=tau_w, motor_torque=tau_m,
                      current=current, motor_speed=w_m, voltage=voltage,
                      duty=voltage / S.V_s)


def rim_speeds(layout: WheelLayout, v_body: sp.Matrix, psi_rate: sp.Expr) -> sp.Matrix:
    """The wheels' rim speeds along their drive directions, from the contact kinematics.

    Parameters
    ----------
    layout : WheelLayout
        The wheels (their angles).
    v_body : sympy.Matrix
        The platform's velocity in the body frame.
    psi_rate : sympy.Expr
        The heading rate.

    Returns
    -------
    sympy.Matrix
        ``u_i . (v_b + psi' z x r_i)``, one speed per wheel (equal to
        ``B^T (v_bx, v_by, L psi')``: checked by :mod:`derive.verify.robot_checks`).
    """
    speeds = []
    for phi in layout.angles:
        r = S.L * sp.Matrix([sp.cos(phi), sp.sin(phi)])
        contact = sp.Matrix([v_body[0] - psi_rate * r[1], v_body[1] + psi_rate * r[0]])
        speeds.append((drive_direction(phi).T * contact)[0])
    return sp.Matrix(speeds)
