"""The derivation's own symbolic tools: the exact zero test, truncated series, and the cheap
rewrites used before code generation. Each is checked against SymPy's slow general routes."""

from __future__ import annotations

import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from derive.symbolic.exact_zero import is_zero, trig_reduce, zero_check
from derive.symbolic.series import taylor
from derive.symbolic.tidy import tidy, trig_cancel

a, b, x, y = sp.symbols("a b x y", real=True)
M, m = sp.symbols("M m", positive=True)
eps = sp.Symbol("eps", positive=True)
t = sp.Symbol("t")


@pytest.mark.parametrize("expr", [
    sp.sin(a) ** 2 + sp.cos(a) ** 2 - 1,
    sp.tan(a) * sp.cos(a) - sp.sin(a),
    sp.sin(2 * a) - 2 * sp.sin(a) * sp.cos(a),
    sp.cos(2 * a) - 1 + 2 * sp.sin(a) ** 2,
    sp.sin(a + b) - sp.sin(a) * sp.cos(b) - sp.cos(a) * sp.sin(b),
    1 / sp.cos(a) ** 2 - 1 - sp.tan(a) ** 2,
    (M + m * sp.sin(a) ** 2) / (M + m - m * sp.cos(a) ** 2) - 1,
    sp.Function("q")(t).diff(t) * (sp.sin(sp.Function("q")(t)) ** 2
                                    + sp.cos(sp.Function("q")(t)) ** 2 - 1),
], ids=["pythagoras", "tan", "double-sin", "double-cos", "sum", "sec", "rational", "of-time"])
def test_trig_reduce_proves_identities(expr):
    assert trig_reduce(expr).zero
    assert zero_check(expr).proved


@pytest.mark.parametrize("expr", [
    sp.sin(a) - sp.cos(a), sp.sin(a) ** 2 - sp.cos(a) ** 2, sp.sin(a) * x - y,
    1 / (M + m * sp.sin(a) ** 2) - 1 / M,
])
def test_trig_reduce_refutes_non_identities(expr):
    red = trig_reduce(expr)
    assert red.complete
    assert not red.zero
    assert not is_zero(expr)
    chk = zero_check(expr)
    assert not chk.zero
    assert chk.point is not None


def test_trig_reduce_proves_radical_identities_only_on_the_domain():
    """Square roots are handled for |angles| < pi/2: a proof there is marked as such, and
    a root it cannot rewrite stays an independent variable (sound, undecided)."""
    w = sp.sqrt(1 + sp.tan(a) ** 2)
    red = trig_reduce(w * sp.cos(a) - 1)  # true only for cos a > 0
    assert red.zero
    assert red.on_domain
    assert not red.complete
    assert "pi/2" in zero_check(w * sp.cos(a) - 1).method
    g = 1 - sp.sin(a) ** 2 * sp.sin(b) ** 2  # the rod's norm, and l_xz = l cos b / sqrt(g)
    lxz = sp.sqrt(sp.cos(b) ** 2 / g)
    red = trig_reduce(lxz * sp.sqrt(g) - sp.cos(b))
    assert red.zero
    assert red.radicals == (1 - sp.sin(a) ** 2 * sp.sin(b) ** 2,)
    assert not trig_reduce(lxz * sp.sqrt(g) + sp.cos(b)).zero
    assert not trig_reduce(sp.sqrt(x**2) - x).zero  # |x| for a real x: not rewritten


_polys = st.lists(st.tuples(st.integers(-3, 3), st.integers(0, 3), st.integers(0, 3),
                            st.integers(0, 2)), min_size=1, max_size=6)


def _poly(terms):
    return sp.Add(*(k * sp.sin(a) ** i * sp.cos(a) ** j * x ** n for k, i, j, n in terms))


@settings(max_examples=40, deadline=None)
@given(_polys, _polys)
def test_trig_reduce_decides_ideal_membership(p_terms, q_terms):
    """p + (sin^2 + cos^2 - 1) q is zero exactly when p is, for random polynomials p, q."""
    p, q = _poly(p_terms), _poly(q_terms)
    expr = p + (sp.sin(a) ** 2 + sp.cos(a) ** 2 - 1) * q
    red = trig_reduce(expr)
    assert red.complete
    # decided independently: p vanishes on the circle iff it does at 8 rational points of it
    pts = [(sp.Rational(2 * k, k * k + 1), sp.Rational(k * k - 1, k * k + 1)) for k in range(2, 10)]
    vanishes = all(sp.expand(p.subs({sp.sin(a): s, sp.cos(a): c, x: xv})) == 0
                   for s, c in pts for xv in (sp.Rational(1, 3), 2, -5))
    assert red.zero == vanishes


@pytest.mark.parametrize("expr", [
    sp.sqrt(1 + sp.tan(eps * a) ** 2 + sp.tan(eps * b) ** 2),
    sp.sin(eps * a) / (M + m * sp.cos(eps * b) ** 2),
    (1 + eps * x) ** sp.Rational(-3, 2) * sp.cos(1 + eps * a),
    sp.exp(eps * x) * sp.tan(eps * a) ** 2 + eps ** 3 * y,
    sp.cos(eps * a) ** 2 * x ** 2 / (1 + eps * y) ** 2,
], ids=["rod-norm", "rational", "offset-angle", "exp", "lagrangian-like"])
def test_taylor_matches_sympy_series(expr):
    order = 5
    ref = sp.series(expr, eps, 0, order + 1).removeO()
    got = taylor(expr, eps, order)
    assert len(got) == order + 1
    for n, c in enumerate(got):
        assert is_zero(c - ref.coeff(eps, n)), n


