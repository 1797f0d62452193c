"""The constrained NMPC (omip.model.nmpc) and its sampled runs (omip.run.sampled)."""

from __future__ import annotations

import casadi as ca
import control
import numpy as np
import pytest

from omip.core import artifacts
from omip.core.params import Initial, ParameterError, Params
from omip.model import nmpc as N
from omip.run import sampled
from omip.run.experiment import Hardware

BOUND = 2.0


def _model_run(controller="nmpc", duration=8.0, force_max=BOUND, initial=None, options=None):
    """The NMPC on its own model: coupled plant, the true state, wheels not clipped."""
    p = Params.paper(force_max=force_max)
    return sampled.run(controller, p, initial or Initial.paper(),
                       hardware=Hardware.ideal(force_max), duration=duration, sensing="true",
                       saturate=False, nmpc=options)


@pytest.fixture(scope="module")
def bounded():
    return _model_run()


def test_nmpc_balances_the_papers_start_within_its_bounds(bounded):
    sim = bounded
    assert sim.event is None
    final = sim.final()
    assert max(abs(final["alpha"]), abs(final["beta"])) < 1e-3
    assert np.hypot(final["x"], final["y"]) < 0.05  # it brings the platform back as well
    summary = sampled.nmpc_summary(sim)
    assert summary["wheel_force_violations"] == 0
    assert summary["angle_violations"] == 0
    assert summary["peak_wheel_force"] <= BOUND * (1 + 1e-9)


def test_the_wheel_bound_is_active_and_matters(bounded):
    """The bound binds at the start; without it the same controller asks for more."""
    assert sampled.nmpc_summary(bounded)["peak_wheel_force"] > 0.99 * BOUND
    free = _model_run(force_max=50.0, duration=1.0)
    assert sampled.nmpc_summary(free)["peak_wheel_force"] > 1.5 * BOUND


def test_the_solve_times_are_recorded(bounded):
    s = sampled.nmpc_summary(bounded)
    assert s["samples"] == len(bounded.t)
    assert 0 < s["solve_time_median"] <= s["solve_time_max"]
    assert s["period"] == 0.01


def _dlqr(p: Params, ts: float):
    A, B = (np.asarray(m) for m in artifacts.function("linearization_3d")(
        p.port_vector("linearization_3d")))
    q, r, P = N._terminal(p, N.NmpcOptions().weights, ts)
    d = control.c2d(control.ss(A, B, np.eye(8), np.zeros((8, 2))), ts)
    return d.A, d.B, np.diag(q) * ts, np.diag(r) * ts, P


def test_the_terminal_cost_solves_the_discrete_riccati_equation():
    Ad, Bd, Q, R, P = _dlqr(Params.paper(), 0.01)
    gain = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    residual = Ad.T @ P @ Ad - Ad.T @ P @ Bd @ gain + Q - P
    assert np.abs(residual).max() < 1e-8 * np.abs(P).max()


def test_near_upright_and_unconstrained_the_nmpc_is_the_discrete_lqr():
    """With the LQR cost-to-go as terminal cost, the linear-quadratic problem's first move
    is the discrete LQR's for any horizon: checks the cost, the dynamics and the QP's
    assembly (Jacobian order, signs) together."""
    p = Params.paper(force_max=50.0)
    Ad, Bd, _, R, P = _dlqr(p, 0.01)
    K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    x = 1e-5 * np.array([1.0, -2.0, 3.0, 1.5, -1.0, 2.0, 0.5, -3.0])
    for horizon in (5, 12):
        mpc = N.Nmpc(p, 0.01, N.NmpcOptions(horizon=horizon, warm_up=3))
        step = mpc(x)
        assert step.ok
        np.testing.assert_allclose(step.force, -K @ x, rtol=2e-3, atol=1e-12)


def test_the_real_time_iteration_converges_to_the_nlp_optimum():
    """Many SQP iterations from one state reach IPOPT's optimum of the same NLP."""
    p = Params.paper(force_max=BOUND)
    n, ts = 10, 0.01
    options = N.NmpcOptions(horizon=n, warm_up=30)
    mpc = N.Nmpc(p, ts, options)
    x0 = np.array([0.0, 0.0, 0.2, 0.1, 0.0, 0.0, 0.0, 0.0])
    step = mpc(x0)
    assert step.ok
    q, r, P = N._terminal(p, options.weights, ts)
    opti = ca.Opti()
    S, U = opti.variable(8, n + 1), opti.variable(2, n)
    pp = ca.DM(p.port_vector("omip_dynamics"))
    cost = 0
    for k in range(n):
        opti.subject_to(S[:, k + 1] == N._rk4(S[:, k], U[:, k], pp, ts))
        body = artifacts.function("world_to_body")(U[:, k], 0.0)
        wheels = artifacts.function("wheel_forces")(ca.vertcat(body, 0.0), p.L)
        opti.subject_to(opti.bounded(-BOUND, wheels, BOUND))
        opti.subject_to(opti.bounded(-options.angle_bound, S[2:4, k + 1], options.angle_bound))
        cost += ts * (ca.sumsqr(ca.sqrt(ca.DM(q)) * S[:, k]) + ca.sumsqr(ca.sqrt(ca.DM(r))
                                                                         * U[:, k]))
    cost += ca.bilin(ca.DM(P), S[:, n])
    opti.subject_to(S[:, 0] == x0)
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "tol": 1e-12})
    sol = opti.solve()
    np.testing.assert_allclose(step.force, np.asarray(sol.value(U[:, 0])).ravel(), atol=1e-6)
    states, forces = mpc.predicted()
    np.testing.assert_allclose(forces, np.asarray(sol.value(U)).T, atol=1e-6)
    np.testing.assert_allclose(states, np.asarray(sol.value(S)).T, atol=1e-7)


