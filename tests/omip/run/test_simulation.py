"""The closed-loop simulator on the generated functions: accuracy, Lyapunov, events."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson, solve_ivp

from omip.core import artifacts
from omip.core.params import Initial, ParameterError, Params
from omip.model.controllers import CONTROLLERS, PLANTS
from omip.model.designs import gains_for
from omip.model.layout import param_layout, param_vector
from omip.run.simulation import simulate, step_function

NAMES = artifacts.state_order("closed_loop")


def _reference(plant, controller, duration, initial, t_eval=None):
    """Tight-tolerance solve_ivp (DOP853) on the same closed-loop right-hand side."""
    if t_eval is None:  # the dopri5 and rk4 cases share one reference
        return _final_reference(plant, controller, duration, initial)
    return _solve(plant, controller, duration, initial, t_eval)


@functools.cache
def _final_reference(plant, controller, duration, initial):
    return _solve(plant, controller, duration, initial, None)


def _solve(plant, controller, duration, initial, t_eval):
    import casadi as ca  # noqa: PLC0415

    from omip.model.loop import LoopSpec  # noqa: PLC0415

    spec = LoopSpec(plant, controller)
    z, P = ca.SX.sym("z", len(NAMES)), ca.SX.sym("P", param_layout().size)
    f = ca.Function("f", [z, P], [spec.rhs(z, P)[0]])
    p = param_vector(Params.paper(), controller=controller,
                     lqr=gains_for(controller, Params.paper()))
    sol = solve_ivp(lambda _t, x: np.asarray(f(x, p)).ravel(), (0, duration), initial.vector(),
                    method="DOP853", rtol=1e-12, atol=1e-13, t_eval=t_eval)
    return sol.y if t_eval is not None else sol.y[:, -1]


@pytest.mark.parametrize("method", ["dopri5", "rk4"])
@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_final_state_matches_a_tight_reference(plant, controller, method):
    ini = Initial.paper()
    sim = simulate(plant=plant, controller=controller, duration=5.0, method=method)
    ref = _reference(plant, controller, 5.0, ini)
    got = np.array([sim.x[n][-1] for n in NAMES])
    assert np.max(np.abs(got - ref)) < 1e-6


def test_adaptive_lyapunov_function_decreases_as_designed():
    """V3 = x_e^2/2 + e_b^2/2 + (l - lhat)^2/(2 lambda l), V3' = -K1 x_e^2 - K2 e_b^2."""
    p = Params.paper()
    sim = simulate(controller="adaptive", duration=6.0, method="rk4")  # uniform grid
    for xe, eb, lh in (("x_e_x", "e_b_x", "lhat_x"), ("x_e_y", "e_b_y", "lhat_y")):
        x_e, e_b, lhat = sim.s[xe], sim.s[eb], sim.x[lh]
        V3 = x_e**2 / 2 + e_b**2 / 2 + (p.l - lhat) ** 2 / (2 * p.lam * p.l)
        rate = -(p.K1 * x_e**2 + p.K2 * e_b**2)
        integral = cumulative_simpson(rate, x=sim.t, initial=0.0)
        assert np.all(np.diff(V3) <= 1e-12)
        # Simpson on the 1 ms grid: ~dt^4 error; a wrong update law misses by O(1)
        assert np.max(np.abs(V3 - V3[0] - integral)) < 1e-8 * V3[0]


def test_known_l_backstepping_drifts_like_the_derivation():
    """The platform ends moving: x' -> 0.7614 m/s in x-z after 20 s (derive.control.drift)."""
    sim = simulate(controller="backstepping")
    assert sim.x["xdot"][-1] == pytest.approx(0.7614, abs=5e-5)
    assert sim.x["x"][-1] == pytest.approx(15.07, abs=5e-3)


def test_coupled_plant_in_one_plane_equals_the_planar_model():
    ini = Initial.paper(beta0=0.0)
    a = simulate(initial=ini, plant="decoupled", duration=3.0, method="rk4")
    b = simulate(initial=ini, plant="coupled", duration=3.0, method="rk4")
    for n in ("x", "alpha", "xdot", "alphadot", "lhat_x"):
        np.testing.assert_allclose(a.x[n], b.x[n], rtol=0, atol=1e-12)
    assert np.all(b.x["beta"] == 0.0)


