"""Free-body diagram of the platform (OMP) translating in the horizontal plane.

The platform (mass ``M``) is driven by the wheel force ``F``, resisted by viscous friction
``k s'`` and pushed by the rod through the joint with ``-R_h`` (Newton's third law)::

     -R_h <- [  M  ] -> F        k s' opposes the motion
"""

from __future__ import annotations

import sympy as sp

from derive.model import symbols as S


def newton_residual(s: sp.Expr, force: sp.Expr, reaction_h: sp.Expr,
                    mass: sp.Expr = S.M, friction: sp.Expr = S.k) -> sp.Expr:
    """``F - R_h - k s' - M s''`` along one horizontal axis (zero on solutions)."""
    return force - reaction_h - friction * s.diff(S.t) - mass * s.diff(S.t, 2)
