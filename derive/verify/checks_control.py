"""Checks of the printed controller and its proofs (Eqs. 30-45) against the design.

The design (``derive.control.backstepping``) is carried out by recipe from the derived model; here
each printed step is compared with it. The Lyapunov identities are checked along the real
closed loop (``backstepping.closed_loop_lyapunov``), not along the paper's Eq. 38.
"""

from __future__ import annotations

from collections.abc import Callable

import sympy as sp

from derive.control import backstepping as BS
from derive.model import symbols as S
from derive.verify import paper as P
from derive.verify.verdict import Check, Kind, Verdict, register, residual, residuals_vanish

t = S.t
CHECKS: dict[str, Check] = {}
"""The controller's checks (Eqs. 23-45) by equation key."""

CLOSED_LOOP = ("along the real closed loop (model alpha''(F) of Eq. 24 with the force of "
               "Eq. 29), for a general x_r(t)")


def _state_subs() -> dict:
    """Printed plain symbols -> design quantities (state or error coordinates)."""
    d = BS.derive()
    return {P.delta: d.delta.subs({S.alpha: BS.Xe + S.x_r}), P.xe_d: d.dx_e, P.eb_d: d.de_b,
            P.V1_d: d.dV1, P.u: BS.U, P.phi: BS.Phi}


# Every name a printed relation defines (its left side, x_e, V1' ...) is replaced by the
# design's expression for that name, never by whatever the printed left side is; then each
# residual must vanish.
_compare = residuals_vanish


def _rows(number: int, *reps: dict) -> list[sp.Expr]:
    """Residuals of every printed form of ``number``, each with its own substitution."""
    eqs = P.printed(number).eqs
    reps = reps if len(reps) == len(eqs) else reps * len(eqs)
    return [residual(e).subs(r) for e, r in zip(eqs, reps, strict=True)]


def _check(key: str) -> Callable[[Check], Check]:
    return register(CHECKS, key)


def _eq30() -> Verdict:
    d = BS.derive()
    return _compare("30", _rows(30, {P.x_e: d.x_e}), "tracking error (definition)",
                    f"x_e = {d.x_e}")


def _eq31() -> Verdict:
    d = BS.derive()
    return _compare("31", _rows(31, {P.e_b: d.e_b, P.delta: d.delta}),
                    "backstepping error (definition)", f"e_b = {d.e_b}")


def _eq32() -> Verdict:
    d = BS.derive()
    return _compare("32", _rows(32, {P.delta: d.delta, P.x_e: d.x_e}),
                    "virtual control solved from V1' = -K1 x_e^2 when x2 = delta",
                    f"delta = {d.delta}", detail="needs K1 > 0 for V1' < 0")


def _eq_dxe(key: str) -> Verdict:
    d = BS.derive()
    return _compare(key, _rows(int(key), {P.xe_d: d.dx_e}),
                    "x_e' from x_e = x1 - x_r, x1' = x2 (Eq. 27) in error coordinates",
                    f"x_e' = {d.dx_e}")


def _eq34() -> Verdict:
    d = BS.derive()
    return _compare("34", [r.xreplace({P.x_e: d.x_e}) for r in _rows(34, {P.V1s: d.V1})],
                    "V1 (definition; positive definite in x_e)", f"V1 = {d.V1}")


def _eq35() -> Verdict:
    d = BS.derive()
    return _compare("35", _rows(35, _state_subs()), "each printed form vs V1' in error "
                    "coordinates", f"V1' = {d.dV1}")


def _eq36() -> Verdict:
    d = BS.derive()
    reps = {P.eb_d: d.e_b.diff(t), P.x2_d: S.alpha.diff(t, 2), P.delta_d: d.delta.diff(t),
            P.xe_d: d.x_e.diff(t)}
    return _compare("36", _rows(36, reps), "both forms vs d/dt of e_b = x2 - delta (before "
                    "using the model)", f"e_b' = {d.e_b.diff(t)}")


def _eq38() -> Verdict:
    return _compare("38", _rows(38, _state_subs()),
                    "e_b' along the design model x2' = u/l + phi (Eq. 28), error coordinates",
                    f"e_b' = {BS.derive().de_b}", kind=Kind.ASSUMPTION, assumption="3")


