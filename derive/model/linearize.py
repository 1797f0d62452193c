"""Linearization about upright for the planar and the coupled 3-D models.

States follow ``derive.model.symbols.STATE_ORDER``: planar ``(x, alpha, xdot, alphadot)`` with
input ``F_x``; 3-D ``(x, y, alpha, beta, xdot, ydot, alphadot, betadot)`` with inputs
``(F_x, F_y)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp

from derive.model import coupled, planar
from derive.model import symbols as S


@dataclass(frozen=True)
class Linearization:
    """``z' = A z + B u`` about the upright equilibrium ``z = 0, u = 0``."""

    states: tuple[sp.Symbol, ...]
    inputs: tuple[sp.Symbol, ...]
    A: sp.Matrix
    B: sp.Matrix


def plain_states(q: tuple) -> tuple[dict, tuple[sp.Symbol, ...]]:
    """Map ``q, q'`` onto plain state symbols named as in STATE_ORDER.

    Returns the substitution (derivatives first) and the symbols.
    """
    pos = [sp.Symbol(str(v.func), real=True) for v in q]
    vel = [sp.Symbol(f"{v.func}dot", real=True) for v in q]
    reps = {v.diff(S.t): w for v, w in zip(q, vel, strict=True)}
    reps.update(dict(zip(q, pos, strict=True)))
    return reps, (*pos, *vel)


def _at_zero(expr: sp.Matrix, z: tuple) -> sp.Matrix:
    return sp.simplify(expr.subs(dict.fromkeys(z, 0)))


@cache
def planar_linearization(plane: str = "xz", paper_assumption: bool = True) -> Linearization:
    """Linearize the Newton-Euler planar model (``I = c = k = 0`` when ``paper_assumption``)."""
    mdl = planar.paper_model(plane) if paper_assumption else planar.derive(plane)
    q = (mdl.s, mdl.angle)
    reps, z = plain_states(q)
    acc = [S.replace(mdl.accelerations[v.diff(S.t, 2)], reps) for v in q]
    f = sp.Matrix([z[2], z[3], *acc])
    A = _at_zero(f.jacobian(z).subs(mdl.force, 0), z)
    B = _at_zero(f.diff(mdl.force).subs(mdl.force, 0), z)
    return Linearization(states=z, inputs=(mdl.force,), A=A, B=B)


@cache
def coupled_linearization(paper_assumption: bool = True) -> Linearization:
    """Linearize the coupled model: ``A = M(0)^-1 df/dz``, valid since ``f(0) = 0``."""
    mdl = coupled.derive()
    if paper_assumption:
        mdl = mdl.subs({S.I: 0, S.c: 0, S.k: 0})
    reps, z = plain_states(mdl.q)
    u = (S.F_x, S.F_y)
    forcing = S.replace(mdl.forcing, reps)
    m0 = _at_zero(S.replace(mdl.mass_matrix, reps), z)
    # Linear part by one derivative along the ray (z, u) -> eps (z, u) at eps = 0: cheaper
    # than a full Jacobian of the large forcing, and exactly the same first-order terms.
    eps = sp.Symbol("eps")
    ray = {v: eps * v for v in (*z, *u)}
    linear = forcing.xreplace(ray).diff(eps).subs(eps, 0)
    linear = sp.expand(sp.simplify(linear))
    df_dz = linear.jacobian(z)
    df_du = linear.jacobian(u)
    m0_inv = sp.simplify(m0.inv())
    n = len(mdl.q)
    A = sp.zeros(2 * n, 2 * n)
    A[:n, n:] = sp.eye(n)
    A[n:, :] = sp.simplify(m0_inv * df_dz)
    B = sp.zeros(2 * n, len(u))
    B[n:, :] = sp.simplify(m0_inv * df_du)
    return Linearization(states=z, inputs=u, A=A, B=B)


def controllability_matrix(lin: Linearization) -> sp.Matrix:
    """``[B, AB, A^2 B, ...]``."""
    blocks = [lin.B]
    for _ in range(lin.A.shape[0] - 1):
        blocks.append(lin.A * blocks[-1])
    return sp.Matrix.hstack(*blocks)
