"""The fixed-point period (``omip_fixed.c``) against the double-precision ``omip_period``:
every output within its derived bound on random inputs over the whole envelope, the guard,
the bounds small enough to matter, and the pieces of the derivation (the polynomial fits, the
one reciprocal, the product's error)."""

from __future__ import annotations

import ctypes
import functools
import json
import math
import re
import subprocess
import tomllib

import numpy as np
import pytest
import sympy as sp

from derive.codegen import fixed_point as FP
from derive.codegen.c_library import STRICT_CFLAGS
from derive.codegen.fixed_point import emission, translation
from derive.codegen.fixed_point.approximations import _taylor
from derive.codegen.spec import defaults
from derive.model.robot import load, paper
from derive.symbolic.exact_zero import is_zero
from tests.derive.codegen.c_api import Params, Reference, State
from tests.targets import fixed_harness
from tests.tiers import only

N_WHEELS = 3  # the paper's robot
OK, ENVELOPE, SATURATED, NULL, PROJECTED = 0, 2, 4, 16, 32


@functools.cache
def _nominal() -> dict:
    """The paper's robot's values (an LQR design: computed on first use, not at collection)."""
    return defaults(paper())


class QState(ctypes.Structure):
    _fields_ = [(n, ctypes.c_int32) for n in
                ("alpha", "alphadot", "beta", "betadot", "lhat_x", "lhat_y", "psi", "psidot")]


class QReference(ctypes.Structure):
    _fields_ = [("alpha_r", ctypes.c_int32 * 3), ("beta_r", ctypes.c_int32 * 3),
                ("psi_r", ctypes.c_int32)]


def _command(kind, n: int) -> type:
    """``omip_q_command`` (``kind`` int32) or ``omip_command`` (double) for ``n`` wheels."""
    fields = [("F_x", kind), ("F_y", kind), ("N_z", kind), ("F_w", kind * n), ("lhat_x", kind),
              ("lhat_y", kind)]
    if kind is ctypes.c_double:  # the outer loop's filter states
        fields += [(f, kind) for f in ("ref_x", "refdot_x", "ref_y", "refdot_y")]
    return type(f"Command{n}", (ctypes.Structure,), {"_fields_": fields})


def _lib(cdir, out):
    """The double library and the fixed-point period of the tree ``cdir`` in one shared
    object (strict flags, and -Wconversion for the fixed-point file)."""
    so = out / "libfixed.so"
    subprocess.run(["gcc", *STRICT_CFLAGS, "-Wconversion", "-Wshadow", "-O2", "-fPIC", "-c",
                    "-I", str(cdir), str(cdir / "omip_fixed.c"), "-o", str(out / "f.o")],
                   check=True)
    subprocess.run(["gcc", *STRICT_CFLAGS, "-O2", "-shared", "-fPIC", "-I", str(cdir),
                    str(cdir / "omip_model.c"), str(cdir / "omip_controller.c"),
                    str(out / "f.o"), "-lm", "-o", str(so)], check=True)
    return ctypes.CDLL(str(so))


