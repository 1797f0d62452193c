"""Reference paths (omip.model.paths): their motion, their feed-forward, their limits."""

from __future__ import annotations

import numpy as np
import pytest

from omip.core import artifacts
from omip.core.params import ParameterError, Params
from omip.model.paths import PATHS, ReferencePath

T = np.linspace(0.0, 30.0, 30001)


@pytest.mark.parametrize("name", PATHS)
def test_every_path_starts_at_the_origin_at_rest_and_its_derivatives_agree(name):
    path = ReferencePath(name)
    p, v, a = path.motion(T)
    assert np.all(p[0] == 0)
    assert np.all(v[0] == 0)
    dt = T[1] - T[0]
    np.testing.assert_allclose(np.gradient(p, dt, axis=0)[1:-1], v[1:-1], atol=2e-6)
    np.testing.assert_allclose(np.gradient(v, dt, axis=0)[1:-1], a[1:-1], atol=2e-4)  # jerk steps


def test_the_circle_has_its_radius_and_speed_after_the_ramp():
    path = ReferencePath("circle", size=0.7, speed=0.3, ramp=2.0)
    p, v, a = path.motion(T[T > 2.0])
    np.testing.assert_allclose(np.hypot(p[:, 0], p[:, 1] - 0.7), 0.7, atol=1e-12)
    np.testing.assert_allclose(np.hypot(v[:, 0], v[:, 1]), 0.3, atol=1e-12)
    np.testing.assert_allclose(np.hypot(a[:, 0], a[:, 1]), 0.3**2 / 0.7, atol=1e-12)


def test_the_figure_eight_crosses_at_its_speed_and_spans_its_size():
    path = ReferencePath("figure8", size=0.5, speed=0.25, ramp=1.0)
    p, v, _ = path.motion(T)
    late = T > 1.0
    crossing = late & (np.abs(p[:, 0]) < 1e-3) & (np.abs(p[:, 1]) < 1e-3)
    assert crossing.any()
    np.testing.assert_allclose(np.hypot(v[crossing, 0], v[crossing, 1]), 0.25, rtol=1e-4)
    assert np.isclose(np.abs(p[late, 0]).max(), 0.5, rtol=1e-6)
    assert np.isclose(np.abs(p[late, 1]).max(), 0.25, rtol=1e-4)


def test_the_point_to_point_move_ends_at_rest_at_its_length_with_its_peak_speed():
    path = ReferencePath("point", size=1.2, speed=0.4)
    p, v, a = path.motion(T)
    np.testing.assert_allclose(p[-1], [1.2, 0.0], atol=1e-12)
    assert np.all(v[-1] == 0)
    assert np.all(a[-1] == 0)
    assert np.isclose(v[:, 0].max(), 0.4, rtol=1e-5)


def test_the_feed_forward_gives_the_reference_acceleration_with_the_rod_at_rest():
    """At the lean and force of :meth:`reference`, the linearized model's accelerations are
    the path's and the rod's are zero."""
    params = Params.paper()
    path = ReferencePath("figure8", size=0.4, speed=0.3)
    t = np.linspace(0.0, 10.0, 101)
    states, force = path.reference(t, params)
    _, _, a = path.motion(t)
    A, B = (np.asarray(m) for m in artifacts.function("linearization_3d")(
        params.port_vector("linearization_3d")))
    order = artifacts.state_order("omip")
    acc = [order.index(n) for n in ("xdot", "ydot", "alphadot", "betadot")]
    dd = (A @ states.T + B @ force.T)[acc].T
    np.testing.assert_allclose(dd[:, :2], a, atol=1e-12)
    np.testing.assert_allclose(dd[:, 2:], 0.0, atol=1e-12)
    assert np.abs(states[:, 2:4]).max() > 1e-3  # it does lean


def test_a_path_beyond_the_wheels_is_refused_with_when_and_by_how_much():
    with pytest.raises(ParameterError) as err:
        ReferencePath("circle", size=0.2, speed=1.5).check(Params.paper(force_max=2.0), 20.0,
                                                             0.6)
    text = str(err.value)
    assert "path circle (size 0.2 m, speed 1.5 m/s) needs a wheel force of 4.5 N" in text
    assert "first over 2 N at t = " in text
    assert "lower the speed" in text


def test_a_path_beyond_the_lean_is_refused():
    with pytest.raises(ParameterError, match="needs a lean of"):
        ReferencePath("circle", size=0.2, speed=0.5).check(Params.paper(force_max=50.0), 20.0,
                                                           0.05)


def test_a_path_within_the_limits_passes():
    ReferencePath("circle").check(Params.paper(force_max=2.0), 20.0, 0.6)


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"name": "square"}, "path = 'square' is not one of point, circle, figure8"),
    ({"size": 0.0}, "size = 0.0 is out of range"),
    ({"speed": 4.0}, "speed = 4.0 is out of range"),
    ({"ramp": 0.0}, "ramp = 0.0 is out of range"),
    ({"size": float("nan")}, "size"),
])
def test_bad_path_options_name_the_option(kwargs, needle):
    with pytest.raises(ParameterError) as err:
        ReferencePath(**kwargs)
    assert needle in str(err.value)


def _numbers(text: str) -> list[float]:
    import re  # noqa: PLC0415

    return [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", text)]


@pytest.mark.parametrize("name", PATHS)
def test_the_description_states_what_the_path_does(name):
    """The numbers of the report's one line, measured on the motion itself: the move's length
    and peak speed, the circle's radius and speed, the figure-eight's width and crossing
    speed, the ramp."""
    path = ReferencePath(name, size=0.7, speed=0.3, ramp=1.5)
    t = np.linspace(0.0, 60.0, 60001)
    p, v, _ = path.motion(t)
    late, speed = t > 1.5 + 1e-9, np.hypot(v[:, 0], v[:, 1])
    if name == "point":
        measured = [p[-1, 0], speed.max()]
    elif name == "circle":
        measured = [np.hypot(p[late, 0] - p[late, 0].mean(), p[late, 1] - p[late, 1].mean()).max(),
                    speed[late].mean()]
    else:
        cross = late & (np.hypot(p[:, 0], p[:, 1]) < 2e-3)
        measured = [np.ptp(p[late, 0]), speed[cross].mean()]
    stated = _numbers(path.describe())
    np.testing.assert_allclose(stated[:2], measured, rtol=2e-2)
    assert stated[-1] == 1.5
