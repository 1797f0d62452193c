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

from dataclasses import dataclass
from functools import cache

import sympy as sp

from derive import backstepping as BS
from derive import feedback
from derive import symbols as S
from derive.tidy import collect_in


@dataclass(frozen=True)
class Staged:
    """The closed loop as named intermediate quantities, then the outputs.

    ``definitions`` are ``(symbol, expression)`` in order, each using the state, the
    reference, the parameters and earlier symbols: ``phi``, the errors ``x_e, e_b``, the
    design's bracket ``B`` (``u = -lhat B``, Eq. 43), ``rho = lhat/l`` and ``alphaddot``
    (``u/l + phi``, which the platform's acceleration reuses). Code generators
    emit them as named temporaries, so the generated code follows the design's structure
    instead of an expanded form: fewer operations, and the division by ``l`` does not wait
    for the angle's sine and cosine.
    """

    definitions: tuple[tuple[sp.Symbol, sp.Expr], ...]
    outputs: tuple[sp.Expr, ...]
    state: tuple[sp.Symbol, ...]
    reference: tuple[sp.Symbol, ...]

    def expanded(self) -> tuple[sp.Expr, ...]:
        """The outputs with every definition substituted (plain expressions)."""
        outs = list(self.outputs)
        for sym, expr in reversed(self.definitions):
            outs = [o.xreplace({sym: expr}) for o in outs]
        return tuple(outs)


@cache
def staged_closed_loop() -> Staged:
    """``(x', alpha', xdot', alphadot', lhat', F, x_e, e_b)`` in terms of ``phi, x_e, e_b, B``.

    Plain symbols: states ``(x, alpha, xdot, alphadot, lhat)``, reference ``(alpha_r,
    alphadot_r, alphaddot_r)``.
    """
    des, fl = BS.derive(), feedback.derive()
    x, a, xd, ad, lh = sp.symbols("x alpha xdot alphadot lhat", real=True)
    r0, r1, r2 = sp.symbols("alpha_r alphadot_r alphaddot_r", real=True)
    t = S.t
    plain = {S.x_r.diff(t, 2): r2, S.x_r.diff(t): r1, S.x_r: r0, S.x.diff(t): xd,
             S.alpha.diff(t): ad, S.alpha: a, S.x: x, S.l_hat: lh}
    # sin(2a), cos(2a), tan(a) in terms of sin(a), cos(a): two transcendental calls in all
    trig = {sp.tan(a): sp.sin(a) / sp.cos(a)}

    def state_form(e: sp.Expr) -> sp.Expr:
        return sp.expand_trig(e.subs(plain)).subs(trig)

    phi, xe, eb, br, rho = sp.symbols("phi x_e e_b B rho", real=True)
    errors = {BS.Xe: xe, BS.Eb: eb, BS.Phi: phi}
    definitions = ((phi, state_form(fl.phi)), (xe, des.x_e.subs(plain)),
                   (eb, sp.expand(des.e_b.subs(plain).subs(a, xe + r0))),
                   (br, des.bracket.subs(errors).subs(plain)), (rho, lh / S.l))
    # the adaptive law is u = -lhat B and l^' = lambda e_b B: checked, not assumed
    if sp.expand(des.u_adaptive + S.l_hat * des.bracket) != 0:
        raise ArithmeticError("the adaptive law is not -lhat * bracket")
    gain = sp.cancel(des.lhat_dot / (BS.Eb * des.bracket))
    if gain.free_symbols & {BS.Xe, BS.Eb, BS.Phi}:
        raise ArithmeticError("the update law is not proportional to e_b * bracket")
    u = -lh * br
    add = sp.Symbol("alphaddot", real=True)
    definitions += ((add, -rho * br + phi),)  # u/l + phi, rho = lhat/l known before the angle
    alpha_acc = add
    x_acc = state_form(fl.platform_acc_from_rod.subs(S.alpha.diff(t, 2), add))
    force = state_form(fl.force_law.subs(fl.u_sym, u))
    outputs = (xd, ad, x_acc, alpha_acc, gain * eb * br, force, xe, eb)
    # grouped by the state-dependent quantities: parameter combinations stay together
    atoms = [*(sym for sym, _ in definitions), sp.sin(a), sp.cos(a), x, a, xd, ad, lh,
             r0, r1, r2]
    definitions = tuple((sym, collect_in(e, atoms)) for sym, e in definitions)
    outputs = tuple(collect_in(e, atoms) for e in outputs)
    return Staged(definitions, outputs, (x, a, xd, ad, lh), (r0, r1, r2))


@cache
def planar_closed_loop() -> tuple[tuple[sp.Expr, ...], tuple[sp.Symbol, ...],
                                  tuple[sp.Symbol, ...]]:
    """The outputs of :func:`staged_closed_loop`, expanded; the states and the reference."""
    st = staged_closed_loop()
    return st.expanded(), st.state, st.reference
