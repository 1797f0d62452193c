"""Self-consistency of the derivation (not printed equations): independent routes agree.

Each check returns a :class:`Consistency`; ``python -m derive verify`` exits non-zero when
one fails.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import sympy as sp

from derive import decoupling, linearize, planar, planar_kane, wheels
from derive import symbols as S
from derive.identity import is_zero


@dataclass(frozen=True)
class Consistency:
    """Outcome of one self-consistency check."""

    name: str
    ok: bool
    detail: str


def routes_agree() -> Consistency:
    """Newton-Euler (free-body diagrams) and Kane's method give the same accelerations."""
    diffs = []
    for plane in ("xz", "yz"):
        ne = planar.derive(plane).accelerations
        kane = planar_kane.derive_accelerations(plane)
        diffs += [ne[kk] - kane[kk] for kk in ne]
    ok = all(is_zero(d) for d in diffs)
    return Consistency("Newton-Euler = Kane (x-z and y-z, I, c, k symbolic)", ok,
                       "accelerations: difference reduces to 0" if ok else str(diffs))


def coupled_reduces() -> Consistency:
    """The 3-D model at beta = beta' = 0, y' = 0, F_y = 0 is the x-z model (Eqs. 12-13)."""
    res = decoupling.reduction_residual()
    ok = all(is_zero(r) for r in res)
    return Consistency("3-D model at beta = 0, F_y = 0 reduces to Eqs. 12-13", ok,
                       "M q'' - f with the planar q'' reduces to 0" if ok else str(res))


def linearizations_agree() -> Consistency:
    """The 3-D linearization is block-diagonal and equals the two planar ones."""
    diff = decoupling.linearization_difference()
    ok = all(is_zero(d) for d in diff)
    return Consistency("3-D linearization about upright = decoupled pair", ok,
                       "A and B differences are exactly 0" if ok else str(diff))


def decoupling_order() -> Consistency:
    """The decoupling changes the accelerations only at third order."""
    dt = decoupling.dropped_terms()
    ok = dt.first_nonzero_order == 3
    return Consistency("decoupling error is third order in (angles, rates, forces)", ok,
                       f"first nonzero order: {dt.first_nonzero_order}")


def wheel_maps_inverse() -> Consistency:
    """Allocation followed by the balance gives back (F_x, F_y) with zero yaw moment."""
    w = wheels.derive()
    prod = sp.simplify(w.balance * w.allocation)
    ok = prod == sp.Matrix([[1, 0], [0, 1], [0, 0]])
    return Consistency("wheel allocation inverts the force balance (zero yaw)", ok, str(prod))


def controllable() -> Consistency:
    """The planar linearization is controllable for every positive M, l, g."""
    lin = linearize.planar_linearization("xz")
    det = sp.factor(linearize.controllability_matrix(lin).det())
    ok = det != 0 and all(s in {S.M, S.l, S.g, S.m} for s in det.free_symbols)
    return Consistency("planar linearization controllable", ok, f"det C = {det}")


CONSISTENCY: tuple[Callable[[], Consistency], ...] = tuple(cache(f) for f in (
    routes_agree, coupled_reduces, linearizations_agree, decoupling_order, wheel_maps_inverse,
    controllable,
))
