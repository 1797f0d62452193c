"""Checks of the printed model equations (Eqs. 1-29, 46-47) against the derivation.

Each ``eqN`` function compares printed equation N (``derive.verify.paper``) with what the
derivation units produce and returns a :class:`derive.verify.verdict.Verdict`; what each kind of
comparison decides is written in :mod:`derive.verify.verdict`. Every check reads the whole printed
relation (both sides), never only its right-hand side, and reads it from ``paper.PRINTED``
at call time, so a wrong variant put there is judged like the printed one. Nothing here
feeds a printed equation back into the derivation.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import sympy as sp

from derive.control import feedback_linearization as FL
from derive.model import geometry, planar, rod, sensor, wheels
from derive.model import symbols as S
from derive.verify import paper as P
from derive.verify.verdict import (
    Check,
    Kind,
    Verdict,
    counterexample_text,
    register,
    residual,
    residuals_vanish,
    same_equation,
    same_sign,
    same_system,
    small_angle_leading,
    solve_linear,
    zero_check,
)

CHECKS: dict[str, Check] = {}
"""The model's checks (Eqs. 1-22, 46-47) by equation key."""


def _check(key: str) -> Callable[[Check], Check]:
    return register(CHECKS, key)


@cache
def _geo() -> geometry.JointGeometry:
    return geometry.derive()


@cache
def _plane(name: str, paper_assumption: bool = False) -> planar.PlanarModel:
    return planar.paper_model(name) if paper_assumption else planar.derive(name)


def _same_equation(key: str, printed_eq: sp.Eq, derived_residual: sp.Expr, kind: Kind,
                   what: str, assumption: str = "", general: sp.Expr | None = None
                   ) -> Verdict:
    """Verdict from :func:`derive.verify.verdict.same_equation` of a printed and a derived residual.

    When ``general`` (the derived residual without the assumption) is given, it is also
    checked that the printed form does *not* hold without the assumption.
    """
    cmp = same_equation(residual(printed_eq), derived_residual)
    if not cmp.ok:
        return Verdict(key, Kind.FAILS, f"{what}: {cmp.how}", checks=cmp.checks,
                       correct=f"{sp.factor(derived_residual)} = 0",
                       counterexample=cmp.counterexample)
    method = f"{what}: {cmp.how} ({cmp.methods})"
    if general is not None:
        if same_equation(residual(printed_eq), general).ok:
            return Verdict(key, Kind.EXACT, method + "; holds without the assumption too",
                           checks=cmp.checks)
        method += "; fails with the assumption lifted (I, c, k symbolic)"
    return Verdict(key, kind, method, assumption=assumption, checks=cmp.checks)


_zero = residuals_vanish


def _value_of(eq: sp.Eq, sym: sp.Expr) -> sp.Expr | None:
    """The value of ``sym`` that the relation ``eq`` states, if it is linear in ``sym``."""
    return solve_linear(residual(eq), sym)


# --- Eqs. 1-4: geometry ----------------------------------------------------------------------

@_check("1")
def eq1() -> Verdict:
    """tan^2 theta from the rod direction (cos theta = d_z)."""
    exact = residual(P.printed(1).eqs[0]).subs(P.theta, sp.acos(_geo().cos_theta))
    return _zero("1", [exact], "theta = acos(d_z) of the unit rod vector d in the printed "
                 "residual", correct=f"tan^2(theta) = {sp.sstr(sp.factor(_geo().tan2_theta))}")


