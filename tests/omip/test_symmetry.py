"""Turn the scenario, the run turns; mirror it, the run mirrors: symmetries that need no
expected number and catch a wrong rotation or a frame mix-up wherever it sits.

On the paper's decoupled plant with exact wheels (no saturation), the platform's world-frame
motion does not depend on its heading: the controller's world-frame force is turned into the
body frame at the heading and the wheels' wrench turned back. So a scenario turned by a
quarter turn about the vertical (the platform's position and the rod's tilt turned, the
heading started a quarter turn on) gives the first run turned, to rounding, although the
second platform also turns back to its reference heading on the way. A turn by q quarters
maps ``(x, y) -> R(q) (x, y)`` and the tilts ``(alpha, beta)`` (toward +x, toward +y) the
same way; the estimates ``lhat_x, lhat_y`` swap with the axes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import omip
from omip.model.controllers import CONTROLLERS

TILT = (0.1, -0.04)
KW = {"duration": 5.0, "method": "rk4", "dt": 0.002, "plant": "decoupled"}


def _turn(q: int, a: float, b: float) -> tuple[float, float]:
    c, s = round(math.cos(q * math.pi / 2)), round(math.sin(q * math.pi / 2))
    return c * a - s * b, s * a + c * b


@pytest.fixture(scope="module")
def unturned() -> dict[str, omip.Simulation]:
    return {c: omip.simulate(omip.Params.paper(), omip.Initial.paper(alpha0=TILT[0],
                                                                     beta0=TILT[1]),
                             controller=c, **KW) for c in CONTROLLERS}


@pytest.mark.parametrize("quarters", [1, 2, 3])
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_a_turned_scenario_gives_the_turned_run(unturned, controller, quarters):
    first = unturned[controller]
    alpha0, beta0 = _turn(quarters, *TILT)
    turned = omip.simulate(omip.Params.paper(),
                           omip.Initial.paper(alpha0=alpha0, beta0=beta0,
                                              psi0=quarters * math.pi / 2 - (quarters == 3)
                                              * 2 * math.pi),
                           controller=controller, **KW)
    assert first.event is None
    assert turned.event is None
    assert np.array_equal(first.t, turned.t)
    x, y = _turn(quarters, np.asarray(first.x["x"]), np.asarray(first.x["y"]))
    alpha, beta = _turn(quarters, np.asarray(first.x["alpha"]), np.asarray(first.x["beta"]))
    scale = max(np.abs(first.x["x"]).max(), np.abs(first.x["y"]).max())
    for name, want in (("x", x), ("y", y), ("alpha", alpha), ("beta", beta)):
        np.testing.assert_allclose(turned.x[name], want, rtol=0, atol=1e-12 * max(scale, 1))
    lx, ly = ("lhat_y", "lhat_x") if quarters % 2 else ("lhat_x", "lhat_y")
    np.testing.assert_allclose(turned.x["lhat_x"], first.x[lx], rtol=0, atol=1e-12)
    np.testing.assert_allclose(turned.x["lhat_y"], first.x[ly], rtol=0, atol=1e-12)
    assert abs(turned.x["psi"][0]) > 1  # the second platform did start turned


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_a_mirrored_scenario_gives_the_mirrored_run(unturned, controller):
    """x -> -x (and the tilt toward x with it): the paper's wheels at 90, -30, 210 deg are
    mirror images of themselves, so the mirrored run is the run mirrored."""
    first = unturned[controller]
    mirrored = omip.simulate(omip.Params.paper(),
                             omip.Initial.paper(alpha0=-TILT[0], beta0=TILT[1]),
                             controller=controller, **KW)
    np.testing.assert_allclose(mirrored.x["x"], -np.asarray(first.x["x"]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(mirrored.x["alpha"], -np.asarray(first.x["alpha"]), rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(mirrored.x["y"], first.x["y"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(mirrored.x["psi"], -np.asarray(first.x["psi"]), rtol=0,
                               atol=1e-12)
