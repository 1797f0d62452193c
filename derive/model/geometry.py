"""Universal-joint geometry: the rod direction from the projection angles (Eqs. 1-4).

Sketch (rod from the rotary point O to its centre of gravity G)::

            z
            |   G = l d
            |  /
            | /  theta = angle(d, z)
            |/
            O---------- x      alpha: angle of the projection of d on x-z, from z to x
           /                   beta:  angle of the projection of d on y-z, from z to y
          y

The projection angles define the unit vector exactly: its x-z projection has
``d_x / d_z = tan(alpha)`` and its y-z projection ``d_y / d_z = tan(beta)``, so
``d = (tan a, tan b, 1) / sqrt(1 + tan^2 a + tan^2 b)`` for ``|alpha|, |beta| < pi/2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derive.model import symbols as S


@dataclass(frozen=True)
class JointGeometry:
    """The rod direction and the paper's derived lengths, as exact expressions.

    Attributes
    ----------
    d : sympy.Matrix
        Unit vector from O to the COG, in (x, y, z).
    cos_theta, tan2_theta : sympy.Expr
        Cosine of the tilt theta from the z axis and tan^2(theta).
    l_xz, l_yz : sympy.Expr
        Distances from O to the projections R_x, R_y of the COG on the x-z and y-z planes.
    """

    d: sp.Matrix
    cos_theta: sp.Expr
    tan2_theta: sp.Expr
    l_xz: sp.Expr
    l_yz: sp.Expr


def rod_direction_tan(a: sp.Expr, b: sp.Expr) -> sp.Matrix:
    """Unit vector of the rod from its definition: ``d_x/d_z = tan a``, ``d_y/d_z = tan b``."""
    v = sp.Matrix([sp.tan(a), sp.tan(b), 1])
    return v / sp.sqrt(1 + sp.tan(a) ** 2 + sp.tan(b) ** 2)


def rod_direction(a: sp.Expr, b: sp.Expr) -> sp.Matrix:
    """Unit vector of the rod for projection angles ``a`` (x-z) and ``b`` (y-z).

    :func:`rod_direction_tan` multiplied through by ``cos a cos b > 0``; the norm becomes
    ``sqrt(cos^2 b + cos^2 a sin^2 b) = sqrt(1 - sin^2 a sin^2 b)``. Same vector on
    ``|a|, |b| < pi/2``, with no ``|cos|`` for the simplifier to carry.
    """
    v = sp.Matrix([sp.sin(a) * sp.cos(b), sp.cos(a) * sp.sin(b), sp.cos(a) * sp.cos(b)])
    return v / sp.sqrt(1 - sp.sin(a) ** 2 * sp.sin(b) ** 2)


def derive(a: sp.Expr = S.alpha, b: sp.Expr = S.beta, length: sp.Expr = S.l) -> JointGeometry:
    """Derive theta, l_xz and l_yz from the rod direction (no small-angle assumption)."""
    d = rod_direction(a, b)
    cos_theta = d[2]  # d . e_z
    tan2_theta = (d[0] ** 2 + d[1] ** 2) / d[2] ** 2
    # |projection of l d on the x-z plane| and on the y-z plane
    l_xz = length * sp.sqrt(d[0] ** 2 + d[2] ** 2)
    l_yz = length * sp.sqrt(d[1] ** 2 + d[2] ** 2)
    return JointGeometry(d=d, cos_theta=cos_theta, tan2_theta=tan2_theta, l_xz=l_xz, l_yz=l_yz)


def projection_angles(d: sp.Matrix) -> tuple[sp.Expr, sp.Expr]:
    """Inverse map: the projection angles of a direction ``d`` with ``d_z > 0``."""
    return sp.atan(d[0] / d[2]), sp.atan(d[1] / d[2])