def test_wheel_round_trip_applies_the_commanded_force():
    sim = simulate(duration=2.0)
    f123 = np.vstack([sim.s["F1"], sim.s["F2"], sim.s["F3"]])
    net = np.asarray(artifacts.function("platform_force").map(f123.shape[1])(f123, 0.2))
    np.testing.assert_allclose(net[0], sim.s["F_x"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(net[1], sim.s["F_y"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(sim.s["N_z"], 0.0, atol=1e-12)  # no yaw moment


def test_a_fall_is_reported_with_time_and_state():
    weak = Params.paper(force_max=0.05)
    sim = simulate(weak, Initial.paper(alpha0=0.5), saturate=True)
    assert sim.event is not None
    assert sim.event.kind == "envelope"
    assert 0 < sim.event.t < 20
    assert abs(sim.event.state["alpha"]) >= weak.angle_limit
    assert sim.t[-1] == sim.event.t
    assert all(np.all(np.isfinite(v)) for v in (*sim.x.values(), *sim.s.values()))
    assert "stopped at t = " in sim.event.describe()


def test_adaptive_steps_cover_the_run_and_are_accurate_at_every_point():
    a = simulate(duration=8.0)
    ref = _reference("decoupled", "adaptive", 8.0, Initial.paper(), t_eval=a.t)
    assert a.t[0] == 0.0
    assert a.t[-1] == pytest.approx(8.0, abs=1e-12)
    assert np.all(np.diff(a.t) > 0)
    assert np.max(np.diff(a.t)) <= 0.5 + 1e-12
    got = np.array([a.x[n] for n in NAMES])
    assert np.max(np.abs(got - ref)) < 1e-6


@pytest.mark.parametrize("duration", [0.37, 7.3, 13.7, 20.0, 123.4])
def test_adaptive_runs_end_exactly_at_the_duration_without_an_event(duration):
    sim = simulate(duration=duration)
    assert sim.event is None
    assert sim.t[-1] == pytest.approx(duration, rel=1e-12)


def test_a_start_outside_the_envelope_stops_at_zero():
    sim = simulate(initial=Initial.paper(alpha0=1.3))
    assert sim.event is not None
    assert (sim.event.t, sim.event.kind, len(sim.t)) == (0.0, "envelope", 1)


def test_the_step_never_returns_non_finite_values():
    step = step_function("decoupled", "adaptive", 1e-3)
    z = np.array(Initial.paper().vector())
    z[NAMES.index("alphadot")] = np.nan
    nxt, y = step(z, param_vector(Params.paper()))
    assert np.isnan(np.asarray(nxt)).sum() == 1  # frozen, not propagated
    y = np.asarray(y).ravel()
    assert y[-1] == 1  # envelope/non-finite status
    assert np.all(np.isfinite(y))


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"dt": 0.0}, "dt = 0.0 is out of range"), ({"dt": 0.1}, "allowed (0, 0.01]"),
    ({"duration": 1e5}, "duration = 100000.0"), ({"rtol": 0.1}, "rtol = 0.1"),
    ({"h_max": 0.0}, "h_max = 0.0"), ({"method": "euler"}, "method = 'euler'"),
    ({"plant": "rigid"}, "plant = 'rigid'"),
    ({"controller": "pid"}, "controller = 'pid'"),
])
def test_bad_simulation_options_are_refused(kwargs, message):
    with pytest.raises(ParameterError, match=message.replace("(", r"\(").replace("[", r"\[")
                       .replace("]", r"\]")):
        simulate(**kwargs)


@pytest.mark.parametrize("controller", CONTROLLERS[:3])
def test_joint_closed_loop_equals_the_composition(controller):
    """The generated closed_loop_planar against plant(controller(.)) on the same grid."""
    a = simulate(controller=controller, duration=4.0, method="rk4", joint=True)
    b = simulate(controller=controller, duration=4.0, method="rk4", joint=False)
    assert (a.meta["rhs"], b.meta["rhs"]) == ("joint", "composed")
    for n in NAMES:
        np.testing.assert_allclose(a.x[n], b.x[n], rtol=1e-9, atol=1e-11)
    for n in a.s:
        np.testing.assert_allclose(a.s[n], b.s[n], rtol=1e-9, atol=1e-10)


def test_joint_is_used_only_where_it_is_exact():
    assert simulate(duration=1.0).meta["rhs"] == "joint"
    mismatch = Params.paper(M=0.6)
    assert simulate(duration=1.0, controller_params=mismatch).meta["rhs"] == "composed"
    assert simulate(Params.paper(I=0.003), duration=1.0).meta["rhs"] == "composed"
    assert simulate(duration=1.0, saturate=True).meta["rhs"] == "composed"
    with pytest.raises(ParameterError, match="joint = True needs"):
        simulate(duration=1.0, plant="coupled", joint=True)


def test_step_size_control_is_efficient():
    """The 5(4) pair's controller (exponent -1/5): the 20 s paper run in under 350 steps."""
    sim = simulate(Params.paper(), Initial.paper(), controller="adaptive")
    assert 200 < len(sim.t) < 350


def test_the_wheel_signals_are_the_robots_wheels_and_nothing_else():
    """``F1 ... Fn`` for the robot's n wheels, whatever else a run records (a duty ``D1``, an
    ``E2``, ``F_x``, ``Fmax``)."""
    import dataclasses  # noqa: PLC0415

    sim = simulate(Params.paper(), duration=0.05)
    want = tuple(f"F{i + 1}" for i in range(artifacts.wheel_count()))
    assert sim.wheels == want
    zero = np.zeros_like(sim.t)
    more = dataclasses.replace(sim, s={**sim.s, "D1": zero, "E2": zero, "A3": zero,
                                       "Fmax": zero, "G4": zero})
    assert more.wheels == want
