"""Free-body diagram of the platform (OMP): translation along an axis, and its heading.

The platform (mass ``M``) is driven by the wheel force ``F``, resisted by viscous friction
``k s'`` and pushed by the rod through the joint with ``-R_h`` (Newton's third law)::

     -R_h <- [  M  ] -> F        k s' opposes the motion

Heading (top view): the wheels are fixed to the platform, so their net force ``(F_bx, F_by)``
and moment ``N_z`` act in the body frame, turned by the heading ``psi`` from the world frame::

          y_world   y_body
             |     /
             |    /  psi
             |   /__________ x_body
             |  /
             O------------- x_world

The rod's own inertia about the vertical is neglected (a slender rod near upright:
``m l^2 sin^2(theta)``, second order in the angles), and the rod's angles are those of the
world frame (the controller sees them so).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derive.model import symbols as S


def newton_residual(s: sp.Expr, force: sp.Expr, reaction_h: sp.Expr,
                    mass: sp.Expr = S.M, friction: sp.Expr = S.k) -> sp.Expr:
    """``F - R_h - k s' - M s''`` along one horizontal axis (zero on solutions)."""
    return force - reaction_h - friction * s.diff(S.t) - mass * s.diff(S.t, 2)


def rotation(angle: sp.Expr) -> sp.Matrix:
    """The planar rotation by ``angle`` (counter-clockwise): body to world for the heading."""
    return sp.Matrix([[sp.cos(angle), -sp.sin(angle)], [sp.sin(angle), sp.cos(angle)]])


@dataclass(frozen=True)
class YawModel:
    """The platform's heading dynamics and the body-to-world map of the wheel forces.

    Attributes
    ----------
    world_force : sympy.Matrix
        ``(F_x, F_y)`` in the world frame of the body-frame ``(F_bx, F_by)``.
    psi_ddot : sympy.Expr
        The heading acceleration from ``I_z psi'' = N_z``.
    """

    world_force: sp.Matrix
    psi_ddot: sp.Expr


def yaw_model() -> YawModel:
    """Newton-Euler of the platform about the vertical through O.

    Returns
    -------
    YawModel
        Euler's equation ``I_z psi'' = N_z`` (the only moment about the vertical through O
        is the wheels': the joint at O and gravity give none) solved for ``psi''``, and the
        rotation of the body-frame force into the world frame.
    """
    acc = sp.Symbol("psi_ddot", real=True)
    psi_ddot = sp.solve(sp.Eq(S.I_z * acc, S.N_z), acc)[0]
    return YawModel(world_force=rotation(S.psi) * sp.Matrix([S.F_bx, S.F_by]),
                    psi_ddot=psi_ddot)
