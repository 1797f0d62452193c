"""Checks of the printed model equations (Eqs. 1-29, 46-47) against the derivation.

Each ``eqN`` function compares printed equation N (``derive.paper``) with what the
derivation units produce and returns a :class:`derive.verdict.Verdict`. Nothing here feeds a
printed equation back into the derivation.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import sympy as sp

from derive import feedback, geometry, planar, rod, sensor, wheels
from derive import paper as P
from derive import symbols as S
from derive.verdict import Kind, Verdict, proportional, residual, small_angle_order, zero_check

CHECKS: dict[str, Callable[[], Verdict]] = {}


def _check(key: str) -> Callable:
    def deco(fn: Callable[[], Verdict]) -> Callable[[], Verdict]:
        CHECKS[key] = cache(fn)  # pure: the report and the tests share one evaluation
        return fn
    return deco


@cache
def _geo() -> geometry.JointGeometry:
    return geometry.derive()


@cache
def _plane(name: str, paper_assumption: bool = False) -> planar.PlanarModel:
    return planar.paper_model(name) if paper_assumption else planar.derive(name)


def _same_equation(key: str, printed_eq: sp.Eq, derived_residual: sp.Expr, kind: Kind,
                   what: str, assumption: str = "", general: sp.Expr | None = None
                   ) -> Verdict:
    """Verdict from a proportionality test of a printed and a derived residual.

    When ``general`` (the derived residual without the assumption) is given, it is also
    checked that the printed form does *not* hold without the assumption.
    """
    ok, ratio = proportional(residual(printed_eq), derived_residual)
    if not ok:
        return Verdict(key, Kind.FAILS, f"ratio printed/derived = {ratio}: not constant",
                       correct=f"{sp.simplify(derived_residual)} = 0")
    method = f"printed residual = ({ratio}) x derived residual of the {what} (sympy cancel)"
    if general is not None:
        ok_general, _ = proportional(residual(printed_eq), general)
        if ok_general:
            return Verdict(key, Kind.EXACT, method + "; holds without the assumption too")
        method += "; fails with the assumption lifted (I, c, k symbolic)"
    return Verdict(key, kind, method, assumption=assumption)


def _zero(key: str, exprs: list[sp.Expr], what: str, kind: Kind = Kind.EXACT,
          assumption: str = "", detail: str = "") -> Verdict:
    checks = tuple(zero_check(e) for e in exprs)
    bad = [c for c in checks if not c.zero]
    if bad:
        return Verdict(key, Kind.FAILS, f"{what}: counterexample", checks=checks,
                       counterexample=f"at {bad[0].point}: printed - derived = {bad[0].value}")
    methods = sorted({c.method for c in checks})
    return Verdict(key, kind, f"{what}: printed - derived {', '.join(methods)}",
                   assumption=assumption, detail=detail, checks=checks)


# --- Eqs. 1-4: geometry ----------------------------------------------------------------------

@_check("1")
def eq1() -> Verdict:
    """tan^2 theta from the rod direction (cos theta = d_z)."""
    return _zero("1", [_geo().tan2_theta - P.printed(1).eqs[0].rhs],
                 "tan^2(theta) = (d_x^2 + d_y^2)/d_z^2 of the unit rod vector")


def _eq_l_plane(key: str, derived: sp.Expr, cos_proj: sp.Expr) -> Verdict:
    eqs = P.printed(int(key)).eqs
    first = eqs[0].rhs.subs(P.theta, sp.acos(_geo().cos_theta))
    # Both sides are positive lengths, so comparing squares is equivalent (and provable).
    return _zero(key, [derived**2 - first**2, derived**2 - eqs[1].rhs ** 2],
                 f"squares of |projection of l d| on the plane and of both printed forms "
                 f"(positive, cos {cos_proj.func}, cos theta > 0)")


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
    orders = [small_angle_order(_geo().l_xz - S.l), small_angle_order(_geo().l_yz - S.l)]
    bb = sp.Symbol("beta", real=True)
    series = sp.series(_geo().l_xz.subs({S.alpha: 0}).subs(S.beta, bb), bb, 0, 4).removeO()
    if min(orders) < 2:
        return Verdict("4", Kind.FAILS, f"error of order {min(orders)}")
    return Verdict("4", Kind.FIRST_ORDER,
                   "series in eps (alpha, beta -> eps alpha, eps beta): "
                   f"error O(eps^{min(orders)})",
                   detail=f"l_xz = {series} + ... at alpha = 0; exact when the rod stays in "
                          "the plane (l_xz = l at beta = 0)")


# --- Eqs. 5-9: Newton-Euler of rod and platform ------------------------------------------------

def _cog_3d() -> sp.Matrix:
    return sp.Matrix([S.x, S.y, 0]) + S.l * geometry.rod_direction(S.alpha, S.beta)


def _newton_component(key: str, axis: int, what: str) -> Verdict:
    """Newton at the COG, one component: the printed equation vs the 3-D rod's Newton."""
    printed = P.printed(int(key))
    G = _cog_3d()
    R = sp.Matrix([S.H_x, sp.Symbol("H_y", real=True), S.V_r])
    derived = rod.newton_residual(G, R)[axis]
    exact = residual(printed.eqs[0]).subs(P.l_xz_t, _geo().l_xz).doit()
    # second derivatives of square roots: the exact reduction handles them; simplify is slow
    chk = zero_check(exact - derived, simplify=False)
    if not chk.zero:
        return Verdict(key, Kind.FAILS, f"{what}: printed residual - derived",
                       counterexample=f"at {chk.point}: {chk.value}")
    order = small_angle_order(residual(printed.approx[0]) - derived)
    return Verdict(key, Kind.EXACT,
                   f"{what}: printed residual (l_xz from the geometry) - residual of the 3-D "
                   f"rod's Newton {chk.method}",
                   detail=f"'~=' form (l for l_xz): error O(eps^{order}) in the 3-D model, "
                          "exact in the planar model (beta = 0)", checks=(chk,))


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
    """Eq. 8 repeats Eq. 6."""
    v = CHECKS["6"]()
    return Verdict("8", v.kind, "identical to Eq. 6: " + v.method, detail=v.detail,
                   checks=v.checks)