def test_a_start_the_bounds_cannot_hold_is_a_qp_failure_event_with_when_and_why():
    """Leaning 0.55 rad with 0.05 N per wheel: the rod passes the 0.6 rad bound in the
    horizon whatever the wheels do. The run ends there, reported, never held."""
    sim = _model_run(force_max=0.05, initial=Initial.paper(alpha0=0.55, beta0=0.0),
                     duration=2.0)
    assert sim.event is not None
    assert sim.event.kind == "qp failure"
    assert sim.t[-1] < 0.5
    text = sim.event.describe()
    assert "QP was not solved" in text
    assert "hpipm" in text
    assert "stopped at t = " in text


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"horizon": 2}, "horizon = 2 is out of range; allowed integers in [5, 200]"),
    ({"horizon": 30.0}, "horizon = 30.0 is out of range"),
    ({"warm_up": 0}, "warm_up = 0 is out of range"),
    ({"angle_bound": 0.0}, "angle_bound = 0.0 is out of range"),
    ({"qp_solver": "gurobi"}, "qp_solver = 'gurobi' is not one of hpipm, qpoases, osqp"),
])
def test_bad_options_name_the_option_and_its_range(kwargs, needle):
    with pytest.raises(ParameterError) as err:
        N.NmpcOptions(**kwargs)
    assert needle in str(err.value)


def test_an_angle_bound_outside_the_envelope_is_refused():
    with pytest.raises(ParameterError, match=r"angle_bound = 1\.1 rad is not inside "
                                             r"angle_limit = 1 rad"):
        N.Nmpc(Params.paper(angle_limit=1.0), 0.01, N.NmpcOptions(angle_bound=1.1))


def test_a_non_finite_state_gets_no_command():
    mpc = N.Nmpc(Params.paper(), 0.01)
    step = mpc(np.array([0.0, 0, np.nan, 0, 0, 0, 0, 0]))
    assert not step.ok
    assert np.all(step.force == 0)
    assert "not 8 finite numbers" in step.status


@pytest.mark.parametrize("solver", [s for s in N.QP_SOLVERS if s != "hpipm"])
def test_the_other_qp_solvers_give_the_same_first_move(solver):
    p = Params.paper(force_max=BOUND)
    x0 = np.array([0.0, 0.0, 0.2, 0.1, 0.0, 0.0, 0.0, 0.0])
    ref = N.Nmpc(p, 0.01, N.NmpcOptions(horizon=10, warm_up=1))(x0)
    other = N.Nmpc(p, 0.01, N.NmpcOptions(horizon=10, warm_up=1, qp_solver=solver))(x0)
    assert ref.ok
    assert other.ok
    np.testing.assert_allclose(other.force, ref.force, atol=1e-5)


def test_one_sqp_step_from_the_shifted_solution_is_the_converged_optimum():
    """Real-time iteration works because the guess is the last solution shifted by one
    interval: at the predicted next state, one SQP step lands on what 30 iterations from
    rest reach (within 1e-4 N here; an unshifted guess is off by 1e-2 to 1 N)."""
    p = Params.paper(force_max=50.0)
    mpc = N.Nmpc(p, 0.01, N.NmpcOptions(warm_up=30))
    mpc(np.array([0.0, 0.0, 0.2, 0.1, 0.0, 0.0, 0.0, 0.0]))
    for _ in range(3):
        x = mpc.predicted()[0][1]  # where the model goes under the first move
        step = mpc(x)
        converged = N.Nmpc(p, 0.01, N.NmpcOptions(warm_up=30))(x)
        assert step.ok
        assert converged.ok
        np.testing.assert_allclose(step.force, converged.force, atol=1e-4)


def test_the_chain_rule_jacobian_of_an_interval_is_casadis_ad_of_rk4():
    """The stage's Jacobian (the model's Jacobians through the four RK4 slopes) against
    CasADi's AD of the plain RK4 step, at random states, forces, headings and periods."""
    stage = N.stage_function()
    z, h = ca.MX.sym("z", 18), ca.MX.sym("h")
    p = ca.MX.sym("p", stage.sparsity_in(1))
    gap = N._rk4(z[:8], z[8:10], p, h) - z[10:]
    ad = ca.Function("ad", [z, p, h], [gap, ca.jacobian(gap, z)])
    params = Params.paper()
    pv = params.port_vector("omip_dynamics")
    rng = np.random.default_rng(3)
    for _ in range(5):
        zz = rng.normal(0, 0.4, 18)
        ts = rng.uniform(0.002, 0.05)
        rows, J = (np.asarray(v) for v in stage(zz, pv, rng.uniform(-3, 3), 0.01, params.L, ts))
        g_ad, J_ad = (np.asarray(v) for v in ad(zz, pv, ts))
        np.testing.assert_allclose(rows[:8, 0], g_ad.ravel(), rtol=0, atol=1e-15)
        np.testing.assert_allclose(J[:8], J_ad, rtol=0, atol=1e-13 * np.abs(J_ad).max())
