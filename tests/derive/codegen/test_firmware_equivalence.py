"""``omip.model.firmware.control_step`` (Python) gives the numbers of ``omip_control_step`` (C).

The documented way to compute on the host what the firmware must output; held equal here on
random inputs that reach every branch (projection, saturation, envelope, non-finite).
"""

from __future__ import annotations

import ctypes
import subprocess
from dataclasses import replace

import numpy as np
import pytest

from omip.core.params import Params as PyParams
from omip.model import firmware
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


def _c_step(lib, force_max, state, ref, dt, law="adaptive"):
    params = Params(**c_fields(force_max=force_max), law=firmware.LAWS.index(law))
    cst = State(*(getattr(state, n) for n, _ in State._fields_))
    cref = Reference((ctypes.c_double * 3)(*ref.alpha_r), (ctypes.c_double * 3)(*ref.beta_r),
                     ref.psi_r)
    cmd = type(control_step(lib, params, cst)[1])()
    f = lib.omip_control_step
    f.restype = ctypes.c_int
    status = f(ctypes.byref(params), ctypes.byref(cst), ctypes.byref(cref), ctypes.c_double(dt),
               ctypes.byref(cmd))
    return status, [cmd.F_x, cmd.F_y, cmd.N_z, *cmd.F_w, cmd.lhat_x, cmd.lhat_y, cmd.ref_x,
                    cmd.refdot_x, cmd.ref_y, cmd.refdot_y]


def test_python_control_step_equals_the_c_one(lib):
    rng = np.random.default_rng(16)
    seen = 0
    for _ in range(3000):
        state, ref, dt, fmax = _draw(rng)
        status, c_values = _c_step(lib, fmax, state, ref, dt)
        py = firmware.control_step(PyParams.paper(force_max=fmax), state, ref, dt)
        assert py.status == status
        got = [py.F_x, py.F_y, py.N_z, *py.F_w, py.lhat_x, py.lhat_y, *py.filter]
        np.testing.assert_allclose(got, c_values, rtol=1e-12, atol=1e-12)
        seen |= status
    assert seen & firmware.FAULTS["saturated"]
    assert seen & firmware.FAULTS["projected"]
    assert seen & firmware.FAULTS["envelope"]


@pytest.mark.parametrize("law", ["lqr", "outer"])
def test_python_lqr_and_outer_loop_equal_the_c_ones(lib, law):
    """omip_init's other controllers against omip.model.firmware.control_step, off heading zero,
    away from the origin, saturated or not; the fields a law does not read are NaN."""
    rng = np.random.default_rng(31 + len(law))
    seen = 0
    for _ in range(1500):
        state, ref, dt, fmax = _draw(rng)
        size = float(rng.choice([0.1, 1.0, 5.0]))
        moving = dict(zip(("x", "y", "xdot", "ydot"), rng.uniform(-size, size, 4), strict=True))
        filt = dict(zip(("ref_x", "refdot_x", "ref_y", "refdot_y"),
                        rng.uniform(-0.1, 0.1, 4) if law == "outer" else [np.nan] * 4,
                        strict=True))
        state = replace(state, **moving, **filt)
        status, c_values = _c_step(lib, fmax, state, ref, dt, law)
        py = firmware.control_step(PyParams.paper(force_max=fmax), state, ref, dt, law=law)
        assert py.status == status
        got = [py.F_x, py.F_y, py.N_z, *py.F_w, py.lhat_x, py.lhat_y, *py.filter]
        np.testing.assert_allclose(got, c_values, rtol=1e-12, atol=1e-12)
        assert np.all(np.isfinite(c_values))
        seen |= status
    assert seen & firmware.FAULTS["saturated"]
    assert seen & firmware.FAULTS["envelope"]
    assert not seen & firmware.FAULTS["projected"]  # only the adaptive law reads l^


def test_the_adaptive_law_reads_neither_the_platform_nor_the_filter(lib):
    state = firmware.StepState(0.1, 0.2, -0.1, 0.0, 0.3, 0.3)
    clean = _c_step(lib, 50.0, state, firmware.StepReference(), 0.01)
    nan = replace(state, **dict.fromkeys(("x", "y", "xdot", "ydot", "ref_x", "refdot_x",
                                          "ref_y", "refdot_y"), np.nan))
    assert _c_step(lib, 50.0, nan, firmware.StepReference(), 0.01) == clean
    # and the LQR refuses a NaN position
    status, values = _c_step(lib, 50.0, nan, firmware.StepReference(), 0.01, "lqr")
    assert status == firmware.FAULTS["nonfinite"]
    assert values[:3] == [0.0] * 3


def test_a_non_finite_input_faults_the_same(lib):
    state = firmware.StepState(0.1, np.nan, 0.0, 0.0, 0.3, 0.3)
    status, c_values = _c_step(lib, 50.0, state, firmware.StepReference(), 0.01)
    py = firmware.control_step(PyParams.paper(), state)
    assert status == py.status == firmware.FAULTS["nonfinite"]
    assert c_values[:-6] == [0.0] * (len(c_values) - 6) == [py.F_x, py.F_y, py.N_z, *py.F_w]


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