@_check("7")
def eq7() -> Verdict:
    """Moment about the COG: the y moment of the joint reaction in 3-D, and the planar balance."""
    G = _cog_3d()
    O = sp.Matrix([S.x, S.y, 0])
    R = sp.Matrix([S.H_x, sp.Symbol("H_y", real=True), S.V_r])
    torque_y = (O - G).cross(R)[1]
    printed = P.printed(7)
    rhs = printed.eqs[0].rhs.subs(P.l_xz_t, _geo().l_xz)
    chk = zero_check(rhs - torque_y)
    ok, ratio = proportional(residual(printed.approx[0]), _plane("xz").rod_moment)
    if not (chk.zero and ok):
        return Verdict("7", Kind.FAILS, "moment balance differs",
                       counterexample=str(chk.point))
    return Verdict("7", Kind.EXACT,
                   f"right side - y moment of the joint reaction about the COG (3-D) "
                   f"{chk.method}; '~=' form = ({ratio}) x planar moment balance",
                   detail="left side I alpha'' + c alpha' is the planar rate of angular momentum; "
                          "exact for a point-mass rod (I = 0) in 3-D", checks=(chk,))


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
    CHECKS[_key] = cache(lambda k=_key, p=_plane_name, w=_which, a=_assume: _planar_eq(k, p, w, a))


# --- Eqs. 16-20: wheels --------------------------------------------------------------------

