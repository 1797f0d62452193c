"""Experiment design (omip.studies.design): the choice, the prediction, the verdict, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from omip import Hardware, IdentifyError, Params, read_log
from omip.core.params import ParameterError
from omip.studies import design as D
from omip.studies import identify as I

ROOT = Path(__file__).resolve().parents[3]

SMALL = (D.Excitation("release", tilt=0.05), D.Excitation("release", tilt=0.1),
         D.Excitation("point", size=0.5, speed=1.0))
"""Two feasible releases and a move too fast for the paper's robot (it falls)."""


@pytest.fixture(scope="module")
def small():
    return D.design(Params.paper(), excitations=SMALL, duration=3.0)


def test_the_chosen_run_is_the_feasible_one_with_the_most_information(small):
    scores = [c.score for c in small.candidates]
    feasible = [c.feasible for c in small.candidates]
    assert feasible == [True, True, False]
    assert "ends early" in small.candidates[2].reason
    assert small.candidates[2].information is None
    assert scores[2] == -np.inf
    assert small.best == int(np.argmax(scores))
    for c in small.candidates[:2]:
        assert c.score == pytest.approx(c.information.eigenvalues[0])
    d = D.design(Params.paper(), excitations=SMALL, duration=3.0, criterion="determinant")
    for c in d.candidates[:2]:
        assert c.score == pytest.approx(float(np.sum(np.log(c.information.eigenvalues))))
    assert d.best == int(np.argmax([c.score for c in d.candidates]))


def test_the_information_grows_as_the_square_of_the_release(small):
    """The rod's parameters are seen through the motion, so (near upright, where the robot
    is nearly linear) the information a release carries about them grows as the tilt's
    square; the biases' does not grow with the tilt."""
    weak, strong = (c.information for c in small.candidates[:2])
    rod = [small.names.index(n) for n in ("l", "I", "c", "k")]
    ratio = np.diag(strong.fisher)[rod] / np.diag(weak.fisher)[rod]
    np.testing.assert_allclose(ratio, 4.0, rtol=0.1)
    for name in ("bias_alpha", "bias_beta"):
        j = small.names.index(name)
        assert strong.fisher[j, j] == pytest.approx(weak.fisher[j, j], rel=0.1)


def test_a_sensor_more_never_tells_less():
    """Information adds: the encoders' on top of the angles' (Loewner order)."""
    ex = (D.Excitation("release", tilt=0.1),)
    angles = D.design(Params.paper(), excitations=ex, duration=2.0, sensors=("angles",))
    every = D.design(Params.paper(), excitations=ex, duration=2.0)
    fa, fe = angles.chosen.information.fisher, every.chosen.information.fisher
    gap = np.linalg.eigvalsh(fe - fa)
    assert gap.min() >= -1e-6 * np.abs(fe).max()
    k = every.names.index("k")
    assert fe[k, k] > 10 * fa[k, k]  # the platform's friction is seen through its velocity


@pytest.mark.slow
def test_the_prediction_is_what_a_fit_of_the_proposed_run_knows(tmp_path):
    """The design's half-widths against a fit of the run on the virtual robot, noise on: the
    robot assumed as it is, so the two see the same robot."""
    plant = Hardware().plant(Params.paper())
    d = D.design(plant, excitations=(D.Excitation("release", tilt=0.1),), duration=3.0)
    D.write_design(tmp_path, d, plant)
    log = read_log(tmp_path / "design-log.csv")
    fit = I.fit(log, plant)
    predicted = d.chosen.information.half_width
    size = np.array([abs(v) or I.ESTIMABLE[n].typical for n, v in zip(fit.names, fit.start,
                                                                      strict=True)])
    found = (fit.interval95[:, 1] - fit.interval95[:, 0]) / 2 / size
    np.testing.assert_allclose(found, predicted, rtol=0.35)
    metrics = json.loads((tmp_path / "design.json").read_text())
    assert metrics["chosen"]["description"] == d.chosen.excitation.describe()
    assert [v["identifiable"] for v in metrics["verdict"]] == list(fit.identifiable)
    report = (tmp_path / "design.md").read_text()
    assert "nan" not in report.lower()
    assert (tmp_path / "design.png").stat().st_size > 0


