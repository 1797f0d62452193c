"""The virtual experiment: sensor chain, sampling, saturation, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omip.core.params import ParameterError, Params
from omip.run.experiment import Hardware, run_experiment
from omip.run.simulation import simulate


def test_measured_angles_lie_on_the_adc_grid():
    hw = Hardware()
    exp = run_experiment(hardware=hw, duration=2.0)
    lsb = (math.pi / 3) / (2**hw.adc_bits - 1)
    for name in ("alpha_m", "beta_m"):
        codes = (exp.s[name] + math.pi / 6) / lsb
        np.testing.assert_allclose(codes, np.round(codes), atol=1e-6)
        assert np.max(np.abs(exp.s[name] - exp.x[name[:-2]])) < 5 * lsb + 5 * hw.noise_v


def test_wheel_forces_respect_the_saturation():
    hw = Hardware(force_max=0.5)
    exp = run_experiment(hardware=hw, duration=3.0)
    f = np.vstack([exp.s["F1"], exp.s["F2"], exp.s["F3"]])
    assert np.max(np.abs(f)) <= 0.5 + 1e-12
    assert np.max(np.abs(f)) == pytest.approx(0.5)  # it does saturate at the start


def test_same_seed_same_run_and_other_seed_other_run():
    a = run_experiment(hardware=Hardware(seed=3), duration=1.0)
    b = run_experiment(hardware=Hardware(seed=3), duration=1.0)
    c = run_experiment(hardware=Hardware(seed=4), duration=1.0)
    np.testing.assert_array_equal(a.x["alpha"], b.x["alpha"])
    assert np.max(np.abs(a.x["alpha"] - c.x["alpha"])) > 0


def test_ideal_hardware_approaches_the_continuous_simulation():
    ideal = Hardware(sample_time=0.001, substeps=1, adc_bits=16, noise_v=0.0, rate_tau=0.0,
                     force_max=1e4, joint_friction=0.0, platform_friction=0.0, motors=False)
    exp = run_experiment(Params.paper(), hardware=ideal, duration=3.0)
    assert exp.params.I > 0  # still the uniform rod
    rod = exp.params.with_(I=0.0)
    sim = simulate(rod, plant="coupled", duration=3.0)
    assert np.max(np.abs(exp.x["alpha"] - np.interp(exp.t, sim.t, sim.x["alpha"]))) < 0.01


def test_one_sample_delay_changes_the_response():
    a = run_experiment(hardware=Hardware(delay=0, noise_v=0.0), duration=2.0)
    b = run_experiment(hardware=Hardware(delay=1, noise_v=0.0), duration=2.0)
    assert b.s["F_x"][0] == 0.0 != a.s["F_x"][0]


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"sample_time": 0.5}, "sample_time"), ({"adc_bits": 4}, "adc_bits"),
    ({"noise_v": -1.0}, "noise_v"), ({"delay": 2}, "delay"), ({"v_max": -1.0}, "v_max"),
    ({"force_max": 0.0}, "force_max"), ({"substeps": 0}, "substeps"),
    ({"bias": 0.1}, "bias"), ({"bias": -0.1}, "bias"), ({"adc_bits": 10.0}, "adc_bits"),
    ({"adc_bits": 17}, "adc_bits"), ({"noise_v": 1.5}, "noise_v"), ({"rate_tau": -1e-9},
                                                                    "rate_tau"),
    ({"v_min": 4.0, "v_max": 4.0}, "v_max"), ({"rod_inertia": -1.0}, "rod_inertia"),
    ({"sample_time": 0.0009}, "sample_time"),
])
def test_bad_hardware_is_refused(kwargs, name):
    with pytest.raises(ParameterError, match=f"^{name} = .* allowed"):
        Hardware(**kwargs)


def _integer_edges():
    """``(field, value, admitted)`` at both ends of every integer field's range (its own or
    the range table's), and a fraction and a bool inside it."""
    from omip.core import artifacts  # noqa: PLC0415
    from omip.run import experiment  # noqa: PLC0415

    out = []
    for name, fixed in experiment._INTEGERS.items():
        r = artifacts.ranges().get(name)
        low, high = fixed or (int(r["low"]), int(r["high"]))
        out += [(name, low, True), (name, high, True), (name, low - 1, False),
                (name, high + 1, False), (name, low + 0.5, False), (name, True, False)]
    return out


@pytest.mark.parametrize(("name", "value", "admitted"), _integer_edges(),
                         ids=repr)
def test_every_integer_field_admits_its_ends_and_refuses_past_them(name, value, admitted):
    if admitted:
        assert getattr(Hardware(**{name: value}), name) == value
    else:
        with pytest.raises(ParameterError, match=f"^{name} = .* allowed integers in"):
            Hardware(**{name: value})


def test_the_documented_integer_ranges_are_the_checked_ones():
    """An integer range the module keeps itself (not the table's) is stated in the class's
    docstring: the two must agree (the check reads one, the user the other)."""
    import re  # noqa: PLC0415

    from omip.run import experiment  # noqa: PLC0415

    own = {n: r for n, r in experiment._INTEGERS.items() if r is not None}
    assert own
    for name, (low, high) in own.items():
        stated = re.search(rf"{name} : int\n\s+.*?in \[(\d+), (\d+)\]", Hardware.__doc__)
        assert stated, name
        assert (int(stated.group(1)), int(stated.group(2))) == (low, high), name
