"""omip.loop: the l^ projection and the wheel saturation, value by value."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from omip.loop import N_PARAM, SLOTS, LoopSpec, param_vector
from omip.params import Params


def _P(**slots: float) -> ca.DM:
    P = np.array(param_vector(Params.paper(), controller="adaptive"), dtype=float)
    for name, value in slots.items():
        P[SLOTS[name]] = value
    assert P.size == N_PARAM
    return ca.DM(P)


@pytest.mark.parametrize(("est", "rate", "want"), [
    (0.05, -1.0, 0.0), (0.05, 1.0, 1.0), (0.04, -1.0, 0.0),   # at / below l_min
    (2.0, 1.0, 0.0), (2.0, -1.0, -1.0), (2.5, 1.0, 0.0),     # at / above l_max
    (0.3, -1.0, -1.0), (0.3, 1.0, 1.0),                       # inside: the law itself
])
def test_projection_stops_only_the_outward_rate(est, rate, want):
    spec = LoopSpec("decoupled", "adaptive-projection")
    got = float(spec._lhat_rate(ca.DM(est), ca.DM(rate), _P(l_min=0.05, l_max=2.0)))
    assert got == want


def test_the_paper_law_is_not_projected():
    spec = LoopSpec("decoupled", "adaptive")
    assert float(spec._lhat_rate(ca.DM(0.01), ca.DM(-1.0), _P())) == -1.0


@pytest.mark.parametrize("saturate", [0.0, 1.0])
def test_saturation_clips_each_wheel_force_at_force_max(saturate):
    force = ca.DM([30.0, -5.0])  # F1 = -(2/3) 30 = -20 N; F2, F3 about 10 -/+ 2.9 N
    net, f123, _ = LoopSpec.actuate(force, _P(force_max=12.0, saturate=saturate))
    f123 = np.asarray(f123).ravel()
    want = np.array([-20.0, 10.0 - 5.0 / np.sqrt(3), 10.0 + 5.0 / np.sqrt(3)])
    if saturate:
        want = np.clip(want, -12.0, 12.0)
    np.testing.assert_allclose(f123, want, rtol=1e-12)
    if not saturate:
        np.testing.assert_allclose(np.asarray(net).ravel(), [30.0, -5.0], rtol=1e-12)
