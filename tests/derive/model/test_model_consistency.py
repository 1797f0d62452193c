"""The derivation against itself: independent routes, the 3-D model, the geometry."""

from __future__ import annotations

import mpmath
import pytest
import sympy as sp

from derive.model import coupled, decoupling, geometry, linearize
from derive.model import scenario as SC
from derive.model import symbols as S
from derive.symbolic.exact_zero import is_zero
from derive.verify import consistency


@pytest.mark.parametrize("check", consistency.CONSISTENCY, ids=lambda f: f.__name__)
def test_consistency(check):
    result = check()
    assert result.ok, result.detail


def test_rod_direction_forms_agree_and_are_unit():
    a, b = sp.Rational(7, 10), sp.Rational(-11, 10)
    d = geometry.rod_direction(a, b)
    d_tan = geometry.rod_direction_tan(a, b)
    assert all(abs(sp.N(d[i] - d_tan[i], 40)) < 1e-35 for i in range(3))
    assert abs(sp.N((d.T * d)[0] - 1, 40)) < 1e-35
    pa, pb = geometry.projection_angles(d)
    assert abs(sp.N(pa - a, 40)) < 1e-35
    assert abs(sp.N(pb - b, 40)) < 1e-35


def test_dropped_terms_match_exact_model_numerically():
    """(coupled - decoupled)/eps^3 at a state scaled by eps -> the eps^3 terms, eps = 1e-3."""
    with mpmath.workdps(40):  # not mp.dps = 40: that would leak into every later test
        mdl = coupled.derive().subs(decoupling.PAPER)
        reps, z = linearize.plain_states(mdl.q)
        mass = mdl.mass_matrix.subs(reps)
        forcing = mdl.forcing.subs(reps)
        dec = sp.Matrix([e.subs(reps) for e in decoupling.decoupled_accelerations()])
        par = SC.table1()
        R = sp.Rational
        base = dict(zip(z, [0, 0, R(3, 10), R(-2, 10), 0, 0, R(5, 10), R(7, 10)], strict=True))
        base.update({S.F_x: R(4, 10), S.F_y: R(-3, 10)})
        eps = R(1, 1000)
        point = {**{kk: v * eps for kk, v in base.items()}, **par}
        acc = sp.N(mass.subs(point), 40).LUsolve(sp.N(forcing.subs(point), 40))
        d = sp.N(dec.subs(point), 40)
        terms = decoupling.dropped_terms().terms
        for i in range(4):
            measured = (acc[i] - d[i]) / eps**3
            predicted = sp.N(terms[i].subs({**base, **par}), 40)
            # the next term is O(eps^2) relative: 1e-6 of the eps^3 coefficient's size
            assert abs(measured - predicted) < 1e-5 * (1 + abs(predicted)), (i, measured, predicted)


def test_dropped_terms_vanish_in_a_single_plane():
    """At beta = beta' = 0, F_y = 0 the x-z accelerations are exact: no dropped terms."""
    reps = {sp.Symbol("beta", real=True): 0, sp.Symbol("betadot", real=True): 0, S.F_y: 0}
    terms = decoupling.dropped_terms().terms
    assert is_zero(terms[0].subs(reps))
    assert is_zero(terms[2].subs(reps))


def test_planar_linearization_closed_form():
    lin = linearize.planar_linearization("xz")
    M, m, l, g = S.M, S.m, S.l, S.g
    A = sp.Matrix([[0, 0, 1, 0], [0, 0, 0, 1], [0, -m * g / M, 0, 0],
                   [0, (M + m) * g / (M * l), 0, 0]])
    B = sp.Matrix([0, 0, 1 / M, -1 / (M * l)])
    assert all(is_zero(e) for e in lin.A - A)
    assert all(is_zero(e) for e in lin.B - B)


@pytest.mark.parametrize(("det", "ok"), [
    (S.M * S.l * S.g * S.m, True),  # every parameter the plane has: still decided
    (S.M**2 * S.g**3 / S.l, True),
    (S.M - S.m, False),  # not a product of positive factors
    (S.M * S.K1, False),  # a symbol the plant does not have
    (sp.Integer(0), False),
])
def test_controllability_is_decided_from_the_determinant(monkeypatch, det, ok):
    """The verdict of :func:`consistency.controllable` on constructed determinants: it says
    "controllable" only for a product of powers of the plane's positive parameters."""
    monkeypatch.setattr(linearize, "controllability_matrix",
                        lambda _lin: sp.diag(det, 1, 1, 1))
    assert consistency.controllable().ok is ok
