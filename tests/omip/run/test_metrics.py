"""Metrics: definitions on synthetic signals, and independence of the time grid."""

from __future__ import annotations

import numpy as np
import pytest

from omip.run.metrics import run_metrics, settling_time
from omip.run.simulation import simulate


def test_settling_time_is_the_last_exit_from_the_band():
    t = np.linspace(0.0, 10.0, 1001)
    y = np.exp(-t) * np.cos(5 * t)
    ts = settling_time(t, y, 1e-2)
    assert np.all(np.abs(y[t >= ts]) < 1e-2)
    assert np.abs(y[t < ts][-1]) >= 1e-2
    assert settling_time(t, np.ones_like(t), 0.5) is None
    assert settling_time(t, np.zeros_like(t), 0.5) == 0.0


@pytest.mark.parametrize("key", ["control_energy", "peak_wheel_force", "settling_time",
                                 "platform_displacement", "final_speed"])
def test_metrics_do_not_depend_on_the_integrator_grid(key):
    adaptive = run_metrics(simulate())
    fine = run_metrics(simulate(method="rk4", dt=5e-4))
    assert adaptive[key] == pytest.approx(fine[key], rel=2e-3, abs=2e-3)
