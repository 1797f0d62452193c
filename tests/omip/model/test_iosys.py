"""python-control interop: the I/O systems agree with the simulator and the linearization."""

from __future__ import annotations

import control
import numpy as np
import pytest

from omip.core import artifacts
from omip.core.params import Initial, Params
from omip.model.iosys import closed_loop_iosys, controller_iosys, plant_iosys
from omip.run.simulation import simulate

TIGHT = {"rtol": 1e-10, "atol": 1e-12}


def test_interconnected_plant_and_controller_match_the_simulator():
    plant, ctrl = plant_iosys(), controller_iosys()
    loop = control.interconnect([plant, ctrl], inplist=[], outlist=list(plant.output_labels))
    T = np.linspace(0.0, 3.0, 301)
    full = dict(zip(artifacts.state_order("closed_loop"), Initial.paper().vector(), strict=True))
    x0 = [full[n] for n in (*plant.state_labels, *ctrl.state_labels)]
    res = control.input_output_response(loop, T, 0, x0, solve_ivp_kwargs=TIGHT)
    sim = simulate(duration=3.0)
    assert list(loop.state_labels)[8:] == ["omip_controller_" + n for n in ctrl.state_labels]
    want = np.array([sim.x[n][-1] for n in plant.state_labels])
    np.testing.assert_allclose(res.states[:8, -1], want, rtol=0, atol=1e-8)


@pytest.mark.parametrize("plant", ["decoupled", "coupled"])
@pytest.mark.parametrize("extra", [{}, {"I": 0.004, "c": 0.01, "k": 0.3}], ids=["paper", "full"])
def test_plant_linearization_equals_the_generated_one(plant, extra):
    """The generated linearization against a numerical Jacobian of the generated plant, with
    the rod's inertia and the frictions (which LQR, the feed-forward and the NMPC use)."""
    p = Params.paper(**extra)
    lin = control.linearize(plant_iosys(p, plant), np.zeros(8), np.zeros(2))
    A, B = artifacts.function("linearization_3d")(p.port_vector("linearization_3d"))
    np.testing.assert_allclose(lin.A, np.asarray(A), rtol=0, atol=1e-7)
    np.testing.assert_allclose(lin.B, np.asarray(B), rtol=0, atol=1e-7)


def test_params_argument_overrides_fields():
    sys = plant_iosys()
    x = np.r_[0, 0, 0.1, 0, 0, 0, 0, 0]
    a = sys.dynamics(0.0, x, np.zeros(2))
    b = sys.dynamics(0.0, x, np.zeros(2), params={"l": 0.6})
    assert b[6] == pytest.approx(a[6] / 2)  # alpha'' ~ g sin(alpha)/l at rest, F = 0


def test_closed_loop_recovers_from_a_force_disturbance():
    loop = closed_loop_iosys()
    T = np.linspace(0.0, 4.0, 401)
    U = np.zeros((2, T.size))
    U[0, (T > 1) & (T < 1.2)] = 1.0  # 1 N push along x for 0.2 s
    res = control.input_output_response(loop, T, U, Initial.paper().vector(),
                                        solve_ivp_kwargs=TIGHT)
    alpha = res.outputs[list(loop.output_labels).index("alpha")]
    assert np.all(np.isfinite(res.outputs))
    assert abs(alpha[-1]) < 1e-2 < np.max(np.abs(alpha[(T > 1) & (T < 1.5)]))


def test_the_closed_loop_has_the_manifests_sixteen_states():
    loop = closed_loop_iosys(controller="lqr")
    order = artifacts.state_order("closed_loop")
    assert loop.nstates == len(order) == 16
    assert list(loop.state_labels) == list(order)
    assert list(loop.input_labels) == ["d_x", "d_y"]


@pytest.mark.parametrize("psi0", [0.0, 1.0, -2.5])
def test_the_linearization_holds_at_every_heading(psi0):
    """The designs' linearization (world frame) against a numerical Jacobian of the generated
    plant actuated as the loop actuates it at the heading psi0: the world-frame command turned
    into the body frame, allocated to the wheels, their forces back on the platform at psi0.
    With the heading held the linearization does not depend on psi; without the turn it would
    (the B matrix rotated by psi0)."""
    import casadi as ca  # noqa: PLC0415 - this test alone builds SX

    from omip.model.designs import gains_for  # noqa: PLC0415
    from omip.model.layout import param_layout, param_vector  # noqa: PLC0415
    from omip.model.loop import LoopSpec  # noqa: PLC0415

    p = Params.paper(I=0.004, c=0.01, k=0.3)
    order = artifacts.state_order("closed_loop")
    mech = artifacts.state_order("omip")
    z, F = ca.SX.sym("z", len(order)), ca.SX.sym("F", 2)
    P = ca.DM(param_vector(p, saturate=False, controller="lqr", lqr=gains_for("lqr", p)))
    spec = LoopSpec("coupled", "lqr")
    fw, _ = spec.allocate(F, z, P)
    applied, _, _ = spec.platform(fw, z, P)
    acc = spec.acceleration(z, applied, P)
    moving = [order.index(n) for n in mech]
    x = ca.vertcat(*(z[j] for j in moving))
    rhs = ca.vertcat(x[len(mech) // 2:], acc)
    jac = ca.Function("linear_part", [z, F], [ca.jacobian(rhs, z)[:, moving], ca.jacobian(rhs, F)])
    at = np.zeros(len(order))
    at[order.index("psi")] = psi0
    A_num, B_num = (np.asarray(m) for m in jac(at, np.zeros(2)))
    A, B = artifacts.function("linearization_3d")(p.port_vector("linearization_3d"))
    np.testing.assert_allclose(A_num, np.asarray(A), rtol=0, atol=1e-9)
    np.testing.assert_allclose(B_num, np.asarray(B), rtol=0, atol=1e-9)
    assert float(P[param_layout()["yaw_hold"]]) == 1.0  # the loop holds the heading
