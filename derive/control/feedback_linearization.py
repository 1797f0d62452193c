"""Feedback linearization of the planar model (Eqs. 21-29).

Starting from the Newton-Euler model under the paper's assumption (3) (``I = c = k = 0``),
eliminate ``s''`` to get ``angle'' = u/l + phi`` with ``phi`` the part that does not
depend on the force, and invert for the force that realizes a chosen ``u``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp

from derive.model import planar
from derive.model import symbols as S
from derive.symbolic.exact_zero import is_zero
from derive.symbolic.tidy import trig_cancel


@dataclass(frozen=True)
class FeedbackLinearization:
    """``angle'' = u/l + phi`` and its inverse.

    Attributes
    ----------
    angle_acc : sympy.Expr
        ``angle''`` as a function of the state and the force (Eq. 24 right-hand side).
    u : sympy.Expr
        ``l`` times the part of ``angle''`` that scales as ``1/l`` (Eq. 26): force and
        gravity; independent of ``l``.
    phi : sympy.Expr
        The part of ``angle''`` independent of ``l`` (Eq. 26): the velocity term.
    platform_acc_from_rod : sympy.Expr
        ``s''`` from the rod equation alone (Eq. 23).
    force_law : sympy.Expr
        The force that gives a chosen ``u`` (Eq. 29), in terms of the symbol ``u_sym``.
    u_sym : sympy.Symbol
        The new input.
    """

    angle_acc: sp.Expr
    u: sp.Expr
    phi: sp.Expr
    platform_acc_from_rod: sp.Expr
    force_law: sp.Expr
    u_sym: sp.Symbol


@cache
def derive(plane: str = "xz") -> FeedbackLinearization:
    """Derive the feedback linearization of ``plane``."""
    mdl = planar.paper_model(plane)
    s, a, F = mdl.s, mdl.angle, mdl.force
    sdd, add = s.diff(S.t, 2), a.diff(S.t, 2)
    # Eq. 23: the rod equation solved for the platform acceleration.
    sdd_rod = sp.solve(mdl.eq_rod, sdd)[0]
    # Eq. 24: substitute into the platform equation and solve for the angle acceleration.
    acc = trig_cancel(sp.solve(mdl.eq_platform.subs(sdd, sdd_rod), add)[0])
    # Split by the dependence on l: l * angle'' is affine in l, ``l angle'' = u + l phi``.
    # u (force and gravity) does not depend on l, nor does phi (the velocity term): the
    # property the adaptive design needs, since phi is computed without knowing l.
    l_acc = sp.expand(trig_cancel(S.l * acc))
    u = trig_cancel(l_acc.subs(S.l, 0))
    phi = trig_cancel(sp.diff(l_acc, S.l))
    if not is_zero(l_acc - u - S.l * phi):  # guard: l * angle'' is affine in l
        raise ArithmeticError("l * angle'' is not affine in l")
    u_sym = sp.Symbol("u", real=True)
    force_law = trig_cancel(sp.solve(sp.Eq(u, u_sym), F)[0])
    return FeedbackLinearization(angle_acc=acc, u=u, phi=phi, platform_acc_from_rod=sdd_rod,
                                 force_law=force_law, u_sym=u_sym)
