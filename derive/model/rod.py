r"""Free-body diagram of the rod: Newton at the COG and the moment balance about the COG.

The rod (mass ``m``, transverse inertia ``I`` about its COG ``G``) is held at the rotary
point ``O`` by the joint, which exerts the reaction force ``R`` at ``O`` and a viscous
friction couple. Gravity acts at ``G``::

        G  <- m g (down)
         \
          \  l
           \
            O  <- R = (H, V) from the joint, friction couple -c * angle'
"""

from __future__ import annotations

import sympy as sp

from derive.model import symbols as S

E_Z = sp.Matrix([0, 0, 1])


def newton_residual(G: sp.Matrix, R: sp.Matrix, mass: sp.Expr = S.m,
                    grav: sp.Expr = S.g) -> sp.Matrix:
    """``R + weight - m G''`` (zero on solutions): Newton's second law at the COG."""
    return R - mass * grav * E_Z - mass * G.diff(S.t, 2)


def moment_about_cog(G: sp.Matrix, O: sp.Matrix, R: sp.Matrix) -> sp.Matrix:
    """Moment about ``G`` of the reaction force ``R`` applied at ``O``."""
    return (O - G).cross(R)


def planar_moment_residual(G: sp.Matrix, O: sp.Matrix, R: sp.Matrix, e_n: sp.Matrix,
                           angle: sp.Expr, inertia: sp.Expr = S.I,
                           friction: sp.Expr = S.c) -> sp.Expr:
    """Moment balance about the COG for rotation about the fixed axis ``e_n``.

    For planar motion the rod's angular momentum about ``G`` is ``I angle' e_n``, so the
    balance reads ``I angle'' = e_n . ((O - G) x R) - c angle'``; returned as
    ``rhs - lhs``.
    """
    torque = (e_n.T * moment_about_cog(G, O, R))[0]
    return torque - friction * angle.diff(S.t) - inertia * angle.diff(S.t, 2)
