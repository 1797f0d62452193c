"""omip.robustness: the Monte Carlo draws are what the report says they are."""

from __future__ import annotations

import numpy as np

from omip import noise
from omip import robustness as R

LSB = 5.0 / 1023


def test_scenarios_span_their_documented_ranges():
    d = R.draw_scenarios(4000, 1)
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
    a, b, c = R.draw_scenarios(50, 7), R.draw_scenarios(50, 7), R.draw_scenarios(50, 8)
    np.testing.assert_array_equal(a.factors, b.factors)
    assert not np.array_equal(a.factors, c.factors)


def test_each_run_has_its_own_noise_stream():
    first = R.run_noise(1, 0, 500, 2 * LSB)
    np.testing.assert_array_equal(first, R.run_noise(1, 0, 500, 2 * LSB))
    other = R.run_noise(1, 1, 500, 2 * LSB)
    assert abs(np.corrcoef(first.ravel(), other.ravel())[0, 1]) < 0.1
    assert 0.9 * 2 * LSB < np.std(first) < 1.1 * 2 * LSB
    # sample s's two voltages are the run's normals 2s and 2s + 1 (omip.noise's reference)
    np.testing.assert_array_equal(R.run_noise(1, 3, 10, 0.5),
                                  0.5 * noise.normals(1, 3, 20).reshape(10, 2).T)
