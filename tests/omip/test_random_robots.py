"""Properties that hold for any robot: robots drawn at random within the schema's ranges.

Each robot (a fixed seed: the same robots every run) gets a runtime-only tree (the CasADi
functions and the manifest: ``derive.generate.generate(..., runtime_only=True)``), then:
the virtual robot reads its true tilt within one step of its own ADC; the generated
allocation reproduces any wrench; LQR, designed on its full model, balances it from a tilt;
what the studies state is the robot's, not the paper's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from derive import generate
from derive.model import robot as R
from omip import Initial, Params, simulate, use_generated
from omip.core import artifacts
from omip.model.designs import LqrWeights
from omip.run.experiment import Hardware, run_experiment, travel
from omip.studies.comparison import scenarios
from omip.studies.robustness import Study, roa_extent

pytestmark = pytest.mark.slow

SEED, COUNT = 20261221, 4


def _robot(rng: np.random.Generator, k: int) -> dict:
    """A robot file's data: 3 to 6 wheels at irregular angles, everything else at random."""
    n = 3 + k % 4
    angles = [round(360 * i / n + rng.uniform(-15, 15), 1) for i in range(n)]
    u = rng.uniform
    M = round(u(0.3, 20), 3)
    return {
        "name": f"random-{k}",
        "platform": {"M": M, "L": round(u(0.1, 0.5), 3), "I_z": round(u(0.005, 2), 4),
                     "k": round(u(0, 1), 3)},
        "rod": {"m": round(u(0.05, 0.5) * M, 3), "l": round(u(0.1, 1.0), 3),
                "I": round(u(0, 0.05), 4), "c": round(u(0, 0.01), 4)},
        "wheels": {"angles_deg": angles, "radius": round(u(0.02, 0.1), 3)},
        "motors": {"gear_ratio": round(u(5, 100), 1), "efficiency": round(u(0.5, 0.95), 2),
                   "torque_constant": round(u(0.01, 0.2), 3),
                   "resistance": round(u(0.5, 5), 2), "supply_voltage": round(u(6, 48), 1)},
        "sensor": {"travel_deg": round(u(30, 340), 1), "adc_bits": int(rng.integers(8, 17)),
                   "v_min": round(u(0, 1), 2), "v_max": round(u(2, 5), 2)},
        "environment": {"g": round(u(1.6, 25), 2)},
        "control": {"K1": round(u(2, 10), 2), "K2": round(u(2, 10), 2),
                    "lambda": round(u(0.5, 5), 2), "yaw_wn": round(u(2, 20), 1),
                    "yaw_zeta": round(u(0.5, 2), 2)},
    }


ROBOTS = [_robot(np.random.default_rng([SEED, k]), k) for k in range(COUNT)]


@pytest.fixture(scope="module", params=range(COUNT), ids=[r["name"] for r in ROBOTS])
def robot(request, tmp_path_factory):
    data = ROBOTS[request.param]
    out = tmp_path_factory.mktemp(data["name"])
    generate.generate(out, R.parse(data, data["name"]), runtime_only=True)
    use_generated(out)
    yield data
    use_generated(None)


def test_the_virtual_robot_reads_the_true_tilt_within_one_adc_step(robot):
    # the run may fall (a random robot's motors too slow to catch the rod, or LQR's gains too
    # high for the sampled loop's lags): the property holds between the end stops, beyond
    # them the reading is the rail
    hw = Hardware(noise_v=0.0, bias=0.0)
    assert travel() == pytest.approx(math.radians(robot["sensor"]["travel_deg"]), rel=1e-15)
    tilt = min(0.1, travel() / 4)
    run = run_experiment(Params.paper(), Initial.paper(alpha0=tilt, beta0=-tilt / 2),
                         hardware=hw, controller="lqr", duration=2.0)
    step = hw.resolution()
    for true, measured in (("alpha", "alpha_m"), ("beta", "beta_m")):
        angle, reading = np.asarray(run.x[true]), np.asarray(run.s[measured])
        inside = np.abs(angle) < travel() / 2
        assert inside[:10].all()
        err = np.abs(reading - angle)[inside]
        assert err.max() <= step, (true, err.max(), step)
        beyond = reading[~inside]
        assert np.allclose(np.abs(beyond), travel() / 2, rtol=1e-12)


def test_the_allocation_reproduces_any_wrench(robot):
    alloc, balance = artifacts.function("wheel_forces"), artifacts.function("platform_force")
    assert alloc.size1_out(0) == len(robot["wheels"]["angles_deg"])
    rng = np.random.default_rng(1)
    for _ in range(100):
        wrench, L = rng.uniform(-100, 100, 3), robot["platform"]["L"]
        back = np.asarray(balance(alloc(wrench, L), L)).ravel()
        assert np.allclose(back, wrench, rtol=1e-12, atol=1e-11)


@pytest.mark.usefixtures("robot")
def test_lqr_balances_it_from_a_tilt():
    sim = simulate(plant="coupled", controller="lqr", duration=20.0,
                   initial=Initial.paper(alpha0=0.1, beta0=-0.05))
    assert sim.event is None
    final = sim.final()
    assert max(abs(final["alpha"]), abs(final["beta"])) < 1e-3


def test_what_the_studies_state_is_the_robots(robot):
    p = Params.paper()
    stall = (robot["motors"]["efficiency"] * robot["motors"]["gear_ratio"]
             * robot["motors"]["torque_constant"] * robot["motors"]["supply_voltage"]
             / (robot["motors"]["resistance"] * robot["wheels"]["radius"]))
    assert p.force_max == pytest.approx(min(stall, 1e4), rel=1e-12)
    assert scenarios(p)["wrong_l"][2]["l"] == pytest.approx(1.5 * robot["rod"]["l"])
    assert roa_extent(p)[1] == pytest.approx(1.1 * math.sqrt(p.g / p.l))
    assert LqrWeights().force_max == pytest.approx(2.0 / (0.6 * 9.81) * (p.M + p.m) * p.g)
    text = "\n".join(Study().markdown())
    assert "Table 1" not in text
    assert f"saturated at {p.force_max:g} N" in text
