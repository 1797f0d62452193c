"""The SymPy-to-CasADi translator against SymPy's own evaluation, node type by node type,
at random points: every function the module says it supports, in both argument orders."""

from __future__ import annotations

import zlib

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from derive.codegen.to_casadi import translate

x, y, z = sp.symbols("x y z", real=True)
SUPPORTED = [
    sp.sin(x) * y, sp.cos(x) - z, sp.tan(x / 3), sp.asin(x / 4), sp.acos(y / 4), sp.atan(x * y),
    sp.atan2(x, y), sp.atan2(y, x) + sp.atan2(-z, x), sp.exp(x / 2) / y, sp.log(y * y + 1),
    sp.Abs(x - y), sp.sign(x - z), sp.sinh(x / 2), sp.cosh(y / 3), sp.tanh(z),
    sp.Min(x, y), sp.Max(x, y, z), sp.Min(x, 2 * y) - sp.Max(z, -x),
    x**3 / y**2, sp.sqrt(y * y + 1), (x * x + 1) ** sp.Rational(-3, 2), x**-1 * z**-2 * y,
    sp.pi * x + sp.E * y + sp.Rational(3, 7) * z + sp.Float(0.25),
]


@pytest.mark.parametrize("expr", SUPPORTED, ids=str)
@pytest.mark.parametrize("cse", [True, False])
def test_the_translation_evaluates_as_sympy(expr, cse):
    sx = ca.SX.sym("v", 3)
    out = translate([expr], {x: sx[0], y: sx[1], z: sx[2]}, cse=cse)[0]
    f = ca.Function("f", [sx], [out])
    rng = np.random.default_rng(zlib.crc32(str(expr).encode()))
    for _ in range(20):
        v = rng.uniform(-3, 3, 3)
        v[1] = v[1] if abs(v[1]) > 0.1 else 0.5  # away from the divisions by y and z
        v[2] = v[2] if abs(v[2]) > 0.1 else -0.5
        want = float(expr.xreplace({x: v[0], y: v[1], z: v[2]}).evalf(30))
        got = float(f(v))
        assert got == pytest.approx(want, rel=1e-12, abs=1e-12), (expr, v)


def test_an_unsupported_node_is_named():
    with pytest.raises(TypeError, match="gamma"):
        translate([sp.gamma(x)], {x: ca.SX.sym("x")})
