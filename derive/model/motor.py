r"""DC motors from the wheel force down to the PWM duty cycle.

Each omni-wheel is driven by a DC motor through a gearbox. For a wheel whose drive force is
``f`` (along its drive direction) and whose rim moves at ``s`` along the same direction::

    wheel torque     tau_w = f r_w                      (radius r_w)
    motor torque     tau_m = g tau_w / N_g               (gear ratio N_g, gear factor g)
    current          i     = tau_m / K_t                 (torque constant K_t)
    motor speed      w_m   = N_g s / r_w
    voltage          v     = R_a i + K_t w_m             (winding resistance, back-EMF)
    duty cycle       d     = v / V_s, clipped to [-1, 1] (supply V_s)

The gearbox loses a fraction ``1 - eta`` of the power that goes *through* it, whichever way it
flows. Driving (``f s > 0``: the motor pushes the wheel along its motion) the motor gives
``tau_m w_m = f s / eta``, so ``g = 1/eta``; braking (``f s < 0``: the wheel's force is against
its motion and the wheel drives the gearbox) the motor receives only ``eta`` of the wheel's
power, ``tau_m w_m = eta f s``, so ``g = eta``. The textbook ``g = 1/eta`` in both would have
the gearbox *create* power when braking (``tau_m w_m - f s = f s (1/eta - 1) > 0`` with
``f s < 0``). The regime turns over the rim speeds ``|s| <= GEAR_BAND`` (``c`` below goes
linearly from -1 to 1), where no power flows at standstill and the model stays continuous::

    c = clamp(s / GEAR_BAND, -1, 1),  g f = f + a f |c| + b |f| c,
    a = (1 - eta)^2 / (2 eta),  b = (1 - eta^2) / (2 eta)

so ``g = 1/eta`` when ``f`` and ``c = +-1`` share their sign, ``g = eta`` when they do not, and
``g = 1`` at ``s = 0``; the gearbox's loss ``tau_m w_m - f s = f s (g - 1)`` is never negative
(:func:`derive.verify.robot_checks.motor_energy_balance` decides it region by region). ``g``
lies in ``[eta, 1/eta]`` and is positive, so the force has the sign of the motor's torque and
the chain inverts in closed form (:meth:`MotorChain.force_at`).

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
from derive.symbolic.clip import clip

GEAR_BAND = sp.Rational(1, 128)
"""The rim speed [m/s], about 8 mm/s, over which the gearbox turns from braking to driving (a
modelling choice, like a gear-loss model's velocity threshold): the force changes by up to
``(1/eta - eta) f`` across twice it, so a narrower band makes the model stiffer and the
fixed-point duty's error bound larger (that bound grows with ``1 / GEAR_BAND``). A power of
two, so that the fixed point scales the speed by a shift."""


def gear_coefficients() -> tuple[sp.Expr, sp.Expr]:
    """``(a, b)`` of ``g f = f + a f |c| + b |f| c`` from the efficiency ``eta``."""
    return (1 - S.eta) ** 2 / (2 * S.eta), (1 - S.eta**2) / (2 * S.eta)


def gear_regime(speed: sp.Expr) -> sp.Expr:
    """``c = clamp(s / GEAR_BAND, -1, 1)``: -1 moving backwards, 1 forwards, linear between."""
    return clip(speed / GEAR_BAND, -1, 1)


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
        """The force a duty cycle gives at the rim speed ``speed`` (the chain inverted).

        The voltage gives the current, hence the motor's torque and the lossless force
        ``T = tau_m N_g / r_w = g f``; ``g > 0``, so ``f`` has the sign of ``T`` and
        ``f = max(T, 0) / (1 + a|c| + b c) + min(T, 0) / (1 + a|c| - b c)``.
        """
        current = (duty * S.V_s - S.K_t * self.motor_speed) / S.R_a
        lossless = S.K_t * current * S.N_g / S.r_w
        a, b = gear_coefficients()
        c = gear_regime(self.speed)
        return (clip(lossless, 0, sp.oo) / (1 + a * sp.Abs(c) + b * c)
                + clip(lossless, -sp.oo, 0) / (1 + a * sp.Abs(c) - b * c))

    @property
    def gear_loss(self) -> sp.Expr:
        """The power the gearbox loses, ``tau_m w_m - f s`` [W] (never negative)."""
        return self.motor_torque * self.motor_speed - self.force * self.speed


def chain() -> MotorChain:
    """The motor chain of one wheel, from its force and rim speed.

    Returns
    -------
    MotorChain
        Wheel torque, motor torque, current, motor speed, voltage and duty cycle.
    """
    f, s = sp.symbols("f s", real=True)
    tau_w = f * S.r_w
    a, b = gear_coefficients()
    c = gear_regime(s)
    tau_m = (f + a * f * sp.Abs(c) + b * sp.Abs(f) * c) * S.r_w / S.N_g  # g tau_w / N_g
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
