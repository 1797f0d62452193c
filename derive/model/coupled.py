"""The coupled 3-D model: rod on a universal joint on a platform translating in x-y.

Coordinates ``q = (x, y, alpha, beta)`` (``derive.model.symbols.STATE_ORDER["omip"]``), derived by
Lagrange's equations from the kinetic and potential energy; no planar assumption::

    G = P + l d(alpha, beta),   P = (x, y, 0),   d = (tan a, tan b, 1)/sqrt(1+tan^2 a+tan^2 b)
    T = M/2 |P'|^2 + m/2 |G'|^2 + I/2 |d'|^2      (slender rod: no spin about its axis)
    U = m g l d_z
    Q = (F_x - k x', F_y - k y', -c alpha', -c beta')

The equations are returned as ``mass_matrix(q) q'' = forcing(q, q', F)``; both are kept
unsolved so that code generation can solve the 4x4 system numerically.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp

from derive.model import geometry
from derive.model import symbols as S


@dataclass(frozen=True)
class CoupledModel:
    """``mass_matrix * qdd = forcing`` for ``q = (x, y, alpha, beta)``."""

    q: tuple
    qd: tuple
    qdd: tuple
    mass_matrix: sp.Matrix
    forcing: sp.Matrix
    kinetic: sp.Expr
    potential: sp.Expr

    def subs(self, reps: dict) -> CoupledModel:
        """The model with ``reps`` substituted (parameters or states)."""
        return CoupledModel(self.q, self.qd, self.qdd, S.replace(self.mass_matrix, reps),
                            S.replace(self.forcing, reps), S.replace(self.kinetic, reps),
                            S.replace(self.potential, reps))


@cache
def derive() -> CoupledModel:
    """Derive the coupled model with I, c, k symbolic."""
    q = S.OMIP_Q
    qd = tuple(v.diff(S.t) for v in q)
    qdd = tuple(v.diff(S.t, 2) for v in q)
    d = geometry.rod_direction(S.alpha, S.beta)
    P = sp.Matrix([S.x, S.y, 0])
    G = P + S.l * d
    vel = G.diff(S.t)
    dd = d.diff(S.t)
    T = (S.M / 2 * (S.x.diff(S.t) ** 2 + S.y.diff(S.t) ** 2)
         + S.m / 2 * (vel.T * vel)[0] + S.I / 2 * (dd.T * dd)[0])
    U = S.m * S.g * S.l * d[2]
    Q = [S.F_x - S.k * qd[0], S.F_y - S.k * qd[1], -S.c * qd[2], -S.c * qd[3]]

    # Mass matrix: Hessian of T in the velocities (T is quadratic in them).
    mass = sp.Matrix(4, 4, lambda i, j: T.diff(qd[i]).diff(qd[j]))
    # Lagrange: d/dt(dT/dq') - dT/dq + dU/dq = Q; the part without q'' moves to the right.
    zero_acc = dict.fromkeys(qdd, 0)
    forcing = []
    for i in range(4):
        lhs = T.diff(qd[i]).diff(S.t) - T.diff(q[i]) + U.diff(q[i])
        forcing.append(Q[i] - lhs.subs(zero_acc))
    return CoupledModel(q=q, qd=qd, qdd=qdd, mass_matrix=mass, forcing=sp.Matrix(forcing),
                        kinetic=T, potential=U)