def test_a_combination_no_sensor_sees_is_called_so():
    """The masses, the rod's length and its inertia: with the forces known the outputs fix
    three combinations of the four, in every run."""
    d = D.design(Params.paper(), ("M", "m", "l", "I"), excitations=SMALL[:2], duration=2.0)
    assert d.structural()
    assert all(c.information.rank == 3 for c in d.candidates if c.feasible)
    report = D._report(D._metrics(d))
    assert "rank-deficient" in report
    assert not any(d.reachable())
    assert "cannot be made identifiable from these sensors" in report


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"sensors": ("angles", "lidar")}, "sensor 'lidar' is unknown"),
    ({"sensors": ("gyro",)}, "sensors must include angles"),
    ({"criterion": "trace"}, "criterion 'trace' is unknown"),
    ({"duration": 0.99}, "duration = 0.99 is out of range"),
    ({"duration": 120.01}, "duration = 120.01 is out of range"),
    ({"estimate": ("gyro_offset",), "sensors": ("angles", "encoders")}, "has no gyro"),
    ({"estimate": ("mass",)}, "cannot estimate 'mass'"),
    ({"excitations": (D.Excitation("point", size=0.5, speed=1.0),)},
     "no candidate excitation stays within the robot's limits: point of 0.5 m at 1 m/s: "),
])
def test_bad_input_is_named(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        D.design(Params.paper(), **{"duration": 1.0, **kwargs})


def test_the_duration_range_is_closed():
    d = D.design(Params.paper(), excitations=SMALL[:1], duration=1.0)
    assert d.duration == 1.0
    assert d.chosen.information.rank == len(d.names)


def test_an_unknown_kind_is_refused():
    with pytest.raises(ParameterError, match="excitation 'wiggle' is unknown"):
        D.Excitation("wiggle")


def test_the_gyro_offset_needs_the_gyro():
    with pytest.raises(IdentifyError):
        D.design(Params.paper(), ("gyro_offset",), sensors=("angles",), duration=1.0)


@pytest.mark.parametrize(("args", "message"), [
    (["--log", "x.csv"], "--log: --design proposes an experiment before any log"),
    (["--sensors", "angles,sonar"], "sensor 'sonar' is unknown"),
    (["--duration", "0.5"], "duration = 0.5 is out of range"),
])
def test_the_command_refuses_bad_input_in_one_line(tmp_path, args, message):
    proc = subprocess.run([sys.executable, "-m", "omip", "identify", "--design", *args,
                           "--robot", str(ROOT / "robots" / "viet2012.toml"), "--out",
                           str(tmp_path / "d")], capture_output=True, text=True, cwd=tmp_path,
                          check=False)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    assert proc.stderr.count("\n") == 1
    assert "Traceback" not in proc.stderr


def test_identify_without_a_log_says_so(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "omip", "identify", "--robot",
                           str(ROOT / "robots" / "viet2012.toml"), "--out",
                           str(tmp_path / "x.toml")], capture_output=True, text=True,
                          cwd=tmp_path, check=False)
    assert proc.returncode == 2
    assert "--log is required (or --design" in proc.stderr


@pytest.mark.slow
def test_the_command_designs_and_its_log_is_identified(tmp_path):
    """``omip identify --design`` over every candidate, then the proposed log fitted."""
    out = tmp_path / "design"
    proc = subprocess.run([sys.executable, "-m", "omip", "identify", "--design", "--robot",
                           str(ROOT / "robots" / "viet2012.toml"), "--out", str(out),
                           "--duration", "3"], capture_output=True, text=True, cwd=tmp_path,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("record: ")
    metrics = json.loads((out / "design.json").read_text())
    scores = [c["score"] for c in metrics["candidates"] if c["feasible"]]
    assert metrics["candidates"][metrics["chosen"]["index"]]["score"] == max(scores)
    assert any(not c["feasible"] for c in metrics["candidates"])  # the limits are enforced
    fit = I.fit(read_log(out / "design-log.csv"), Params.paper())
    for v, ok in zip(metrics["verdict"], fit.identifiable, strict=True):
        if v["name"] in ("l", "k", "bias_alpha", "bias_beta"):
            assert v["identifiable"], v["name"]
            assert ok, v["name"]
