"""omip.studies.robustness: the Monte Carlo draws are what the report says they are."""

from __future__ import annotations

import numpy as np
import pytest

from omip.run import montecarlo as MC
from omip.run import noise

LSB = 5.0 / 1023


def test_scenarios_span_their_documented_ranges():
    d = MC.draw_scenarios(4000, 1)
    assert d.factors.shape == (4000, 3)
    assert d.factors.min() >= 0.5
    assert d.factors.max() <= 1.5
    assert np.all(d.factors.min(axis=0) < 0.51)
    assert np.all(d.factors.max(axis=0) > 1.49)  # +-50 % of Table 1 for each of l, M, m
    assert 0.0 <= d.noise_v.min() < 0.01 * LSB
    assert 1.99 * LSB < d.noise_v.max() <= 2 * LSB  # 0-2 LSB
    assert -0.01 <= d.bias.min() < -0.0099
    assert 0.0099 < d.bias.max() <= 0.01
    assert set(np.unique(d.delay)) == {0, 1}
    assert 0.45 < d.delay.mean() < 0.55  # a delay in half of the runs


def test_scenarios_are_reproducible_by_seed():
    a, b, c = MC.draw_scenarios(50, 7), MC.draw_scenarios(50, 7), MC.draw_scenarios(50, 8)
    np.testing.assert_array_equal(a.factors, b.factors)
    assert not np.array_equal(a.factors, c.factors)


def test_each_run_has_its_own_noise_stream():
    first = MC.run_noise(1, 0, 500, 2 * LSB)
    np.testing.assert_array_equal(first, MC.run_noise(1, 0, 500, 2 * LSB))
    other = MC.run_noise(1, 1, 500, 2 * LSB)
    assert abs(np.corrcoef(first.ravel(), other.ravel())[0, 1]) < 0.1
    assert 0.9 * 2 * LSB < np.std(first) < 1.1 * 2 * LSB
    # sample s's two voltages are the run's normals 2s and 2s + 1 (omip.run.noise's reference)
    np.testing.assert_array_equal(MC.run_noise(1, 3, 10, 0.5),
                                  0.5 * noise.normals(1, 3, 20).reshape(10, 2).T)


def test_runs_are_classified_by_status_then_by_their_final_state():
    """Status names the failure; a run that ran to the end is ``ok`` only when it settled
    (|alpha|, |beta| <= 0.05 rad) with bounded estimates (|l_hat| <= 100 m)."""
    order = MC.artifacts.state_order("closed_loop")
    i = {n: k for k, n in enumerate(order)}
    finals = np.zeros((len(order), 9))
    finals[i["alpha"], 1] = 0.051  # unsettled
    finals[i["beta"], 2] = -0.051
    finals[i["lhat_y"], 3] = 100.5  # a runaway estimate
    finals[i["alpha"], 4] = 0.049  # settled, just
    finals[i["beta"], 5] = np.nan  # not finite: not settled
    status = [0, 0, 0, 0, 0, 0, 1, 4, 2]
    want = ["ok", "divergence", "divergence", "divergence", "ok", "divergence", "fall",
            "guard trip", "divergence"]
    assert [MC.CLASSES[c] for c in MC.classes(finals, status)] == want
    assert [MC.classify(finals[:, k], s) for k, s in enumerate(status)] == want
    assert MC.classify(finals[:, 0], 6) == "qp failure"


def test_the_disk_margins_guaranteed_gain_and_phase_are_the_balanced_disks():
    """A balanced disk of size alpha guarantees gains in [(2 - alpha)/(2 + alpha), (2 +
    alpha)/(2 - alpha)] and phases up to 2 atan(alpha/2) (Seiler, Packard, Gahinet 2020): the
    three reported numbers of each axis must be one disk's."""
    from omip.studies.robustness import disk_margins  # noqa: PLC0415

    for controller in ("lqr", "adaptive"):
        for axis, m in disk_margins(controller).items():
            a = m["disk_margin"]
            assert 0 < a < 2, (controller, axis)
            assert m["gain_margin_db"] == pytest.approx(20 * np.log10((2 + a) / (2 - a)),
                                                        rel=1e-6), (controller, axis)
            assert m["phase_margin_deg"] == pytest.approx(np.degrees(2 * np.arctan(a / 2)),
                                                          rel=1e-6), (controller, axis)


def test_the_nmpc_pairing_names_every_other_controller():
    """The report's sentence on the runs the NMPC shared: each other controller's failures
    among them, constructed here (failed run indices below and beyond the NMPC's share)."""
    from omip.studies.robustness import Study  # noqa: PLC0415

    def mc(runs, failed):
        return {"runs": runs, "failure_rate": len(failed) / runs, "interval95": (0.0, 0.1),
                "counts": {"fall": len(failed), "guard trip": 0, "divergence": 0,
                           "qp failure": 0}, "failed_runs": failed}

    study = Study(mc={"adaptive": mc(100, [1, 5, 60]), "lqr": mc(100, [70]),
                      "backstepping-outer": mc(100, [2, 3, 4, 99]), "nmpc": mc(50, [7])})
    text = " ".join(study.markdown())
    assert "on those 50 runs the others failed: adaptive 2, lqr 0, backstepping-outer 3." in text
