"""omip.studies.claims: verdicts no stronger than their numbers."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from omip.studies import claims


def _run(force: float, speed: float, force_max: float = 2.0):
    t = np.linspace(0.0, 10.0, 1001)
    wheels = np.full_like(t, force)
    return SimpleNamespace(
        t=t, s={"F1": wheels, "F2": -wheels, "F3": 0 * wheels}, wheels=("F1", "F2", "F3"),
        x={"x": speed * t, "y": 0 * t, "xdot": np.full_like(t, speed), "ydot": 0 * t},
        params=SimpleNamespace(force_max=force_max), event=None)


def test_a_quiet_run_is_evidence():
    assert claims.experiment_caveat(_run(0.1, 0.01)) == ""


def test_saturated_wheels_make_a_run_inconclusive():
    caveat = claims.experiment_caveat(_run(2.0, 0.01))
    assert caveat == "wheels at their 2 N limit 100% of the time after 5 s"


def test_a_run_that_stopped_says_so_first():
    run = _run(0.1, 0.6)
    run.event = SimpleNamespace(t=3.114, kind="envelope")
    assert claims.experiment_caveat(run).startswith("it stopped at t = 3.11 s (envelope); ")


def test_a_runaway_platform_makes_a_run_inconclusive():
    caveat = claims.experiment_caveat(_run(0.1, 0.6))
    assert caveat == "platform running away (0.6 m/s at the end, 6 m from the start)"
    assert claims.experiment_caveat(_run(0.1, claims.RUNAWAY_SPEED)) == ""


def test_inconclusive_and_qualified_verdicts():
    claim = claims.CLAIMS[0]
    assert claims.Finding(claim, True, "", {}, inconclusive=True).verdict == "inconclusive"
    assert claims.Finding(claim, True, "", {}, "one-sided: 0.5x").verdict == (
        "reproduced (one-sided: 0.5x)")
    assert claims.Finding(claim, False, "", {}).verdict == "not reproduced"
    assert claims.Finding(claim, None, "", {}).verdict == "not measurable"


@pytest.mark.parametrize(("settle", "holds"), [(2.0, True), (4.99, True), (5.01, False)])
def test_settling_claim_is_one_sided_with_its_ratio(settle, holds):
    t = np.linspace(0.0, 10.0, 10001)
    y = np.where(t < settle, 0.1, 0.0)
    sim = SimpleNamespace(t=t, x={"alpha": y, "beta": y}, s={}, event=None)
    found = claims._settle_claim(claims.CLAIMS[1], sim, ("alpha", "beta"), 1e-3, "|angle|")
    assert found.holds is holds
    ratio = found.values["ratio_to_printed"]["xz"]
    assert ratio == pytest.approx(settle / 4.0, abs=1e-3)
    assert found.verdict == (f"reproduced (one-sided: {ratio:.2f}x and {ratio:.2f}x the "
                             "printed 4 s)" if holds else "not reproduced")


def _pair(deviation: float):
    t = np.linspace(0.0, 10.0, 1001)
    sim = SimpleNamespace(t=t, x={"alpha": 0 * t, "beta": 0 * t})
    exp = _run(0.01, 0.0)
    exp.x.update({"alpha": np.full_like(t, deviation), "beta": 0 * t,
                  "lhat_x": np.full_like(t, 0.68), "lhat_y": np.full_like(t, 0.3)})
    exp.event = None
    return sim, exp


@pytest.mark.parametrize(("deviation", "verdict"), [(0.02, "consistent"),
                                                   (0.03, "not consistent")])
def test_experiment_angles_within_the_printed_0025_rad(deviation, verdict):
    sim, exp = _pair(deviation)
    by = {c.key: c for c in claims.CLAIMS}
    found = claims._experiment_findings(by, sim, exp)
    assert found[0].verdict == verdict
    assert found[0].values["max_deviation"]["alpha"] == pytest.approx(deviation)
    assert found[2].verdict == "consistent"  # l^ at the printed 0.68 and 0.3
