"""Omni-wheels at any angles: the balance and its minimum-norm allocation, checked exactly."""

from __future__ import annotations

import re

import numpy as np
import pytest
import sympy as sp

from derive.model import wheels
from derive.model.robot import Robot
from derive.symbolic.exact_zero import zero_check
from derive.verify import robot_checks

DEG = sp.pi / 180


def _layout(*deg):
    return wheels.layout(tuple(sp.Rational(d) * DEG for d in deg))


@pytest.mark.parametrize("deg", [(90, -30, 210), (45, 135, 225, 315), (0, 72, 144, 216, 288),
                                 (10, 100, 200, 290, 37)])
def test_allocation_reproduces_any_wrench_exactly(deg):
    robot = Robot("t", "", (), tuple(sp.Rational(d) for d in deg))
    for check in (robot_checks.allocation_exact, robot_checks.allocation_least_norm):
        result = check(robot)
        assert result.ok, result.detail
        assert "exact" in result.detail  # decided, not sampled


def test_four_wheels_at_45_deg_share_the_force_evenly():
    lay = _layout(45, 135, 225, 315)
    fx, fy, nz = sp.symbols("F_x F_y N_z", real=True)
    f = lay.wheel_forces(fx, fy, nz)
    r2 = sp.sqrt(2)
    want = [(-fx + fy) * r2 / 4, (-fx - fy) * r2 / 4, (fx - fy) * r2 / 4, (fx + fy) * r2 / 4]
    for got, w in zip(f, want, strict=True):
        assert zero_check(got - w - nz / (4 * wheels.S.L)).zero


def test_three_wheels_give_the_papers_allocation():
    lay = _layout(90, -30, 210)
    assert all(zero_check(e).zero for e in lay.allocation[:, :2] - wheels.derive().allocation)


def test_allocation_is_the_least_norm_solution_numerically():
    lay = _layout(0, 80, 170, 260)
    B = np.array(lay.balance.evalf(), dtype=float)
    A = np.array(lay.allocation.evalf(), dtype=float)
    w = np.array([3.0, -2.0, 0.5])
    f = A @ w
    assert np.allclose(B @ f, w)
    null = np.linalg.svd(B)[2][3:]  # the wheel forces that change no wrench
    assert np.allclose(null @ f, 0)  # none of them in the allocation
    g = f + 2.0 * null[0]
    assert np.allclose(B @ g, w)
    assert np.linalg.norm(g) > np.linalg.norm(f)


def test_a_least_norm_mutant_is_caught(monkeypatch):
    lay = _layout(45, 135, 225, 315)
    bad = wheels.WheelLayout(lay.angles, lay.balance,
                             lay.allocation + sp.Matrix([1, -1, 1, -1]) * sp.Matrix([[0, 0, 1]]))
    robot = Robot("t", "", (), (45, 135, 225, 315))
    monkeypatch.setattr(Robot, "layout", lambda _self: bad)
    assert robot_checks.allocation_exact(robot).ok  # (1,-1,1,-1) changes no wrench...
    assert not robot_checks.allocation_least_norm(robot).ok  # ...but is not least-norm


@pytest.mark.parametrize(("deg", "reason"), [((0, 180), "at least three"),
                                             ((0, 90, -270), "same angle"),
                                             ((0, 1, 2), "close to one side")])
def test_a_layout_that_cannot_produce_every_wrench_is_rejected(deg, reason):
    with pytest.raises(wheels.LayoutError, match=reason):
        _layout(*deg)


def test_three_even_wheels_give_the_conditioning_the_message_states():
    lay = wheels.layout((sp.pi / 2, -sp.pi / 6, 7 * sp.pi / 6))
    gram = lay.balance * lay.balance.T
    ratio = sp.nsimplify(gram.det() / gram.trace() ** 3)
    assert ratio == sp.Rational(1, 32)
    stated = re.search(r"apart give (1/\d+)", wheels._ill_conditioned(lay.angles)).group(1)
    assert sp.Rational(stated) == ratio