def _eq_l_plane(key: str, derived: sp.Expr, cos_proj: sp.Expr) -> Verdict:
    name = P.l_xz if key == "2" else P.l_yz
    values = [_value_of(e.subs(P.theta, sp.acos(_geo().cos_theta)), name)
              for e in P.printed(int(key)).eqs]
    correct = f"{name} = {sp.sstr(derived)}"
    if any(v is None for v in values):
        return Verdict(key, Kind.FAILS, f"a printed form does not state {name}",
                       correct=correct)
    # derived > 0 is continuous on the connected domain: equal squares and one sign at a
    # point make the two equal everywhere
    v = _zero(key, [derived**2 - val**2 for val in values],
              f"squares of |projection of l d| on the plane and of both printed forms "
              f"(cos {cos_proj.func}, cos theta > 0)", correct=correct)
    if v.kind is Kind.FAILS:
        return v
    sign = next((i for i, val in enumerate(values) if not same_sign(val, derived)), None)
    if sign is not None:
        return Verdict(key, Kind.FAILS, f"printed form {sign + 1} has the opposite sign",
                       correct=correct, counterexample="the printed length is negative")
    return Verdict(key, Kind.EXACT, v.method + "; the same sign at a point", checks=v.checks)


@_check("2")
def eq2() -> Verdict:
    """l_xz: length of the COG's projection on the x-z plane."""
    return _eq_l_plane("2", _geo().l_xz, S.alpha)


@_check("3")
def eq3() -> Verdict:
    """l_yz: length of the COG's projection on the y-z plane."""
    return _eq_l_plane("3", _geo().l_yz, S.beta)


@_check("4")
def eq4() -> Verdict:
    """l_xz ~= l_yz ~= l: the order of the error in the small angles."""
    derived = (_geo().l_xz, _geo().l_yz)
    errors = []
    for e, name, d in zip(P.printed(4).approx, (P.l_xz, P.l_yz), derived, strict=True):
        val = _value_of(e, name)
        errors.append(None if val is None else small_angle_leading(val - d))
    bb = sp.Symbol("beta", real=True)
    series = sp.series(_geo().l_xz.subs({S.alpha: 0}).subs(S.beta, bb), bb, 0, 4).removeO()
    correct = f"l_xz = {series} + ... at alpha = 0 (likewise l_yz)"
    bad = next((i for i, err in enumerate(errors) if err is None or err[0] < 2), None)
    if bad is not None:
        err = errors[bad]
        return Verdict("4", Kind.FAILS, "printed minus derived length: " + (
            "not a value of the length" if err is None else f"error O(eps^{err[0]})"),
            correct=correct, counterexample="" if err is None else
            f"leading error term {sp.sstr(err[1])} (eps = 1): not 0")
    order = min(err[0] for err in errors)
    return Verdict("4", Kind.FIRST_ORDER,
                   "series in eps (alpha, beta -> eps alpha, eps beta) of printed minus "
                   f"derived: error O(eps^{order})",
                   detail=f"{correct}; exact when the rod stays in the plane (l_xz = l at "
                          "beta = 0)")


# --- Eqs. 5-9: Newton-Euler of rod and platform ------------------------------------------------

def _cog_3d() -> sp.Matrix:
    return sp.Matrix([S.x, S.y, 0]) + S.l * geometry.rod_direction(S.alpha, S.beta)


def _joint_reaction() -> sp.Matrix:
    return sp.Matrix([S.H_x, sp.Symbol("H_y", real=True), S.V_r])


def _in_plane(expr: sp.Expr) -> sp.Expr:
    """``expr`` with the rod in the x-z plane: ``beta = beta' = beta'' = 0``."""
    b = S.beta
    return expr.subs({b.diff(S.t, 2): 0, b.diff(S.t): 0}).subs(b, 0)


