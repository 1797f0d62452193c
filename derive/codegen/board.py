"""The robot's board constants for a firmware: ``c/omip_board.h``.

What a firmware needs beyond the controller to fill ``omip_fixed.h``'s inputs from its
sensors: the control period and the rates' filter, Eq. 46 as a map from volts (derived by
:func:`derive.model.sensor.angle_from_voltage` with the robot's travel), the heading gyro,
and the odometry of the wheel encoders (the least-squares inverse of the rims' speeds, the
transpose of the wheel layout's balance map). Every number is the robot file's or derived
from it; the firmware types none.
"""

from __future__ import annotations

import sympy as sp

from derive.codegen import spec as SP
from derive.codegen.banner import fill
from derive.model import symbols as S
from derive.model.robot import Robot

__all__ = ["odometry", "render"]


def _c(value: sp.Expr) -> str:
    """A C double literal that round-trips the exact value."""
    number = float(sp.N(value, 30))
    text = repr(number)
    return text if any(c in text for c in ".e") else text + ".0"


def odometry(robot: Robot) -> sp.Matrix:
    """The body-frame displacement and heading change per rim travel: ``3 x n``.

    A rim's speed is its wheel's unit force's share of the body's wrench dotted with the
    body's twist (virtual power): ``ds = G^T (dx_b, dy_b, dpsi)`` with ``G`` the balance
    map's Jacobian. With three or more wheels ``G G^T`` is invertible (the layout's check);
    its least-squares inverse is ``(G G^T)^-1 G``.

    Parameters
    ----------
    robot : Robot
        The robot (its wheel layout and ``L``).

    Returns
    -------
    sympy.Matrix
        ``3 x n``, the robot's ``L`` substituted.
    """
    _, balance = SP.wheel_expressions(robot)
    forces = SP.wheel_symbols(robot.layout().count)
    G = sp.Matrix(balance).jacobian(sp.Matrix(forces)).subs(S.L, robot.value("platform.L"))
    return (G * G.T).inv() * G


def _q(value: sp.Expr, frac: int) -> int:
    """``value 2^frac`` rounded to nearest, exactly (half away from zero)."""
    scaled = sp.sympify(value) * 2**frac
    r = sp.floor(sp.Abs(scaled) + sp.Rational(1, 2))
    return int(r) * (1 if scaled >= 0 else -1)


def _odometry_frac(per_edge: sp.Matrix) -> int:
    """The largest Q up to 40 whose rounded entries of ``per_edge`` all fit in 32 bits."""
    for frac in range(40, -1, -1):
        if all(abs(_q(e, frac)) <= 2**31 - 1 for e in per_edge):
            return frac
    raise ValueError("an odometry entry is beyond 2^31 even in Q0")


def _rows(matrix: sp.Matrix, cell) -> str:
    """A C initializer's rows, continued lines of a macro."""
    rows, cols = matrix.shape
    return "\n".join("    { " + ", ".join(cell(matrix[i, k]) for k in range(cols)) + " }"
                     + ("," if i < rows - 1 else "") + " \\" for i in range(rows))


def render(robot: Robot) -> dict[str, bytes]:
    """``c/omip_board.h`` for ``robot``.

    Parameters
    ----------
    robot : Robot
        The robot generated for.

    Returns
    -------
    dict
        ``{"c/omip_board.h": bytes}``.
    """
    v = robot.value
    angle = SP.sensor_expression(robot).subs({S.V_min: v("sensor.v_min"),
                                              S.V_max: v("sensor.v_max")})
    slope = sp.diff(angle, S.V_pot)
    n = robot.layout().count
    rim = 2 * sp.pi * v("wheels.radius") / (4 * v("sensor.encoder_cpr") * v("motors.gear_ratio"))
    rows = odometry(robot)
    bits, vref = v("sensor.adc_bits"), v("sensor.adc_vref")
    step = vref / 2**bits
    gyro = (S.V_pot - v("sensor.gyro_zero")) / v("sensor.gyro_sensitivity")
    ts, tau = v("virtual.sample_time"), v("virtual.rate_tau")
    per_edge = rows * rim
    frac = _odometry_frac(per_edge)
    ints = {"POT_PER_CODE": _q(slope * step, 32),
            "POT_AT_CODE0": _q(angle.subs(S.V_pot, step / 2), 32),
            "GYRO_PER_CODE": _q(sp.diff(gyro, S.V_pot) * step, 32),
            "GYRO_AT_CODE0": _q(gyro.subs(S.V_pot, step / 2), 32),
            "RATE_HZ": _q(1 / ts, 0), "RATE_TAU_US": _q(tau * 10**6, 0)}
    text = fill("omip_board.h.in", {
        "ROBOT": robot.name, "N_WHEELS": n,
        "ANGLES": ", ".join(sp.sstr(a) for a in robot.angles_deg),
        "SAMPLE_TIME": _c(v("virtual.sample_time")), "RATE_TAU": _c(v("virtual.rate_tau")),
        "POT_RAD_PER_V": _c(slope), "POT_RAD_AT_0V": _c(angle.subs(S.V_pot, 0)),
        "V_MIN": _c(v("sensor.v_min")), "V_MAX": _c(v("sensor.v_max")),
        "GYRO_ZERO": _c(v("sensor.gyro_zero")),
        "GYRO_SENSITIVITY": _c(v("sensor.gyro_sensitivity")),
        "ENCODER_CPR": v("sensor.encoder_cpr"), "RIM_M_PER_COUNT": _c(rim),
        "ODOMETRY": _rows(rows, _c), "ADC_BITS": bits, "ADC_VREF": _c(vref),
        "ODOMETRY_FRAC": frac, "ODOMETRY_Q": _rows(per_edge, lambda e: str(_q(e, frac))),
        **ints})
    return {"c/omip_board.h": text.encode()}
