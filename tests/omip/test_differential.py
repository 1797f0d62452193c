"""The generated wheel and motor maps against independent numpy written here.

Nothing below is taken from ``derive/``: the balance is built from the robot's angles by
hand (each wheel pushes along its counter-clockwise tangent, at the platform's radius), its
minimum-norm inverse is numpy's pseudo-inverse, and the motor chain is the textbook one
(torque through the gearbox, current, back-EMF from the rim speed in the body frame, duty
against the supply). The paper's three wheels and the five-wheel robot's irregular ones
(sines and cosines that are not radicals: the generator's 30-digit numbers), at headings and
velocities away from zero.
"""

from __future__ import annotations

import numpy as np
import pytest

from omip import use_generated
from omip.core import artifacts

TREES = [pytest.param("paper", id="paper"),
         pytest.param("five", id="five-wheel", marks=pytest.mark.slow)]


@pytest.fixture(params=TREES)
def tree(request):
    if request.param == "five":
        use_generated(request.getfixturevalue("five_wheels"))
    yield request.param
    use_generated(None)


def _balance() -> np.ndarray:
    """``(F_x, F_y, N_z / L) = B f`` in the body frame, from the robot's angles."""
    phi = np.radians(artifacts.robot()["wheels"]["angles_deg"])
    return np.vstack([-np.sin(phi), np.cos(phi), np.ones_like(phi)])


def test_the_allocation_is_numpys_pseudo_inverse(tree):
    del tree
    B = _balance()
    alloc, platform = artifacts.function("wheel_forces"), artifacts.function("platform_force")
    rng = np.random.default_rng(33)
    for _ in range(200):
        wrench = rng.uniform(-30, 30, 3)
        L = rng.uniform(0.05, 0.5)
        got = np.asarray(alloc(wrench, L)).ravel()
        want = np.linalg.pinv(B) @ np.array([wrench[0], wrench[1], wrench[2] / L])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * max(1.0, abs(want).max()))
        f = rng.uniform(-20, 20, B.shape[1])
        net = B @ f
        np.testing.assert_allclose(np.asarray(platform(f, L)).ravel(),
                                   [net[0], net[1], L * net[2]], rtol=0, atol=1e-12)


def _chain(rng) -> dict:
    return {"L": rng.uniform(0.1, 0.5), "r_w": rng.uniform(0.02, 0.1),
            "N_g": rng.uniform(5, 50), "eta": rng.uniform(0.5, 1.0),
            "K_t": rng.uniform(0.01, 0.1), "R_a": rng.uniform(0.5, 5.0),
            "V_s": rng.uniform(6.0, 24.0)}


def _rim_speeds(B: np.ndarray, v_world: np.ndarray, psi: float, psidot: float,
                L: float) -> np.ndarray:
    c, s = np.cos(psi), np.sin(psi)
    v_body = np.array([[c, s], [-s, c]]) @ v_world  # the world velocity seen from the body
    return B[0] * v_body[0] + B[1] * v_body[1] + L * psidot


BAND = 1 / 128
"""The rim speed [m/s] over which a gearbox turns from braking to driving (derive's
``GEAR_BAND``, the one number taken from the model)."""


def _gear(sign_f: np.ndarray, s: np.ndarray, eta: float) -> np.ndarray:
    """The motor's torque over the lossless one: ``1/eta`` while the motor drives the wheel
    along its motion, ``eta`` while the wheel drives the gearbox (the force against the
    motion: the loss is taken from the wheel's power), 1 at standstill and linear in the
    speed over the band between."""
    c = np.clip(s / BAND, -1.0, 1.0) * sign_f  # > 0 driving, < 0 braking
    return 1.0 + (1.0 / eta - 1.0) * np.maximum(c, 0.0) - (1.0 - eta) * np.maximum(-c, 0.0)


def test_the_motor_chain_is_the_textbook_one_at_any_heading(tree):
    del tree
    B = _balance()
    command, force = artifacts.function("motor_command"), artifacts.function("motor_force")
    order = artifacts.elements("motor_command", "p")
    assert tuple(order) == tuple(artifacts.elements("motor_force", "p"))
    rng = np.random.default_rng(3300)
    clipped = in_band = 0
    for _ in range(300):
        p = _chain(rng)
        v, psi, psidot = rng.uniform(-1.5, 1.5, 2), rng.uniform(-np.pi, np.pi), rng.uniform(-3, 3)
        if rng.random() < 0.3:  # slow: the wheels in the band where the regime turns
            v, psidot = v * BAND, psidot * BAND
        f = rng.uniform(-8, 8, B.shape[1])
        s = _rim_speeds(B, v, psi, psidot, p["L"])
        in_band += int(np.sum(np.abs(s) < BAND))
        current = f * p["r_w"] * _gear(np.sign(f), s, p["eta"]) / p["N_g"] / p["K_t"]
        volts = p["R_a"] * current + p["K_t"] * p["N_g"] * s / p["r_w"]
        want = np.clip(volts / p["V_s"], -1.0, 1.0)
        pv = [p[n] for n in order]
        duty, saturated = (np.asarray(a).ravel() for a in command(f, v, psi, psidot, pv))
        np.testing.assert_allclose(duty, want, rtol=0, atol=1e-12)
        assert saturated[0] == float(np.any(np.abs(volts / p["V_s"]) > 1.0))
        clipped += int(saturated[0])
        back = np.asarray(force(duty, v, psi, psidot, pv)).ravel()  # the chain inverted
        amps = (duty * p["V_s"] - p["K_t"] * p["N_g"] * s / p["r_w"]) / p["R_a"]
        lossless = amps * p["K_t"] * p["N_g"] / p["r_w"]  # = g f, and g > 0
        np.testing.assert_allclose(back, lossless / _gear(np.sign(lossless), s, p["eta"]),
                                   rtol=0, atol=1e-9)
        if not saturated[0]:
            np.testing.assert_allclose(back, f, rtol=0, atol=1e-9)
    assert 30 < clipped < 270  # both sides of the supply's limit were exercised
    assert 50 < in_band < 500  # and wheels within the band, as well as driving and braking