def _approx_note(approx: sp.Expr, exact: sp.Expr) -> tuple[str, bool, sp.Expr]:
    """What the '~=' form drops: the order of its error against that of the term it keeps.

    ``approx`` is the printed '~=' residual, ``exact`` the derived residual scaled like the
    printed exact form. Returns the note, whether the '~=' form is exact in the plane
    (``beta = 0``), and the error.
    """
    err = approx - exact
    in_plane = zero_check(_in_plane(err)).zero
    err_order, err_lead = small_angle_leading(err)
    # the printed terms that carry l (the ones l_xz -> l changed), and their exact counterpart
    kept = approx - approx.subs(S.l, 0) - err
    kept_order, kept_lead = small_angle_leading(kept)
    text = f"'~=' form (l for l_xz): error O(eps^{err_order}) in the 3-D model"
    if kept_order is not None and err_order is not None and err_order <= kept_order:
        text += (f", the same order as the term it approximates ({sp.sstr(kept_lead)} at "
                 f"leading order, small quantities scaled by eps = 1): with beta != 0 it is "
                 f"no approximation, it drops {sp.sstr(sp.factor(-err_lead))} of that term")
    return text + ("; exact in the planar model (beta = 0, checked)" if in_plane else ""), \
        in_plane, err


def _newton_component(key: str, axis: int, what: str) -> Verdict:
    """Newton at the COG, one component: the printed equation vs the 3-D rod's Newton."""
    printed = P.printed(int(key))
    derived = rod.newton_residual(_cog_3d(), _joint_reaction())[axis]
    exact = residual(printed.eqs[0]).subs(P.l_xz_t, _geo().l_xz).doit()
    cmp = same_equation(exact, derived)
    correct = f"{sp.sstr(derived)} = 0"
    if not cmp.ok:
        return Verdict(key, Kind.FAILS, f"{what}: {cmp.how}", checks=cmp.checks,
                       correct=correct, counterexample=cmp.counterexample)
    scaled = cmp.ratio * derived  # = the printed exact residual (proved above)
    note, in_plane, err = _approx_note(residual(printed.approx[0]), scaled)
    if not in_plane:
        return Verdict(key, Kind.FAILS, f"{what}: the '~=' form is not exact even in the "
                       "plane (beta = 0)", correct=correct,
                       counterexample=_plane_counterexample(err))
    return Verdict(key, Kind.EXACT,
                   f"{what}: printed residual (l_xz from the geometry) vs the 3-D rod's "
                   f"Newton: {cmp.how} ({cmp.methods})", detail=note, checks=cmp.checks)


def _plane_counterexample(err: sp.Expr) -> str:
    return "beta = 0, " + counterexample_text(zero_check(_in_plane(err)), "'~=' minus exact")


@_check("5")
def eq5() -> Verdict:
    """Vertical Newton at the COG."""
    return _newton_component("5", 2, "vertical Newton at the COG")


@_check("6")
def eq6() -> Verdict:
    """Horizontal Newton at the COG."""
    return _newton_component("6", 0, "horizontal Newton at the COG")


@_check("8")
def eq8() -> Verdict:
    """Eq. 8 prints Eq. 6 again: checked again from its own printed form."""
    return _newton_component("8", 0, "horizontal Newton at the COG (Eq. 6 printed again)")


@_check("7")
def eq7() -> Verdict:
    """Moment about the COG: the y moment of the joint reaction in 3-D, and the planar balance."""
    G = _cog_3d()
    O = sp.Matrix([S.x, S.y, 0])
    torque_y = (O - G).cross(_joint_reaction())[1]
    printed = P.printed(7)
    exact = residual(printed.eqs[0]).subs(P.l_xz_t, _geo().l_xz)
    lhs = printed.eqs[0].lhs
    # the right side: exact residual minus its left side (both printed)
    chk = zero_check(lhs - exact - torque_y)
    planar_moment = _plane("xz").rod_moment
    in_plane = same_equation(_in_plane(exact.doit()), planar_moment)
    approx = same_equation(residual(printed.approx[0]), planar_moment)
    correct = f"{sp.sstr(planar_moment)} = 0 (planar)"
    if not chk.zero:
        return Verdict("7", Kind.FAILS, "right side differs from the y moment of the joint "
                       "reaction about the COG", correct=f"right side = {sp.sstr(torque_y)}",
                       counterexample=counterexample_text(chk, "difference"))
    for cmp, form in ((in_plane, "exact form at beta = 0"), (approx, "'~=' form")):
        if not cmp.ok:
            return Verdict("7", Kind.FAILS, f"{form} vs the planar moment balance: {cmp.how}",
                           correct=correct, counterexample=cmp.counterexample)
    return Verdict("7", Kind.EXACT,
                   f"right side - y moment of the joint reaction about the COG (3-D) "
                   f"{chk.method}; exact form at beta = 0 and '~=' form vs the planar moment "
                   f"balance: {approx.how}",
                   detail="the left side I alpha'' + c alpha' is checked in the plane only "
                          "(beta = 0); in 3-D only the right side is compared",
                   checks=(chk, *in_plane.checks, *approx.checks))


