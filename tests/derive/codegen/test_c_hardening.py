"""The C guard under any compiler flags: fuzzed inputs, -ffast-math, parameter ranges."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from derive.codegen import spec as SP
from derive.codegen.c_library import STRICT_CFLAGS
from derive.model import scenario as SC
from tests.derive.codegen.c_api import Params, State, control_step
from tests.tiers import only
from tests.values import c_fields, range_edges

HERE = Path(__file__).resolve().parent

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")

BUILDS = {
    "double-O2": ["-O2"], "single-O2": ["-O2", "-DOMIP_SINGLE"],
    "double-O3-fast-math": ["-O3", "-ffast-math"],
    "single-O3-fast-math": ["-O3", "-ffast-math", "-DOMIP_SINGLE"],
    "double-Ofast": ["-Ofast"], "single-Ofast": ["-Ofast", "-DOMIP_SINGLE"],
    "double-finite-math-only": ["-O2", "-ffinite-math-only"],
    "single-finite-math-only": ["-O2", "-ffinite-math-only", "-DOMIP_SINGLE"],
}
SANITIZE = ["-O1", "-g", "-fsanitize=address,undefined,float-divide-by-zero",
            "-fno-sanitize-recover=all"]


def fuzz_ranges_header() -> str:
    """``OMIP_FUZZ_RANGES(X)``: the generator's table of parameter ranges, for the driver."""
    rows = []
    for field, key, _ in SP.PARAMS_FIELDS:
        r = SC.RANGES[key]
        lo = f"p->{r.low}" if r.low.isidentifier() else repr(float(r.low))
        rows.append(f"X({field}, {lo}, {int(r.low_closed)}, {float(r.high)!r}, "
                    f"{int(r.high_closed)})")
    return "#define OMIP_FUZZ_RANGES(X) " + " ".join(rows) + "\n"


def _build(root, tmp_path, flags, name):
    cdir = root / "generated" / "c"
    (tmp_path / "fuzz_ranges.h").write_text(fuzz_ranges_header())
    exe = tmp_path / name
    cmd = ["gcc", *STRICT_CFLAGS, *flags, "-I", str(cdir), "-I", str(tmp_path),
           str(cdir / "omip_model.c"), str(cdir / "omip_controller.c"),
           str(HERE / "c" / "fuzz_step.c"), "-lm", "-o", str(exe)]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    assert res.stderr == "", res.stderr  # no warnings, whatever the flags
    return exe


def _fuzz(exe, calls, seed):
    run = subprocess.run([str(exe), str(calls), str(seed)], capture_output=True, text=True,
                         check=False, timeout=600)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    assert run.stdout.strip().splitlines()[-1].startswith(f"fuzz: {calls} calls, 0 violations")
    return run.stdout


# the fast tier: the build that once found a bound a float could not hold
@pytest.mark.parametrize("build", only(BUILDS, ["single-O2"]))
def test_fuzz_a_million_calls(root, tmp_path, build):
    """1e6 random and absurd inputs: finite commands, |F_i| <= force_max, fault bits."""
    out = _fuzz(_build(root, tmp_path, BUILDS[build], build), 1_000_000, 7)
    faulted = int(out.split()[-2])
    assert 100_000 < faulted < 900_000  # both kinds of input are exercised


@pytest.mark.slow
@pytest.mark.parametrize("precision", [[], ["-DOMIP_SINGLE"]], ids=["double", "single"])
def test_fuzz_under_sanitizers(root, tmp_path, precision):
    _fuzz(_build(root, tmp_path, [*SANITIZE, *precision], "fuzz_asan"), 200_000, 11)


NOMINAL = c_fields()


@pytest.fixture(scope="module")
def lib(root, tmp_path_factory):
    cdir = root / "generated" / "c"
    so = tmp_path_factory.mktemp("c") / "libomip.so"
    subprocess.run(["gcc", *STRICT_CFLAGS, "-O2", "-shared", "-fPIC", "-I", str(cdir),
                    str(cdir / "omip_model.c"), str(cdir / "omip_controller.c"), "-lm",
                    "-o", str(so)], check=True)
    return ctypes.CDLL(str(so))


def _step(lib, state, **params):
    return control_step(lib, Params(**{**NOMINAL, **params}), state)


