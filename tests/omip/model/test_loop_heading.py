"""The heading: a state of the plant, held by the controller; what a 5 % torque error does."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from omip.core import artifacts
from omip.core.params import Initial, ParameterError, Params
from omip.model.layout import param_layout, param_vector, signals, wheel_names
from omip.model.loop import LoopSpec
from omip.run.simulation import simulate
from omip.studies.reproduction import HEADING_ERROR, heading_study


def _actuation(hold: bool, psi: float, force: tuple[float, float]) -> tuple:
    spec = LoopSpec("coupled", "adaptive")
    n = len(artifacts.state_order("closed_loop"))
    z = np.zeros(n)
    z[artifacts.state_order("closed_loop").index("psi")] = psi
    P = param_vector(Params.paper(), yaw_hold=hold)
    zs, Ps, fs = ca.SX.sym("z", n), ca.SX.sym("P", param_layout().size), ca.SX.sym("F", 2)
    fw, _, _ = spec.actuate(fs, zs, Ps)
    applied, nz, _psidd = spec.platform(fw, zs, Ps)
    fn = ca.Function("a", [zs, Ps, fs], [applied, nz, fw])
    return tuple(np.asarray(v).ravel() for v in fn(z, P, list(force)))


def test_the_heading_loop_turns_the_command_into_the_body_frame():
    applied, _nz, _ = _actuation(True, np.pi / 2, (3.0, -1.0))
    assert np.allclose(applied, [3.0, -1.0], atol=1e-12)  # the world gets what was asked
    applied, _, _ = _actuation(False, np.pi / 2, (3.0, -1.0))
    assert np.allclose(applied, [1.0, 3.0], atol=1e-12)  # turned a quarter with the body


def test_the_heading_loop_pushes_back_against_a_heading_error():
    _, nz, fw = _actuation(True, 0.1, (0.0, 0.0))
    p = Params.paper()
    assert nz[0] == pytest.approx(-p.I_z * p.yaw_wn**2 * 0.1)
    assert nz[0] < 0
    assert np.all(np.isfinite(fw))


def test_signals_name_every_wheel():
    names = wheel_names()
    assert names == tuple(f"F{i + 1}" for i in range(artifacts.wheel_count()))
    assert signals()[2:2 + len(names)] == names


def test_a_five_percent_torque_error_without_the_heading_loop():
    p, ini = Params.paper(), Initial.paper()
    free, held = heading_study(p, ini, "adaptive", 20.0)
    assert HEADING_ERROR == 0.05
    assert free["event"] is not None
    assert "envelope" in free["event"]
    assert free["max_heading"] > 1.0  # after the platform turned by more than a radian
    assert held["event"] is None
    assert held["max_heading"] < 0.02
    assert held["max_angle"] == pytest.approx(max(ini.alpha0, ini.beta0), rel=1e-6)


def test_exact_wheels_leave_the_heading_at_rest():
    sim = simulate(plant="coupled")
    assert np.max(np.abs(sim.x["psi"])) < 1e-12
    assert np.max(np.abs(sim.s["N_z"])) < 1e-9


def test_wheel_gains_are_checked():
    with pytest.raises(ParameterError, match="wheel_gain has 2 entries; the robot has 3"):
        simulate(wheel_gain=(1.0, 1.0))
    with pytest.raises(ParameterError, match=r"wheel_gain = 3.0 is out of range; allowed \(0, 2\]"):
        simulate(wheel_gain=(3.0, 1.0, 1.0))
    with pytest.raises(ParameterError, match="psi0"):
        Initial.paper(psi0=4.0)


def test_motors_far_from_their_limits_change_nothing():
    big = Params.paper(V_s=1000.0)  # no duty cycle near 1
    plain = simulate(big, plant="coupled", duration=5.0)
    driven = simulate(big, plant="coupled", duration=5.0, motors=True)
    assert np.max(driven.s["motor_saturated"]) == 0
    np.testing.assert_allclose(driven.x["alpha"][-1], plain.x["alpha"][-1], atol=1e-9)
    np.testing.assert_allclose(driven.x["x"][-1], plain.x["x"][-1], rtol=1e-6)


def test_the_motor_study_reports_when_the_motors_run_out_of_voltage():
    from omip.studies.reproduction import motor_study  # noqa: PLC0415

    loop, exp = motor_study(Params.paper(), Initial.paper(), "adaptive", 20.0)
    p = Params.paper()
    assert loop["no_load_rim_speed"] == pytest.approx(p.V_s * p.r_w / (p.K_t * p.N_g))
    assert loop["first_saturation"] is None  # the paper's loop stays below 0.95 m/s
    assert exp["first_saturation"] is not None
    assert exp["saturated_fraction"] > 0
    assert exp["speed_at_saturation"] > 0.5 * loop["no_load_rim_speed"]


def test_motors_out_of_voltage_limit_the_force():
    low = Params.paper(V_s=6.0)  # no-load rim speed 0.47 m/s, below the paper loop's drift
    plain = simulate(low, plant="coupled", duration=10.0, saturate=True)
    driven = simulate(low, plant="coupled", duration=10.0, saturate=True, motors=True)
    assert np.max(driven.s["motor_saturated"]) == 1
    speed = np.hypot(driven.x["xdot"], driven.x["ydot"])
    assert np.max(speed) < np.max(np.hypot(plain.x["xdot"], plain.x["ydot"])) - 0.05
