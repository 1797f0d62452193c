"""The generated C library: strict compilation, equality with CasADi, fault injection."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from derive.codegen.c_library import STRICT_CFLAGS
from tests.derive.codegen.c_api import Params, State, control_step
from tests.values import c_fields, paper_port

HERE = Path(__file__).resolve().parent

STRICT = list(STRICT_CFLAGS)
RNG = np.random.default_rng(46)
P_PLANAR = paper_port("planar_dynamics")

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


def _compile(root, out, extra, sources=("omip_model.c", "omip_controller.c")):
    cdir = root / "generated" / "c"
    cmd = ["gcc", *STRICT, *extra, "-I", str(cdir), *(str(cdir / s) for s in sources),
           "-lm", "-o", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    assert res.stderr == "", res.stderr  # no warnings at all
    return out


@pytest.fixture(scope="module")
def lib(root, tmp_path_factory):
    so = _compile(root, tmp_path_factory.mktemp("c") / "libomip.so",
                  ["-O2", "-shared", "-fPIC"])
    return ctypes.CDLL(str(so))


@pytest.mark.parametrize("flags", [[], ["-DOMIP_SINGLE"], ["-DOMIP_LIBM_TRIG"]],
                         ids=["double", "single", "double-libm-trig"])
def test_compiles_strict(root, tmp_path, flags):
    extra = ["-O2", "-c", *flags]
    for src in ("omip_model.c", "omip_controller.c"):
        _compile(root, tmp_path / f"{src}.o", extra, sources=(src,))


def _ptr(a):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def test_planar_dynamics_equal_casadi(lib, root):
    fun = ca.Function.load(str(root / "generated" / "casadi" / "planar_dynamics.casadi"))
    n = 100_000
    q = np.column_stack([RNG.uniform(-2, 2, n), RNG.uniform(-1.4, 1.4, n)])
    dq = RNG.uniform(-3, 3, (n, 2))
    F = RNG.uniform(-20, 20, n)
    want = np.array(fun.map(n)(q.T, dq.T, F[None, :], P_PLANAR[:, None])).T
    got = np.empty((n, 2))
    f = lib.omip_planar_dynamics
    f.restype = None
    f.argtypes = [ctypes.POINTER(ctypes.c_double)] * 2 + [ctypes.c_double] + [
        ctypes.POINTER(ctypes.c_double)] * 2
    p = np.ascontiguousarray(P_PLANAR)
    out = np.empty(2)
    for i in range(n):
        qi, dqi = np.ascontiguousarray(q[i]), np.ascontiguousarray(dq[i])
        f(_ptr(qi), _ptr(dqi), F[i], _ptr(p), _ptr(out))
        got[i] = out
    # error model: rounding relative to the largest term (F/M, g, l alphadot^2 ...)
    scale = 1.0 + np.abs(F)[:, None] / 0.5 + 20.0 + 3.0 * dq[:, 1:2] ** 2
    assert np.all(np.abs(got - want) <= 1e-13 * scale)


def test_omip_dynamics_equal_casadi(lib, root):
    fun = ca.Function.load(str(root / "generated" / "casadi" / "omip_dynamics.casadi"))
    f = lib.omip_dynamics
    f.restype = None
    f.argtypes = [ctypes.POINTER(ctypes.c_double)] * 5
    p = paper_port("omip_dynamics", I=0.003, c=0.01, k=0.05)
    out = np.empty(4)
    for _ in range(5000):
        q = np.r_[RNG.uniform(-2, 2, 2), RNG.uniform(-1.4, 1.4, 2)]
        dq = RNG.uniform(-3, 3, 4)
        F = RNG.uniform(-20, 20, 2)
        f(_ptr(q), _ptr(dq), _ptr(F), _ptr(p), _ptr(out))
        want = np.array(fun(q, dq, F, p)).ravel()
        assert np.allclose(out, want, rtol=1e-9, atol=1e-9)


ROOT = Path(__file__).resolve().parents[3] / "generated"
PARAMS = Params(**c_fields())
HALF_PI = np.pi / 2
BAD = [HALF_PI, -HALF_PI, np.nextafter(HALF_PI, 4), np.nextafter(HALF_PI, 0),
       -np.nextafter(HALF_PI, 4), float(np.float32(HALF_PI)), np.nan, np.inf, -np.inf, 1e300]


def _step(lib, state, dt=0.01, params=PARAMS):
    status, cmd = control_step(lib, params, state, dt)
    return status, [cmd.F_x, cmd.F_y, cmd.N_z, *cmd.F_w, cmd.lhat_x, cmd.lhat_y]


@pytest.mark.parametrize("field", ["alpha", "alphadot", "beta", "betadot", "lhat_x", "lhat_y",
                                   "psi", "psidot"])
@pytest.mark.parametrize("value", BAD, ids=repr)
def test_fault_injection_gives_fault_and_finite_command(lib, field, value):
    state = State(0.1, 0.0, -0.1, 0.0, 0.3, 0.3)
    setattr(state, field, value)
    status, values = _step(lib, state)
    assert np.all(np.isfinite(values)), (status, values)
    if field in {"alpha", "beta"} or not np.isfinite(value) or (
            field.endswith("dot") and abs(value) > 1e100):
        assert status != 0
    if field.startswith("lhat"):
        assert 0.05 <= values[-2] <= 2.0
        assert 0.05 <= values[-1] <= 2.0


@pytest.mark.parametrize("psi", [0.0, np.pi / 2, -2.5])
def test_the_control_step_holds_the_heading_in_the_body_frame(lib, psi):
    """The world-frame force turned by -psi, plus the heading law's moment, allocated."""
    state = State(0.1, 0.2, -0.05, 0.0, 0.3, 0.3, psi, 0.4)
    status, values = _step(lib, state)
    assert status == 0
    p = c_fields()
    F = np.array(values[:2])
    body = np.asarray(ca.Function.load(str(ROOT / "casadi" / "world_to_body.casadi"))(
        F, psi)).ravel()
    nz = float(ca.Function.load(str(ROOT / "casadi" / "yaw_control.casadi"))(
        [psi, 0.4], 0.0, [p["I_z"], p["yaw_wn"], p["yaw_zeta"]]))
    fw = np.asarray(ca.Function.load(str(ROOT / "casadi" / "wheel_forces.casadi"))(
        [*body, nz], p["L"])).ravel()
    assert values[2] == pytest.approx(nz, rel=1e-12)
    np.testing.assert_allclose(values[3:-2], fw, rtol=1e-12, atol=1e-12)
    if psi:  # the world-frame force itself does not depend on the heading
        _, at_zero = _step(lib, State(0.1, 0.2, -0.05, 0.0, 0.3, 0.3, 0.0, 0.4))
        assert values[:2] == at_zero[:2]


