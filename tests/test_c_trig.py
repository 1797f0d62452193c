"""The generated C's own sin and cos (``derive/trig_kernel.py``) against 50-digit mpmath.

The double build evaluates sin and cos of |x| <= pi/2 by one polynomial; elsewhere it calls
libm. Bound: 3 ulp of the correctly rounded value (observed: about 2.3), including next to
cos's zero at pi/2 and for subnormal arguments.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import mpmath
import numpy as np
import pytest

from derive import trig_kernel

STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror"]
ULP_BOUND = 3.0
HI = trig_kernel.half_pi_split()[0]

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")

SHIM = """\
#include "omip.h"
double k_sin(double x) { return omip_sin(x); }
double k_cos(double x) { return omip_cos(x); }
double libm_sin(double x) { return sin(x); }
double libm_cos(double x) { return cos(x); }
"""


@pytest.fixture(scope="module")
def trig(root, tmp_path_factory):
    d = tmp_path_factory.mktemp("trig")
    (d / "shim.c").write_text(SHIM)
    so = d / "libtrig.so"
    res = subprocess.run(["gcc", *STRICT, "-O2", "-shared", "-fPIC", "-I",
                          str(root / "generated" / "c"), str(d / "shim.c"), "-lm", "-o",
                          str(so)], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    assert res.stderr == "", res.stderr
    lib = ctypes.CDLL(str(so))
    for name in ("k_sin", "k_cos", "libm_sin", "libm_cos"):
        f = getattr(lib, name)
        f.restype, f.argtypes = ctypes.c_double, [ctypes.c_double]
    return lib


def _points() -> np.ndarray:
    rng = np.random.default_rng(7)
    below = HI - np.geomspace(1e-16, 0.5, 300)
    tiny = np.geomspace(5e-324, 1e-3, 300)
    return np.concatenate([rng.uniform(-HI, HI, 6000), tiny, -tiny, below, -below,
                           [0.0, -0.0, HI, -HI, np.pi / 4, np.nextafter(np.pi / 4, 0)]])


def _ulps(got: float, want: mpmath.mpf) -> float:
    ref = float(want)
    ulp = np.spacing(abs(ref)) if ref != 0 else 5e-324
    return float(abs(mpmath.mpf(got) - want)) / ulp


@pytest.mark.parametrize(("name", "exact"), [("sin", mpmath.sin), ("cos", mpmath.cos)])
def test_kernel_within_3_ulp_on_the_domain(trig, name, exact):
    f = getattr(trig, f"k_{name}")
    with mpmath.workdps(50):
        worst = max(_ulps(f(float(x)), exact(mpmath.mpf(float(x)))) for x in _points())
    assert worst <= ULP_BOUND, worst


@pytest.mark.parametrize("x", [np.nextafter(HI, 4), -np.nextafter(HI, 4), 2.0, -3.5, 100.0,
                               1e300, np.inf, -np.inf, np.nan])
def test_outside_the_domain_it_is_libm(trig, x):
    for name in ("sin", "cos"):
        got = getattr(trig, f"k_{name}")(x)
        want = getattr(trig, f"libm_{name}")(x)
        assert (np.isnan(got) and np.isnan(want)) or got == want


def test_odd_and_even_exactly(trig):
    x = np.random.default_rng(8).uniform(0, HI, 2000)
    assert all(trig.k_sin(-v) == -trig.k_sin(v) for v in x)
    assert all(trig.k_cos(-v) == trig.k_cos(v) for v in x)


def test_fit_and_split_are_below_an_ulp():
    coef, err = trig_kernel.coefficients()
    assert len(coef) == trig_kernel.DEGREE + 1
    assert err < 1e-17  # the fit's own error in sin; one ulp near 1 is 1.1e-16
    hi, lo = trig_kernel.half_pi_split()
    with mpmath.workdps(50):
        assert abs(mpmath.mpf(hi) + mpmath.mpf(lo) - mpmath.pi / 2) < 1e-32
    assert 0 < lo < np.spacing(hi)
