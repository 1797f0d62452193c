"""omip.loop: the l^ projection and the wheel saturation, value by value."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from omip import artifacts
from omip.designs import OuterLoop
from omip.loop import (
    CONTROLLER_TABLE,
    CONTROLLERS,
    LoopSpec,
    joint_applies,
    param_layout,
    param_vector,
)
from omip.params import ParameterError, Params


def _P(**slots: float) -> ca.DM:
    P = np.array(param_vector(Params.paper(), controller="adaptive"), dtype=float)
    for name, value in slots.items():
        P[param_layout()[name]] = value
    assert P.size == param_layout().size
    return ca.DM(P)


@pytest.mark.parametrize(("est", "rate", "want"), [
    (0.05, -1.0, 0.0), (0.05, 1.0, 1.0), (0.04, -1.0, 0.0),   # at / below l_min
    (2.0, 1.0, 0.0), (2.0, -1.0, -1.0), (2.5, 1.0, 0.0),     # at / above l_max
    (0.3, -1.0, -1.0), (0.3, 1.0, 1.0),                       # inside: the law itself
])
def test_projection_stops_only_the_outward_rate(est, rate, want):
    spec = LoopSpec("decoupled", "adaptive-projection")
    got = float(spec._lhat_rate(ca.DM(est), ca.DM(rate), _P(l_min=0.05, l_max=2.0)))
    assert got == want


def test_the_paper_law_is_not_projected():
    spec = LoopSpec("decoupled", "adaptive")
    assert float(spec._lhat_rate(ca.DM(0.01), ca.DM(-1.0), _P())) == -1.0


@pytest.mark.parametrize("saturate", [0.0, 1.0])
def test_saturation_clips_each_wheel_force_at_force_max(saturate):
    force = ca.DM([30.0, -5.0])  # F1 = -(2/3) 30 = -20 N; F2, F3 about 10 -/+ 2.9 N
    z = ca.DM.zeros(len(artifacts.state_order("closed_loop")))  # heading 0
    P = _P(force_max=12.0, saturate=saturate)
    f123, _, _ = LoopSpec.actuate(force, z, P)
    net, _, _ = LoopSpec.platform(f123, z, P)
    f123 = np.asarray(f123).ravel()
    want = np.array([-20.0, 10.0 - 5.0 / np.sqrt(3), 10.0 + 5.0 / np.sqrt(3)])
    if saturate:
        want = np.clip(want, -12.0, 12.0)
    np.testing.assert_allclose(f123, want, rtol=1e-12)
    if not saturate:
        np.testing.assert_allclose(np.asarray(net).ravel(), [30.0, -5.0], rtol=1e-12)


def test_the_parameter_layout_names_every_entry_once_from_the_manifest():
    layout = param_layout()
    assert len(set(layout.names)) == layout.size == len(layout.names)
    groups = dict(layout.groups)
    assert groups["plant"] == artifacts.elements("omip_dynamics", "p")
    assert groups["model"] == artifacts.elements("backstepping", "p")


def test_param_vector_puts_each_value_under_its_name():
    plant = Params.paper(I=1e-3, c=2e-3, k=0.3)
    ctrl = Params.paper(M=0.7, m=0.2, g=9.7, K1=4.0, K2=6.0, lam=3.0, l=0.4)
    outer = OuterLoop(k_p=0.1, k_v=0.2, wn=3.0, zeta=0.9, limit=0.05)
    P = param_vector(plant, controller_params=ctrl, outer=outer, lqr=[1.0, 2.0, 3.0, 4.0],
                     saturate=True, controller="adaptive")
    got = dict(zip(param_layout().names, P, strict=True))
    want = {"plant.M": 0.5, "plant.m": 0.1, "plant.l": 0.3, "plant.g": 9.81, "plant.I": 1e-3,
            "plant.c": 2e-3, "plant.k": 0.3, "model.M": 0.7, "model.m": 0.2, "model.g": 9.7,
            "model.K1": 4.0, "model.K2": 6.0, "model.lambda": 3.0, "l_known": 0.4,
            "l_min": 0.05, "l_max": 2.0, "L": 0.2, "force_max": 50.0, "saturate": 1.0,
            "angle_limit": 1.2, "outer.k_p": 0.1, "outer.k_v": 0.2, "outer.wn": 3.0,
            "outer.zeta": 0.9, "outer.limit": 0.05, "lqr.k_s": 1.0, "lqr.k_angle": 2.0,
            "lqr.k_v": 3.0, "lqr.k_rate": 4.0, "I_z": 0.01, "yaw_wn": 10.0, "yaw_zeta": 1.0,
            "yaw_hold": 1.0, "wheel_gain.F1": 1.0, "wheel_gain.F2": 1.0, "wheel_gain.F3": 1.0,
            "motors": 0.0, "motor.L": 0.2, "motor.r_w": 0.03, "motor.N_g": 19.0,
            "motor.eta": 0.8, "motor.K_t": 0.02, "motor.R_a": 2.5, "motor.V_s": 12.0}
    assert got == want


def test_the_controller_table_describes_every_controller():
    assert tuple(CONTROLLER_TABLE) == CONTROLLERS
    adaptive = {n for n, c in CONTROLLER_TABLE.items() if c.adaptive}
    assert adaptive == {"adaptive", "adaptive-projection"}
    assert {n for n, c in CONTROLLER_TABLE.items() if c.outer} == {"backstepping-outer"}
    paper = Params.paper()
    joint = {n for n in CONTROLLERS if joint_applies(paper, None, "decoupled", False, n)}
    assert joint == {"backstepping", "adaptive", "adaptive-projection"}
    assert not joint_applies(paper.with_(c=1e-3), None, "decoupled", False, "adaptive")


def test_a_wrong_number_of_lqr_gains_is_a_parameter_error():
    with pytest.raises(ParameterError, match="lqr has 3 gains; it needs 4"):
        param_vector(Params.paper(), lqr=[1.0, 2.0, 3.0])


def test_the_controller_uses_its_own_model_not_the_plants():
    plant, ctrl = Params.paper(), Params.paper(M=0.8, m=0.2, g=9.7, K1=4.0)
    P = ca.DM(param_vector(plant, controller_params=ctrl, controller="backstepping"))
    order = artifacts.state_order("closed_loop")
    z = ca.DM([{"alpha": 0.2, "beta": -0.1, "alphadot": 0.3}.get(n, 0.0) for n in order])
    angles, rates = ca.DM([0.2, -0.1]), ca.DM([0.3, 0.0])
    force, _, _ = LoopSpec("decoupled", "backstepping").control(z, angles, rates, P)
    law = artifacts.function("backstepping")
    for k in (0, 1):
        s = ca.DM([float(angles[k]), float(rates[k]), ctrl.l])
        want = float(law(s, ca.DM.zeros(3), ctrl.port_vector("backstepping"))[0])
        plant_law = float(law(s, ca.DM.zeros(3), plant.port_vector("backstepping"))[0])
        assert float(force[k]) == want
        assert want != plant_law
