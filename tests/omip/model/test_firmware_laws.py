"""The firmware's LQR and outer loop decide what the runtime's sampled loop decides.

``omip.model.firmware.control_step`` is held equal to the C ``omip_control_step`` bit for bit
(``tests/derive/codegen/test_firmware_equivalence.py``); here it is held to the runtime's
sampled controllers (``omip.run.experiment.sample_function``, the loop every study runs) on the
same measurements: the world-frame command, the wheel forces and the outer loop's filter after
one period, at random states off heading zero and away from the origin. So what ``omip
compare`` ranks is what ``omip_init`` deploys.
"""

from __future__ import annotations

import numpy as np
import pytest

from omip.core import artifacts
from omip.core.params import Params
from omip.model import firmware
from omip.model.designs import designs, gains_for, lqr_gain
from omip.model.layout import LQR_GAINS, param_vector, signals
from omip.run.experiment import EXTERNAL, Hardware, sample_function

LAWS = {"lqr": "lqr", "backstepping-outer": "outer"}


def _states(rng, n):
    order = artifacts.state_order("closed_loop")
    for _ in range(n):
        z = dict.fromkeys(order, 0.0)
        z.update(x=rng.uniform(-1, 1), y=rng.uniform(-1, 1), alpha=rng.uniform(-0.1, 0.1),
                 beta=rng.uniform(-0.1, 0.1), xdot=rng.uniform(-0.5, 0.5),
                 ydot=rng.uniform(-0.5, 0.5), alphadot=rng.uniform(-0.5, 0.5),
                 betadot=rng.uniform(-0.5, 0.5), ref_x=rng.uniform(-0.05, 0.05),
                 refdot_x=rng.uniform(-0.2, 0.2), ref_y=rng.uniform(-0.05, 0.05),
                 refdot_y=rng.uniform(-0.2, 0.2), psi=rng.uniform(-3, 3),
                 psidot=rng.uniform(-1, 1), lhat_x=0.3, lhat_y=0.3)
        # the last measurement and the filtered rate: near the state, not on it
        extra = [z["alpha"] + rng.normal(0, 0.01), z["beta"] + rng.normal(0, 0.01),
                 z["alphadot"] + rng.normal(0, 0.05), z["betadot"] + rng.normal(0, 0.05), 0, 0]
        yield np.array([*(z[k] for k in order), *extra]), z


def test_the_designed_lqr_gain_is_the_runtimes():
    """derive's Riccati solution (mpmath, 40 digits) against python-control's."""
    gain = designs()["lqr"]["gain"]
    got = np.array([gain[n] for n in LQR_GAINS])
    np.testing.assert_allclose(got, lqr_gain(Params.paper()), rtol=1e-9)


@pytest.mark.parametrize("controller", list(LAWS))
def test_the_firmware_law_decides_what_the_sampled_loop_decides(controller):
    params = Params.paper()
    hw = Hardware().resolved(params)
    key = (hw.sample_time, hw.substeps)
    P = np.asarray(param_vector(params.with_(force_max=hw.force_max), saturate=True,
                                controller=controller, lqr=gains_for(controller, params)),
                   float)
    H = np.asarray(hw.vector(), float)
    loop, seen = sample_function(controller, key), sample_function(EXTERNAL, key)
    names = signals()
    order = artifacts.state_order("closed_loop")
    rng = np.random.default_rng(7)
    for w, z in _states(rng, 40):
        meas = np.asarray(seen(w, P, H, np.zeros(2), np.zeros(2))[2]).ravel()
        nxt, sig = (np.asarray(a).ravel() for a in loop(w, P, H, np.zeros(2)))
        state = firmware.StepState(meas[0], meas[2], meas[1], meas[3], z["lhat_x"],
                                   z["lhat_y"], z["psi"], z["psidot"], z["x"], z["y"],
                                   z["xdot"], z["ydot"], z["ref_x"], z["refdot_x"],
                                   z["ref_y"], z["refdot_y"])
        cmd = firmware.control_step(params.with_(force_max=hw.force_max), state,
                                    dt=hw.sample_time, law=LAWS[controller])
        assert cmd.status == 0  # small states: inside every limit, as the loop's clip
        np.testing.assert_allclose([cmd.F_x, cmd.F_y], sig[:2], rtol=1e-9, atol=1e-9)
        wheels = [sig[names.index(n)] for n in names if n.startswith("F") and n[1:].isdigit()]
        np.testing.assert_allclose(cmd.F_w, wheels, rtol=1e-9, atol=1e-9)
        if controller == "backstepping-outer":
            after = [nxt[order.index(n)] for n in ("ref_x", "refdot_x", "ref_y", "refdot_y")]
            np.testing.assert_allclose(cmd.filter, after, rtol=1e-12, atol=1e-12)
