"""The firmware controller's parameter constants (``derive/codegen/controller_c.py``) and the
``omip_init`` / ``omip_step`` / ``omip_duty`` API that uses them."""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import numpy as np
import pytest
import sympy as sp

from derive.codegen import controller_c
from derive.codegen.c_library import STRICT_CFLAGS
from derive.model.robot import paper
from derive.verify.consistency import all_zero
from tests.derive.codegen.c_api import Command, Motion, Params, Reference, State, control_step
from tests.values import c_fields

NONFINITE, ENVELOPE, SATURATED, FAULT_PARAMS, FAULT_NULL = 1, 2, 4, 8, 16


def test_the_hoisted_expressions_are_the_derived_ones():
    """Every constant's definition substituted back gives the derived expression exactly."""
    res = all_zero("hoisting", list(controller_c.check(paper())), "hoisted - derived")
    assert res.ok, res.detail


def test_a_wrong_constant_is_caught():
    table, parts = controller_c.blocks(paper())
    k0, d0 = table.definitions[1]
    wrong = [e.xreplace({k0: 2 * k0}) for _, e in parts["plane"].definitions]
    diffs = [table.back(a) - b for a, b in zip(wrong, parts["plane"].original, strict=False)]
    assert not all_zero("hoisting", diffs, "hoisted - derived").ok
    assert d0.free_symbols  # a real constant of the parameters


def test_constants_are_made_of_parameters_only():
    table, _ = controller_c.blocks(paper())
    assert len(table.definitions) > 5
    for _, d in table.definitions:
        assert d.free_symbols <= set(controller_c.FIELDS)
        assert not d.is_Symbol
        assert not d.is_Rational
        assert not (-d).is_Symbol


def test_the_step_divides_by_no_parameter_and_takes_no_root(root):
    """What the parameters alone decide is computed once, in omip_init."""
    text = (root / "generated" / "c" / "omip_controller.c").read_text()
    step = text[text.index("static void plane_law("):]
    init = text[text.index("int omip_init("):text.index("static void plane_law(")]
    assert "/p->" not in step.replace(" ", "")
    assert "OMIP_SQRT" not in step
    assert "OMIP_SQRT" in init
    assert "ctl->k[" in init


def test_hoisting_groups_the_parameter_factors():
    a, b, x = sp.symbols("a b x", real=True)
    table = controller_c.Constants([a, b])
    e = table.hoist(a * b * x + (a + b) * sp.sin(x) - a * x)
    assert len(table.definitions) == 2  # a*b and a + b; -a stays a sign
    res = all_zero("toy", [table.back(e) - (a * b * x + (a + b) * sp.sin(x) - a * x)], "back")
    assert res.ok, res.detail


