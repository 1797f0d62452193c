"""Sampled runs of every controller (omip.run.sampled) and the loop's extra inputs."""

from __future__ import annotations

import numpy as np
import pytest

from omip.core.params import Initial, ParameterError, Params
from omip.model.designs import gains_for
from omip.model.layout import param_layout, param_vector
from omip.model.paths import ReferencePath
from omip.run import sampled
from omip.run.experiment import Hardware, run_experiment, sample_function, sample_state


@pytest.mark.parametrize("controller", ["adaptive", "lqr"])
def test_a_sampled_run_is_the_virtual_experiment(controller):
    """Without a path, :func:`sampled.run` is :func:`run_experiment`, bit for bit."""
    p, hw = Params.paper(), Hardware()
    exp = run_experiment(p, controller=controller, duration=3.0)
    run = sampled.run(controller, hw.plant(p), hardware=hw, controller_params=p, duration=3.0)
    assert np.array_equal(exp.t, run.t)
    for name in exp.x:
        assert np.array_equal(exp.x[name], run.x[name]), name
    for name in exp.s:
        assert np.array_equal(exp.s[name], run.s[name]), name


def test_a_zero_reference_is_the_regulator():
    """The tracking loop with a reference of zeros gives the regulator's step exactly."""
    key = (0.01, 10)
    plain = sample_function("lqr", key)
    tracking = sample_function("lqr", key, reference=True)
    w = sample_state(Initial.paper())
    P = param_vector(Params.paper(), saturate=True, controller="lqr",
                     lqr=gains_for("lqr", Params.paper()))
    H = Hardware().vector()
    noise = np.array([0.001, -0.002])
    a = plain(w, P, H, noise)
    b = tracking(w, P, H, noise, np.zeros(10))
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(np.asarray(x), np.asarray(y))


def test_the_external_loop_applies_the_command_it_is_given():
    """With the LQR's own command as input, the external loop steps as the LQR loop."""
    key = (0.01, 10)
    w = sample_state(Initial.paper())
    P = param_vector(Params.paper(), saturate=True, controller="lqr",
                     lqr=gains_for("lqr", Params.paper()))
    H = Hardware(delay=0).vector()
    noise = np.zeros(2)
    w1, y = (np.asarray(v).ravel() for v in sample_function("lqr", key)(w, P, H, noise))
    command = y[:2]
    ext = sample_function("external", key)
    w2, y2, seen = (np.asarray(v).ravel() for v in ext(w, P, H, noise, command))
    np.testing.assert_allclose(w2, w1, rtol=0, atol=1e-15)
    assert np.array_equal(y2[:2], command)
    assert len(seen) == 4  # the measured angles and rates


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"controller": "pid"}, "controller = 'pid' is not one of"),
    ({"controller": "adaptive", "path": ReferencePath()}, ("controller 'adaptive' cannot follow "
                                                           "a path; those that can: "
                                                           "backstepping-outer, lqr, nmpc")),
    ({"controller": "lqr", "sensing": "true"}, "sensing = 'true' is for the NMPC only"),
    ({"controller": "nmpc", "sensing": "psychic"}, "sensing = 'psychic' is not one of"),
    ({"controller": "lqr", "plant": "paper"}, "plant = 'paper' is not one of coupled"),
    ({"controller": "lqr", "duration": 0.001}, "duration = 0.001 is out of range"),
    ({"controller": "lqr", "duration": 0.02, "hardware": Hardware(sample_time=0.05)},
     "shorter than one control period"),
    ({"controller": "lqr", "off_path": -1.0}, "off_path = -1.0 is out of range"),
])
def test_bad_run_inputs_are_one_line_naming_the_input(kwargs, needle):
    with pytest.raises(ParameterError) as err:
        sampled.run(**kwargs)
    assert needle in str(err.value)


def test_the_parameter_vector_layout_has_every_entry_the_loop_reads():
    layout = param_layout()
    for group in ("yaw_hold", "I_z", "yaw_wn", "yaw_zeta", "force_max", "saturate"):
        assert isinstance(layout[group], int)


@pytest.mark.parametrize("controller", ["lqr", "backstepping-outer"])
def test_a_run_segment_by_segment_is_the_run_in_one_go(controller, monkeypatch):
    """A long run goes SEGMENT samples at a time, so its progress shows; the numbers are
    those of one evaluation, bit for bit, with a path and without."""
    path = ReferencePath("circle", size=0.2)
    whole = sampled.run(controller, duration=3.0, path=path)
    monkeypatch.setattr(sampled, "SEGMENT", 37)
    seen = []
    parts = sampled.run(controller, duration=3.0, path=path, progress=seen.append)
    for name in whole.x:
        assert np.array_equal(whole.x[name], parts.x[name]), name
    for name in whole.s:
        assert np.array_equal(whole.s[name], parts.s[name]), name
    assert seen == sorted(seen)
    assert seen[-1] == 1.0
    assert len(seen) == -(-301 // 37)
