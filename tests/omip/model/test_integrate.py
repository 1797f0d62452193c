"""The Dormand-Prince 5(4) tableau against the Runge-Kutta order conditions (Butcher's rooted
trees up to order five), computed here from the tableau itself: a wrong coefficient breaks an
order condition even where a test run's tolerance would hide it."""

from __future__ import annotations

import numpy as np
import pytest

from omip.model import integrate as I


def _tableau():
    s = len(I._A)
    A = np.zeros((s, s))
    for i, row in enumerate(I._A):
        A[i, :len(row)] = row
    return A, A.sum(axis=1)  # the nodes: the row sums (the right-hand side is autonomous)


def _conditions(b, A, c):
    """``(order, value, want)`` for each rooted tree up to order five."""
    Ac, Ac2, Ac3 = A @ c, A @ c**2, A @ c**3
    return [
        (1, b.sum(), 1), (2, b @ c, 1 / 2),
        (3, b @ c**2, 1 / 3), (3, b @ Ac, 1 / 6),
        (4, b @ c**3, 1 / 4), (4, b @ (c * Ac), 1 / 8), (4, b @ Ac2, 1 / 12),
        (4, b @ (A @ Ac), 1 / 24),
        (5, b @ c**4, 1 / 5), (5, b @ (c**2 * Ac), 1 / 10), (5, b @ (c * Ac2), 1 / 15),
        (5, b @ (c * (A @ Ac)), 1 / 30), (5, b @ Ac**2, 1 / 20), (5, b @ Ac3, 1 / 20),
        (5, b @ (A @ (c * Ac)), 1 / 40), (5, b @ (A @ Ac2), 1 / 60),
        (5, b @ (A @ (A @ Ac)), 1 / 120),
    ]


def test_the_fifth_order_weights_meet_every_condition_to_order_five():
    A, c = _tableau()
    b = np.r_[I._A[6], 0.0]
    for order, got, want in _conditions(b, A, c):
        assert got == pytest.approx(want, abs=1e-14), (order, got, want)
    assert c[-1] == pytest.approx(1.0)
    assert c[-2] == pytest.approx(1.0)


def test_the_embedded_weights_are_fourth_order_and_not_fifth():
    A, c = _tableau()
    b4 = np.array(I._B4)
    conds = _conditions(b4, A, c)
    assert all(got == pytest.approx(want, abs=1e-14) for o, got, want in conds if o <= 4)
    assert any(abs(got - want) > 1e-6 for o, got, want in conds if o == 5)  # a real estimate
    assert np.allclose(np.array(I._E), np.r_[I._A[6], 0.0] - b4, atol=1e-16)


def test_the_stages_are_explicit():
    assert all(len(row) == i for i, row in enumerate(I._A))
