"""Self-consistency of the derivation (not printed equations): independent routes agree.

Each check returns a :class:`Consistency`, decided by the project's zero test (its method is
recorded in the detail); ``python -m derive verify`` and ``generate`` exit 1 when one fails.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import sympy as sp

from derive.model import decoupling, linearize, planar, planar_kane, wheels
from derive.model import symbols as S
from derive.symbolic.exact_zero import zero_check


@dataclass(frozen=True)
class Consistency:
    """Outcome of one self-consistency check."""

    name: str
    ok: bool
    detail: str


def all_zero(name: str, exprs: list[sp.Expr], what: str) -> Consistency:
    """Every expression decided zero by the project's zero test, with its methods."""
    checks = [zero_check(e) for e in exprs]
    bad = next((c for c in checks if not c.zero), None)
    if bad is not None:
        return Consistency(name, False, f"{what}: not 0 at {bad.point}: {bad.value}")
    methods = ", ".join(sorted({c.method for c in checks}))
    return Consistency(name, True, f"{what}: {methods}")


def routes_agree() -> Consistency:
    """Newton-Euler (free-body diagrams) and Kane's method give the same accelerations."""
    diffs = []
    for plane in ("xz", "yz"):
        ne = planar.derive(plane).accelerations
        kane = planar_kane.derive_accelerations(plane)
        diffs += [ne[kk] - kane[kk] for kk in ne]
    return all_zero("Newton-Euler = Kane (x-z and y-z, I, c, k symbolic)", diffs,
                     "accelerations, difference")


def coupled_reduces() -> Consistency:
    """The 3-D model with either plane at rest is that plane's model (I, c, k symbolic)."""
    res = [r for plane in ("xz", "yz") for r in decoupling.reduction_residual(plane)]
    return all_zero("3-D model with the other plane at rest reduces to the planar model "
                     "(x-z and y-z, I, c, k symbolic; Eqs. 12-15 under (3))", res,
                     "M q'' - f with the planar q''")


def linearizations_agree() -> Consistency:
    """The 3-D linearization is block-diagonal and equals the two planar ones."""
    return all_zero("3-D linearization about upright = decoupled pair",
                     list(decoupling.linearization_difference()), "A and B differences")


def decoupling_order() -> Consistency:
    """The decoupling changes the accelerations only at third order."""
    dt = decoupling.dropped_terms()
    ok = dt.first_nonzero_order == 3
    return Consistency("decoupling error is third order in (angles, rates, forces)", ok,
                       f"first nonzero order: {dt.first_nonzero_order}")


def wheel_maps_inverse() -> Consistency:
    """Allocation followed by the balance gives back (F_x, F_y) with zero yaw moment."""
    w = wheels.derive()
    prod = w.balance * w.allocation - sp.Matrix([[1, 0], [0, 1], [0, 0]])
    return all_zero("wheel allocation inverts the force balance (zero yaw)", list(prod),
                     "balance x allocation - [[1, 0], [0, 1], [0, 0]]")


def controllable() -> Consistency:
    """The planar linearization is controllable for every positive M, l, g."""
    lin = linearize.planar_linearization("xz")
    det = sp.factor(linearize.controllability_matrix(lin).det())
    # a product of powers of positive parameters: nonzero for all of them
    factors = [f for f in sp.Mul.make_args(det) if not f.is_number]
    ok = (not zero_check(det).zero and det.free_symbols <= {S.M, S.l, S.g, S.m}
          and all(f.as_base_exp()[0].is_positive for f in factors))
    return Consistency("planar linearization controllable", ok, f"det C = {det}")


CONSISTENCY: tuple[Callable[[], Consistency], ...] = tuple(cache(f) for f in (
    routes_agree, coupled_reduces, linearizations_agree, decoupling_order, wheel_maps_inverse,
    controllable,
))
