r"""Omni-wheel platform: force and moment balance of three wheels 120 degrees apart (Eqs. 16-20).

Top view (the paper's Fig. 3): wheel 1 sits on the +y axis, wheels 2 and 3 at -30 and
210 degrees. Each omni-wheel pushes only along its drive direction, the counter-clockwise
tangent ``(-sin phi_i, cos phi_i)`` of the circle of radius ``L`` (its rollers let it slide
freely along the axle)::

                 y
          <-F1   1          F1 > 0 points along -x
                 |
                 O------ x
               /   \
             3       2      wheel 2 at -30 deg, wheel 3 at 210 deg
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp

from derive.model import symbols as S

WHEEL_ANGLES = (sp.pi / 2, -sp.pi / 6, sp.pi + sp.pi / 6)
"""Angular positions phi_i of wheels 1, 2, 3, counter-clockwise from +x."""


def angles_text() -> str:
    """The wheel angles in degrees as reports write them.

    Returns
    -------
    str
        E.g. ``"90, -30, 210"`` for :data:`WHEEL_ANGLES`.
    """
    return ", ".join(sp.sstr(sp.nsimplify(a * 180 / sp.pi)) for a in WHEEL_ANGLES)


@dataclass(frozen=True)
class WheelModel:
    """The linear maps between wheel forces and the platform's net force and yaw moment.

    Attributes
    ----------
    balance : sympy.Matrix
        3x3 matrix ``B`` with ``(F_x, F_y, N_z / L) = B (F1, F2, F3)``.
    allocation : sympy.Matrix
        3x2 matrix ``A`` with ``(F1, F2, F3) = A (F_x, F_y)`` for zero yaw moment.
    """

    balance: sp.Matrix
    allocation: sp.Matrix

    def platform_force(self, f123: sp.Matrix) -> sp.Matrix:
        """``(F_x, F_y, N_z)`` from the three wheel forces (``N_z`` the yaw moment about O)."""
        out = self.balance * f123
        return sp.Matrix([out[0], out[1], S.L * out[2]])

    def wheel_forces(self, fx: sp.Expr, fy: sp.Expr) -> sp.Matrix:
        """Wheel forces that produce ``(fx, fy)`` with no yaw moment."""
        return self.allocation * sp.Matrix([fx, fy])


def drive_direction(phi: sp.Expr) -> sp.Matrix:
    """Unit drive direction of a wheel at angular position ``phi`` (CCW tangent)."""
    return sp.Matrix([-sp.sin(phi), sp.cos(phi)])


@cache
def derive() -> WheelModel:
    """Balance of forces (x, y) and of the moment about O, and its inverse at zero moment."""
    rows_x, rows_y, rows_n = [], [], []
    for phi in WHEEL_ANGLES:
        pos = S.L * sp.Matrix([sp.cos(phi), sp.sin(phi)])
        u = drive_direction(phi)
        rows_x.append(u[0])
        rows_y.append(u[1])
        rows_n.append(sp.simplify((pos[0] * u[1] - pos[1] * u[0]) / S.L))  # (r x u)_z / L
    B = sp.Matrix([rows_x, rows_y, rows_n]).applyfunc(sp.nsimplify)
    A = sp.simplify(B.inv()[:, :2])
    return WheelModel(balance=B, allocation=A)
