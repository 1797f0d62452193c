"""Change the unit of time: what is dimensionally consistent scales, exactly.

Run the world ``sigma`` times slower: every quantity whose unit holds ``s^n`` is multiplied by
``sigma^n`` (gravity by ``sigma^-2``, a friction in N s/m by ``sigma^-1``, a force by
``sigma^-2``, a gain in 1/s by ``sigma^-1``), rates by ``1/sigma``, accelerations by
``sigma^-2``. A model built from free-body diagrams then gives the same motion on the slower
clock; with ``sigma = 2`` every scaling is a power of two, so the numbers agree to the last bit
wherever the arithmetic is dimensionally consistent, and a term with a wrong unit (a rate for
an angle, ``g`` where ``g l`` belongs) shows. The time exponents come from the units of the
range table, parsed here, not from ``derive/``.

Not everything is consistent, and the tests say which: the paper's backstepping design adds
``x_e^2 / 2`` [rad^2] and ``e_b^2 / 2`` [(rad/s)^2] in one Lyapunov function (Eq. 39), so its
law holds a hidden weight of 1 s^2 between them and is another controller on another clock;
the gearbox's band (``derive.model.motor.GEAR_BAND``) is a fixed speed, so the motors are not
tested here.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from omip.core import artifacts
from omip.core.params import Params
from omip.model.designs import LqrWeights, lqr_gain

SIGMA = 2.0
_TIME = {"s": 1, "N": -2, "V": -3, "ohm": -3, "A": 0, "kg": 0, "m": 0, "rad": 0, "deg": 0, "1": 0}
"""Each base unit's power of seconds (N = kg m s^-2, V = kg m^2 s^-3 A^-1, ohm = V / A)."""


def time_exponent(unit: str) -> int:
    """The power of seconds in a unit such as ``m^2 s/rad^2`` or ``N m s/rad``."""
    total, sign = 0, 1
    for token in re.split(r"\s+|(/)", unit.strip()):
        if not token:
            continue
        if token == "/":
            sign = -1
            continue
        base, _, power = token.partition("^")
        total += sign * _TIME[base] * int(power or 1)
    return total


def test_the_unit_parser_reads_the_table():
    assert [time_exponent(u) for u in ("m/s^2", "N s/m", "m^2 s/rad^2", "1/s", "N m/A", "ohm",
                                       "kg m^2", "")] == [-2, -1, 1, -1, -2, -3, 0, 0]
    units = {r["unit"] for r in artifacts.ranges().values()}
    for unit in units:  # every unit of the table parses
        time_exponent(unit)


def _slower(params: Params, sigma: float = SIGMA) -> Params:
    ranges = artifacts.ranges()
    changes = {}
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        n = time_exponent(ranges[{"lam": "lambda"}.get(f.name, f.name)]["unit"])
        if value is not None and n:
            changes[f.name] = value * sigma**n
    return params.with_(**changes)


def _vector(params: Params, function: str) -> np.ndarray:
    return np.array([params.value(n) for n in artifacts.elements(function, "p")], float)


@pytest.mark.parametrize("function", ["omip_dynamics", "planar_dynamics",
                                      "planar_dynamics_full"])
def test_the_plant_on_a_slower_clock_is_the_same_motion_to_the_bit(function):
    """Random states, rates and forces, friction and inertia included: the accelerations of
    the slowed world are the accelerations over ``sigma^2``, bit for bit."""
    fn = artifacts.function(function)
    n = fn.size1_in(0)
    p = Params.paper(I=0.004, c=0.02, k=0.3)
    rng = np.random.default_rng(33)
    for _ in range(200):
        q, dq = rng.uniform(-0.5, 0.5, n), rng.uniform(-2, 2, n)
        F = rng.uniform(-20, 20, fn.size1_in(2))
        fast = np.asarray(fn(q, dq, F, _vector(p, function))).ravel()
        slow = np.asarray(fn(q, dq / SIGMA, F / SIGMA**2, _vector(_slower(p), function))).ravel()
        np.testing.assert_array_equal(slow, fast / SIGMA**2)


def test_the_heading_loop_and_the_platform_on_a_slower_clock_scale_to_the_bit():
    """The heading law's moment (I_z, its natural frequency) and the platform's response."""
    yaw, motion = artifacts.function("yaw_control"), artifacts.function("platform_motion")
    p, slow = Params.paper(), _slower(Params.paper())
    rng = np.random.default_rng(34)
    for _ in range(100):
        psi, rate, ref = rng.uniform(-3, 3), rng.uniform(-2, 2), rng.uniform(-3, 3)
        fast_nz = float(yaw([psi, rate], ref, _vector(p, "yaw_control")))
        slow_nz = float(yaw([psi, rate / SIGMA], ref, _vector(slow, "yaw_control")))
        assert slow_nz == fast_nz / SIGMA**2
        F = np.r_[rng.uniform(-10, 10, 2), fast_nz]
        fast = [np.asarray(v).ravel() for v in motion(F, psi, p.I_z)]
        slower = [np.asarray(v).ravel() for v in motion(F / SIGMA**2, psi, slow.I_z)]
        for a, b in zip(fast, slower, strict=True):
            np.testing.assert_array_equal(b, a / SIGMA**2)


def test_the_lqr_on_a_slower_clock_is_the_same_policy():
    """Bryson's weights with the speed, rate and force bounds slowed: the Riccati solution
    gives the same policy, so the gains on the positions scale by ``sigma^-2`` and on the rates
    by ``sigma^-1`` (to the solver's rounding)."""
    w = LqrWeights()
    ws = dataclasses.replace(w, v_max=w.v_max / SIGMA, rate_max=w.rate_max / SIGMA,
                             force_max=w.force_max / SIGMA**2)
    fast, slow = lqr_gain(Params.paper(), w), lqr_gain(_slower(Params.paper()), ws)
    want = fast * np.array([SIGMA**-2, SIGMA**-2, SIGMA**-1, SIGMA**-1])
    np.testing.assert_allclose(slow, want, rtol=1e-9, atol=0)


def test_eq_39_makes_the_backstepping_law_another_law_on_another_clock():
    """A result, not a bug: Eq. 39 adds ``x_e^2 / 2`` and ``e_b^2 / 2`` (rad^2 and
    (rad/s)^2), and Eq. 40's ``(1 - K1^2) x_e`` follows, whose 1 is 1 s^-2: the law's force on
    the slowed world is not the force over ``sigma^2``, although its angle error is the same
    angle."""
    fn = artifacts.function("backstepping")
    p, slow = Params.paper(), _slower(Params.paper())
    rng = np.random.default_rng(35)
    worst = 0.0
    for _ in range(50):
        a, ad, lhat = rng.uniform(-0.3, 0.3), rng.uniform(-1, 1), rng.uniform(0.1, 0.5)
        F, _, x_e, _ = (float(v) for v in fn([a, ad, lhat], [0, 0, 0],
                                             _vector(p, "backstepping")))
        Fs, _, x_es, _ = (float(v) for v in fn([a, ad / SIGMA, lhat], [0, 0, 0],
                                               _vector(slow, "backstepping")))
        assert x_es == x_e  # the angle error is an angle
        worst = max(worst, abs(Fs * SIGMA**2 - F) / max(abs(F), 1e-9))
    assert worst > 1e-3  # another controller, by far more than rounding
