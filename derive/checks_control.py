"""Checks of the printed controller and its proofs (Eqs. 30-45) against the design.

The design (``derive.backstepping``) is carried out by recipe from the derived model; here
each printed step is compared with it. The Lyapunov identities are checked along the real
closed loop (``backstepping.closed_loop_lyapunov``), not along the paper's Eq. 38.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import sympy as sp

from derive import backstepping as BS
from derive import paper as P
from derive import symbols as S
from derive.verdict import Kind, Verdict, zero_check

t = S.t
CHECKS: dict[str, Callable[[], Verdict]] = {}

CLOSED_LOOP = ("along the real closed loop (model alpha''(F) of Eq. 24 with the force of "
               "Eq. 29), for a general x_r(t)")


def _state_subs() -> dict:
    """Printed plain symbols -> design quantities (state or error coordinates)."""
    d = BS.derive()
    return {P.delta: d.delta.subs({S.alpha: BS.Xe + S.x_r}), P.xe_d: d.dx_e, P.eb_d: d.de_b,
            P.V1_d: d.dV1, P.u: BS.U, P.phi: BS.Phi}


def _compare(key: str, pairs: list[tuple[sp.Expr, sp.Expr]], what: str,
             kind: Kind = Kind.EXACT, assumption: str = "", detail: str = "") -> Verdict:
    checks = tuple(zero_check(p - q) for p, q in pairs)
    bad = [c for c in checks if not c.zero]
    if bad:
        return Verdict(key, Kind.FAILS, f"{what}: printed and derived differ", checks=checks,
                       counterexample=f"at {bad[0].point}: printed - derived = {bad[0].value}")
    methods = ", ".join(sorted({c.method for c in checks}))
    return Verdict(key, kind, f"{what}: printed - derived {methods}", assumption=assumption,
                   detail=detail, checks=checks)


def _reg(key: str, fn: Callable[[], Verdict]) -> None:
    CHECKS[key] = cache(fn)


def _eq30() -> Verdict:
    d = BS.derive()
    return _compare("30", [(P.printed(30).eqs[0].rhs, d.x_e)], "tracking error (definition)")


def _eq31() -> Verdict:
    d = BS.derive()
    rhs = P.printed(31).eqs[0].rhs.subs(P.delta, d.delta)
    return _compare("31", [(rhs, d.e_b)], "backstepping error (definition)")


def _eq32() -> Verdict:
    d = BS.derive()
    rhs = P.printed(32).eqs[0].rhs.subs(P.x_e, d.x_e)
    return _compare("32", [(rhs, d.delta)],
                    "virtual control solved from V1' = -K1 x_e^2 when x2 = delta",
                    detail="needs K1 > 0 for V1' < 0")


def _eq_dxe(key: str) -> Verdict:
    return _compare(key, [(P.printed(int(key)).eqs[0].rhs, BS.derive().dx_e)],
                    "x_e' from x_e = x1 - x_r, x1' = x2 (Eq. 27) in error coordinates")


def _eq34() -> Verdict:
    return _compare("34", [(P.printed(34).eqs[0].rhs.subs(P.x_e, BS.derive().x_e),
                            BS.derive().V1)], "V1 (definition; positive definite in x_e)")


def _eq35() -> Verdict:
    d = BS.derive()
    subs = _state_subs()
    pairs = [(e.rhs.subs(subs), d.dV1) for e in P.printed(35).eqs]
    return _compare("35", pairs, "each printed form vs V1' in error coordinates")


def _eq36() -> Verdict:
    d = BS.derive()
    a = S.alpha
    reps = {P.x2_d: a.diff(t, 2), P.delta_d: d.delta.diff(t), P.xe_d: d.x_e.diff(t)}
    pairs = [(e.rhs.subs(reps), d.e_b.diff(t)) for e in P.printed(36).eqs]
    return _compare("36", pairs, "both forms vs d/dt of e_b = x2 - delta (before using the model)")


def _eq38() -> Verdict:
    rhs = P.printed(38).eqs[0].rhs.subs(_state_subs())
    return _compare("38", [(rhs, BS.derive().de_b)],
                    "e_b' along the design model x2' = u/l + phi (Eq. 28), error coordinates",
                    kind=Kind.ASSUMPTION, assumption="3")


def _eq39() -> Verdict:
    d = BS.derive()
    rhs = P.printed(39).eqs[0].rhs.subs({P.V1s: d.V1, P.e_b: d.e_b})
    return _compare("39", [(rhs, d.V2)], "V2 (definition; positive definite in (x_e, e_b))")


def _eq_u(key: str, derived: sp.Expr, what: str) -> Verdict:
    rhs = P.printed(int(key)).eqs[0].rhs.subs(_state_subs())
    return _compare(key, [(rhs, derived)], what,
                    detail="singular where the force law is: cos alpha = 0")


def _eq41() -> Verdict:
    d = BS.derive()
    subs = _state_subs()
    e = P.printed(41).eqs
    dV2_design = sp.expand(d.dV1 + BS.Eb * d.de_b)
    closed = BS.closed_loop_lyapunov()["V2"]
    pairs = [(e[0].rhs.subs(subs), dV2_design), (e[1].rhs.subs(subs), dV2_design),
             (e[2].rhs, dV2_design.subs(BS.U, d.u_known)), (closed, 0)]
    return _compare("41", pairs, "the three forms vs the design's V2'; and V2' + K1 x_e^2 + "
                    "K2 e_b^2 " + CLOSED_LOOP, kind=Kind.ASSUMPTION, assumption="3",
                    detail="needs K1, K2 > 0; x_e, e_b -> 0 exponentially (Lyapunov)")


def _eq42() -> Verdict:
    d = BS.derive()
    rhs = P.printed(42).eqs[0].rhs.subs({P.V2s: d.V2, P.l_tilde: S.l - S.l_hat})
    return _compare("42", [(rhs, d.V3)], "V3 (definition)",
                    detail="positive definite in (x_e, e_b, ltilde) only if lambda l > 0")


def _eq44() -> Verdict:
    d = BS.derive()
    subs = {**_state_subs(), P.l_tilde: S.l - S.l_hat, P.lt_d: -P.lhat_d}
    e = P.printed(44).eqs
    dV2_ad = sp.expand(d.dV1 + BS.Eb * d.de_b.subs(BS.U, d.u_adaptive))
    dV3 = d.dV3_before_update  # in terms of the symbol lhatdot, as P.lhat_d
    first = e[0].rhs.subs({P.V2_d: dV2_ad}).subs(subs)
    closed = BS.closed_loop_lyapunov()["V3"]
    pairs = [(first, dV3), (e[1].rhs.subs(subs), dV3), (closed, 0)]
    return _compare("44", pairs, "both forms vs the design's V3' with the adaptive law and "
                    "ltilde' = -lhat' (constant l); with Eq. 45, V3' + K1 x_e^2 + K2 e_b^2 " +
                    CLOSED_LOOP, kind=Kind.ASSUMPTION, assumption="3",
                    detail="V3' <= 0 gives bounded (x_e, e_b, lhat) and, by Barbalat, "
                           "x_e, e_b -> 0; it does not make lhat converge to l")


def _eq45() -> Verdict:
    rhs = P.printed(45).eqs[0].rhs.subs(_state_subs())
    return _compare("45", [(rhs, BS.derive().lhat_dot)],
                    "update law solved from cancelling the ltilde terms of V3'",
                    detail="needs lambda > 0")


_reg("30", _eq30)
_reg("31", _eq31)
_reg("32", _eq32)
_reg("33", lambda: _eq_dxe("33"))
_reg("34", _eq34)
_reg("35", _eq35)
_reg("36", _eq36)
_reg("37", lambda: _eq_dxe("37"))
_reg("38", _eq38)
_reg("39", _eq39)
_reg("40", lambda: _eq_u("40", BS.derive().u_known,
                         "known-l law solved from V2' = -K1 x_e^2 - K2 e_b^2"))
_reg("41", _eq41)
_reg("42", _eq42)
_reg("43", lambda: _eq_u("43", BS.derive().u_adaptive,
                         "certainty equivalence: l -> lhat in the known-l law"))
_reg("44", _eq44)
_reg("45", _eq45)
