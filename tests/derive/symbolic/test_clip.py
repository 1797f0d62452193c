"""``Clip``: folds only numbers, and every translator writes the same function."""

from __future__ import annotations

import casadi as ca
import mpmath
import numpy as np
import pytest
import sympy as sp

from derive.codegen.to_casadi import translate
from derive.symbolic.clip import Clip, clip

x = sp.Symbol("x", real=True)
CASES = [(-1, 1), (0, sp.oo), (-sp.oo, 0), (sp.Rational(-1, 3), sp.Rational(5, 2))]


@pytest.mark.parametrize(("low", "high"), CASES)
def test_every_evaluation_is_min_of_max(low, high):
    e = clip(2 * x - 1, low, high)
    assert isinstance(e, Clip)
    sx = ca.SX.sym("x")
    cas = ca.Function("f", [sx], translate([e], {x: sx}))
    num = sp.lambdify(x, e, "numpy")
    mp = sp.lambdify(x, e, "mpmath")
    for v in (-7.0, -1.0, -0.2, 0.0, 0.4, 0.5, 1.3, 9.0):
        want = min(max(2 * v - 1, float(low)), float(high))
        assert float(cas(v)) == want
        assert float(num(np.array([v]))[0]) == want
        assert float(mp(mpmath.mpf(v))) == want
        assert float(e.subs(x, sp.Float(v))) == want  # a number folds


def test_a_symbolic_value_stays_and_its_derivative_is_the_indicator():
    e = clip(x**2, -1, 1)
    assert e.is_real
    assert e.xreplace({x: sp.Symbol("y", real=True)}).func is Clip
    d = sp.diff(e, x)
    assert d.subs(x, sp.Rational(1, 2)) == 1  # inside: 2 x times 1
    assert d.subs(x, 2) == 0
    assert e.rewrite(sp.Max) == sp.Min(sp.Max(x**2, -1), 1)


@pytest.mark.parametrize(("low", "high"), [(1, 1), (2, 1), (sp.Symbol("a"), 1), (0, sp.pi)])
def test_bounds_that_are_not_an_interval_of_constants_are_refused(low, high):
    with pytest.raises(ValueError, match="Clip"):
        clip(x, low, high)