class Runner:
    """Both controllers of one tree on the same inputs (the fixed point's integers, the
    double's the numbers those integers mean)."""

    def __init__(self, lib, meta, params: dict) -> None:
        self.lib, self.meta = lib, meta
        self.n = sum(1 for k in meta["outputs"] if k.startswith("F_w"))
        self.qcmd, self.cmd = _command(ctypes.c_int32, self.n), _command(ctypes.c_double,
                                                                          self.n)
        self.ctl = ctypes.create_string_buffer(4096)
        assert lib.omip_init(ctypes.byref(Params(**params)), self.ctl) == 0

    def quantize(self, values: dict) -> dict:
        return {k: round(v * 2.0 ** self.meta["inputs"][k]["frac"]) for k, v in values.items()}

    def fixed(self, q: dict):
        s = QState(*(q[k] for k, _ in QState._fields_))
        r = QReference((ctypes.c_int32 * 3)(*(q[f"alpha_r[{i}]"] for i in range(3))),
                       (ctypes.c_int32 * 3)(*(q[f"beta_r[{i}]"] for i in range(3))),
                       q["psi_r"])
        v = (ctypes.c_int32 * 2)(q["velocity[0]"], q["velocity[1]"])
        cmd, duty = self.qcmd(), (ctypes.c_int32 * self.n)()
        status = self.lib.omip_q_period(ctypes.byref(s), ctypes.byref(r), v,
                                        ctypes.c_int32(q["dt"]), ctypes.byref(cmd), duty)
        return status, self._outputs(cmd, duty, scaled=True)

    def exact(self, q: dict):
        x = {k: v / 2.0 ** self.meta["inputs"][k]["frac"] for k, v in q.items()}
        s = State(**{k: x[k] for k, _ in State._fields_ if k in x})
        r = Reference((ctypes.c_double * 3)(*(x[f"alpha_r[{i}]"] for i in range(3))),
                      (ctypes.c_double * 3)(*(x[f"beta_r[{i}]"] for i in range(3))), x["psi_r"])
        v = (ctypes.c_double * 2)(x["velocity[0]"], x["velocity[1]"])
        cmd, duty = self.cmd(), (ctypes.c_double * self.n)()
        self.lib.omip_period.restype = ctypes.c_int
        status = self.lib.omip_period(self.ctl, ctypes.byref(s), ctypes.byref(r), v,
                                      ctypes.c_double(x["dt"]), ctypes.byref(cmd), duty)
        return status, self._outputs(cmd, duty, scaled=False)

    def _outputs(self, cmd, duty, scaled: bool) -> dict:
        out = {"F_x": cmd.F_x, "F_y": cmd.F_y, "N_z": cmd.N_z, "lhat_x": cmd.lhat_x,
               "lhat_y": cmd.lhat_y}
        out.update({f"F_w[{i}]": cmd.F_w[i] for i in range(self.n)})
        out.update({f"duty[{i}]": duty[i] for i in range(self.n)})
        if scaled:
            out = {k: v / 2.0 ** self.meta["outputs"][k]["frac"] for k, v in out.items()}
        return out


TREES = ("paper", "four-wheel", "five-wheel")


def tree_of(request, root, name: str | None = None):
    """``(c directory, robot)`` of the tree ``name`` (default ``request.param``): ``paper``,
    ``four-wheel`` or ``five-wheel`` (the session's generated trees of ``robots/``)."""
    name = name or request.param
    if name == "paper":
        return root / "generated" / "c", paper()
    stem = name.replace("-", "_")
    return (request.getfixturevalue(f"{stem}s") / "c", load(root / "robots" / f"{stem}.toml"))


@pytest.fixture(scope="module", params=only(TREES, ["paper"]))
def tree(request, root, tmp_path_factory):
    """``(runner, meta, force_max)`` of the paper's tree, ``robots/four_wheel.toml``'s and
    ``robots/five_wheel.toml``'s (irregular wheels, its own motors and potentiometers)."""
    cdir, robot = tree_of(request, root)
    meta = json.loads((cdir / "omip_fixed.json").read_text())
    params = defaults(robot)
    lib = _lib(cdir, tmp_path_factory.mktemp(request.param))
    return Runner(lib, meta, params), meta, params["force_max"]


@pytest.fixture(scope="module")
def meta(root):
    return json.loads((root / "generated" / "c" / "omip_fixed.json").read_text())


@pytest.fixture(scope="module")
def lib(root, tmp_path_factory):
    return _lib(root / "generated" / "c", tmp_path_factory.mktemp("fixed"))


@pytest.fixture(scope="module")
def runner(lib, meta):
    return Runner(lib, meta, _nominal())


