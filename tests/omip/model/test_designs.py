"""LQR and the outer platform loop designs and their closed-loop effect."""

from __future__ import annotations

import numpy as np
import pytest

from omip.core import artifacts
from omip.core.params import Initial, ParameterError, Params
from omip.model.designs import LqrWeights, OuterLoop, lqr_gain, lqr_gain_3d
from omip.run.simulation import simulate


def test_3d_lqr_is_the_per_axis_design_in_both_axes():
    p = Params.paper()
    K4, K8 = lqr_gain(p), lqr_gain_3d(p)
    order = artifacts.state_order("omip")
    for row, names in ((0, ("x", "alpha", "xdot", "alphadot")),
                       (1, ("y", "beta", "ydot", "betadot"))):
        cols = [order.index(n) for n in names]
        np.testing.assert_allclose(K8[row, cols], K4, rtol=1e-8)
        others = [j for j in range(8) if j not in cols]
        np.testing.assert_allclose(K8[row, others], 0.0, atol=1e-8)


def test_lqr_closed_loop_is_stable_and_regulates_the_platform():
    p = Params.paper()
    A, B = (np.asarray(m) for m in artifacts.function("linearization_planar")(
        p.port_vector("linearization_planar")))
    eig = np.linalg.eigvals(A - B @ lqr_gain(p)[None, :])
    assert np.all(eig.real < 0)
    sim = simulate(controller="lqr", duration=20.0)
    assert abs(sim.x["x"][-1]) < 1e-3
    assert abs(sim.x["xdot"][-1]) < 1e-3


def test_outer_loop_brings_the_platform_back_and_keeps_the_inner_loop():
    drift = simulate(controller="backstepping", duration=30.0)
    outer = simulate(controller="backstepping-outer", duration=30.0)
    assert drift.x["x"][-1] > 20
    assert abs(outer.x["x"][-1]) < 0.05
    assert abs(outer.x["y"][-1]) < 0.05
    # the inner loop still tracks its (now moving) reference: x_e, e_b decay
    assert np.max(np.abs(outer.s["x_e_x"][outer.t > 10])) < 1e-2


def test_outer_loop_reference_obeys_its_limit():
    lim = 0.02
    sim = simulate(initial=Initial.paper(x0=5.0), controller="backstepping-outer",
                   outer=OuterLoop(limit=lim), duration=10.0)
    assert np.max(np.abs(sim.x["ref_x"])) <= lim + 1e-9


@pytest.mark.parametrize("field", ["s_max", "angle_max", "force_max"])
def test_bad_lqr_weights_are_refused(field):
    with pytest.raises(ParameterError, match=f"^{field} = "):
        LqrWeights(**{field: 0.0})


def test_brysons_rule_gives_each_bound_a_cost_of_one():
    """The weights' meaning, checked on the matrices: a state at one of its bounds (the
    others zero) and the force at its bound each cost exactly one, whatever the bounds; and
    scaling every bound by k scales the cost by 1/k^2."""
    w = LqrWeights(s_max=0.4, angle_max=0.07, v_max=1.3, rate_max=2.0, force_max=17.0)
    Q, R = w.matrices()
    bounds = [w.s_max, w.angle_max, w.v_max, w.rate_max]
    for i, b in enumerate(bounds):
        x = np.zeros(4)
        x[i] = b
        assert x @ Q @ x == pytest.approx(1.0, rel=1e-14)
    assert w.force_max * R[0, 0] * w.force_max == pytest.approx(1.0, rel=1e-14)
    assert np.count_nonzero(Q - np.diag(np.diag(Q))) == 0
    Q3, R3 = LqrWeights(*(3 * v for v in (*bounds, w.force_max))).matrices()
    np.testing.assert_allclose(Q3, Q / 9, rtol=1e-14)
    np.testing.assert_allclose(R3, R / 9, rtol=1e-14)