def _eq39() -> Verdict:
    d = BS.derive()
    rows = [r.xreplace({P.V1s: d.V1, P.e_b: d.e_b}) for r in _rows(39, {P.V2s: d.V2})]
    return _compare("39", rows, "V2 (definition; positive definite in (x_e, e_b))",
                    f"V2 = {d.V2}")


def _eq_u(key: str, derived: sp.Expr, what: str) -> Verdict:
    subs = {**_state_subs(), P.u: derived}
    return _compare(key, _rows(int(key), subs), what, f"u = {derived}",
                    detail="singular where the force law is: cos alpha = 0")


def _eq41() -> Verdict:
    d = BS.derive()
    subs = _state_subs()
    dV2_design = sp.expand(d.dV1 + BS.Eb * d.de_b)
    closed = BS.closed_loop_lyapunov()["V2"]
    rows = _rows(41, {**subs, P.V2_d: dV2_design}, {**subs, P.V2_d: dV2_design},
                 {P.V2_d: dV2_design.subs(BS.U, d.u_known)})
    return _compare("41", [*rows, closed], "the three forms vs the design's V2'; and V2' + "
                    "K1 x_e^2 + K2 e_b^2 " + CLOSED_LOOP, f"V2' = {dV2_design}",
                    kind=Kind.ASSUMPTION, assumption="3",
                    detail="needs K1, K2 > 0; x_e, e_b -> 0 exponentially (Lyapunov)")


def _eq42() -> Verdict:
    d = BS.derive()
    rows = [r.xreplace({P.V2s: d.V2, P.l_tilde: S.l - S.l_hat}) for r in _rows(42, {P.V3s: d.V3})]
    return _compare("42", rows, "V3 (definition)", f"V3 = {d.V3}",
                    detail="positive definite in (x_e, e_b, ltilde) only if lambda l > 0")


def _eq44() -> Verdict:
    d = BS.derive()
    subs = {**_state_subs(), P.l_tilde: S.l - S.l_hat, P.lt_d: -P.lhat_d}
    dV2_ad = sp.expand(d.dV1 + BS.Eb * d.de_b.subs(BS.U, d.u_adaptive))
    dV3 = d.dV3_before_update  # in terms of the symbol lhatdot, as P.lhat_d
    closed = BS.closed_loop_lyapunov()["V3"]
    rows = _rows(44, {**subs, P.V3_d: dV3, P.V2_d: dV2_ad}, {**subs, P.V3_d: dV3})
    return _compare("44", [*rows, closed], "both forms vs the design's V3' with the adaptive "
                    "law and ltilde' = -lhat' (constant l); with Eq. 45, V3' + K1 x_e^2 + "
                    "K2 e_b^2 " + CLOSED_LOOP, f"V3' = {dV3}", kind=Kind.ASSUMPTION,
                    assumption="3",
                    detail="V3' <= 0 gives bounded (x_e, e_b, lhat) and, by Barbalat, "
                           "x_e, e_b -> 0; it does not make lhat converge to l")


def _eq45() -> Verdict:
    d = BS.derive()
    return _compare("45", _rows(45, {**_state_subs(), P.lhat_d: d.lhat_dot}),
                    "update law solved from cancelling the ltilde terms of V3'",
                    f"lhat' = {d.lhat_dot}", detail="needs lambda > 0")


_check("30")(_eq30)
_check("31")(_eq31)
_check("32")(_eq32)
_check("33")(lambda: _eq_dxe("33"))
_check("34")(_eq34)
_check("35")(_eq35)
_check("36")(_eq36)
_check("37")(lambda: _eq_dxe("37"))
_check("38")(_eq38)
_check("39")(_eq39)
_check("40")(lambda: _eq_u("40", BS.derive().u_known,
                          "known-l law solved from V2' = -K1 x_e^2 - K2 e_b^2"))
_check("41")(_eq41)
_check("42")(_eq42)
_check("43")(lambda: _eq_u("43", BS.derive().u_adaptive,
                          "certainty equivalence: l -> lhat in the known-l law"))
_check("44")(_eq44)
_check("45")(_eq45)
