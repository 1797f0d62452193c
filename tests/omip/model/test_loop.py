"""omip.model.loop: the l^ projection and the wheel saturation, value by value."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from omip.core import artifacts
from omip.core.params import Params
from omip.model.layout import param_layout, param_vector
from omip.model.loop import LoopSpec, joint_applies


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


def test_joint_applies_takes_its_options_by_name():
    """The public signature: every argument by name, ``yaw_idle`` only by name (a positional
    boolean after the controller's name reads as another flag), and a heading in motion
    leaves no joint simplification."""
    paper = Params.paper()
    kw = {"params": paper, "controller_params": None, "plant": "decoupled", "saturate": False}
    assert joint_applies(**kw, controller="adaptive")
    assert not joint_applies(**kw, controller="adaptive", yaw_idle=False)
    with pytest.raises(TypeError):
        joint_applies(paper, None, "decoupled", False, "adaptive", True)
