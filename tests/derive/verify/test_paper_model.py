"""Proof-check of the printed model, Eqs. 1-29 and 46-47 of Viet et al. 2012.

DOI 10.1007/s12206-012-0710-2. Each case compares the printed equation (derive/verify/paper.py)
with the derivation; the expected verdict is stated here, independently of the report.
"""

from __future__ import annotations

import pytest
import sympy as sp

from derive.model import geometry, sensor, wheels
from derive.model import symbols as S
from derive.symbolic.exact_zero import is_zero
from derive.verify import checks_control, paper
from derive.verify.checks_model import CHECKS
from derive.verify.verdict import Kind

E, A, F1, X = Kind.EXACT, Kind.ASSUMPTION, Kind.FIRST_ORDER, Kind.FAILS
EXPECTED = {
    "1": E, "2": E, "3": E, "4": F1, "5": E, "6": E, "7": E, "8": E, "9": E,
    "10": E, "11": E, "12": A, "13": A, "14": A, "15": A, "16": A, "17": A, "18": A,
    "19:1/3": X, "19:1/sqrt3": A, "20:1/3": X, "20:1/sqrt3": A,
    "21": A, "22": A, "23": A, "24": A, "25": A, "26": A, "27": E, "28": A, "29": E,
    "46": A, "47": A,
}


def _id(key: str) -> str:
    num, _, reading = key.partition(":")
    return f"eq{int(num):02d}" + (f"-reading-{reading}" if reading else "")


def test_every_printed_equation_has_a_check():
    assert set(CHECKS) == set(EXPECTED)
    assert set(paper.PRINTED) == set(CHECKS) | set(checks_control.CHECKS)


@pytest.mark.parametrize("key", list(EXPECTED), ids=_id)
def test_printed_equation(key):
    verdict = CHECKS[key]()
    assert verdict.kind is EXPECTED[key], verdict
    if verdict.kind is Kind.ASSUMPTION:
        # the model's assumption is the paper's (3); the wheels' is the reading of Fig. 3,
        # the sensor's the pi/3 travel read off Eq. 46 itself
        if key in {"46", "47"}:
            assert verdict.assumption == "travel"
        elif key.partition(":")[0] in {"16", "17", "18", "19", "20"}:
            assert verdict.assumption == "fig3"
        else:
            assert verdict.assumption == "3"
    if verdict.kind is Kind.FAILS:
        assert verdict.correct
        assert verdict.counterexample


def test_eq04_error_is_minus_half_beta_squared():
    """l_xz = l (1 - beta^2/2 + O(beta^4)) at alpha = 0, and l_xz = l exactly at beta = 0."""
    b = sp.Symbol("b", real=True)
    l_xz = geometry.derive().l_xz
    ser = sp.series(l_xz.subs(S.alpha, 0).subs(S.beta, b), b, 0, 4).removeO()
    assert sp.expand(ser - S.l * (1 - b**2 / 2)) == 0
    assert is_zero(l_xz.subs(S.beta, 0) - S.l)


@pytest.mark.parametrize("reading", ["1/3", "1/sqrt3"])
def test_eq19_net_force_of_each_reading(reading):
    """Apply the printed wheel forces for F_y = 1 to the derived balance."""
    forces = sp.Matrix([e.rhs for e in paper.printed(19, reading).eqs]).subs(S.F_y, 1)
    net = wheels.derive().platform_force(forces)
    expected_fy = 1 if reading == "1/sqrt3" else 1 / sp.sqrt(3)
    assert is_zero(net[0])
    assert is_zero(net[1] - expected_fy)
    assert is_zero(net[2])


def test_eq46_needs_the_pi_over_3_travel():
    derived = sensor.angle_from_voltage()
    printed = paper.printed(46).eqs[0].rhs
    assert is_zero(printed - derived.subs(S.span, sp.pi / 3))
    assert not is_zero(printed - derived.subs(S.span, sp.pi / 2))
