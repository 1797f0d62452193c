"""``omip track`` (omip.studies.tracking): paths followed on the virtual robot."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from omip import cli
from omip.core.params import Initial, ParameterError, Params
from omip.model.paths import ReferencePath
from omip.run import montecarlo as MC
from omip.run import sampled
from omip.run.experiment import Hardware
from omip.run.logs import read_log
from omip.studies import robustness as R
from omip.studies import tracking
from tests.values import exit_status


def _robot_run(controller, path, duration=10.0, hardware=None, off_path=None):
    p, hw = Params.paper(), hardware or Hardware()
    return sampled.run(controller, hw.plant(p), Initial.paper(alpha0=0.0, beta0=0.0),
                       hardware=hw, controller_params=p, duration=duration, path=path,
                       off_path=off_path)


def test_lqr_follows_the_circle_with_its_feed_forward():
    m = tracking.tracking_metrics(_robot_run("lqr", ReferencePath("circle")))
    assert m["completed"]
    assert m["rms_error"] < 0.03
    assert m["peak_error"] < 0.04
    assert m["peak_wheel_force"] < 2.0


def test_lqr_feed_forward_force_cuts_the_lag_on_an_ideal_robot():
    """Without noise or friction the error is the controller's own: 0.0077 m RMS on the
    circle with the feed-forward force, 0.012 m with only the lean."""
    sim = _robot_run("lqr", ReferencePath("circle"), hardware=Hardware.ideal(2.0))
    assert tracking.tracking_metrics(sim)["rms_error"] < 0.01


def test_nmpc_follows_the_figure_eight_within_its_bounds():
    sim = _robot_run("nmpc", ReferencePath("figure8", size=0.4, speed=0.2), duration=8.0)
    m = tracking.tracking_metrics(sim)
    assert m["completed"]
    assert m["rms_error"] < 0.03
    s = sampled.nmpc_summary(sim)
    assert s["angle_violations"] == 0
    assert s["wheel_force_violations"] == 0


def test_the_point_to_point_move_arrives():
    sim = _robot_run("lqr", ReferencePath("point", size=1.0, speed=0.3), duration=12.0)
    late = sim.t > 10.0  # averaged over the last 2 s: the sensor noise jitters it
    assert abs(sim.x["x"][late].mean() - 1.0) < 0.02
    assert abs(sim.x["y"][late].mean()) < 0.02
    assert np.hypot(sim.x["xdot"][late].mean(), sim.x["ydot"][late].mean()) < 0.01


def test_the_outer_loop_loses_the_circle_on_the_robot_but_not_without_friction():
    """A regulator without integral action or feed-forward: platform friction's drag
    grows its lag until it is a metre off the circle; without friction it holds about
    0.26 m (the forced response of its error dynamics at 0.4 rad/s)."""
    lost = _robot_run("backstepping-outer", ReferencePath(), duration=20.0, off_path=1.0)
    assert lost.event is not None
    assert lost.event.kind == "off the path"
    assert 5.0 < lost.event.t < 20.0
    assert "more than off_path = 1 m" in lost.event.describe()
    held = _robot_run("backstepping-outer", ReferencePath(), duration=20.0, off_path=1.0,
                      hardware=Hardware(platform_friction=0.0))
    m = tracking.tracking_metrics(held)
    assert m["completed"]
    assert 0.2 < m["peak_error"] < 0.35


def test_track_refuses_a_path_beyond_the_robot_before_any_run(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "omip", "track", "--path", "circle",
                           "--size", "0.2", "--speed", "2", "--out", str(tmp_path)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert len(proc.stderr.splitlines()) == 1
    # the paper's robot's wheels give 50 N (its file): the lean is what the path exceeds
    assert "needs a lean of 2.04 rad" in proc.stderr
    assert not any(tmp_path.iterdir())


def test_a_path_beyond_the_wheels_force_is_refused_naming_the_robots_limit():
    weak = Params.paper(force_max=1.0)
    with pytest.raises(ParameterError, match=r"needs a wheel force of 1.6 N .*the robot "
                       r"allows 1 N"):
        tracking.track(None, ReferencePath("circle", size=1.0, speed=2.0), params=weak,
                       controllers=("lqr",))


@pytest.mark.parametrize(("args", "needle"), [
    (["--path", "square"], "invalid choice: 'square'"),
    (["--size", "-1"], "size = -1.0 is out of range; allowed (0, 20]"),
    (["--speed", "x"], "'x' is not a number"),
    (["--controller", "adaptive"], "invalid choice: 'adaptive'"),
    (["--horizon", "2"], "horizon = 2 is out of range"),
    (["--off-path", "0"], "off_path = 0.0 is out of range"),
])
def test_track_bad_input_exits_2(tmp_path, args, needle, capsys):
    """In-process (``omip.cli.main``); ``tests/omip/test_cli.py`` runs a case in a
    subprocess."""
    code = exit_status(["track", "--out", str(tmp_path / "out"), *args])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert needle in err
    assert not (tmp_path / "out").exists()


def test_the_cli_offers_the_trackers():
    assert cli.TRACKERS == tracking.TRACKERS


@pytest.mark.slow
def test_track_circle_writes_its_report_figures_and_animation(tmp_path):
    """The acceptance run: ``omip track --path circle --animate``."""
    proc = subprocess.run([sys.executable, "-m", "omip", "track", "--path", "circle",
                           "--out", str(tmp_path), "--animate"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((tmp_path / "metrics.json").read_text())
    assert list(data["controllers"]) == list(tracking.TRACKERS)
    assert data["controllers"]["nmpc"]["completed"]
    assert data["controllers"]["nmpc"]["rms_error"] < 0.03
    assert data["nmpc"]["wheel_force_violations"] == 0
    report = (tmp_path / "report.md").read_text()
    assert "| nmpc |" in report
    assert "solve time median" in report
    for name in ("track_path.png", "track_error.png", "filmstrip.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    assert data["logs"] == [f"log-{c}.csv" for c in tracking.TRACKERS]
    for name in data["logs"]:  # each run, as omip identify reads it
        log = read_log(tmp_path / name)
        assert log.rows == 2001 or "nmpc" not in name  # the NMPC's run completes
        assert log.speeds is not None
        assert np.max(np.abs(log.speeds)) > 1.0  # the circle turns the wheels
    gif = Image.open(tmp_path / "animation.gif")
    assert gif.n_frames == 201  # 20 s at 10 frames per second, and t = 0
    assert (tmp_path / "animation.gif").stat().st_size < 5e6


@pytest.mark.slow
def test_the_nmpc_monte_carlo_pairs_its_runs_with_the_others():
    """The NMPC's first runs are the study's: the same plant and hardware draws."""
    _, P_n, H_n, noise_n = MC.inputs("nmpc", 300, 7, 0, 3)
    _, P_b, H_b, noise_b = MC.inputs("backstepping", 300, 7, 0, 3)
    assert np.array_equal(P_n, P_b)
    assert np.array_equal(H_n, H_b)
    assert np.array_equal(noise_n(0, 3), noise_b(0, 3))
    a = R.monte_carlo("nmpc", 300, 7, first=2)
    assert a["runs"] == 2
    assert sum(a["counts"].values()) == 2
    assert a == R.monte_carlo("nmpc", 300, 7, first=2)  # reproducible
