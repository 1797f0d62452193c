"""The planar closed loop (paper plant + adaptive backstepping), simplified jointly.

Composing the generated controller with the generated plant evaluates the force law and
then the plant's response to it. Under assumption (3) and with the controller's ``M, m, g``
equal to the plant's, the feedback linearization cancels exactly (Eqs. 24-29): with the force
of Eq. 29 for the input ``u``, the plant gives ``alpha'' = u/l + phi`` whatever ``lhat``
is, and the platform follows from the rod equation (Eq. 23). This unit writes the closed loop
in that form; the composition check lives in ``tests/derive/control/test_closed_loop.py``.

State ``(x, alpha, xdot, alphadot, lhat)``; the known-l controller is ``lhat = l`` held.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp

from derive.control import backstepping as BS
from derive.control import feedback_linearization as FL
from derive.model import symbols as S
from derive.symbolic.tidy import collect_in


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


_X, _A, _XD, _AD, _LH = sp.symbols("x alpha xdot alphadot lhat", real=True)
_REF = sp.symbols("alpha_r alphadot_r alphaddot_r", real=True)
_PLAIN = {S.x_r.diff(S.t, 2): _REF[2], S.x_r.diff(S.t): _REF[1], S.x_r: _REF[0],
          S.x.diff(S.t): _XD, S.alpha.diff(S.t): _AD, S.alpha: _A, S.x: _X, S.l_hat: _LH}
_ATOMS = [sp.sin(_A), sp.cos(_A), _X, _A, _XD, _AD, _LH, *_REF]


def _state_form(e: sp.Expr) -> sp.Expr:
    # sin(2a), cos(2a), tan(a) in terms of sin(a), cos(a): two transcendental calls in all
    return sp.expand_trig(e.subs(_PLAIN)).subs({sp.tan(_A): sp.sin(_A) / sp.cos(_A)})


def _collected(definitions: tuple, outputs: tuple, state: tuple) -> Staged:
    # grouped by the state-dependent quantities: parameter combinations stay together
    atoms = [*(sym for sym, _ in definitions), *_ATOMS]
    return Staged(tuple((sym, collect_in(e, atoms)) for sym, e in definitions),
                  tuple(collect_in(e, atoms) for e in outputs), state, _REF)


@cache
def staged_controller() -> Staged:
    """The adaptive law ``(F, lhat', x_e, e_b)`` in stages ``phi, x_e, e_b, B``.

    Plain symbols: state ``(alpha, alphadot, lhat)``, reference ``(alpha_r, alphadot_r,
    alphaddot_r)``; the known-l law is ``lhat = l``.
    """
    des, fl = BS.derive(), FL.derive()
    phi, xe, eb, br = sp.symbols("phi x_e e_b B", real=True)
    errors = {BS.Xe: xe, BS.Eb: eb, BS.Phi: phi}
    definitions = ((phi, _state_form(fl.phi)), (xe, des.x_e.subs(_PLAIN)),
                   (eb, sp.expand(des.e_b.subs(_PLAIN).subs(_A, xe + _REF[0]))),
                   (br, des.bracket.subs(errors).subs(_PLAIN)))
    # the adaptive law is u = -lhat B and l^' = lambda e_b B: checked, not assumed
    if sp.expand(des.u_adaptive + S.l_hat * des.bracket) != 0:
        raise ArithmeticError("the adaptive law is not -lhat * bracket")
    gain = sp.cancel(des.lhat_dot / (BS.Eb * des.bracket))
    if gain.free_symbols & {BS.Xe, BS.Eb, BS.Phi}:
        raise ArithmeticError("the update law is not proportional to e_b * bracket")
    force = _state_form(fl.force_law.subs(fl.u_sym, -_LH * br))
    return _collected(definitions, (force, gain * eb * br, xe, eb), (_A, _AD, _LH))


@cache
def staged_closed_loop() -> Staged:
    """``(x', alpha', xdot', alphadot', lhat', F, x_e, e_b)`` of the closed loop, in stages.

    The controller's stages, then ``rho = lhat/l`` and ``alphaddot = u/l + phi =
    phi - rho B``. Plain symbols: states ``(x, alpha, xdot, alphadot, lhat)``, reference ``(alpha_r,
    alphadot_r, alphaddot_r)``.
    """
    ctrl = staged_controller()
    force, lhat_dot, xe, eb = ctrl.outputs
    phi, _, _, br = (sym for sym, _ in ctrl.definitions)
    rho, add = sp.symbols("rho alphaddot", real=True)
    # rho = lhat/l does not wait for the angle's sine and cosine
    definitions = (*ctrl.definitions, (rho, _LH / S.l), (add, -rho * br + phi))
    x_acc = _state_form(FL.derive().platform_acc_from_rod.subs(
        S.alpha.diff(S.t, 2), add))
    return _collected(definitions, (_XD, _AD, x_acc, add, lhat_dot, force, xe, eb),
                      (_X, _A, _XD, _AD, _LH))


@cache
def planar_closed_loop() -> tuple[tuple[sp.Expr, ...], tuple[sp.Symbol, ...],
                                  tuple[sp.Symbol, ...]]:
    """The outputs of :func:`staged_closed_loop`, expanded; the states and the reference."""
    st = staged_closed_loop()
    return st.expanded(), st.state, st.reference