def test_taylor_refuses_what_it_cannot_expand():
    with pytest.raises(ValueError, match="vanishes"):
        taylor(1 / sp.sin(eps * a), eps, 3)
    with pytest.raises(NotImplementedError):
        taylor(sp.atan(eps * a), eps, 3)


_REWRITE_CASES = [
    sp.sin(2 * a) * x / (-2 * M + m * sp.cos(2 * a) - m),
    (sp.cos(a) * y - M * sp.sin(a)) / (M + m - m * sp.cos(a) ** 2) + sp.tan(a),
    x * sp.sin(a) ** 2 / sp.cos(a) - sp.sin(2 * a) / (M + m * sp.sin(a) ** 2),
]


@pytest.mark.parametrize("rewrite", [tidy, trig_cancel])
@pytest.mark.parametrize("expr", _REWRITE_CASES)
def test_rewrites_are_exact_and_drop_double_angles(rewrite, expr):
    out = rewrite(expr)
    assert trig_reduce(out - expr).zero
    assert all(f.args[0] == a for f in out.atoms(sp.sin, sp.cos))  # only sin a, cos a


def test_tidy_gives_the_physical_denominator():
    out = tidy(sp.sin(2 * a) / (-2 * M + m * sp.cos(2 * a) - m))
    assert sp.denom(sp.factor(out)).has(M + m * sp.sin(a) ** 2)


def test_zero_check_never_calls_a_proved_nonzero_expression_zero():
    """Nonzero only far outside the sampled box: the exact reduction still says "not zero"."""
    tiny = sp.Rational(1, 10**60) * x**2 * sp.sin(a)
    chk = zero_check(tiny)
    assert not chk.zero
    assert chk.proved


def test_positivity_certificate_on_the_domain():
    """c0 > sum |c_k| over monomials in sines (|sin| < 1) and cosines (0 < cos <= 1)."""
    from derive.symbolic.circle import circle_variables  # noqa: PLC0415
    from derive.symbolic.radicals import certified_positive  # noqa: PLC0415

    circ = circle_variables(sp.sin(a) + sp.sin(b), cos_positive=True)
    (sa, ca), (sb, cb) = circ.pairs
    assert certified_positive(1 - sa**2 * sb**2, circ)  # the rod's norm squared
    assert certified_positive(ca**2 + cb**2 - ca**2 * cb**2, circ)  # the same, in cosines
    assert certified_positive(2 - ca, circ)
    assert not certified_positive(1 - ca, circ)  # zero at a = 0
    assert not certified_positive(sp.Rational(1, 2) - sa**2, circ)  # negative near pi/2
    assert not certified_positive(1 - x * sa**2, circ)  # a parameter: no certificate


def test_nested_numeric_radicals_are_decided_exactly():
    """sqrt(2 - sqrt(3)) = (sqrt(6) - sqrt(2))/2: simplify cannot denest it; the test can."""
    F = sp.Symbol("F", real=True)
    same = sp.sqrt(2 - sp.sqrt(3)) - (sp.sqrt(6) - sp.sqrt(2)) / 2
    chk = zero_check(same + F * (sp.sqrt(2 + sp.sqrt(3)) - (sp.sqrt(6) + sp.sqrt(2)) / 2))
    assert chk.zero
    assert chk.proved
    wrong = zero_check(same + F * sp.sqrt(2 - sp.sqrt(3)) - F * sp.Rational(1, 4))
    assert not wrong.zero
    assert wrong.point is not None


def test_a_rotated_wheel_layout_inverts_its_balance(monkeypatch):
    """A correct map with nested radicals (wheels turned by 15 deg) is not reported FAILED."""
    from derive.model import wheels  # noqa: PLC0415
    from derive.verify import consistency  # noqa: PLC0415

    quarter = sp.pi / 12
    monkeypatch.setattr(wheels, "WHEEL_ANGLES", tuple(a + quarter for a in wheels.WHEEL_ANGLES))
    wheels.derive.cache_clear()
    try:
        result = consistency.wheel_maps_inverse()
    finally:
        wheels.derive.cache_clear()
    assert result.ok, result
    assert "minimal polynomial" in result.detail


@pytest.mark.parametrize("fn", ["sin", "cos", "tan", "cot", "sec", "csc"])
def test_each_trigonometric_atom_becomes_its_value_in_circle_variables(fn):
    """Every atom the circle variables take (:data:`TRIG`), written in ``s, c`` and put back,
    is the atom's value at random angles, and the exact test decides the reciprocal
    identities through it."""
    from derive.symbolic.circle import circle_variables  # noqa: PLC0415

    a = sp.Symbol("a", real=True)
    atom = getattr(sp, fn)(a)
    circ = circle_variables(atom)
    back = circ.forward[atom].xreplace(circ.back)
    for v in (0.3, -1.1, 2.5):
        assert float(back.subs(a, v)) == pytest.approx(float(atom.subs(a, v)), rel=1e-14)
    identity = {"sin": sp.csc(a) * sp.sin(a) - 1, "cos": sp.sec(a) * sp.cos(a) - 1,
                "tan": sp.tan(a) * sp.cot(a) - 1, "cot": sp.cot(a) ** 2 + 1 - sp.csc(a) ** 2,
                "sec": sp.sec(a) ** 2 - sp.tan(a) ** 2 - 1, "csc": sp.csc(a) - 1 / sp.sin(a)}
    assert zero_check(identity[fn]).zero
    assert not zero_check(identity[fn] + sp.sec(a) - sp.cos(a)).zero
