"""The generator's LQR (``derive/control/lqr.py``): the Riccati solution solves the equation,
a stiff robot that 40 digits cannot serve gets more, and the robot check refuses a gain that
does not stabilize."""

from __future__ import annotations

import mpmath
import sympy as sp

from derive.control import lqr
from derive.model import robot as R
from derive.model import symbols as S
from derive.verify import robot_checks


class _Stiff:
    """A valid robot's values that are hard to design for: a 5 g platform, a 4 mm rod and a
    joint friction of 1,488 N m s/rad (open-loop eigenvalues 2e-6 and -1.9e10)."""

    name = "stiff"

    def symbol_values(self):
        v = {S.M: "0.005247807992143493", S.m: "0.02932267918919699",
             S.l: "0.004197645154152314", S.g: "25.636633629300174", S.I: "0",
             S.c: "1487.77521635696", S.k: "0"}
        return {k: sp.Rational(x) for k, x in v.items()}


def test_the_riccati_solution_solves_the_riccati_equation():
    robot = R.paper()
    d = lqr.design(robot)
    A_exact, B_exact = lqr.plant(robot)
    with mpmath.workdps(40):
        A = mpmath.matrix([[mpmath.mpf(sp.N(v, 40)) for v in row] for row in A_exact.tolist()])
        B = mpmath.matrix([[mpmath.mpf(sp.N(v, 40))] for v in B_exact])
        Q = mpmath.diag([1 / mpmath.mpf(d.bounds[k]) ** 2
                         for k in ("s_max", "angle_max", "v_max", "rate_max")])
        r = 1 / mpmath.mpf(d.bounds["force_max"]) ** 2
        X = lqr._care(A, B, Q, r)
        residual = A.T * X + X * A - X * B * B.T * X / r + Q
        assert mpmath.mnorm(residual, 1) < mpmath.mpf(10) ** -30 * mpmath.mnorm(Q, 1)
        assert max(abs(float(v)) for v in (B.T * X / r - mpmath.matrix([d.gain]))) < 1e-12


def test_a_stiff_robot_gets_the_digits_it_needs():
    d = lqr.design(_Stiff())
    assert all(p.real < 0 for p in d.poles)
    # at 40 digits alone the closed loop's slow pole comes out unstable
    _, poles = lqr._solve(*lqr.plant(_Stiff()), d.bounds, lqr.DIGITS[0])
    assert not all(p.real < 0 for p in poles)
    # and its gain (5e14 N/rad) is beyond the firmware's range: the generator refuses it
    check = robot_checks.lqr_design(_Stiff())
    assert not check.ok
    assert "too stiff" in check.detail


def test_the_robot_check_refuses_a_gain_that_does_not_stabilize(monkeypatch):
    robot = R.paper()
    assert robot_checks.lqr_design(robot).ok
    good = lqr.design(robot)
    flipped = lqr.LqrDesign(good.bounds, tuple(-g for g in good.gain), good.poles)
    monkeypatch.setattr(lqr, "design", lambda _robot: flipped)
    assert not robot_checks.lqr_design(robot).ok
    huge = lqr.LqrDesign(good.bounds, (2e10, *good.gain[1:]), good.poles)
    monkeypatch.setattr(lqr, "design", lambda _robot: huge)
    check = robot_checks.lqr_design(robot)
    assert not check.ok
    assert "too stiff" in check.detail