def test_saturation_and_projection(lib):
    tight = Params(**c_fields(force_max=5.0))
    status, values = _step(lib, State(1.0, 5.0, 0.5, 0.0, 0.3, 0.3), params=tight)
    assert status == 4  # OMIP_FAULT_SATURATED
    assert max(abs(v) for v in values[3:-2]) == pytest.approx(5.0)
    _, free = _step(lib, State(1.0, 5.0, 0.5, 0.0, 0.3, 0.3))
    assert values[0] / values[1] == pytest.approx(free[0] / free[1])  # direction kept
    # a huge dt drives lhat to a bound, never outside
    status, values = _step(lib, State(0.5, 1.0, 0.0, 0.0, 0.3, 0.3), dt=1e6)
    assert values[-2] in (0.05, 2.0)


def test_bad_parameters_fault(lib):
    bad = Params(**{**c_fields(), "angle_limit": HALF_PI})  # limit > 1.5
    status, values = _step(lib, State(0.1, 0.0, 0.0, 0.0, 0.3, 0.3), params=bad)
    assert status == 8
    assert values[:-2] == [0.0] * (len(values) - 2)


def test_controller_under_sanitizers(root, tmp_path):
    driver = HERE / "c" / "fault_driver.c"
    exe = tmp_path / "fault_driver"
    cdir = root / "generated" / "c"
    cmd = ["gcc", *STRICT, "-O1", "-g",
           "-fsanitize=address,undefined,float-divide-by-zero", "-fno-sanitize-recover=all",
           "-I", str(cdir), str(cdir / "omip_model.c"), str(cdir / "omip_controller.c"),
           str(driver), "-lm", "-o", str(exe)]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "runtime error" not in run.stderr


# name -> (input vector sizes, output size, C call style)
GOLDEN = {
    "planar_dynamics": ([2, 2, 1, 4], 2),
    "omip_dynamics": ([4, 4, 2, 7], 4),
    "backstepping": ([3, 3, 6], 4),
    "wheel_forces": ([3, 1], 3),
    "platform_force": ([3, 1], 3),
    "world_to_body": ([2, 1], 2),
    "yaw_control": ([2, 1, 3], 1),
    "motor_command": ([3, 2, 1, 1, 7], 4),
    "sensor_angle": ([1, 1, 1], 1),
}


@pytest.mark.parametrize("name", list(GOLDEN))
def test_golden_vectors(lib, root, name):
    """The compiled C reproduces the 30-digit SymPy reference tables (for target boards)."""
    sizes, n_out = GOLDEN[name]
    table = np.loadtxt(root / "generated" / "c" / "golden" / f"{name}.csv", delimiter=",",
                       skiprows=2, ndmin=2)
    f = getattr(lib, name if name.startswith("omip_") else f"omip_{name}")
    dbl, arr = ctypes.c_double, ctypes.POINTER(ctypes.c_double)
    if name == "sensor_angle":
        f.restype, f.argtypes = dbl, [dbl] * 3
    elif name == "yaw_control":
        f.restype, f.argtypes = dbl, [arr, dbl, arr]
    else:
        f.restype = None
        f.argtypes = [dbl if size == 1 and name in {"planar_dynamics", "platform_force",
                                                    "wheel_forces", "world_to_body",
                                                    "motor_command"}
                      else arr for size in sizes] + [arr] * (2 if name == "motor_command"
                                                             else 1)
    for row in table:
        args, pos = [], 0
        for size, kind in zip(sizes, f.argtypes, strict=False):
            chunk = np.ascontiguousarray(row[pos:pos + size])
            args.append(float(chunk[0]) if kind is dbl else chunk)
            pos += size
        want = row[pos:]
        if name in {"sensor_angle", "yaw_control"}:
            got = np.array([f(*[_ptr(a) if isinstance(a, np.ndarray) else a for a in args])])
        elif name == "motor_command":  # duty[3] and the saturation flag
            duty, flag = np.empty(n_out - 1), np.empty(1)
            f(*[_ptr(a) if isinstance(a, np.ndarray) else a for a in args], _ptr(duty),
              _ptr(flag))
            got = np.r_[duty, flag]
        else:
            out = np.empty(n_out)
            f(*[_ptr(a) if isinstance(a, np.ndarray) else a for a in args], _ptr(out))
            got = out
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(want).max()))


