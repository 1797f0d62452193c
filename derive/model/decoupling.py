"""What the paper's decoupling into two planar pendulums keeps and what it drops.

Three statements about the coupled model (``derive.model.coupled``):

* with the other plane at rest (e.g. ``beta = beta' = 0``, ``F_y = 0``) it is exactly the
  planar model of each plane, with ``I, c, k`` symbolic (Eqs. 10-11; Eqs. 12-15 under (3));
* under assumption (3), its linearization about upright equals that of the two decoupled planes;
* the accelerations differ from the decoupled ones first at third order in the small
  quantities (angles, rates, forces), by the terms :func:`dropped_terms` writes out.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp

from derive.model import coupled, linearize, planar
from derive.model import symbols as S
from derive.symbolic.series import taylor

PAPER = {S.I: 0, S.c: 0, S.k: 0}


def decoupled_accelerations() -> list[sp.Expr]:
    """``(x'', y'', alpha'', beta'')`` of the two planar models side by side."""
    xz = planar.paper_model("xz")
    yz = planar.paper_model("yz")
    return [xz.accelerations[S.x.diff(S.t, 2)], yz.accelerations[S.y.diff(S.t, 2)],
            xz.accelerations[S.alpha.diff(S.t, 2)], yz.accelerations[S.beta.diff(S.t, 2)]]


OTHER_PLANE = {
    # plane: the other plane's angle, platform coordinate and force, held at rest / zero
    "xz": (S.beta, S.y, S.F_y),
    "yz": (S.alpha, S.x, S.F_x),
}


@cache
def reduction_residual(plane: str = "xz", general: bool = True) -> sp.Matrix:
    """The 3-D equations ``M q'' - f`` with the other plane at rest (should be 0).

    For ``"xz"``: ``beta = beta' = 0``, ``y' = 0``, ``F_y = 0``, and ``q''`` the planar x-z
    model's ``(x'', 0, alpha'', 0)``; ``"yz"`` likewise. With ``general`` the rod inertia and
    both frictions stay symbolic (``I, c, k``) in both models; otherwise both use assumption
    (3). Since the mass matrix is invertible, a zero residual means the 3-D accelerations are
    exactly the planar ones, with the other plane's accelerations 0. Returned unsimplified;
    ``exact_zero.zero_check`` decides it.
    """
    other_angle, other_coord, other_force = OTHER_PLANE[plane]
    mdl = coupled.derive() if general else coupled.derive().subs(PAPER)
    at = {other_angle.diff(S.t): 0, other_coord.diff(S.t): 0, other_force: 0}
    mdl = mdl.subs(at).subs({other_angle: 0})
    acc = (planar.derive(plane) if general else planar.paper_model(plane)).accelerations
    qdd = [acc.get(v.diff(S.t, 2), 0) for v in S.OMIP_Q]
    return mdl.mass_matrix * sp.Matrix(qdd) - mdl.forcing


@cache
def linearization_difference() -> sp.Matrix:
    """Coupled minus block-diagonal decoupled (A | B), 3-D state order (unsimplified)."""
    lin3 = linearize.coupled_linearization()
    xz = linearize.planar_linearization("xz")
    yz = linearize.planar_linearization("yz")
    A = sp.zeros(8, 8)
    B = sp.zeros(8, 2)
    # planar order (s, ang, sdot, angdot) -> 3-D indices
    for lin, idx, col in ((xz, (0, 2, 4, 6), 0), (yz, (1, 3, 5, 7), 1)):
        for i, ii in enumerate(idx):
            B[ii, col] = lin.B[i, 0]
            for j, jj in enumerate(idx):
                A[ii, jj] = lin.A[i, j]
    return sp.Matrix.hstack(lin3.A - A, lin3.B - B)


@dataclass(frozen=True)
class DroppedTerms:
    """Third-order terms of coupled minus decoupled accelerations (plain state symbols)."""

    first_nonzero_order: int
    terms: tuple[sp.Expr, ...]


@cache
def dropped_terms() -> DroppedTerms:
    """Third-order part of coupled minus decoupled accelerations.

    Every coordinate and the forces are scaled by ``eps`` (``q -> eps q``, ``F -> eps F``;
    translation invariance makes scaling ``x, y`` harmless). The Lagrangian of the coupled
    model is expanded to ``eps^4``; its Euler-Lagrange equations are then the equations of
    motion correct to third order, ``M0 q'' - f1 + eps^2 (M2 q'' - f3) = 0``, solved as
    ``q'' = a1 + eps^2 a3``. The decoupled planes are expanded the same way.
    """
    eps = sp.Symbol("eps", positive=True)
    mdl = coupled.derive().subs(PAPER)
    reps, z = linearize.plain_states(mdl.q)
    q, qd = z[:4], z[4:]
    qdd = tuple(sp.Symbol(f"{v}ddot", real=True) for v in q)
    lag = S.replace(mdl.kinetic - mdl.potential, reps)
    lag = lag.subs({v: eps * v for v in z}, simultaneous=True)
    # Taylor coefficients by series arithmetic (derive.symbolic.series): sympy.series (1.14)
    # silently drops the eps^4 velocity cross terms of this Lagrangian.
    lag = sum(c * eps**n for n, c in enumerate(taylor(lag, eps, 4)))
    forces = [eps * S.F_x, eps * S.F_y, 0, 0]

    def ddt(expr: sp.Expr) -> sp.Expr:
        return sum(expr.diff(v) * w for v, w in zip((*q, *qd), (*qd, *qdd), strict=True))

    # Euler-Lagrange of L(eps q): each equation carries one extra factor eps (from the
    # chain rule), and the leading order is eps^2: divide both out.
    eqs = [sp.expand((ddt(lag.diff(qd[i])) - lag.diff(q[i]) - eps * forces[i]) / eps**2)
           for i in range(4)]
    lo = [e.coeff(eps, 0) for e in eqs]
    hi = [e.coeff(eps, 2) for e in eqs]
    sol1 = sp.solve(lo, qdd, dict=True)[0]
    # second order: lo(a1 + eps^2 a3) + eps^2 hi(a1) = 0  ->  J a3 = -hi(a1)
    J = sp.Matrix(lo).jacobian(qdd)
    a3 = J.LUsolve(-sp.Matrix(hi).subs(sol1))
    coupled3 = [sp.expand(sp.cancel(e)) for e in a3]
    plain = {**{v.diff(S.t, 2): 0 for v in mdl.q}, **reps}
    dec = sp.Matrix([e.subs(plain) for e in decoupled_accelerations()])
    zscale = {w: eps * w for w in (*z, S.F_x, S.F_y)}
    dec = dec.subs(zscale, simultaneous=True)
    dec3 = [taylor(e, eps, 3)[3] for e in dec]
    dec1 = [taylor(e, eps, 1)[1] for e in dec]
    first_diff = [sp.cancel(sol1[v] - d1) for v, d1 in zip(qdd, dec1, strict=True)]
    terms = tuple(sp.factor(sp.cancel(c3 - d3))
                  for c3, d3 in zip(coupled3, dec3, strict=True))
    first = 1 if any(e != 0 for e in first_diff) else (3 if any(terms) else 5)
    return DroppedTerms(first_nonzero_order=first, terms=terms)
