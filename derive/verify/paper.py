"""The paper's printed equations, as data, keyed by equation number.

Source: T. D. Viet, P. T. Doan, H. Giang, H. K. Kim, S. B. Kim, "Control of a 2-DOF
omnidirectional mobile inverted pendulum", J. Mech. Sci. Technol. 26(9) (2012) 2921-2928,
DOI 10.1007/s12206-012-0710-2; transcribed from ``shared/paper/EQUATIONS.md``.

Nothing in the derivation imports this module: these are what the derivation is checked
against. Each entry keeps the printed text and the SymPy form; equations printed with
"~=" keep the exact and the approximate right-hand sides separately. Eqs. 19-20 carry two
readings of the extracted coefficient (1/3 as extracted, 1/sqrt(3) if a radical was lost).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp
from sympy.physics.mechanics import dynamicsymbols

from derive.model import symbols as S

a, b, x, y = S.alpha, S.beta, S.x, S.y
M, m, l, g, I, F_x, F_y = S.M, S.m, S.l, S.g, S.I, S.F_x, S.F_y
c_x, k_x = S.c, S.k
V, H_x = S.V_r, S.H_x
F1, F2, F3, L = S.F1, S.F2, S.F3, S.L
theta = sp.Symbol("theta", real=True)
l_xz_t, l_yz_t = dynamicsymbols("l_xz l_yz", real=True)  # functions of time in Eqs. 5-8
l_xz, l_yz = sp.symbols("l_xz l_yz", positive=True)
F1x, F2x, F3x, F1y, F2y, F3y = sp.symbols("F1x F2x F3x F1y F2y F3y", real=True)
u, phi = sp.symbols("u phi", real=True)
x1, x2 = S.alpha, S.alpha.diff(S.t)
x_r, K1, K2, lam, l_hat = S.x_r, S.K1, S.K2, S.lam, S.l_hat
x_e, e_b, delta = sp.symbols("x_e e_b delta", real=True)
l_tilde = sp.Symbol("ltilde", real=True)
# time derivatives written in the printed proofs, as plain symbols
xe_d, eb_d, delta_d, x2_d, V1_d, V2_d, V3_d, lhat_d, lt_d = sp.symbols(
    "xedot ebdot deltadot x2dot V1dot V2dot V3dot lhatdot ltildedot", real=True)
V1s, V2s, V3s = sp.symbols("V1 V2 V3", real=True)
xr_dd = sp.Derivative(S.x_r, (S.t, 2))
BRACKET = (K1 + K2) * e_b + (1 - K1**2) * x_e - xr_dd + phi
Vx, Vmin, Vmax = S.V_pot, S.V_min, S.V_max
Vy = sp.Symbol("V_y", real=True)
pi3 = sp.pi / 3


def D(f: sp.Expr, n: int = 1) -> sp.Expr:
    """``n``-th time derivative."""
    return sp.diff(f, S.t, n)


@dataclass(frozen=True)
class Printed:
    """One printed equation.

    ``eqs`` are the printed relations (for "~=" equations: the exact ones), ``approx`` the
    approximate forms printed after "~=", ``text`` the printed form as in EQUATIONS.md.
    """

    number: int
    text: str
    eqs: tuple
    approx: tuple = ()
    reading: str = ""
    extra: dict = field(default_factory=dict)


def _p(n: int, text: str, *eqs: sp.Eq, approx: tuple = (), reading: str = "",
       **extra: sp.Expr) -> Printed:
    return Printed(n, text, tuple(eqs), approx, reading, extra)


_S3 = sp.sin(sp.pi / 3)
_C3 = sp.cos(sp.pi / 3)

PRINTED: dict[str, Printed] = {f"{p.number}:{p.reading}" if p.reading else str(p.number): p
                               for p in [
    _p(1, "tan^2(theta) = tan^2(alpha) + tan^2(beta)",
       sp.Eq(sp.tan(theta) ** 2, sp.tan(a) ** 2 + sp.tan(b) ** 2)),
    _p(2, "l_xz = l cos(theta)/cos(alpha) = l / sqrt(1 + sin^2(beta) cos^2(alpha) / cos^2(beta))",
       sp.Eq(l_xz, l * sp.cos(theta) / sp.cos(a)),
       sp.Eq(l_xz, l / sp.sqrt(1 + sp.sin(b) ** 2 * sp.cos(a) ** 2 / sp.cos(b) ** 2))),
    _p(3, "l_yz = l cos(theta)/cos(beta) = l / sqrt(1 + sin^2(alpha) cos^2(beta) / cos^2(alpha))",
       sp.Eq(l_yz, l * sp.cos(theta) / sp.cos(b)),
       sp.Eq(l_yz, l / sp.sqrt(1 + sp.sin(a) ** 2 * sp.cos(b) ** 2 / sp.cos(a) ** 2))),
    _p(4, "l_xz ~= l_yz ~= l", approx=(sp.Eq(l_xz, l), sp.Eq(l_yz, l))),
    _p(5, "V - m g = m d2/dt2 (l_xz cos a) ~= m d2/dt2 (l cos a)",
       sp.Eq(V - m * g, m * D(l_xz_t * sp.cos(a), 2)),
       approx=(sp.Eq(V - m * g, m * D(l * sp.cos(a), 2)),)),
    _p(6, "H_x = m d2/dt2 (x + l_xz sin a) ~= m d2/dt2 (x + l sin a)",
       sp.Eq(H_x, m * D(x + l_xz_t * sp.sin(a), 2)),
       approx=(sp.Eq(H_x, m * D(x + l * sp.sin(a), 2)),)),
    _p(7, "I a'' + c_x a' = V l_xz sin a - H_x l_xz cos a ~= V l sin a - H_x l cos a",
       sp.Eq(I * D(a, 2) + c_x * D(a), V * l_xz_t * sp.sin(a) - H_x * l_xz_t * sp.cos(a)),
       approx=(sp.Eq(I * D(a, 2) + c_x * D(a), V * l * sp.sin(a) - H_x * l * sp.cos(a)),)),
    _p(8, "H_x = m d2/dt2 (x + l_xz sin a) ~= m d2/dt2 (x + l sin a)   (printed again)",
       sp.Eq(H_x, m * D(x + l_xz_t * sp.sin(a), 2)),
       approx=(sp.Eq(H_x, m * D(x + l * sp.sin(a), 2)),)),
    _p(9, "F_x - H_x = M x'' + k_x x'", sp.Eq(F_x - H_x, M * D(x, 2) + k_x * D(x))),
    _p(10, "(M + m) x'' + l m (a'' cos a - a'^2 sin a) = F_x - k_x x'",
       sp.Eq((M + m) * D(x, 2) + l * m * (D(a, 2) * sp.cos(a) - D(a) ** 2 * sp.sin(a)),
             F_x - k_x * D(x))),
    _p(11, "(I + l^2 m) a'' - l m (g sin a - x'' cos a) = -c_x a'",
       sp.Eq((I + l**2 * m) * D(a, 2) - l * m * (g * sp.sin(a) - D(x, 2) * sp.cos(a)),
             -c_x * D(a))),
    _p(12, "(M + m) x'' + l m (a'' cos a - a'^2 sin a) = F_x",
       sp.Eq((M + m) * D(x, 2) + l * m * (D(a, 2) * sp.cos(a) - D(a) ** 2 * sp.sin(a)), F_x)),
    _p(13, "l a'' - g sin a + x'' cos a = 0",
       sp.Eq(l * D(a, 2) - g * sp.sin(a) + D(x, 2) * sp.cos(a), 0)),
    _p(14, "(M + m) y'' + l m (b'' cos b - b'^2 sin b) = F_y",
       sp.Eq((M + m) * D(y, 2) + l * m * (D(b, 2) * sp.cos(b) - D(b) ** 2 * sp.sin(b)), F_y)),
    _p(15, "l b'' - g sin b + y'' cos b = 0",
       sp.Eq(l * D(b, 2) - g * sp.sin(b) + D(y, 2) * sp.cos(b), 0)),
    _p(16, "F1 L + F2 L + F3 L = 0; -F1 + F2 cos(pi/3) + F3 cos(pi/3) = F_x; "
           "F2 sin(pi/3) - F3 sin(pi/3) = 0",
       sp.Eq(F1 * L + F2 * L + F3 * L, 0), sp.Eq(-F1 + F2 * _C3 + F3 * _C3, F_x),
       sp.Eq(F2 * _S3 - F3 * _S3, 0)),
    _p(17, "F1x = -(2/3) F_x; F2x = (1/3) F_x; F3x = (1/3) F_x",
       sp.Eq(F1x, -sp.Rational(2, 3) * F_x), sp.Eq(F2x, F_x / 3), sp.Eq(F3x, F_x / 3)),
    _p(18, "F1 L + F2 L + F3 L = 0; F2 sin(pi/3) - F3 sin(pi/3) = F_y; "
           "-F1 + F2 cos(pi/3) + F3 cos(pi/3) = 0",
       sp.Eq(F1 * L + F2 * L + F3 * L, 0), sp.Eq(F2 * _S3 - F3 * _S3, F_y),
       sp.Eq(-F1 + F2 * _C3 + F3 * _C3, 0)),
    _p(19, "F1y = 0; F2y = (1/3) F_y; F3y = -(1/3) F_y", sp.Eq(F1y, 0), sp.Eq(F2y, F_y / 3),
       sp.Eq(F3y, -F_y / 3), reading="1/3"),
    _p(19, "F1y = 0; F2y = (1/sqrt(3)) F_y; F3y = -(1/sqrt(3)) F_y", sp.Eq(F1y, 0),
       sp.Eq(F2y, F_y / sp.sqrt(3)), sp.Eq(F3y, -F_y / sp.sqrt(3)), reading="1/sqrt3"),
    _p(20, "F1 = -(2/3) F_x; F2 = (1/3) F_x + (1/3) F_y; F3 = (1/3) F_x - (1/3) F_y",
       sp.Eq(F1, -sp.Rational(2, 3) * F_x), sp.Eq(F2, F_x / 3 + F_y / 3),
       sp.Eq(F3, F_x / 3 - F_y / 3), reading="1/3"),
    _p(20, "F1 = -(2/3) F_x; F2 = (1/3) F_x + (1/sqrt(3)) F_y; F3 = (1/3) F_x - (1/sqrt(3)) F_y",
       sp.Eq(F1, -sp.Rational(2, 3) * F_x), sp.Eq(F2, F_x / 3 + F_y / sp.sqrt(3)),
       sp.Eq(F3, F_x / 3 - F_y / sp.sqrt(3)), reading="1/sqrt3"),
    _p(21, "(M + m) x'' + l m (a'' cos a - a'^2 sin a) = F_x   (= Eq. 12)",
       sp.Eq((M + m) * D(x, 2) + l * m * (D(a, 2) * sp.cos(a) - D(a) ** 2 * sp.sin(a)), F_x)),
    _p(22, "l a'' - g sin a + x'' cos a = 0   (= Eq. 13)",
       sp.Eq(l * D(a, 2) - g * sp.sin(a) + D(x, 2) * sp.cos(a), 0)),
    _p(23, "x'' = (g sin a - l a'') / cos a",
       sp.Eq(D(x, 2), (g * sp.sin(a) - l * D(a, 2)) / sp.cos(a))),
    _p(24, "F_x = (M + m)(g sin a - l a'')/cos a + l m (a'' cos a - a'^2 sin a)  <=>  "
           "a'' = (F_x cos a - (M + m) g sin a)/(-l (M + m sin^2 a)) "
           "+ m a'^2 sin a cos a/(-(M + m sin^2 a))",
       sp.Eq(F_x, (M + m) * (g * sp.sin(a) - l * D(a, 2)) / sp.cos(a)
             + l * m * (D(a, 2) * sp.cos(a) - D(a) ** 2 * sp.sin(a))),
       sp.Eq(D(a, 2), (F_x * sp.cos(a) - (M + m) * g * sp.sin(a))
             / (-l * (M + m * sp.sin(a) ** 2))
             + m * D(a) ** 2 * sp.sin(a) * sp.cos(a) / (-(M + m * sp.sin(a) ** 2)))),
    _p(25, "a'' = u/l + phi", sp.Eq(D(a, 2), u / l + phi)),
    _p(26, "u/l = (F_x cos a - (M + m) g sin a)/(-l (M + m sin^2 a)); "
           "phi = m a'^2 sin a cos a/(-(M + m sin^2 a))",
       sp.Eq(u / l, (F_x * sp.cos(a) - (M + m) * g * sp.sin(a)) / (-l * (M + m * sp.sin(a) ** 2))),
       sp.Eq(phi, m * D(a) ** 2 * sp.sin(a) * sp.cos(a) / (-(M + m * sp.sin(a) ** 2)))),
    _p(27, "x1' = x2", sp.Eq(D(x1), x2, evaluate=False)),
    _p(28, "x2' = u/l + phi", sp.Eq(D(x2), u / l + phi)),
    _p(29, "F_x = (M + m) g tan a - u (M + m sin^2 a)/cos a",
       sp.Eq(F_x, (M + m) * g * sp.tan(a) - u * (M + m * sp.sin(a) ** 2) / sp.cos(a))),
    _p(30, "x_e = x1 - x_r", sp.Eq(x_e, x1 - x_r)),
    _p(31, "e_b = x2 - delta", sp.Eq(e_b, x2 - delta)),
    _p(32, "delta = -K1 x_e + x_r'", sp.Eq(delta, -K1 * x_e + D(x_r))),
    _p(33, "x_e' = e_b - K1 x_e", sp.Eq(xe_d, e_b - K1 * x_e)),
    _p(34, "V1 = (1/2) x_e^2", sp.Eq(V1s, x_e**2 / 2)),
    _p(35, "V1' = x_e x_e' = x_e (e_b - K1 x_e) = -K1 x_e^2 + x_e e_b",
       sp.Eq(V1_d, x_e * xe_d), sp.Eq(V1_d, x_e * (e_b - K1 * x_e)),
       sp.Eq(V1_d, -K1 * x_e**2 + x_e * e_b)),
    _p(36, "e_b' = x2' - delta' = x2' + K1 x_e' - x_r''",
       sp.Eq(eb_d, x2_d - delta_d), sp.Eq(eb_d, x2_d + K1 * xe_d - xr_dd)),
    _p(37, "x_e' = e_b - K1 x_e", sp.Eq(xe_d, e_b - K1 * x_e)),
    _p(38, "e_b' = -K1^2 x_e + K1 e_b - x_r'' + u/l + phi",
       sp.Eq(eb_d, -K1**2 * x_e + K1 * e_b - xr_dd + u / l + phi)),
    _p(39, "V2 = V1 + (1/2) e_b^2", sp.Eq(V2s, V1s + e_b**2 / 2)),
    _p(40, "u = -l [ (K1 + K2) e_b + (1 - K1^2) x_e - x_r'' + phi ]", sp.Eq(u, -l * BRACKET)),
    _p(41, "V2' = V1' + e_b e_b' = -K1 x_e^2 + x_e e_b + e_b (-K1^2 x_e + K1 e_b - x_r'' + phi "
           "+ u/l) = -K1 x_e^2 - K2 e_b^2 <= 0",
       sp.Eq(V2_d, V1_d + e_b * eb_d),
       sp.Eq(V2_d, -K1 * x_e**2 + x_e * e_b
             + e_b * (-K1**2 * x_e + K1 * e_b - xr_dd + phi + u / l)),
       sp.Eq(V2_d, -K1 * x_e**2 - K2 * e_b**2)),
    _p(42, "V3 = V2 + ltilde^2 / (2 lambda l)", sp.Eq(V3s, V2s + l_tilde**2 / (2 * lam * l))),
    _p(43, "u = -lhat [ (K1 + K2) e_b + (1 - K1^2) x_e - x_r'' + phi ]",
       sp.Eq(u, -l_hat * BRACKET)),
    _p(44, "V3' = V2' + ltilde ltilde' / (lambda l) = -K1 x_e^2 - K2 e_b^2 + (ltilde / l) "
           "( -(1/lambda) lhat' + e_b [ (K1 + K2) e_b + (1 - K1^2) x_e - x_r'' + phi ] )",
       sp.Eq(V3_d, V2_d + l_tilde * lt_d / (lam * l)),
       sp.Eq(V3_d, -K1 * x_e**2 - K2 * e_b**2
             + (l_tilde / l) * (-lhat_d / lam + e_b * BRACKET))),
    _p(45, "lhat' = lambda e_b [ (K1 + K2) e_b + (1 - K1^2) x_e - x_r'' + phi ]",
       sp.Eq(lhat_d, lam * e_b * BRACKET)),
    _p(46, "V0 = (V_min + V_max)/2; alpha = (pi/3)(V_x - V0)/(V_max - V_min)",
       sp.Eq(a, pi3 * (Vx - (Vmin + Vmax) / 2) / (Vmax - Vmin))),
    _p(47, "beta = (pi/3)(V_y - V0)/(V_max - V_min)",
       sp.Eq(b, pi3 * (Vy - (Vmin + Vmax) / 2) / (Vmax - Vmin))),
]}


def printed(number: int, reading: str = "") -> Printed:
    """The printed equation ``number`` (and ``reading`` for Eqs. 19-20)."""
    return PRINTED[f"{number}:{reading}" if reading else str(number)]