@pytest.mark.parametrize("deg", [
    (0, 10, 180),  # a RecursionError once
    tuple(round(30 * i + 0.37 * i, 2) for i in range(12)),  # twelve decimal angles: > 900 s
    (0, 97.3, 181.9, 275.4),
])
def test_irregular_layouts_give_their_numeric_maps(deg):
    """What code generation takes of a layout (:meth:`WheelLayout.allocation_for_code`):
    numbers that invert the balance, built without the exact entries (twelve decimal angles
    once took over 900 s; the entries' cost is the bench's business, not a wall time here)."""
    lay = wheels.layout(tuple(sp.Rational(str(d)) * sp.pi / 180 for d in deg))
    alloc = np.array(lay.allocation_for_code().subs(wheels.S.L, 1), dtype=float)
    balance = np.array(lay.for_code(lay.balance), dtype=float)
    np.testing.assert_allclose(balance @ alloc, np.eye(3), atol=1e-12)
    assert "allocation" not in lay.__dict__ or lay.generic is None  # not built on the way


def test_a_generic_layouts_exact_allocation_agrees_with_its_numbers():
    """The exact entries, built when asked for, are the numbers code generation takes."""
    lay = wheels.layout(tuple(sp.Rational(d) * sp.pi / 180 for d in ("0", "97.3", "181.9",
                                                                      "275.4")))
    assert lay.generic is not None
    exact = np.array(lay.allocation.evalf(20), dtype=float)
    np.testing.assert_allclose(exact, np.array(lay.allocation_for_code(), dtype=float),
                               rtol=0, atol=1e-14)


@pytest.mark.parametrize("deg", [(90, -30, 210), (45, 135, 225, 315), (0, 70, 150, 220, 290)])
def test_relabelling_the_wheels_permutes_their_forces_and_speeds(deg):
    """The same wheels listed in another order: the balance's columns, the allocation's rows
    and the rim speeds come permuted, nothing else changes (exactly, for radical layouts;
    to the code's 30 digits for the five-wheel robot's)."""
    from derive.model import motor  # noqa: PLC0415

    order = list(range(len(deg)))[::-1]
    order = order[1:] + order[:1]  # a permutation that moves every wheel
    lay, rel = _layout(*deg), _layout(*(deg[i] for i in order))
    v = sp.Matrix(sp.symbols("v_x v_y", real=True))
    w = sp.Symbol("w", real=True)
    speeds, speeds_rel = motor.rim_speeds(lay, v, w), motor.rim_speeds(rel, v, w)
    alloc, alloc_rel = lay.allocation_for_code(), rel.allocation_for_code()
    for k, i in enumerate(order):
        assert all(zero_check(e).zero for e in rel.balance[:, k] - lay.balance[:, i])
        assert zero_check(speeds_rel[k] - speeds[i]).zero
        diff = (alloc_rel[k, :] - alloc[i, :]).subs(wheels.S.L, 1)
        assert max(abs(float(e)) for e in diff) < 1e-25, (k, i)


def _condition_ratio(deg) -> float:
    """``det(B B^T) / trace(B B^T)^3`` in numpy, from the balance's definition."""
    a = np.radians(np.asarray(deg, dtype=float))
    B = np.vstack([-np.sin(a), np.cos(a), np.ones_like(a)])
    G = B @ B.T
    return float(np.linalg.det(G) / np.trace(G) ** 3)


def _spread_at(ratio: float) -> str:
    """The spread ``d`` (degrees, four decimals) of wheels at ``0, d, 2 d`` whose condition is
    ``ratio``: bisection on the numpy ratio, which grows with ``d``."""
    lo, hi = 1e-3, 60.0
    for _ in range(80):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _condition_ratio((0, mid, 2 * mid)) < ratio else (lo, mid)
    return f"{hi:.4f}"


@pytest.mark.parametrize(("factor", "admitted"), [(0.5, False), (0.9, False), (1.1, True),
                                                  (2.0, True)])
def test_the_conditioning_floor_is_where_the_message_says(factor, admitted):
    """Either side of :data:`wheels.CONDITION_FLOOR`, by the ratio's own definition here: a
    layout just below is refused with the reason, one just above is built."""
    d = _spread_at(factor * wheels.CONDITION_FLOOR)
    deg = (0, d, str(2 * sp.Rational(d)))
    ratio = _condition_ratio([float(sp.Rational(v)) for v in deg])
    assert (ratio >= wheels.CONDITION_FLOOR) == admitted  # the rounded angles: same side
    if admitted:
        assert _layout(*deg).count == 3
    else:
        with pytest.raises(wheels.LayoutError, match="close to one side"):
            _layout(*deg)