@pytest.mark.parametrize(("field", "value"), [("g", 1e308), ("M", 1e38), ("K1", 1e308),
                                              ("l_max", 0.04), ("angle_limit", 1.5000001),
                                              ("force_max", 1e5), ("lambda", -1.0)])
def test_parameter_outside_its_range_faults(lib, field, value):
    status, cmd = _step(lib, State(0.1, 0.0, 0.0, 0.0, 0.3, 0.3), **{field: value})
    assert status == 8  # OMIP_FAULT_PARAMS
    assert [cmd.F_x, cmd.F_y, *cmd.F_w] == [0.0] * (2 + len(cmd.F_w))


def test_saturated_forces_never_exceed_force_max_by_an_ulp(lib):
    """A subnormal scale factor (force_max 1e-300 against forces of ~1e2) rounds badly."""
    rng = np.random.default_rng(3)
    for _ in range(2000):
        state = State(*rng.uniform(-1.1, 1.1, 4), 0.3, 0.3)
        for fmax in (1e-300, 3e-310, 0.7, 49.999):
            status, cmd = _step(lib, state, force_max=fmax)
            assert status & 4 or fmax > 1e-200  # OMIP_FAULT_SATURATED
            assert max(abs(f) for f in cmd.F_w) <= fmax


def test_an_estimate_outside_the_projection_interval_sets_a_bit(lib):
    status, cmd = _step(lib, State(0.1, 0.0, 0.0, 0.0, 5.0, 0.3))
    assert status == 32  # OMIP_FAULT_PROJECTED
    assert cmd.lhat_x <= 2.0
    assert _step(lib, State(0.1, 0.0, 0.0, 0.0, 2.0, 0.05))[0] == 0  # the bounds are inside


def test_header_documents_the_ranges_of_the_one_table(root):
    header = (root / "generated" / "c" / "omip.h").read_text()
    for field, key, _ in SP.PARAMS_FIELDS:
        assert f"in {SC.RANGES[key].text()} */" in header.split(f"omip_real {field};")[1][:80]


SMALLEST = 5e-324
"""The smallest positive double: in the range of every field open at 0."""


@pytest.mark.parametrize("field", [f for f, key, _ in SP.PARAMS_FIELDS
                                   if SC.RANGES[key].low == "0" and not SC.RANGES[key].low_closed])
def test_a_parameter_at_the_smallest_double_initializes_or_is_refused(lib, field):
    """In range, yet its step constants may overflow (a subnormal V_s: 1/V_s is infinite):
    omip_init then refuses (OMIP_FAULT_PARAMS, zero command), instead of every period
    faulting on a non-finite result."""
    status, cmd = _step(lib, State(0.1, 0.0, 0.0, 0.0, 0.3, 0.3), **{field: SMALLEST})
    assert not status & 1, status  # never OMIP_FAULT_NONFINITE from a parameter in range
    forces = [cmd.F_x, cmd.F_y, *cmd.F_w]
    if status & 8:
        assert forces == [0.0] * len(forces)
    else:
        assert all(np.isfinite(forces))


def _c_edges():
    """``(field, value, admitted)`` at both ends of every ``omip_params`` range, one ulp
    either side, from the one range table (a new field is probed without a new test); one
    ulp above zero is the smallest-double test's (it may overflow a constant)."""
    out = []
    for field, key, _ in SP.PARAMS_FIELDS:
        r = SC.RANGES[key]
        low = NOMINAL[r.low] if r.low.isidentifier() else float(r.low)
        out += [(field, v, ok) for v, ok in range_edges(low, float(r.high), r.low_closed,
                                                        r.high_closed, inside_low=low != 0)]
    return out


C_EDGES = _c_edges()


@pytest.mark.parametrize(("field", "value", "admitted"), C_EDGES,
                         ids=[f"{f}-{v!r}" for f, v, _ in C_EDGES])
def test_omip_init_admits_each_last_value_and_refuses_the_next(lib, field, value, admitted):
    others = {"l_max": 10.0} if field == "l_min" else {}  # l_min's top end needs room above
    status, _ = _step(lib, State(0.01, 0.0, 0.0, 0.0, 0.3, 0.3), **{**others, field: value})
    assert bool(status & 8) != admitted, (field, value, status)  # OMIP_FAULT_PARAMS