def test_single_precision_build_matches_within_float_error(root, tmp_path):
    """-DOMIP_SINGLE: float rounding (~6e-8) relative to the largest term."""
    so = _compile(root, tmp_path / "libomipf.so", ["-O2", "-shared", "-fPIC", "-DOMIP_SINGLE"])
    lib = ctypes.CDLL(str(so))
    fl, fptr = ctypes.c_float, ctypes.POINTER(ctypes.c_float)
    f = lib.omip_planar_dynamics
    f.restype = None
    f.argtypes = [fptr, fptr, fl, fptr, fptr]
    fun = ca.Function.load(str(root / "generated" / "casadi" / "planar_dynamics.casadi"))
    p = P_PLANAR.astype(np.float32)
    out = np.empty(2, np.float32)
    for _ in range(2000):
        q = np.array([RNG.uniform(-2, 2), RNG.uniform(-1.4, 1.4)], np.float32)
        dq = RNG.uniform(-3, 3, 2).astype(np.float32)
        F = np.float32(RNG.uniform(-20, 20))
        f(q.ctypes.data_as(fptr), dq.ctypes.data_as(fptr), F, p.ctypes.data_as(fptr),
          out.ctypes.data_as(fptr))
        want = np.array(fun(q.astype(float), dq.astype(float), float(F), P_PLANAR)).ravel()
        scale = 1.0 + abs(F) / 0.5 + 20.0 + 3.0 * float(dq[1]) ** 2
        assert np.all(np.abs(out - want) <= 2e-6 * scale), (out, want)


@settings(max_examples=300, deadline=None)
@given(alpha=st.floats(-1.2, 1.2), alphadot=st.floats(-5, 5), lhat=st.floats(0.05, 2.0),
       r0=st.floats(-0.5, 0.5), r1=st.floats(-1, 1), r2=st.floats(-1, 1))
def test_backstepping_c_equals_casadi_hypothesis(lib, root, alpha, alphadot, lhat, r0, r1, r2):
    fun = ca.Function.load(str(root / "generated" / "casadi" / "backstepping.casadi"))
    f = lib.omip_backstepping
    f.restype = None
    f.argtypes = [ctypes.POINTER(ctypes.c_double)] * 4
    s, r = np.array([alpha, alphadot, lhat]), np.array([r0, r1, r2])
    p = paper_port("backstepping")
    out = np.empty(4)
    f(_ptr(s), _ptr(r), _ptr(p), _ptr(out))
    want = np.array([float(v) for v in fun(s, r, p)])
    scale = 1.0 + np.abs(want) + 100.0 * (1 + alphadot**2)  # largest terms: K^2 x_e, a'^2
    assert np.all(np.abs(out - want) <= 1e-13 * scale)


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs g++")
def test_a_cpp_firmware_links_every_public_header(root, tmp_path):
    """Every public header declares C linkage: a C++ translation unit links the C objects."""
    cdir = root / "generated" / "c"
    main = tmp_path / "firmware.cpp"
    main.write_text('#include "omip.h"\n#include "omip_model.h"\n#include "omip_fixed.h"\n'
                    "int main() {\n    omip_params p = OMIP_ROBOT_DEFAULTS;\n"
                    "    omip_controller m;\n    omip_q_state s = {};\n"
                    "    omip_q_reference r = {};\n"
                    "    omip_q_command c;\n    int32_t v[2] = {0, 0}, d[OMIP_Q_N_WHEELS];\n"
                    "    return (omip_init(&p, &m) | omip_q_period(&s, &r, v, 0, &c, d)) < 0;\n"
                    "}\n")
    objects = []
    for src in ("omip_model.c", "omip_controller.c", "omip_fixed.c"):
        obj = tmp_path / src.replace(".c", ".o")
        subprocess.run(["gcc", *STRICT, "-I", str(cdir), "-c", str(cdir / src), "-o",
                        str(obj)], check=True)
        objects.append(str(obj))
    res = subprocess.run(["g++", "-std=c++17", "-Wall", "-Wextra", "-Werror", "-I", str(cdir),
                          str(main), *objects, "-lm", "-o", str(tmp_path / "fw")],
                         capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