def _random_inputs(meta, rng, n: int) -> list[dict]:
    """Inputs over the whole envelope: uniform, with a third of the rows at smaller scales
    (the typical flight) and some at the very edges."""
    rows = []
    for k in range(n):
        scale = (1.0, 0.1, 0.01)[k % 3]
        x = {}
        for name, spec in meta["inputs"].items():
            lo, hi = spec["low"], spec["high"]
            if name == "dt":
                x[name] = rng.uniform(0, hi)
            elif name.startswith("lhat"):
                x[name] = rng.uniform(0.0, 2.5)
            elif k % 17 == 0:
                x[name] = rng.choice([lo, hi]) * (1 - 2.0 ** -20)
            else:
                x[name] = rng.uniform(lo, hi) * (scale if not name.endswith("r[0]") else 1)
        rows.append(x)
    return rows


@pytest.fixture(scope="module")
def compared(tree):
    """Per output: the largest error over 6000 random rows, and each status pair."""
    runner, meta, fmax = tree
    rng = np.random.default_rng(20261217)
    worst = dict.fromkeys(meta["outputs"], 0.0)
    statuses = []
    for x in _random_inputs(meta, rng, 6000):
        q = runner.quantize(x)
        (sf, fo), (sd, do) = runner.fixed(q), runner.exact(q)
        statuses.append((sf, sd, do))
        for k in worst:
            worst[k] = max(worst[k], abs(fo[k] - do[k]))
    return worst, statuses, meta, runner.n, fmax


def test_every_output_is_within_its_derived_bound_over_the_envelope(compared):
    worst, _, meta, _, _ = compared
    for name, spec in meta["outputs"].items():
        assert worst[name] <= spec["bound"], (name, worst[name], spec["bound"])


def test_the_comparison_sees_the_fixed_points_own_error(compared):
    """Not vacuous: the fixed point is not the double (errors above zero), and the bounds are
    not absurdly loose (within a factor 10^4 of what is seen)."""
    worst, _, meta, _, _ = compared
    for name, spec in meta["outputs"].items():
        assert worst[name] > 0, name
        assert spec["bound"] < 1e4 * worst[name], (name, worst[name], spec["bound"])


def test_the_status_is_the_doubles_but_at_a_threshold(compared):
    _, statuses, _, n, fmax = compared
    flips = 0
    for sf, sd, do in statuses:
        assert sf & ENVELOPE == sd & ENVELOPE
        if sf != sd:
            near = (any(abs(abs(do[f"F_w[{i}]"]) - fmax) < 1e-2 for i in range(n))
                    or any(abs(abs(do[f"duty[{i}]"]) - 1) < 1e-3 for i in range(n)))
            assert (sf ^ sd) & ~SATURATED == 0, (sf, sd)
            assert near, (sf, sd, do)
            flips += 1
    assert flips <= len(statuses) // 100
    assert sum(1 for sf, _, _ in statuses if sf & SATURATED) > 100  # both branches run


def test_the_bounds_are_finer_than_the_actuators(meta):
    """Over the whole envelope: the duty cycles within a 12-bit PWM's step, the wheel forces
    within 0.02 N (a 10-bit PWM's step is 0.05 N of wheel force here), l^ within a
    millimetre a step."""
    out = meta["outputs"]
    assert all(out[f"duty[{i}]"]["bound"] < 2.0**-12 for i in range(N_WHEELS))
    assert all(out[f"F_w[{i}]"]["bound"] < 2e-2 for i in range(N_WHEELS))
    assert out["lhat_x"]["bound"] < 1e-3


def test_an_input_outside_the_envelope_gives_a_zero_command(runner, meta):
    rng = np.random.default_rng(3)
    base = runner.quantize(_random_inputs(meta, rng, 1)[0])
    for name, spec in meta["inputs"].items():
        for beyond in (spec["low"], spec["high"]):
            q = dict(base)
            q[name] = round(beyond * 2.0 ** spec["frac"]) + (1 if beyond == spec["high"] else -1)
            if name.startswith("lhat"):
                continue  # l^ is projected, not refused: below
            status, out = runner.fixed(q)
            assert status == ENVELOPE, name  # as omip_period: the envelope's bit alone
            assert all(out[k] == 0 for k in out if not k.startswith("lhat")), name


