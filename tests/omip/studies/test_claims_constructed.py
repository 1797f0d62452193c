"""Verdicts and metrics on constructed runs: stopped early, saturated, running away, noisy.

Each expectation is computed here by hand from the constructed arrays, not taken from a run
of the code under test.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import omip
from omip.run.metrics import run_metrics, settling_time
from omip.run.simulation import Event
from omip.studies import claims, tracking


@pytest.fixture(scope="module")
def paper_run():
    return omip.simulate(duration=20.0)


def _cut(sim, t_stop: float, kind: str = "envelope"):
    """``sim`` as if it had stopped at ``t_stop`` with an event of ``kind``."""
    keep = sim.t <= t_stop
    return dataclasses.replace(
        sim, t=sim.t[keep], x={k: v[keep] for k, v in sim.x.items()},
        s={k: v[keep] for k, v in sim.s.items()},
        event=Event(float(sim.t[keep][-1]), kind, {k: float(v[keep][-1])
                                                  for k, v in sim.x.items()}))


def test_the_paper_run_is_evidence_for_its_claims(paper_run):
    """The control: on the completed run the settling and force claims do hold."""
    found = {f.claim.key: f.holds for f in claims.evaluate(paper_run, None, [])}
    assert found["forces_to_zero"] is True


@pytest.mark.parametrize("t_stop", [3.0, 12.0, 19.0])
@pytest.mark.parametrize("kind", ["envelope", "guard trip", "non-finite"])
def test_a_run_that_stopped_early_is_evidence_for_no_claim(paper_run, t_stop, kind):
    """Whatever it showed before it stopped, a run that ended at an event holds no claim:
    its forces may have been small from 5 s to the stop, it still fell."""
    stopped = _cut(paper_run, t_stop, kind)
    for finding in claims.evaluate(stopped, None, []):
        assert finding.holds is not True, (finding.claim.key, t_stop, kind)
    # the paper run completed, the experiment stopped: its three claims do not hold
    found = claims.evaluate(paper_run, stopped, [])
    for finding in found:
        if finding.claim.key.startswith("experiment_"):
            assert finding.holds is not True, (finding.claim.key, t_stop, kind)


def test_settling_time_is_the_last_exit_interpolated():
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    y = np.array([1.0, -0.5, 0.3, 0.05, 0.01])  # leaves the 0.1 band last between 2 and 3 s
    assert settling_time(t, y, 0.1) == pytest.approx(2.0 + (0.3 - 0.1) / (0.3 - 0.05))
    assert settling_time(t, -y, 0.1) == settling_time(t, y, 0.1)  # the sign does not matter
    assert settling_time(t, 7 * y, 0.7) == pytest.approx(settling_time(t, y, 0.1))
    assert settling_time(t, np.full(5, 0.01), 0.1) == 0.0  # inside from the start
    assert settling_time(t, np.r_[y[:-1], 0.2], 0.1) is None  # outside at the end: never
    # the band is open at its edge: |y| = tol is outside
    assert settling_time(t, np.array([0.0, 0.0, 0.1, 0.0, 0.0]), 0.1) == pytest.approx(2.0)


def test_settling_time_does_not_depend_on_points_added_on_the_line():
    rng = np.random.default_rng(1)
    t = np.sort(np.r_[0.0, rng.uniform(0, 10, 30), 10.0])
    y = np.exp(-t) * np.cos(3 * t)
    base = settling_time(t, y, 0.05)
    i = int(np.flatnonzero(np.abs(y) >= 0.05)[-1])
    mid = t[i] + 0.37 * (t[i + 1] - t[i])  # a point on the segment of the last exit
    t2 = np.insert(t, i + 1, mid)
    y2 = np.insert(y, i + 1, y[i] + 0.37 * (y[i + 1] - y[i]))
    assert settling_time(t2, y2, 0.05) == pytest.approx(base, abs=1e-12)


def test_run_metrics_on_a_constructed_saturated_and_running_away_run(paper_run):
    """Peaks of negative excursions, energy by the trapezoid on an uneven grid, drift."""
    n = 7
    t = np.array([0.0, 0.5, 1.5, 2.0, 3.5, 4.0, 6.0])
    ramp = np.linspace(0.0, 3.0, n)
    sim = dataclasses.replace(
        paper_run, t=t,
        x={k: np.zeros(n) for k in paper_run.x} | {"x": ramp, "y": -ramp, "xdot": np.full(n, 3.0),
                                                  "ydot": np.full(n, -4.0),
                                                  "alpha": np.linspace(0.2, -0.5, n)},
        s={k: np.zeros(n) for k in paper_run.s} | {"F1": np.full(n, -50.0),
                                                  "F2": np.full(n, 50.0)})
    m = run_metrics(sim)
    assert m["peak_wheel_force"] == 50.0
    assert m["control_energy"] == pytest.approx(2 * 50.0**2 * 6.0)
    assert m["planes"]["xz"]["peak_angle"] == pytest.approx(0.5)
    assert m["planes"]["xz"]["overshoot"] == pytest.approx(0.5)  # past zero, opposite side
    assert m["planes"]["xz"]["settling_time_angle"] is None  # still at -0.5 rad: never
    assert m["settling_time"] is None
    assert m["platform_displacement"] == pytest.approx(3.0 * np.sqrt(2))
    assert m["final_speed"] == pytest.approx(5.0)


def test_tracking_rms_is_a_root_mean_square(paper_run):
    """Errors 3 and 4 m at alternate samples: RMS sqrt(12.5), not their mean 3.5."""
    n = 10
    err = np.where(np.arange(n) % 2 == 0, 3.0, 4.0)
    sim = dataclasses.replace(
        paper_run, t=0.01 * np.arange(n),
        x={k: np.zeros(n) for k in paper_run.x} | {"x": err},
        s={k: np.zeros(n) for k in paper_run.s} | {"x_ref": np.zeros(n), "y_ref": np.zeros(n),
                                                  "motor_saturated": (np.arange(n) < 3) * 1.0},
        meta={"hardware": {"sample_time": 0.01}})
    m = tracking.tracking_metrics(sim)
    assert m["rms_error"] == pytest.approx(np.sqrt(12.5))
    assert m["peak_error"] == 4.0
    assert m["motor_saturation_time"] == pytest.approx(0.03)
    assert m["completed"] is True


def _ending_at(sim, lx: float, ly: float):
    """``sim`` with its estimates ending at ``lx``, ``ly`` (the rest of the run unchanged)."""
    x = dict(sim.x)
    for key, end in (("lhat_x", lx), ("lhat_y", ly)):
        x[key] = x[key].copy()
        x[key][-1] = end
    return dataclasses.replace(sim, x=x)


@pytest.mark.parametrize(("dx", "dy", "holds"), [
    (0.0, 0.0, True), (0.5, -0.5, True), (-0.99, 0.99, True),  # within the tolerance
    (1.01, 0.0, False), (0.0, -1.01, False), (-1.5, 1.5, False),
])
def test_the_final_estimates_claim_is_decided_by_its_tolerance(paper_run, dx, dy, holds):
    """The paper's final l^ (0.57 m in x-z, 0.18 m in y-z): the claim holds when each plane's
    final estimate is within ``LHAT_TOL`` of its printed value, in units of that tolerance
    here, and not when either is beyond."""
    tol = claims.LHAT_TOL
    run = _ending_at(paper_run, 0.57 + dx * tol, 0.18 + dy * tol)
    (finding,) = [f for f in claims.evaluate(run, None, []) if f.claim.key == "lhat_simulation"]
    assert finding.holds is holds
    assert finding.values["final_lhat"] == {"xz": 0.57 + dx * tol, "yz": 0.18 + dy * tol}