def _balance_eqs(fx: sp.Expr, fy: sp.Expr) -> list[sp.Expr]:
    """Derived balance residuals in the printed order: moment, x force, y force."""
    B = wheels.derive().balance
    f = sp.Matrix([S.F1, S.F2, S.F3])
    net = B * f
    return [S.L * net[2], net[0] - fx, net[1] - fy]


def _eq_balance(key: str, fx: sp.Expr, fy: sp.Expr, order: tuple[int, int, int]) -> Verdict:
    derived = _balance_eqs(fx, fy)
    printed = P.printed(int(key)).eqs
    ratios = []
    for p_eq, idx in zip(printed, order, strict=True):
        ok, ratio = proportional(residual(p_eq), derived[idx])
        if not ok:
            return Verdict(key, Kind.FAILS, f"balance row differs: ratio {ratio}")
        ratios.append(str(ratio))
    return Verdict(key, Kind.EXACT, "each printed row = (" + ", ".join(ratios) +
                   ") x the derived moment / force balance of three omni-wheels at 90, -30, "
                   "210 deg with counter-clockwise drive directions")


@_check("16")
def eq16() -> Verdict:
    """Balance for motion along x."""
    return _eq_balance("16", S.F_x, 0, (0, 1, 2))


@_check("18")
def eq18() -> Verdict:
    """Balance for motion along y."""
    return _eq_balance("18", 0, S.F_y, (0, 2, 1))


def _eq_alloc(key: str, fx: sp.Expr, fy: sp.Expr) -> Verdict:
    printed = P.PRINTED[key]
    derived = wheels.derive().wheel_forces(fx, fy)
    diffs = [sp.simplify(p.rhs - d) for p, d in zip(printed.eqs, derived, strict=True)]
    if all(dd == 0 for dd in diffs):
        return Verdict(key, Kind.EXACT, "printed wheel forces - inverse of the derived "
                       "balance (zero yaw moment) simplify to 0")
    forces = sp.Matrix([p.rhs for p in printed.eqs])
    net = wheels.derive().platform_force(forces).subs({S.F_x: 0, S.F_y: 1, S.L: sp.Rational(1, 5)})
    test = {S.F_x: 0, S.F_y: 1}
    return Verdict(
        key, Kind.FAILS, "printed wheel forces - derived do not vanish",
        correct="; ".join(f"F{i + 1} = {sp.nsimplify(d)}" for i, d in enumerate(derived)),
        counterexample=(f"F_x = 0, F_y = 1 N: printed forces {[str(f.subs(test)) for f in forces]}"
                        f" give net (F_x, F_y, yaw) = ({', '.join(f'{float(v):.4f}' for v in net)})"
                        " instead of (0, 1, 0)"))


@_check("17")
def eq17() -> Verdict:
    """Wheel forces for F_x alone."""
    return _eq_alloc("17", S.F_x, 0)


for _reading in ("1/3", "1/sqrt3"):
    CHECKS[f"19:{_reading}"] = cache(lambda r=_reading: _eq_alloc(f"19:{r}", 0, S.F_y))
    CHECKS[f"20:{_reading}"] = cache(lambda r=_reading: _eq_alloc(f"20:{r}", S.F_x, S.F_y))


# --- Eqs. 23-29: feedback linearization ------------------------------------------------------

@_check("23")
def eq23() -> Verdict:
    """Platform acceleration from the rod equation."""
    fl = feedback.derive()
    full = _plane("xz")
    xdd = S.x.diff(S.t, 2)
    general = sp.solve(full.eq_rod, xdd)[0]
    v = _zero("23", [P.printed(23).eqs[0].rhs - fl.platform_acc_from_rod],
              "x'' solved from the derived rod equation (cos alpha != 0)",
              kind=Kind.ASSUMPTION, assumption="3")
    if v.kind is Kind.ASSUMPTION and zero_check(P.printed(23).eqs[0].rhs - general).zero:
        return Verdict("23", Kind.EXACT, v.method)
    return v