@_check("9")
def eq9() -> Verdict:
    """Newton for the platform."""
    return _same_equation("9", P.printed(9).eqs[0], _plane("xz").platform_newton, Kind.EXACT,
                          "platform free-body diagram")


# --- Eqs. 10-15: the planar models ---------------------------------------------------------

def _planar_eq(key: str, plane: str, which: str, assumption: bool) -> Verdict:
    mdl = _plane(plane, assumption)
    derived = mdl.eq_platform if which == "platform" else mdl.eq_rod
    general = None
    if assumption:
        full = _plane(plane)
        general = full.eq_platform if which == "platform" else full.eq_rod
    what = (f"{plane} {'platform' if which == 'platform' else 'rod moment'} equation with "
            f"V, H eliminated")
    return _same_equation(key, P.printed(int(key)).eqs[0], derived,
                          Kind.ASSUMPTION if assumption else Kind.EXACT, what,
                          assumption="3" if assumption else "", general=general)


for _key, _plane_name, _which, _assume in [
    ("10", "xz", "platform", False), ("11", "xz", "rod", False),
    ("12", "xz", "platform", True), ("13", "xz", "rod", True),
    ("14", "yz", "platform", True), ("15", "yz", "rod", True),
    ("21", "xz", "platform", True), ("22", "xz", "rod", True),
]:
    _check(_key)(lambda k=_key, p=_plane_name, w=_which, a=_assume: _planar_eq(k, p, w, a))


# --- Eqs. 16-20: wheels --------------------------------------------------------------------

def _balance_eqs(fx: sp.Expr, fy: sp.Expr) -> list[sp.Expr]:
    """Derived balance residuals: moment, x force, y force."""
    B = wheels.derive().balance
    f = sp.Matrix([S.F1, S.F2, S.F3])
    net = B * f
    return [S.L * net[2], net[0] - fx, net[1] - fy]


def _eq_balance(key: str, fx: sp.Expr, fy: sp.Expr) -> Verdict:
    derived = _balance_eqs(fx, fy)
    printed = [residual(e) for e in P.printed(int(key)).eqs]
    cmp = same_system(printed, derived)
    what = ("the printed system and the derived moment / force balance of three omni-wheels "
            f"at {wheels.angles_text()} deg with counter-clockwise drive directions")
    if not cmp.ok:
        return Verdict(key, Kind.FAILS, f"{what}: {cmp.how}", checks=cmp.checks,
                       correct="; ".join(f"{sp.sstr(d)} = 0" for d in derived),
                       counterexample=cmp.counterexample)
    return Verdict(key, Kind.ASSUMPTION, f"{what}: {cmp.how} ({cmp.methods})",
                   assumption="fig3", checks=cmp.checks)


@_check("16")
def eq16() -> Verdict:
    """Balance for motion along x."""
    return _eq_balance("16", S.F_x, 0)


@_check("18")
def eq18() -> Verdict:
    """Balance for motion along y."""
    return _eq_balance("18", 0, S.F_y)


_WHEEL_NAMES = {"17": (P.F1x, P.F2x, P.F3x), "19": (P.F1y, P.F2y, P.F3y),
                "20": (S.F1, S.F2, S.F3)}


