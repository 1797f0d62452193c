"""Symmetries of the sampled robot, every controller (the NMPC included), with the motors.

The virtual robot's world-frame motion does not depend on the platform's heading: each
controller's world-frame force is turned into the body frame at the measured heading, the
motors' duty cycles compensate their back-EMF at the wheels' own speeds, and the wheels' wrench
turns back. So a run at any heading (started there, and held there by the heading law) is the
run at heading zero, its wheels running other speeds. A wrong rotation anywhere (the command,
the back-EMF's wheel speeds, the NMPC's wheel rows) breaks it. (A platform that turns during
the run does not give the same run: the wheel forces are held in the body frame over each
period while it turns.) A scenario turned a quarter turn (positions and tilts turned,
the heading started a quarter on) gives the turned run: the per-axis laws and the NMPC's box
bounds share the square's symmetry, and the ADC's codes are symmetric about the middle of its
range.

The two runs' rounding differs (another heading's sines), by 1e-17 at first. While both read
the same ADC codes, a difference below one code is invisible to the controller, and the rod's
own instability grows it (about tenfold every 0.2 s here) until a code differs. So the runs
are compared sample by sample up to the first sample whose codes differ, to within one ADC
step of the angle (16 bits: 8e-5 rad; a wrong rotation differs by a hundred steps within the
first samples), over at least a second; the NMPC, which solves a QP per sample to HPIPM's
tolerance, to within ten.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from omip.core.params import Initial, Params
from omip.model.controllers import ALL_CONTROLLERS, NMPC
from omip.run import sampled
from omip.run.experiment import Hardware, travel

DURATION = 3.0
TILT = (0.08, -0.05)
WORLD = ("x", "y", "alpha", "beta", "xdot", "ydot", "alphadot", "betadot")


def _hardware() -> Hardware:
    """The robot's motors and rate filter, its finest ADC (16 bits), no noise, bias or delay
    (they break no symmetry, but a noise sample belongs to one axis)."""
    return Hardware(adc_bits=16, noise_v=0.0, bias=0.0, delay=0, motors=True)


def _run(controller: str, initial: Initial):
    """The run, the heading law holding the initial heading."""
    return sampled.run(controller, Params.paper(), initial, hardware=_hardware(),
                       duration=DURATION, psi_ref=initial.psi0)


def _atol(controller: str) -> float:
    """One ADC step of the angle (ten for the NMPC): what the two runs may differ by."""
    hw = _hardware()
    step = travel() / (2.0**hw.adc_bits - 1)
    return 10 * step if controller == NMPC else step


@pytest.fixture(scope="module")
def at_zero() -> dict:
    return {c: _run(c, Initial.paper(alpha0=TILT[0], beta0=TILT[1])) for c in ALL_CONTROLLERS}


def _agree(run, want: dict, atol: float, codes, least: float = 1.0) -> None:
    """``run``'s states equal ``want`` up to its first sample with other ADC codes, which
    comes no earlier than ``least`` seconds."""
    # a code read back as an angle, mirrored: equal to rounding, not bit for bit
    flip = np.flatnonzero((np.abs(run.s["alpha_m"] - codes[0]) > 1e-12)
                          | (np.abs(run.s["beta_m"] - codes[1]) > 1e-12))
    end = int(flip[0]) if flip.size else len(run.t)
    assert run.t[min(end, len(run.t) - 1)] >= least, f"the codes differ before {least} s"
    for name, value in want.items():
        scale = 10 if name.endswith("dot") else 1  # [rad/s], [m/s]: ten steps per second
        np.testing.assert_allclose(run.x[name][:end], np.asarray(value)[:end], rtol=0,
                                   atol=scale * atol, err_msg=name)


@pytest.mark.parametrize("psi0", [0.7, -2.3, math.pi / 2])
@pytest.mark.parametrize("controller", ALL_CONTROLLERS)
def test_a_run_at_any_heading_is_the_run_at_heading_zero(at_zero, controller, psi0):
    first = at_zero[controller]
    other = _run(controller, Initial.paper(alpha0=TILT[0], beta0=TILT[1], psi0=psi0))
    assert first.event is None
    assert other.event is None
    assert np.abs(other.x["psi"] - psi0).max() < 1e-9  # held
    _agree(other, {n: first.x[n] for n in WORLD}, _atol(controller),
           (first.s["alpha_m"], first.s["beta_m"]))
    # the wheels did differ: the same world force from other wheel speeds
    wa = np.vstack([first.s[n] for n in first.wheels])
    wb = np.vstack([other.s[n] for n in other.wheels])
    assert np.abs(wa - wb).max() > 1e-3


def _turn(q: int, a, b):
    c, s = round(math.cos(q * math.pi / 2)), round(math.sin(q * math.pi / 2))
    return c * np.asarray(a) - s * np.asarray(b), s * np.asarray(a) + c * np.asarray(b)


@pytest.mark.parametrize("quarters", [1, 2, 3])
@pytest.mark.parametrize("controller", ALL_CONTROLLERS)
def test_a_quarter_turned_scenario_gives_the_turned_run(at_zero, controller, quarters):
    first = at_zero[controller]
    alpha0, beta0 = _turn(quarters, *TILT)
    psi0 = math.remainder(quarters * math.pi / 2, 2 * math.pi)  # in (-pi, pi]: -pi/2 for 3
    turned = _run(controller, Initial.paper(alpha0=float(alpha0), beta0=float(beta0),
                                            psi0=psi0))
    assert turned.event is None
    want = {}
    for a, b in (("x", "y"), ("alpha", "beta"), ("xdot", "ydot"), ("alphadot", "betadot")):
        want[a], want[b] = _turn(quarters, first.x[a], first.x[b])
    _agree(turned, want, _atol(controller), _turn(quarters, first.s["alpha_m"],
                                                  first.s["beta_m"]))


@pytest.mark.parametrize("psi0", [math.pi / 3, -2 * math.pi / 3])
def test_on_its_wheel_bound_the_nmpc_turns_with_the_wheels_symmetry(psi0):
    """The paper's three wheels are 120 degrees apart: the world forces they can give within
    2 N each form a hexagon that a sixth of a turn maps onto itself. So with the wheel bound
    active, the NMPC's run at a heading of a sixth of a turn (or two) is its run at zero, but
    only if it is told the heading (its wheel rows are the body frame's)."""
    p = Params.paper(force_max=2.0)
    hw = Hardware(adc_bits=16, noise_v=0.0, bias=0.0, delay=0, motors=True, force_max=2.0)
    first, other = (sampled.run(NMPC, p, Initial.paper(alpha0=TILT[0], beta0=TILT[1], psi0=h),
                                hardware=hw, duration=DURATION, psi_ref=h, saturate=False)
                    for h in (0.0, psi0))
    wheels = np.vstack([first.s[n] for n in first.wheels])
    assert np.abs(wheels).max() > 0.999 * 2.0  # the bound is active
    _agree(other, {n: first.x[n] for n in WORLD}, _atol(NMPC),
           (first.s["alpha_m"], first.s["beta_m"]), least=0.5)  # the bound's QPs: sooner
