"""omip.model.layout: the parameter vector's names, each value in its place, packing that designs
nothing."""

from __future__ import annotations

import pytest

from omip.core import artifacts
from omip.core.params import ParameterError, Params
from omip.model.designs import OuterLoop
from omip.model.layout import param_layout, param_vector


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
                     saturate=True, controller="adaptive", psi_ref=-0.25)
    got = dict(zip(param_layout().names, P, strict=True))
    want = {"plant.M": 0.5, "plant.m": 0.1, "plant.l": 0.3, "plant.g": 9.81, "plant.I": 1e-3,
            "plant.c": 2e-3, "plant.k": 0.3, "model.M": 0.7, "model.m": 0.2, "model.g": 9.7,
            "model.K1": 4.0, "model.K2": 6.0, "model.lambda": 3.0, "l_known": 0.4,
            "l_min": 0.05, "l_max": 2.0, "L": 0.2, "force_max": 50.0, "saturate": 1.0,
            "angle_limit": 1.2, "outer.k_p": 0.1, "outer.k_v": 0.2, "outer.wn": 3.0,
            "outer.zeta": 0.9, "outer.limit": 0.05, "lqr.k_s": 1.0, "lqr.k_angle": 2.0,
            "lqr.k_v": 3.0, "lqr.k_rate": 4.0, "I_z": 0.01, "yaw_wn": 10.0, "yaw_zeta": 1.0,
            "yaw_hold": 1.0, "psi_ref": -0.25, "wheel_gain.F1": 1.0, "wheel_gain.F2": 1.0,
            "wheel_gain.F3": 1.0,
            "motors": 0.0, "motor.L": 0.2, "motor.r_w": 0.03, "motor.N_g": 19.0,
            "motor.eta": 0.8, "motor.K_t": 0.02, "motor.R_a": 2.5, "motor.V_s": 12.0}
    assert got == want


def test_a_reference_heading_outside_the_initial_headings_range_is_refused():
    with pytest.raises(ParameterError, match=r"psi_ref = 100\.0 is out of range"):
        param_vector(Params.paper(), psi_ref=100.0)


def test_a_wrong_number_of_lqr_gains_is_a_parameter_error():
    with pytest.raises(ParameterError, match="lqr has 3 gains; it needs 4"):
        param_vector(Params.paper(), lqr=[1.0, 2.0, 3.0])


def test_packing_designs_nothing_and_never_zeroes_a_needed_gain(monkeypatch):
    """No controller's vector calls a design; the LQR's asks for its gain instead."""
    from omip.model import designs  # noqa: PLC0415

    def designed(*_args, **_kwargs):
        raise AssertionError("param_vector designed a gain")

    monkeypatch.setattr(designs, "lqr_gain", designed)
    for controller in ("adaptive", "adaptive-projection", "backstepping", "backstepping-outer"):
        assert len(param_vector(Params.paper(), controller=controller)) == param_layout().size
    with pytest.raises(ParameterError, match="needs its gain"):
        param_vector(Params.paper(), controller="lqr")


def test_an_unknown_group_is_a_key_error_naming_the_known_ones():
    layout = param_layout()
    with pytest.raises(KeyError, match=r"no parameter group 'nope'; known: plant, "):
        layout["nope"]
    assert all(g in str(layout.groups) for g in ("plant", "model"))