@pytest.fixture(scope="module")
def lib(root, tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    cdir = root / "generated" / "c"
    so = tmp_path_factory.mktemp("ctl") / "libomip.so"
    res = subprocess.run(["gcc", *STRICT_CFLAGS, "-O2", "-shared", "-fPIC", "-I", str(cdir),
                          str(cdir / "omip_model.c"), str(cdir / "omip_controller.c"), "-lm",
                          "-o", str(so)], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    return ctypes.CDLL(str(so))


def _n_k(root) -> int:
    head = (root / "generated" / "c" / "omip.h").read_text()
    return int(head.split("omip_real k[")[1].split("]")[0])


@pytest.fixture(scope="module")
def controller_type(root):
    class Ctl(ctypes.Structure):
        """``omip_controller``: the parameters, the constants, the ready word."""

        _fields_ = [("p", Params), ("k", ctypes.c_double * _n_k(root)),
                    ("ready", ctypes.c_ulong)]
    return Ctl


def _step(lib, ctl, state, dt=0.01):
    cmd = Command()
    lib.omip_step.restype = ctypes.c_int
    status = lib.omip_step(ctypes.byref(ctl), ctypes.byref(state), ctypes.byref(Reference()),
                           ctypes.c_double(dt), ctypes.byref(cmd))
    return status, cmd


def _values(cmd: Command) -> list[float]:
    return [cmd.F_x, cmd.F_y, cmd.N_z, *cmd.F_w, cmd.lhat_x, cmd.lhat_y]


def test_init_then_step_is_control_step_bit_for_bit(lib, controller_type):
    params = Params(**c_fields())
    ctl = controller_type()
    assert lib.omip_init(ctypes.byref(params), ctypes.byref(ctl)) == 0
    rng = np.random.default_rng(3)
    for _ in range(200):
        v = rng.uniform(-1, 1, 8)
        state = State(v[0], 3 * v[1], v[2], 3 * v[3], 0.5 + 0.4 * v[4], 0.5 + 0.4 * v[5],
                      10 * v[6], v[7])
        got, want = _step(lib, ctl, state), control_step(lib, params, state)
        assert got[0] == want[0]
        assert _values(got[1]) == _values(want[1])


def test_a_controller_not_initialised_refuses(lib, controller_type):
    state = State(0.1, 0, -0.1, 0, 0.5, 0.5, 0, 0)
    status, cmd = _step(lib, controller_type(), state)  # zeroed: never through omip_init
    assert status == FAULT_PARAMS
    assert _values(cmd)[:-2] == [0.0] * (len(_values(cmd)) - 2)


def test_init_refuses_a_parameter_out_of_range_and_the_step_then_refuses(lib, controller_type):
    ctl = controller_type()
    good = Params(**c_fields())
    assert lib.omip_init(ctypes.byref(good), ctypes.byref(ctl)) == 0
    bad = Params(**{**c_fields(), "K1": -1.0})
    assert lib.omip_init(ctypes.byref(bad), ctypes.byref(ctl)) == FAULT_PARAMS
    assert _step(lib, ctl, State(0.1, 0, 0, 0, 0.5, 0.5, 0, 0))[0] == FAULT_PARAMS
    duty = (ctypes.c_double * len(Command().F_w))()
    forces = (ctypes.c_double * len(duty))(1.0, 2.0, 3.0)
    assert lib.omip_duty(ctypes.byref(ctl), ctypes.byref(Motion()), forces, duty) \
        == FAULT_PARAMS
    assert list(duty) == [0.0] * len(duty)
    assert lib.omip_init(None, ctypes.byref(ctl)) == FAULT_NULL
    assert lib.omip_init(ctypes.byref(good), None) == FAULT_NULL


def test_duty_equals_motor_duty(lib, controller_type):
    params = Params(**c_fields())
    ctl = controller_type()
    assert lib.omip_init(ctypes.byref(params), ctypes.byref(ctl)) == 0
    n = len(Command().F_w)
    rng = np.random.default_rng(4)
    for _ in range(100):
        v = rng.uniform(-1, 1, 4 + n)
        motion = Motion(v[0], v[1], 7 * v[2], 3 * v[3])
        forces = (ctypes.c_double * n)(*(8 * v[4:]))
        a, b = (ctypes.c_double * n)(), (ctypes.c_double * n)()
        sa = lib.omip_duty(ctypes.byref(ctl), ctypes.byref(motion), forces, a)
        sb = lib.omip_motor_duty(ctypes.byref(params), ctypes.byref(motion), forces, b)
        assert sa == sb
        assert list(a) == list(b)


def test_period_is_step_then_duty_bit_for_bit(lib, controller_type):
    """omip_period shares the heading's sine and cosine; the numbers are those of omip_step
    and omip_duty called apart, through the faults too."""
    params = Params(**c_fields())
    ctl = controller_type()
    assert lib.omip_init(ctypes.byref(params), ctypes.byref(ctl)) == 0
    n = len(Command().F_w)
    rng = np.random.default_rng(5)
    seen = set()
    for trial in range(400):
        v = rng.uniform(-1, 1, 10)
        state = State(1.6 * v[0], 3 * v[1], 1.6 * v[2], 3 * v[3], 0.5 + 0.6 * v[4],
                      0.5 + 0.4 * v[5], 10 * v[6], v[7])
        if trial % 50 == 7:
            state.psi = float("nan")
        velocity = (ctypes.c_double * 2)(2 * v[8], 2 * v[9])
        if trial % 50 == 9:
            velocity[1] = float("inf")
        cmd, duty = Command(), (ctypes.c_double * n)()
        status = lib.omip_period(ctypes.byref(ctl), ctypes.byref(state),
                                 ctypes.byref(Reference()), velocity, ctypes.c_double(0.01),
                                 ctypes.byref(cmd), duty)
        s_step, c_step = _step(lib, ctl, state)
        apart = (ctypes.c_double * n)()
        motion = Motion(velocity[0], velocity[1], state.psi, state.psidot)
        s_duty = lib.omip_duty(ctypes.byref(ctl), ctypes.byref(motion), c_step.F_w, apart)
        if s_step & (ENVELOPE | NONFINITE) or s_duty & NONFINITE:  # the fail-safe
            assert list(duty) == [0.0] * n
            assert _values(cmd)[:3 + n] == [0.0] * (3 + n)  # a zero command
            assert status & (ENVELOPE | NONFINITE)
            assert not status & SATURATED
        else:
            assert _values(cmd) == _values(c_step)
            assert list(duty) == list(apart)
            assert status == s_step | s_duty
        seen.add(status)
    assert len(seen) >= 4  # OK, projected, saturated, envelope, non-finite: several branches
    assert {ENVELOPE, NONFINITE} <= seen
