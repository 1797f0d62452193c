"""The planar closed loop (paper plant + adaptive backstepping), simplified jointly.

Composing the generated controller with the generated plant evaluates the force law and
then the plant's response to it. Under assumption (3) and with the controller's ``M, m, g``
equal to the plant's, the feedback linearization cancels exactly (Eqs. 24-29): with the force
of Eq. 29 for the input ``u``, the plant gives ``alpha'' = u/l + phi`` whatever ``lhat``
is, and the platform follows from the rod equation (Eq. 23). This unit writes the closed loop
in that form; the composition check lives in ``tests/test_closed_loop.py``.

State ``(x, alpha, xdot, alphadot, lhat)``; the known-l controller is ``lhat = l`` held.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from derive import backstepping as BS
from derive import feedback
from derive import symbols as S


@cache
def planar_closed_loop() -> tuple[tuple[sp.Expr, ...], tuple[sp.Symbol, ...],
                                  tuple[sp.Symbol, ...]]:
    """``(x', alpha', xdot', alphadot', lhat', F, x_e, e_b)``, the states and the reference.

    Plain symbols: states ``(x, alpha, xdot, alphadot, lhat)``, reference ``(alpha_r,
    alphadot_r, alphaddot_r)``.
    """
    des, fl = BS.derive(), feedback.derive()
    x, a, xd, ad, lh = sp.symbols("x alpha xdot alphadot lhat", real=True)
    r0, r1, r2 = sp.symbols("alpha_r alphadot_r alphaddot_r", real=True)
    t = S.t
    plain = {S.x_r.diff(t, 2): r2, S.x_r.diff(t): r1, S.x_r: r0, S.x.diff(t): xd,
             S.alpha.diff(t): ad, S.alpha: a, S.x: x, S.l_hat: lh}
    u = BS.in_state(des.u_adaptive, des)
    alpha_acc = u / S.l + fl.phi
    x_acc = fl.platform_acc_from_rod.subs(S.alpha.diff(t, 2), alpha_acc)
    force = fl.force_law.subs(fl.u_sym, u)
    exprs = (xd, ad, x_acc, alpha_acc, BS.in_state(des.lhat_dot, des), force, des.x_e,
             des.e_b)
    # sin(2a), cos(2a), tan(a) in terms of sin(a), cos(a): two transcendental calls in all
    trig = {sp.tan(a): sp.sin(a) / sp.cos(a)}
    return (tuple(sp.expand_trig(e.subs(plain)).subs(trig) for e in exprs),
            (x, a, xd, ad, lh), (r0, r1, r2))