def test_the_guard_is_exact_at_the_envelopes_edge(runner, meta):
    """One least-significant bit either side of every input's envelope: the last code inside
    runs, the first outside gives the envelope's status and a zero command (an off-by-one
    would admit a value the derived error bounds do not cover)."""
    base = runner.quantize(dict.fromkeys(meta["inputs"], 0.0))
    base.update({k: runner.quantize({**dict.fromkeys(meta["inputs"], 0.0), k: 0.3})[k]
                 for k in meta["inputs"] if k.startswith("lhat")})  # inside [l_min, l_max]
    for name, spec in meta["inputs"].items():
        if name.startswith("lhat"):
            continue  # l^ is projected, not refused
        scale = 2.0 ** spec["frac"]
        for edge, step in ((int(np.ceil(spec["low"] * scale)), -1),
                           (int(np.floor(spec["high"] * scale)), 1)):
            status, _ = runner.fixed({**base, name: edge})
            assert not status & ENVELOPE, (name, edge)
            status, out = runner.fixed({**base, name: edge + step})
            assert status == ENVELOPE, (name, edge + step)
            assert all(out[k] == 0 for k in out if not k.startswith("lhat")), name


def test_an_incoming_lhat_outside_its_bounds_is_projected(runner, meta):
    q = runner.quantize(_random_inputs(meta, np.random.default_rng(4), 1)[0])
    q["lhat_x"] = round(5.0 * 2.0 ** meta["inputs"]["lhat_x"]["frac"])
    status, out = runner.fixed(q)
    assert status & PROJECTED
    assert out["lhat_x"] <= 2.0


def test_null_pointers_are_refused(lib):
    assert lib.omip_q_period(None, None, None, 0, None, None) == NULL


