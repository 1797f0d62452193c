"""Potentiometer angle sensor at the universal joint (Eqs. 46-47).

A linear potentiometer maps its mechanical travel linearly to voltage. If the travel from
``V_min`` to ``V_max`` spans the angle ``Theta`` and upright sits at mid-travel
``V0 = (V_min + V_max)/2``, then ``angle = Theta (V - V0) / (V_max - V_min)``. ``Theta`` is a
property of the hardware, not derivable: the paper's printed form implies ``Theta = pi/3``.
"""

from __future__ import annotations

import sympy as sp

from derive.model import symbols as S


def angle_from_voltage(v: sp.Expr = S.V_pot, v_min: sp.Expr = S.V_min,
                       v_max: sp.Expr = S.V_max, travel: sp.Expr = S.span) -> sp.Expr:
    """Angle from a linear potentiometer by interpolation between the two end stops."""
    # Linear map through (V_min, -travel/2) and (V_max, +travel/2).
    slope = travel / (v_max - v_min)
    return -travel / 2 + slope * (v - v_min)


def resolution(bits: int, travel: sp.Expr = sp.pi / 3) -> sp.Expr:
    """Angle of one ADC step when ``V_min..V_max`` fills ``bits`` bits exactly."""
    return travel / (2**bits - 1)
