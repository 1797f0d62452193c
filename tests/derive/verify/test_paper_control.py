"""Proof-check of the printed controller, Eqs. 30-45 of Viet et al. 2012.

DOI 10.1007/s12206-012-0710-2. x_e, e_b, delta, V1-V3, u, lhat as in the paper.
"""

from __future__ import annotations

import pytest

from derive.verify.checks_control import CHECKS
from derive.verify.verdict import Kind

E, A = Kind.EXACT, Kind.ASSUMPTION
EXPECTED = {
    "30": E, "31": E, "32": E, "33": E, "34": E, "35": E, "36": E, "37": E, "38": A,
    "39": E, "40": E, "41": A, "42": E, "43": E, "44": A, "45": E,
}


def test_every_controller_equation_has_a_check():
    assert set(CHECKS) == set(EXPECTED)


@pytest.mark.parametrize("key", list(EXPECTED), ids=lambda k: f"eq{k}")
def test_printed_equation(key):
    verdict = CHECKS[key]()
    assert verdict.kind is EXPECTED[key], verdict
    if verdict.kind is Kind.ASSUMPTION:
        assert verdict.assumption == "3"
    assert all(c.zero for c in verdict.checks)
