"""The heading loop: hold the platform's heading ``psi`` with the wheels' yaw moment.

The paper leaves the heading free. The wheels push along directions fixed to the body, so a
heading that drifts turns every commanded force; the controller therefore holds ``psi`` and
turns the commanded world-frame force into the body frame before the allocation.

From ``I_z psi'' = N_z`` (:func:`derive.model.platform.yaw_model`), the moment that gives the
chosen second-order error dynamics
``e'' + 2 yaw_zeta yaw_wn e' + yaw_wn^2 e = 0`` (``e = psi - psi_r``, a constant
reference) is found by solving the model for ``N_z``: feedback linearization, exact here.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp

from derive.model import platform
from derive.model import symbols as S


@dataclass(frozen=True)
class YawLaw:
    """The heading law and the body-frame command.

    Attributes
    ----------
    moment : sympy.Expr
        ``N_z`` in the plain symbols ``psi, psidot, psi_r`` and the parameters.
    state : tuple of sympy.Symbol
        ``(psi, psidot)`` as plain symbols.
    body_force : sympy.Matrix
        The body-frame ``(F_bx, F_by)`` that realizes a world-frame ``(F_x, F_y)`` at the
        heading ``psi``.
    characteristic : sympy.Expr
        The closed loop's characteristic polynomial in ``s``.
    """

    moment: sp.Expr
    state: tuple
    body_force: sp.Matrix
    characteristic: sp.Expr


@cache
def derive() -> YawLaw:
    """Solve the heading dynamics for the moment that places both poles at ``yaw_wn``.

    Returns
    -------
    YawLaw
        The law, its plain state symbols, the world-to-body map and the closed-loop
        characteristic polynomial.
    """
    psi, psidot = sp.symbols("psi psidot", real=True)
    model = platform.yaw_model()
    target = -S.yaw_wn**2 * (psi - S.psi_r) - 2 * S.yaw_zeta * S.yaw_wn * psidot
    moment = sp.solve(sp.Eq(model.psi_ddot, target), S.N_z)[0]
    # closed loop: e'' = psi''(N_z = moment); characteristic polynomial of e
    s, e = sp.symbols("s e")
    closed = model.psi_ddot.subs(S.N_z, moment).subs(psi, e + S.psi_r)
    char = sp.expand(s**2 - closed.subs({psidot: s, e: 1}).diff(s) * s
                     - closed.subs({psidot: 0, e: 1}))
    inverse = platform.rotation(psi).T  # rotation matrices are orthogonal
    return YawLaw(moment=moment, state=(psi, psidot),
                  body_force=inverse * sp.Matrix([S.F_x, S.F_y]), characteristic=char)
