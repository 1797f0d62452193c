"""``omip.firmware.control_step`` (Python) gives the numbers of ``omip_control_step`` (C).

The documented way to compute on the host what the firmware must output; held equal here on
random inputs that reach every branch (projection, saturation, envelope, non-finite).
"""

from __future__ import annotations

import ctypes
import subprocess

import numpy as np
import pytest

from omip import firmware
from omip.params import Params as PyParams
from tests.derive.codegen.c_api import Motion, Params, Reference, State, control_step
from tests.values import c_fields


@pytest.fixture(scope="module")
def lib(root, tmp_path_factory):
    cdir = root / "generated" / "c"
    so = tmp_path_factory.mktemp("fw") / "libomip.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-shared", "-fPIC", "-I", str(cdir),
                    str(cdir / "omip_model.c"), str(cdir / "omip_controller.c"), "-lm", "-o",
                    str(so)], check=True)
    return ctypes.CDLL(str(so))


def _draw(rng):
    state = firmware.StepState(*rng.uniform(-1.3, 1.3, 4), *rng.uniform(0.0, 2.5, 2),
                               rng.uniform(-4, 4), rng.uniform(-3, 3))
    ref = firmware.StepReference(tuple(rng.uniform(-0.2, 0.2, 3)),
                                 tuple(rng.uniform(-0.2, 0.2, 3)), rng.uniform(-1, 1))
    force_max = float(rng.choice([2.0, 20.0, 50.0]))
    return state, ref, float(rng.choice([0.0, 0.01, 0.5])), force_max


def _c_step(lib, force_max, state, ref, dt):
    params = Params(**c_fields(force_max=force_max))
    cst = State(*(getattr(state, n) for n, _ in State._fields_))
    cref = Reference((ctypes.c_double * 3)(*ref.alpha_r), (ctypes.c_double * 3)(*ref.beta_r),
                     ref.psi_r)
    cmd = type(control_step(lib, params, cst)[1])()
    f = lib.omip_control_step
    f.restype = ctypes.c_int
    status = f(ctypes.byref(params), ctypes.byref(cst), ctypes.byref(cref), ctypes.c_double(dt),
               ctypes.byref(cmd))
    return status, [cmd.F_x, cmd.F_y, cmd.N_z, *cmd.F_w, cmd.lhat_x, cmd.lhat_y]


def test_python_control_step_equals_the_c_one(lib):
    rng = np.random.default_rng(16)
    seen = 0
    for _ in range(3000):
        state, ref, dt, fmax = _draw(rng)
        status, c_values = _c_step(lib, fmax, state, ref, dt)
        py = firmware.control_step(PyParams.paper(force_max=fmax), state, ref, dt)
        assert py.status == status
        got = [py.F_x, py.F_y, py.N_z, *py.F_w, py.lhat_x, py.lhat_y]
        np.testing.assert_allclose(got, c_values, rtol=1e-12, atol=1e-12)
        seen |= status
    assert seen & firmware.FAULTS["saturated"]
    assert seen & firmware.FAULTS["projected"]
    assert seen & firmware.FAULTS["envelope"]


def test_a_non_finite_input_faults_the_same(lib):
    state = firmware.StepState(0.1, np.nan, 0.0, 0.0, 0.3, 0.3)
    status, c_values = _c_step(lib, 50.0, state, firmware.StepReference(), 0.01)
    py = firmware.control_step(PyParams.paper(), state)
    assert status == py.status == firmware.FAULTS["nonfinite"]
    assert c_values[:-2] == [0.0] * (len(c_values) - 2) == [py.F_x, py.F_y, py.N_z, *py.F_w]


def test_python_motor_duty_equals_the_c_one(lib):
    rng = np.random.default_rng(17)
    params = Params(**c_fields())
    f = lib.omip_motor_duty
    f.restype = ctypes.c_int
    for _ in range(500):
        fw = rng.uniform(-30, 30, 3)
        motion = Motion(*rng.uniform(-1, 1, 2), rng.uniform(-4, 4), rng.uniform(-2, 2))
        duty = (ctypes.c_double * 3)()
        status = f(ctypes.byref(params), ctypes.byref(motion),
                   (ctypes.c_double * 3)(*fw), duty)
        py_status, py_duty = firmware.motor_duty(PyParams.paper(), (motion.xdot, motion.ydot),
                                                 motion.psi, motion.psidot, tuple(fw))
        assert status == py_status
        np.testing.assert_allclose(list(duty), py_duty, rtol=1e-12, atol=1e-12)
