"""Report sections on the controller and the linearization used for LQR.

What the proof needs, the error dynamics, and the platform the loop leaves moving.
"""

from __future__ import annotations

import sympy as sp

from derive.control import backstepping as BS
from derive.control import drift
from derive.model import linearize
from derive.model import scenario as SC
from derive.model import symbols as S
from derive.symbolic.exact_zero import zero_check


def _gains_text() -> str:
    """Table 1's backstepping gains as the report writes them (``K1 = K2 = 5``)."""
    k1, k2 = SC.TABLE1[S.K1], SC.TABLE1[S.K2]
    return f"K1 = K2 = {k1}" if k1 == k2 else f"K1 = {k1}, K2 = {k2}"


def _m(expr: sp.Basic) -> str:
    return f"`{sp.sstr(expr)}`"


def controller_section() -> list[str]:
    """Markdown lines: proof conditions, error dynamics, platform drift."""
    des = BS.derive()
    A = des.error_matrix
    s = sp.Symbol("s")
    charpoly = sp.factor(A.charpoly(s).as_expr())
    eig_t1 = [sp.nsimplify(e.subs(SC.table1())) for e in BS.error_eigenvalues()]
    dv = BS.platform_drift()
    closed = BS.closed_loop_lyapunov()
    proofs = [zero_check(closed[k]) for k in ("V2", "V3")]
    how = ("each " + "; ".join(sorted({c.method for c in proofs}))
           if all(c.zero for c in proofs) else "do NOT reduce to 0")
    out = [
        "## The controller: what the proof needs and what it covers\n",
        ("The design was carried out again by recipe (`derive/control/backstepping.py`) from the "
        "derived "
        "model, for a general reference `x_r(t)`. Along the real closed loop, the model's "
        "`alpha''(F)` driven by the force of Eq. 29, `V2' + K1 x_e^2 + K2 e_b^2` (known l, "
        f"Eq. 40) and `V3' + K1 x_e^2 + K2 e_b^2` (unknown l, Eqs. 43 and 45): {how}. This is "
        "the planar model of assumption (3).\n"),
        ("- The argument needs `K1, K2 > 0` (negative definiteness), `lambda > 0` and `l > 0` "
        "(V3 positive definite), `cos alpha != 0` (the force law, Eq. 29, divides by it) and a "
        "constant `l` (`ltilde' = -lhat'`). It is a proof for the planar model under "
        "assumption (3); the coupled 3-D plant and friction are outside it."),
        ("- Adaptive case: V3' is only negative semidefinite, so `x_e, e_b -> 0` (Barbalat) and "
        "`lhat` stays bounded but need not converge to `l`."),
        ("- Singular: `cos alpha = 0`. The law stays finite for all `lhat`, but `lhat <= 0` "
        "reverses or removes the stabilizing part of the force.\n"),
        f"Known-l error dynamics `(x_e, e_b)' = A (x_e, e_b)`: `A = {sp.sstr(A.tolist())}`, "
        f"characteristic polynomial {_m(charpoly)}, eigenvalues "
        + ", ".join(_m(e) for e in BS.error_eigenvalues())
        + f"; at Table 1 ({_gains_text()}): {', '.join(_m(e) for e in eig_t1)}.\n",
        "### What the proof does not cover: the platform\n",
        ("The controller regulates only the angle. With `x'' = (g sin alpha - l alpha'')/cos "
        "alpha` (Eq. 23) the platform velocity converges to a nonzero constant and the "
        "position grows without bound. To first order, for `x_r = 0`:\n"),
        f"`x'(inf) - x'(0) = {sp.sstr(dv['delta_velocity'])}`\n",
        ("Closed-loop runs of the derived nonlinear plane (known l, Table 1, rest at t = 0, "
        "DOP853 with rtol 1e-11):\n"),
        ("| plane | angle at 20 s [rad] | platform velocity at 20 s [m/s] | first-order "
        "prediction [m/s] | platform position at 20 s [m] |"),
        "|---|---|---|---|---|",
    ]
    for name, r in drift.runs().items():
        angle = f"{r.angle_end:.2g}" if abs(r.angle_end) > 1e-9 else "below 1e-9"
        out.append(f"| {name} | {angle} | {r.velocity_end:.4f} | "
                   f"{r.velocity_predicted:.4f} | {r.position_end:.2f} |")
    out.append("")
    return out


def linearization_section() -> list[str]:
    """Markdown lines: the planar and 3-D linearizations and controllability."""
    lin = linearize.planar_linearization("xz")
    det = sp.factor(linearize.controllability_matrix(lin).det())
    lin3 = linearize.coupled_linearization()
    rank3 = linearize.controllability_matrix(lin3).rank(simplify=True)
    return [
        "## Linearization about upright (for LQR)\n",
        "Planar, states `(x, alpha, xdot, alphadot)`, input `F_x`, assumption (3):\n",
        f"- `A = {sp.sstr(lin.A.tolist())}`",
        f"- `B = {sp.sstr(lin.B.T.tolist())}^T`",
        (f"- det of the controllability matrix: {_m(det)}: controllable for every "
        "`M, l, g > 0`.\n"),
        ("3-D, states `(x, y, alpha, beta, xdot, ydot, alphadot, betadot)`, inputs "
        "`(F_x, F_y)`: block-diagonal, equal to two copies of the planar one (see the "
        f"self-consistency table); controllability matrix rank {rank3} of 8.\n"),
    ]
