"""The DC motor chain: force -> torque -> current -> voltage -> duty, and its energy balance."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from derive.codegen import casadi_functions as CF
from derive.codegen import spec as SP
from derive.model import motor, robot, wheels
from derive.model import symbols as S
from derive.symbolic.exact_zero import zero_check
from derive.verify import robot_checks


def test_energy_balance_holds_exactly():
    result = robot_checks.motor_energy_balance(robot.paper())
    assert result.ok, result.detail
    assert "exact" in result.detail


def test_a_wrong_back_emf_breaks_the_energy_balance(monkeypatch):
    good = motor.chain()
    bad = motor.MotorChain(good.force, good.speed, good.wheel_torque, good.motor_torque,
                           good.current, good.motor_speed,
                           S.R_a * good.current - S.K_t * good.motor_speed, good.duty)
    monkeypatch.setattr(motor, "chain", lambda: bad)
    assert not robot_checks.motor_energy_balance(robot.paper()).ok


def test_the_duty_cycle_inverts():
    mc = motor.chain()
    d = sp.Symbol("d", real=True)
    assert zero_check(mc.duty.subs(mc.force, mc.force_at(d)) - d).zero


@pytest.mark.parametrize("deg", [(90, -30, 210), (45, 135, 225, 315)])
def test_rim_speeds_from_kinematics_are_the_balance_transposed(deg):
    lay = wheels.layout(tuple(sp.Rational(a) * sp.pi / 180 for a in deg))
    vx, vy, w = sp.symbols("v_x v_y w", real=True)
    got = motor.rim_speeds(lay, sp.Matrix([vx, vy]), w)
    want = lay.balance.T * sp.Matrix([vx, vy, S.L * w])
    assert all(zero_check(e).zero for e in got - want)


def test_generated_motor_command_and_force_round_trip():
    bot = robot.paper()
    cmd = CF.build(SP.spec("motor_command", bot), bot)
    force = CF.build(SP.spec("motor_force", bot), bot)
    p = [float(bot.value(k)) for k in ("platform.L", "wheels.radius", "motors.gear_ratio",
                                       "motors.efficiency", "motors.torque_constant",
                                       "motors.resistance", "motors.supply_voltage")]
    rng = np.random.default_rng(5)
    for _ in range(50):
        fw, v = rng.uniform(-3, 3, 3), rng.uniform(-0.3, 0.3, 2)
        psi, psid = rng.uniform(-3, 3), rng.uniform(-1, 1)
        duty, sat = cmd(fw, v, psi, psid, p)
        assert float(sat) == 0.0
        np.testing.assert_allclose(np.asarray(force(duty, v, psi, psid, p)).ravel(), fw,
                                   rtol=1e-12, atol=1e-12)
    # beyond the supply: clipped to one, flagged, and less force than asked
    duty, sat = cmd([80.0, 0.0, 0.0], [0.0, 0.0], 0.0, 0.0, p)  # 15.8 V at standstill
    assert float(sat) == 1.0
    assert np.asarray(duty).ravel()[0] == 1.0
    assert 0 < float(force(duty, [0.0, 0.0], 0.0, 0.0, p)[0]) < 80.0


def test_the_force_of_a_duty_beyond_the_supply_is_that_of_full_duty():
    bot = robot.paper()
    force = CF.build(SP.spec("motor_force", bot), bot)
    p = [0.2, 0.03, 19.0, 0.8, 0.02, 2.5, 12.0]
    full = np.asarray(force([1.0, -1.0, 0.5], [0.3, 0.1], 0.2, 0.1, p)).ravel()
    beyond = np.asarray(force([2.5, -7.0, 0.5], [0.3, 0.1], 0.2, 0.1, p)).ravel()
    np.testing.assert_array_equal(beyond, full)


def test_the_textbook_gearbox_creates_power_when_braking_and_the_check_says_so(monkeypatch):
    """``tau_m = tau_w / (eta N_g)`` both ways: braking, the motor would receive ``f s / eta``,
    more than the wheel gives; the check names the region."""
    good = motor.chain()
    tau_m = good.wheel_torque / (S.eta * S.N_g)
    current = tau_m / S.K_t
    volts = S.R_a * current + S.K_t * good.motor_speed
    textbook = motor.MotorChain(good.force, good.speed, good.wheel_torque, tau_m, current,
                                good.motor_speed, volts, volts / S.V_s)
    monkeypatch.setattr(motor, "chain", lambda: textbook)
    result = robot_checks.motor_energy_balance(robot.paper())
    assert not result.ok
    assert "not shown >= 0" in result.detail


def test_the_gearbox_loses_power_both_ways_and_is_continuous():
    """Over random forces, speeds (many in the band) and efficiencies: the loss is never
    negative; beyond the band the motor's power is ``f s / eta`` driving and ``eta f s``
    braking; the torque is continuous across the band's edges and zero."""
    mc = motor.chain()
    f_torque = sp.lambdify((mc.force, mc.speed, S.eta, S.r_w, S.N_g), mc.motor_torque)
    rng = np.random.default_rng(37)
    band = float(motor.GEAR_BAND)
    for _ in range(2000):
        f, eta = rng.uniform(-50, 50), rng.uniform(0.3, 1.0)
        s = rng.choice([rng.uniform(-2 * band, 2 * band), rng.uniform(-3, 3)])
        r_w, N_g = rng.uniform(0.01, 0.1), rng.uniform(1, 100)
        power = f_torque(f, s, eta, r_w, N_g) * N_g * s / r_w  # tau_m w_m
        assert power - f * s >= -1e-9 * abs(f * s)
        if abs(s) > band:
            want = f * s / eta if f * s > 0 else eta * f * s
            assert power == pytest.approx(want, rel=1e-12)
    for edge in (-band, 0.0, band):
        near = [f_torque(10.0, edge + d, 0.8, 0.03, 19.0) for d in (-1e-9, 1e-9)]
        assert near[0] == pytest.approx(near[1], rel=1e-6)