@_check("24")
def eq24() -> Verdict:
    """The force in terms of alpha'' and alpha'' in terms of the force."""
    fl = feedback.derive()
    mdl = _plane("xz", True)
    xdd = S.x.diff(S.t, 2)
    first = residual(P.printed(24).eqs[0])
    derived_first = mdl.eq_platform.subs(xdd, fl.platform_acc_from_rod)
    ok, ratio = proportional(first, derived_first)
    v = _zero("24", [P.printed(24).eqs[1].rhs - fl.angle_acc],
              f"first form = ({ratio}) x derived platform equation with Eq. 23 substituted; "
              "second form: alpha'' solved from the derived model", kind=Kind.ASSUMPTION,
              assumption="3")
    return v if ok else Verdict("24", Kind.FAILS, f"first form: ratio {ratio}")


def _printed_u_phi() -> tuple[sp.Expr, sp.Expr]:
    e = P.printed(26).eqs
    return S.l * e[0].rhs, e[1].rhs


@_check("25")
def eq25() -> Verdict:
    """Alpha'' = u/l + phi with u and phi of Eq. 26."""
    u, phi = _printed_u_phi()
    rhs = P.printed(25).eqs[0].rhs.subs({P.u: u, P.phi: phi})
    return _zero("25", [rhs - feedback.derive().angle_acc],
                 "u/l + phi (printed Eq. 26) vs derived alpha''", kind=Kind.ASSUMPTION,
                 assumption="3")


@_check("26")
def eq26() -> Verdict:
    """The split of alpha'' into u/l (force, gravity) and phi (velocity)."""
    fl = feedback.derive()
    u, phi = _printed_u_phi()
    return _zero("26", [u - fl.u, phi - fl.phi],
                 "printed u and phi vs the derived split of l alpha'' = u + l phi by powers of l",
                 kind=Kind.ASSUMPTION, assumption="3",
                 detail="the split is the one that keeps both u and phi free of l")


@_check("27")
def eq27() -> Verdict:
    """x1 = alpha, x2 = alpha': x1' = x2."""
    e = P.printed(27).eqs[0]
    return _zero("27", [residual(e)], "definition x1 = alpha, x2 = alpha'")


@_check("28")
def eq28() -> Verdict:
    """x2' = u/l + phi."""
    u, phi = _printed_u_phi()
    e = P.printed(28).eqs[0]
    return _zero("28", [e.rhs.subs({P.u: u, P.phi: phi}) - feedback.derive().angle_acc],
                 "u/l + phi vs derived alpha''", kind=Kind.ASSUMPTION, assumption="3")


@_check("29")
def eq29() -> Verdict:
    """The force that realizes u."""
    fl = feedback.derive()
    law = fl.force_law.subs(fl.u_sym, P.u)
    return _zero("29", [P.printed(29).eqs[0].rhs - law],
                 "printed F_x(u) vs the derived inverse of u(F_x) (singular at cos alpha = 0)")


# --- Eqs. 46-47: sensor --------------------------------------------------------------------

def _eq_sensor(key: str, volt: sp.Symbol) -> Verdict:
    derived = sensor.angle_from_voltage(v=volt)
    printed = P.printed(int(key)).eqs[0].rhs
    general = zero_check(printed - derived)
    v = _zero(key, [printed - derived.subs(S.span, sp.pi / 3)],
              "printed vs linear potentiometer interpolation with travel Theta = pi/3",
              kind=Kind.ASSUMPTION,
              assumption="a linear potentiometer whose travel V_min..V_max spans pi/3 rad "
                         "(+-30 deg), upright at mid-travel",
              detail=f"10-bit ADC over that travel: {float(sensor.resolution(10)):.3e} rad a step")
    if general.zero:
        return Verdict(key, Kind.EXACT, v.method)
    return v


CHECKS["46"] = cache(lambda: _eq_sensor("46", S.V_pot))
CHECKS["47"] = cache(lambda: _eq_sensor("47", P.Vy))

