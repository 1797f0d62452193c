"""omip.studies.robustness: the Monte Carlo draws are what the report says they are."""

from __future__ import annotations

import numpy as np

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