def test_the_polynomial_fits_bound_their_error():
    """The proven bound of each fit covers its error on a grid ten times finer, and is tight
    (within a factor 2 of it)."""
    R = math.pi / 4 + 1e-6
    for func, odd, deg in ((np.sin, True, FP.SIN_DEGREE), (np.cos, False, FP.COS_DEGREE)):
        fit = FP.fit(odd, deg, R)
        grid = np.linspace(-R, R, 2_000_001)
        powers = [2 * i + (1 if odd else 0) for i in range(deg // 2 + 1)]
        err = np.abs(sum(c * grid**p for c, p in zip(fit.coefficients, powers, strict=True))
                     - func(grid)).max()
        assert err <= fit.bound < 2 * err + 1e-15


def test_the_fits_bits_do_not_depend_on_numpys_sine(monkeypatch):
    """The generated tree must be the same with any numpy: the fit calls no numpy sine,
    cosine or power (they differ in the last bits across versions and SIMD widths), and its
    Taylor reference is within 2 ulp of libm's."""
    R = math.pi / 4 + 1e-6
    want = [FP.fit(odd, deg, R) for odd, deg in ((True, FP.SIN_DEGREE), (False, FP.COS_DEGREE))]

    def refuse(*_args, **_kwargs):
        raise AssertionError("the fit called a numpy function it must not")

    for name in ("sin", "cos", "power"):
        monkeypatch.setattr(np, name, refuse)
    got = [FP.fit(odd, deg, R) for odd, deg in ((True, FP.SIN_DEGREE), (False, FP.COS_DEGREE))]
    monkeypatch.undo()
    assert got == want
    x = np.linspace(-R, R, 10_001)
    for odd, fn in ((True, math.sin), (False, math.cos)):
        ref = np.array([fn(v) for v in x])
        assert np.all(np.abs(_taylor(x, odd) - ref) <= 2 * np.abs(np.spacing(ref)))


def test_the_one_reciprocal_gives_the_law_back():
    """Both divisions of the plane law through one reciprocal: exact (checked by SymPy in
    the generator too), and nothing divides after it."""
    a, b, c = sp.symbols("a b c", positive=True)
    D, out = FP.one_reciprocal([c / a, 1 / b + c])
    assert a * b == D
    assert all(is_zero(e.subs(FP.Y_SYM, 1 / D) - want)
               for e, want in zip(out, [c / a, 1 / b + c], strict=True))
    assert all(not any(p.exp.is_negative for p in e.atoms(sp.Pow)) for e in out)


def _mul_reference(a: int, b: int, first: int = 3, centre: int = 2) -> int:
    """The documented formula: the byte products with ``i + j >= first``, the upper word,
    plus ``centre``, the sign corrections (``first = 4, centre = 510``: the fast one)."""
    ua, ub = a & 0xFFFFFFFF, b & 0xFFFFFFFF
    s = sum(((ua >> 8 * i) & 255) * ((ub >> 8 * j) & 255) << 8 * (i + j)
            for i in range(4) for j in range(4) if i + j >= first)
    hi = (s >> 32) + centre - (ub if a < 0 else 0) - (ua if b < 0 else 0)
    return ((hi + 2**31) & 0xFFFFFFFF) - 2**31


def _round_reference(a: int, b: int) -> int:
    return (a * b + 2**31) >> 32


def _pairs(n: int) -> list[tuple[int, int]]:
    rng = np.random.default_rng(5)
    edges = [2**31 - 1, -(2**31) + 1, 0, 1, -1, 2**16, -(2**16)]
    pairs = [(int(a), int(b)) for a, b in rng.integers(-(2**31) + 1, 2**31, size=(n, 2))]
    return pairs + [(a, b) for a in edges for b in edges]


@pytest.mark.parametrize(("first", "centre", "units", "mean"),
                         [(3, 2, FP.MUL_ULPS, (-0.8, -0.7)),
                          (4, FP.MUL_FAST_CENTRE, FP.MUL_FAST_ULPS, (-257.0, -255.0))])
def test_the_product_is_within_its_stated_units(first, centre, units, mean):
    """MUL_DOC's formula (what the C and the AVR assembly compute) is within
    (a b 2^-32 - MUL_ULPS, a b 2^-32 + MUL_ULPS], edge values included; the fast one within
    MUL_FAST_ULPS, centred on the worst case (so 256 above on average for random operands)."""
    seen = []
    for a, b in _pairs(20000):
        d = a * b / 2**32 - _mul_reference(a, b, first, centre)
        assert -units <= d < units, (a, b, d)
        seen.append(d)
    assert mean[0] < np.mean(seen) < mean[1]  # 0.76 above on average (MUL_DOC), 256
    if first == 4:
        assert max(np.abs(seen)) > units / 2  # the fast one's rounding is real, not a unit


def test_the_host_c_products_are_the_documented_formulas(root, tmp_path):
    """The generated C's products (the portable code, run on this host) are the formulas
    above, bit for bit, on edge and random operands: the Python model the bounds use."""
    cdir = root / "generated" / "c"
    pairs = _pairs(200)
    lines = fixed_harness.parse(fixed_harness.host(cdir, tmp_path, fixed_harness.rows(cdir, 0),
                                                   pairs))
    assert len(lines.products) == len(pairs)
    for a, b, *got in lines.products:
        sa, sb = (x - 2**32 if x >= 2**31 else x for x in (a, b))
        want = [_mul_reference(sa, sb), _round_reference(sa, sb),
                _mul_reference(sa, sb, 4, FP.MUL_FAST_CENTRE)]
        assert [w & 0xFFFFFFFF for w in want] == got, (sa, sb)


def _run_avr(asm: str, a: int, b: int) -> int:
    """The generated ATmega routine's instructions, interpreted (8-bit registers, C flag):
    what the chip computes from the text that the C file holds. Checks on the way that it
    writes only the registers it declares clobbered and leaves r1 (avr-gcc's zero) zero."""
    ops = re.findall(r'"([^"]*)\\n\\t"', asm)
    r = dict.fromkeys(range(32), 0)
    ua, ub = a & 0xFFFFFFFF, b & 0xFFFFFFFF
    byte = {f"%{'ABCD'[k]}{n}": (v >> 8 * k) & 0xFF for n, v in ((0, ua), (1, ub))
            for k in range(4)}

    def get(x: str) -> int:
        return byte[x] if x.startswith("%") else r[int(x[1:])]

    c, pc = 0, 0
    out = [0, 0, 0, 0]
    while pc < len(ops):
        name, _, rest = ops[pc].partition(" ")
        args = [x.strip() for x in rest.split(",")] if rest else []
        pc += 1
        if name.endswith(":"):
            continue
        if name == "mul":
            p = get(args[0]) * get(args[1])
            r[0], r[1] = p & 0xFF, p >> 8
        elif name in ("clr", "ldi", "mov"):
            r[int(args[0][1:])] = (0 if name == "clr" else int(args[1], 0) if name == "ldi"
                                   else get(args[1]))
        elif name in ("add", "adc", "sub", "sbc"):
            d, x = int(args[0][1:]), get(args[1])
            cin = c if name in ("adc", "sbc") else 0
            v = r[d] + x + cin if name in ("add", "adc") else r[d] - x - cin
            c, r[d] = int(v > 0xFF or v < 0), v & 0xFF
        elif name == "sbrs":
            if get(args[0]) >> int(args[1]) & 1:
                pc += 1
        elif name == "rjmp":
            pc = ops.index(args[0][:-1] + ":")
        elif name == "movw":
            k = 0 if args[0] == "%A0" else 2
            out[k], out[k + 1] = get(args[1]), r[int(args[1][1:]) + 1]
        else:
            raise AssertionError(f"instruction {name!r} not interpreted")
        if name in ("mul", "clr", "ldi", "mov", "add", "adc", "sub", "sbc"):
            assert name == "mul" or int(args[0][1:]) in (26, 27, 30, 31, 1), ops[pc - 1]
    assert r[1] == 0
    v = out[0] | out[1] << 8 | out[2] << 16 | out[3] << 24
    return v - 2**32 if v >= 2**31 else v


def _carry_heavy(n: int) -> list[tuple[int, int]]:
    """Operands whose bytes are mostly 0x00, 0x01, 0x7F, 0x80, 0xFE, 0xFF: every carry
    chain of the byte sums is taken."""
    rng = np.random.default_rng(9)
    special = [0x00, 0x01, 0x7F, 0x80, 0xFE, 0xFF]

    def word() -> int:
        v = sum((int(rng.choice(special)) if rng.random() < 0.8 else int(rng.integers(256)))
                << 8 * k for k in range(4))
        return v - 2**32 if v >= 2**31 else v
    return [(word(), word()) for _ in range(n)]


@pytest.mark.parametrize(("name", "first", "centre"),
                         [("omip_q_mul", 3, 2), ("omip_q_mul_fast", 4, FP.MUL_FAST_CENTRE),
                          ("omip_q_mul_round", 0, None)])
def test_the_avr_assembly_is_the_documented_formula(name, first, centre):
    """The ATmega routines' instructions (as generated), interpreted, give the formulas bit
    for bit, on random and carry-heavy operands (the on-target test runs few of these)."""
    asm = emission._avr_product(name, first, centre or 0)
    for a, b in _pairs(3000) + _carry_heavy(6000):
        want = _round_reference(a, b) if centre is None else _mul_reference(a, b, first, centre)
        assert _run_avr(asm, a, b) == want, (name, a, b)


def test_the_design_refuses_a_divisor_that_reaches_zero():
    bld = FP.Builder()
    with pytest.raises(ArithmeticError, match="reaches zero"):
        FP.reciprocal(bld, FP.Q("d", 30, -0.1, 1.0, 0.0), "d")


def test_the_generated_metadata_is_the_design(meta):
    d = FP.design(paper())
    assert {o.field: o.bound for o in d.outputs} == {k: v["bound"] for k, v in
                                                     meta["outputs"].items()}
    assert {k: v[0] for k, v in d.inputs.items()} == {k: v["frac"] for k, v in
                                                      meta["inputs"].items()}


def test_in_closed_loop_the_fixed_point_flies_the_papers_scenario_as_the_double(root, tmp_path):
    """20 s of the Table 2 start on the coupled plant, both controllers every 10 ms: the
    tilts within 2e-5 rad of each other throughout, the wheel forces within 1e-3 N, l^
    within 3 mm (the adaptation integrates the small differences of the transient), both
    settled, neither faulted."""
    cdir = root / "generated" / "c"
    exe = tmp_path / "fixed_loop"
    subprocess.run(["gcc", *STRICT_CFLAGS, "-O2", "-I", str(cdir),
                    str(root / "tests" / "derive" / "codegen" / "c" / "fixed_loop.c"),
                    str(cdir / "omip_model.c"), str(cdir / "omip_controller.c"),
                    str(cdir / "omip_fixed.c"), "-lm", "-o", str(exe)], check=True)
    words = subprocess.run([str(exe)], capture_output=True, text=True,
                           check=True).stdout.split()
    assert words[0] == "fixed_loop:"
    dalpha, dbeta, dlhat, dF, ad, bd, aq, bq, _, _ = (float(w) for w in words[1:11])
    status_d, status_q = int(words[11]), int(words[12])
    assert 0 < dalpha < 2e-5
    assert 0 < dbeta < 2e-5
    assert dF < 1e-3
    assert dlhat < 3e-3
    assert max(abs(ad), abs(bd)) < 1e-9
    assert max(abs(aq), abs(bq)) < 2e-5
    assert status_d & ~SATURATED == 0
    assert status_q & ~SATURATED == 0


def test_float_coefficients_regroup_and_end():
    """SymPy 1.14: ``Float(1.0) != 1``. A layout whose allocation has float coefficients
    (irregular angles) once looped in the regrouping until ``RecursionError``."""
    x, y, z = sp.symbols("x y z")
    assert translation._grouped(sp.Float(1.0) * x + sp.Float(1.0) * y) is None
    grouped = translation._grouped(sp.Float(0.25) * x - sp.Float(0.25) * y + z)
    assert grouped is not None
    assert sp.expand(sp.Add(*grouped) - (0.25 * x - 0.25 * y + z)) == 0
    assert translation._equals(sp.Float(-1.0), -1)
    assert not translation._equals(sp.Float(1.0000001), 1)


@pytest.mark.parametrize(("section", "key", "value"), [("platform", "M", 500)])
def test_a_robot_the_fixed_point_cannot_serve_fails_in_a_way_the_generator_catches(
        root, section, key, value):
    """Valid robot files whose fixed-point design fails (the reciprocal's Newton steps stop,
    a format beyond 32 bits): the generator leaves the artifact out with one line."""
    from derive.generate import FIXED_POINT_LIMITS  # noqa: PLC0415 - the generator's list
    from derive.model.robot import parse  # noqa: PLC0415

    data = tomllib.loads((root / "robots" / "viet2012.toml").read_text())
    data[section][key] = value
    with pytest.raises(FIXED_POINT_LIMITS) as err:
        FP.render(parse(data, "edge"))
    assert "\n" not in str(err.value)


def test_a_tree_without_the_fixed_point_builds_without_it():
    from derive.codegen.c_library import makefile  # noqa: PLC0415

    assert "omip_fixed.c" in makefile(True)
    assert "omip_fixed" not in makefile(False)
    assert makefile(True).replace(" omip_fixed.c", "").replace(" omip_fixed.h", "") == \
        makefile(False)


def test_float_and_fixed_point_fail_safe_alike(runner, meta):
    """Beyond the envelope, moving at 1 m/s: both periods stop the motors (duty 0), command
    zero and report the envelope's bit alone (omip_period once drove the motors at the
    platform's speed and reported SATURATED)."""
    q = runner.quantize({**dict.fromkeys(meta["inputs"], 0.0), "velocity[0]": 1.0,
                         "velocity[1]": -1.0, "lhat_x": 0.3, "lhat_y": 0.3, "dt": 0.01})
    q["alpha"] = round(1.3 * 2.0 ** meta["inputs"]["alpha"]["frac"])  # past angle_limit = 1.2
    for status, out in (runner.fixed(q), runner.exact(q)):
        assert status == ENVELOPE
        assert all(out[k] == 0 for k in out if not k.startswith("lhat")), out