def _eq_alloc(key: str, fx: sp.Expr, fy: sp.Expr) -> Verdict:
    printed = P.PRINTED[key]
    names = _WHEEL_NAMES[key.partition(":")[0]]
    derived = wheels.derive().wheel_forces(fx, fy)
    correct = "; ".join(f"{n} = {sp.sstr(d)}" for n, d in zip(names, derived, strict=True))
    exprs = [residual(e).xreplace(dict(zip(names, derived, strict=True))) for e in printed.eqs]
    v = _zero(key, exprs, "printed wheel forces with the inverse of the derived balance "
              "(zero yaw moment) substituted", correct, kind=Kind.ASSUMPTION,
              assumption="fig3")
    if v.kind is not Kind.FAILS:
        return v
    sol = sp.solve([residual(e) for e in printed.eqs], names, dict=True)
    if len(sol) != 1 or set(sol[0]) != set(names):
        return Verdict(key, Kind.FAILS, "the printed relations do not determine the wheel "
                       "forces", correct=correct, counterexample=v.counterexample)
    forces = sp.Matrix([sol[0][n] for n in names])
    test = {S.F_x: 0 if fx == 0 else 1, S.F_y: 1 if fy != 0 else 0}
    net = wheels.derive().platform_force(forces).subs({**test, S.L: sp.Rational(1, 5)})
    return Verdict(
        key, Kind.FAILS, "printed wheel forces - derived do not vanish", correct=correct,
        counterexample=(f"F_x = {test[S.F_x]}, F_y = {test[S.F_y]} N: printed forces "
                        f"{[str(f.subs(test)) for f in forces]} give net (F_x, F_y, yaw) = "
                        f"({', '.join(f'{float(n):.4f}' for n in net)}) instead of "
                        f"({test[S.F_x]}, {test[S.F_y]}, 0)"))


@_check("17")
def eq17() -> Verdict:
    """Wheel forces for F_x alone."""
    return _eq_alloc("17", S.F_x, 0)


for _reading in ("1/3", "1/sqrt3"):
    _check(f"19:{_reading}")(lambda r=_reading: _eq_alloc(f"19:{r}", 0, S.F_y))
    _check(f"20:{_reading}")(lambda r=_reading: _eq_alloc(f"20:{r}", S.F_x, S.F_y))


# --- Eqs. 23-29: feedback linearization ------------------------------------------------------

def _xdd() -> sp.Expr:
    return S.x.diff(S.t, 2)


def _add() -> sp.Expr:
    return S.alpha.diff(S.t, 2)


def _feedback_names() -> dict:
    """The printed names of the feedback linearization -> their derived expressions."""
    fl = FL.derive()
    return {P.u: fl.u, P.phi: fl.phi}


@_check("23")
def eq23() -> Verdict:
    """Platform acceleration from the rod equation."""
    fl = FL.derive()
    general = sp.solve(_plane("xz").eq_rod, _xdd())[0]
    r = residual(P.printed(23).eqs[0])
    v = _zero("23", [r.subs(_xdd(), fl.platform_acc_from_rod)],
              "x'' solved from the derived rod equation (cos alpha != 0), in the printed "
              "relation", f"x'' = {sp.sstr(fl.platform_acc_from_rod)}",
              kind=Kind.ASSUMPTION, assumption="3")
    if v.kind is Kind.ASSUMPTION and zero_check(r.subs(_xdd(), general)).zero:
        return Verdict("23", Kind.EXACT, v.method, checks=v.checks)
    return v


