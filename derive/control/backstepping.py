"""Backstepping and adaptive backstepping, designed by recipe (Eqs. 30-45).

The design works on the feedback-linearized plane ``x1' = x2, x2' = u/l + phi``
(``derive.control.feedback_linearization``) for a general reference ``x_r(t)``:

1. ``x_e = x1 - x_r``; the virtual control ``delta`` is what makes ``V1 = x_e^2/2`` decay as
   ``V1' = -K1 x_e^2`` if ``x2 = delta``.
2. ``e_b = x2 - delta``; ``V2 = V1 + e_b^2/2``; ``u`` is solved from
   ``V2' = -K1 x_e^2 - K2 e_b^2``.
3. Unknown ``l``: certainty equivalence ``u = -lhat S`` with ``S = -u_known / l``;
   ``V3 = V2 + ltilde^2/(2 lambda l)``; the update law is solved from the requirement that
   ``V3'`` loses its ``ltilde`` terms.

:func:`closed_loop_lyapunov` then differentiates ``V2`` and ``V3`` along the *plant*
(the model's ``alpha''`` with the force of Eq. 29), not along the design's Eq. 38.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp

from derive.control import feedback_linearization as FL
from derive.model import symbols as S

t = S.t
Xe, Eb = sp.symbols("x_e e_b", real=True)  # error coordinates
Phi = sp.Symbol("phi", real=True)           # phi(alpha, alpha') as a known function
U = sp.Symbol("u", real=True)               # the feedback-linearized input


@dataclass(frozen=True)
class Design:
    """Results of the design in error coordinates ``(x_e, e_b)`` (plain symbols ``Xe, Eb``).

    ``x_e``, ``delta``, ``e_b`` are functions of the state ``(alpha, alpha')`` and ``x_r(t)``;
    everything else is in error coordinates with ``phi`` the symbol ``Phi``.
    """

    x_e: sp.Expr
    delta: sp.Expr
    e_b: sp.Expr
    V1: sp.Expr
    dV1: sp.Expr
    dx_e: sp.Expr
    de_b: sp.Expr
    V2: sp.Expr
    u_known: sp.Expr
    bracket: sp.Expr
    u_adaptive: sp.Expr
    V3: sp.Expr
    dV3_before_update: sp.Expr
    lhat_dot: sp.Expr
    error_matrix: sp.Matrix


@cache
def derive() -> Design:
    """Carry out the design for the x-z plane (the y-z plane is the same with beta)."""
    a = S.alpha
    x1, x2 = a, a.diff(t)
    xr = S.x_r
    # Design model: x2' = u/l + phi (Eq. 28, derived in derive.control.feedback_linearization).
    plant = {x2.diff(t): U / S.l + Phi}

    # Step 1: tracking error and virtual control.
    x_e = x1 - xr
    d = sp.Symbol("delta", real=True)
    dV1_if_x2_is_d = x_e * (x_e.diff(t).subs(x2, d))
    delta = sp.solve(sp.Eq(dV1_if_x2_is_d, -S.K1 * x_e**2), d)[0]
    e_b = x2 - delta

    def errors(expr: sp.Expr) -> sp.Expr:
        # x2 first (it is the derivative of x1); delta brings x1 back, replaced next
        return sp.expand(expr.subs(x2, Eb + delta).subs(x1, Xe + xr))

    def rate(expr: sp.Expr) -> sp.Expr:
        """Time derivative along the design model, in error coordinates."""
        return errors(expr.diff(t).subs(plant))

    V1 = x_e**2 / 2
    dV1 = sp.expand(rate(V1))
    dx_e = rate(x_e)
    de_b = rate(e_b)

    # Step 2: V2 and the control law making V2' = -K1 x_e^2 - K2 e_b^2.
    V2 = V1 + e_b**2 / 2
    dV2 = sp.expand(dV1 + Eb * de_b)
    u_known = sp.solve(sp.Eq(dV2, -S.K1 * Xe**2 - S.K2 * Eb**2), U)[0]
    bracket = sp.expand(-u_known / S.l)
    if S.l in bracket.free_symbols:
        raise ArithmeticError("u/l depends on l: certainty equivalence would not apply")

    # Step 3: unknown l.
    lt = S.l - S.l_hat
    u_ad = -S.l_hat * bracket
    V3 = V2 + lt**2 / (2 * S.lam * S.l)
    dV2_ad = sp.expand(dV1 + Eb * de_b.subs(U, u_ad))
    lhd = sp.Symbol("lhatdot", real=True)
    dV3 = sp.expand(dV2_ad + lt * (-lhd) / (S.lam * S.l))  # l constant: ltilde' = -lhat'
    lhat_dot = sp.solve(sp.Eq(dV3, -S.K1 * Xe**2 - S.K2 * Eb**2), lhd)[0]

    # Closed-loop error dynamics of the known-l case.
    de_b_closed = sp.expand(de_b.subs(U, u_known))
    A = sp.Matrix([[dx_e.diff(Xe), dx_e.diff(Eb)], [de_b_closed.diff(Xe), de_b_closed.diff(Eb)]])
    return Design(x_e=x_e, delta=delta, e_b=e_b, V1=V1, dV1=dV1, dx_e=dx_e, de_b=de_b, V2=V2,
                  u_known=u_known, bracket=bracket, u_adaptive=u_ad, V3=V3,
                  dV3_before_update=dV3,
                  lhat_dot=sp.factor(lhat_dot), error_matrix=A)


def in_state(expr: sp.Expr, design: Design) -> sp.Expr:
    """Express a design quantity (in ``Xe, Eb, Phi``) through the plant state."""
    return expr.subs({Xe: design.x_e, Eb: design.e_b, Phi: FL.derive().phi})


@cache
def closed_loop_lyapunov() -> dict[str, sp.Expr]:
    """``V2' + K1 x_e^2 + K2 e_b^2`` and ``V3' + K1 x_e^2 + K2 e_b^2`` along the real loop.

    The plant is the model's ``alpha''(F)`` (Eq. 24, derived), driven by the force of the
    derived inverse (Eq. 29) with ``u`` from the control law; ``l^`` follows the update law.
    Both residuals (returned as built; ``exact_zero.zero_check`` decides them) should be
    identically zero for every ``x_r(t)``.
    """
    des = derive()
    fl = FL.derive()
    a = S.alpha
    add = a.diff(t, 2)
    out = {}
    for name, u_law, V in (("V2", des.u_known, des.V2), ("V3", des.u_adaptive, des.V3)):
        force = fl.force_law.subs(fl.u_sym, in_state(u_law, des))
        alpha_dd = fl.angle_acc.subs(S.F_x, force)
        reps = {add: alpha_dd, S.l_hat.diff(t): in_state(des.lhat_dot, des)}
        dV = V.diff(t).subs(reps)
        target = S.K1 * des.x_e**2 + S.K2 * des.e_b**2
        out[name] = dV + target
    return out


def error_eigenvalues() -> list[sp.Expr]:
    """Eigenvalues of the known-l error dynamics ``(x_e, e_b)' = A (x_e, e_b)``."""
    return list(derive().error_matrix.eigenvals())


def platform_drift() -> dict[str, sp.Expr]:
    """Final platform velocity under the known-l loop, to first order, for ``x_r = 0``.

    From Eq. 23 linearized, ``x'' = g alpha - l alpha''``, so
    ``x'(inf) - x'(0) = g int_0^inf alpha dt + l alpha'(0)``; with ``z = (x_e, e_b)``,
    ``z' = A z`` gives ``int_0^inf z dt = -A^-1 z(0)``.
    """
    des = derive()
    a0, ad0 = sp.symbols("alpha_0 alphadot_0", real=True)
    z0 = sp.Matrix([a0, ad0 + S.K1 * a0])  # x_e = alpha, e_b = alpha' + K1 alpha at x_r = 0
    integral = -des.error_matrix.inv() * z0
    dv = sp.factor(sp.simplify(S.g * integral[0] + S.l * ad0))
    return {"alpha_0": a0, "alphadot_0": ad0, "delta_velocity": dv}