@_check("24")
def eq24() -> Verdict:
    """The force in terms of alpha'' and alpha'' in terms of the force."""
    fl = FL.derive()
    mdl = _plane("xz", True)
    derived_first = mdl.eq_platform.subs(_xdd(), fl.platform_acc_from_rod)
    cmp = same_equation(residual(P.printed(24).eqs[0]), derived_first)
    if not cmp.ok:
        return Verdict("24", Kind.FAILS, f"first form: {cmp.how}", checks=cmp.checks,
                       correct=f"{sp.sstr(sp.factor(derived_first))} = 0",
                       counterexample=cmp.counterexample)
    return _zero("24", [residual(P.printed(24).eqs[1]).subs(_add(), fl.angle_acc)],
                 f"first form vs the derived platform equation with Eq. 23 substituted: "
                 f"{cmp.how}; second form with alpha'' solved from the derived model",
                 f"alpha'' = {sp.sstr(fl.angle_acc)}", kind=Kind.ASSUMPTION, assumption="3")


@_check("25")
def eq25() -> Verdict:
    """Alpha'' = u/l + phi with the derived u and phi."""
    fl = FL.derive()
    r = residual(P.printed(25).eqs[0]).subs(_add(), fl.angle_acc).subs(_feedback_names())
    return _zero("25", [r], "derived alpha'', u and phi in the printed relation",
                 f"alpha'' = u/l + phi with u = {sp.sstr(fl.u)}, phi = {sp.sstr(fl.phi)}",
                 kind=Kind.ASSUMPTION, assumption="3")


@_check("26")
def eq26() -> Verdict:
    """The split of alpha'' into u/l (force, gravity) and phi (velocity)."""
    fl = FL.derive()
    exprs = [residual(e).subs(_feedback_names()) for e in P.printed(26).eqs]
    return _zero("26", exprs, "the derived split of l alpha'' = u + l phi by powers of l "
                 "in both printed relations", f"u = {sp.sstr(fl.u)}; phi = {sp.sstr(fl.phi)}",
                 kind=Kind.ASSUMPTION, assumption="3",
                 detail="the split is the one that keeps both u and phi free of l")


@_check("27")
def eq27() -> Verdict:
    """x1 = alpha, x2 = alpha': x1' = x2."""
    e = P.printed(27).eqs[0]
    return _zero("27", [residual(e).doit()], "definition x1 = alpha, x2 = alpha'",
                 "alpha' = alpha'")


@_check("28")
def eq28() -> Verdict:
    """x2' = u/l + phi."""
    fl = FL.derive()
    r = residual(P.printed(28).eqs[0]).subs(_add(), fl.angle_acc).subs(_feedback_names())
    return _zero("28", [r], "derived alpha'', u and phi in the printed relation",
                 "x2' = u/l + phi", kind=Kind.ASSUMPTION, assumption="3")


@_check("29")
def eq29() -> Verdict:
    """The force that realizes u."""
    fl = FL.derive()
    law = fl.force_law.subs(fl.u_sym, P.u)
    return _zero("29", [residual(P.printed(29).eqs[0]).subs(S.F_x, law)],
                 "the derived inverse of u(F_x) in the printed relation (singular at "
                 "cos alpha = 0)", f"F_x = {sp.sstr(law)}")


# --- Eqs. 46-47: sensor --------------------------------------------------------------------

def _eq_sensor(key: str, angle: sp.Expr, volt: sp.Symbol) -> Verdict:
    derived = sensor.angle_from_voltage(v=volt)
    r = residual(P.printed(int(key)).eqs[0])
    v = _zero(key, [r.subs(angle, derived.subs(S.span, sp.pi / 3))],
              "linear potentiometer interpolation with travel Theta = pi/3 in the printed "
              "relation", f"{angle.func} = {sp.sstr(derived.subs(S.span, sp.pi / 3))}",
              kind=Kind.ASSUMPTION, assumption="travel",
              detail=f"10-bit ADC over that travel: {float(sensor.resolution(10)):.3e} rad a step")
    if v.kind is not Kind.FAILS and zero_check(r.subs(angle, derived)).zero:
        return Verdict(key, Kind.EXACT, v.method, checks=v.checks)
    return v


_check("46")(lambda: _eq_sensor("46", S.alpha, S.V_pot))
_check("47")(lambda: _eq_sensor("47", S.beta, P.Vy))
