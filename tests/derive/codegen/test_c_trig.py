"""The generated C's own sin and cos (``derive/codegen/trig_kernel.py``) against 50-digit mpmath.

Both precisions reduce |x| <= 8192 to |r| <= pi/4 and evaluate two polynomials there; beyond
they call libm. Bound: 3 ulp of the correctly rounded value in the build's precision, on the
tilt envelope, around the multiples of pi/2 (next to the zeros of sin and cos), across the
reduced range and for subnormal arguments.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import mpmath
import numpy as np
import pytest

from derive.codegen import trig_kernel
from derive.codegen.c_library import STRICT_CFLAGS

STRICT = list(STRICT_CFLAGS)
ULP_BOUND = 3.0
PRECISIONS = {"double": (np.float64, ctypes.c_double, []),
              "single": (np.float32, ctypes.c_float, ["-DOMIP_SINGLE"])}

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")

SHIM = """\
#include "omip_internal.h"
omip_real k_sin(omip_real x) { return omip_sin(x); }
omip_real k_cos(omip_real x) { return omip_cos(x); }
void k_sincos(omip_real x, omip_real *s, omip_real *c) { OMIP_SINCOS(x, s, c); }
#ifdef OMIP_SINGLE
float libm_sin(float x) { return sinf(x); }
float libm_cos(float x) { return cosf(x); }
#else
double libm_sin(double x) { return sin(x); }
double libm_cos(double x) { return cos(x); }
#endif
"""


@pytest.fixture(scope="module", params=list(PRECISIONS))
def trig(request, root, tmp_path_factory):
    """(shim library, numpy type, hi) for one precision."""
    precision = request.param
    dtype, ctype, flags = PRECISIONS[precision]
    d = tmp_path_factory.mktemp(f"trig-{precision}")
    (d / "shim.c").write_text(SHIM)
    so = d / "libtrig.so"
    res = subprocess.run(["gcc", *STRICT, *flags, "-O2", "-shared", "-fPIC", "-I",
                          str(root / "generated" / "c"), str(d / "shim.c"), "-lm", "-o",
                          str(so)], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    assert res.stderr == "", res.stderr
    lib = ctypes.CDLL(str(so))
    for name in ("k_sin", "k_cos", "libm_sin", "libm_cos"):
        f = getattr(lib, name)
        f.restype, f.argtypes = ctype, [ctype]
    lib.k_sincos.restype = None
    lib.k_sincos.argtypes = [ctype, ctypes.POINTER(ctype), ctypes.POINTER(ctype)]
    return lib, dtype, trig_kernel.REDUCE_MAX


def _points(dtype, hi) -> np.ndarray:
    rng = np.random.default_rng(7)
    tiny = np.geomspace(float(np.finfo(dtype).smallest_subnormal), 1e-3, 300)
    step = np.geomspace(1e-4, 0.3, 12)
    near = np.arange(-60, 61)[:, None] * (np.pi / 2) + np.concatenate([step, -step])[None, :]
    q = np.pi / 4
    x = np.concatenate([rng.uniform(-1.5, 1.5, 3000), rng.uniform(-10, 10, 2000),
                        rng.uniform(-hi, hi, 1000), tiny, -tiny, near.ravel(),
                        [0.0, -0.0, hi, -hi, q, np.nextafter(q, 0), np.nextafter(q, 1),
                         np.pi / 2, -np.pi / 2, 1.5, -1.5]])
    return x.astype(dtype)


def _ulps(got: float, want: mpmath.mpf, dtype) -> float:
    ref = dtype(float(want))
    ulp = float(np.spacing(abs(ref))) if ref != 0 else float(np.finfo(dtype).smallest_subnormal)
    return float(abs(mpmath.mpf(float(got)) - want)) / ulp


@pytest.mark.parametrize(("name", "exact"), [("sin", mpmath.sin), ("cos", mpmath.cos)])
def test_kernel_within_3_ulp_on_the_domain(trig, name, exact):
    lib, dtype, hi = trig
    f = getattr(lib, f"k_{name}")
    with mpmath.workdps(50):
        worst = max(_ulps(f(float(x)), exact(mpmath.mpf(float(x))), dtype)
                    for x in _points(dtype, hi))
    assert worst <= ULP_BOUND, worst


@pytest.mark.parametrize("x", [8200.0, -1e4, 1e30, np.inf, -np.inf, np.nan])
def test_outside_the_domain_it_is_libm(trig, x):
    lib, dtype, hi = trig
    for v in (x, np.nextafter(dtype(hi), dtype(1e5)), -np.nextafter(dtype(hi), dtype(1e5))):
        for name in ("sin", "cos"):
            got = getattr(lib, f"k_{name}")(float(v))
            want = getattr(lib, f"libm_{name}")(float(v))
            assert (np.isnan(got) and np.isnan(want)) or got == want


def test_odd_and_even_exactly(trig):
    lib, dtype, _ = trig
    x = np.concatenate([np.random.default_rng(8).uniform(0, 10, 2000), [np.pi / 4, 3.0, 100.0]])
    x = x.astype(dtype)
    assert all(lib.k_sin(float(-v)) == -lib.k_sin(float(v)) for v in x)
    assert all(lib.k_cos(float(-v)) == lib.k_cos(float(v)) for v in x)


@pytest.mark.parametrize(("precision", "dtype"), [("double", np.float64), ("single", np.float32)])
def test_fit_and_split_are_below_an_ulp(precision, dtype):
    s, c, err = trig_kernel.coefficients(precision)
    _, ds, dc, bits = trig_kernel.PRECISIONS[precision]
    assert (len(s), len(c)) == (ds + 1, dc + 1)
    assert err < 0.1 * float(np.finfo(dtype).eps)  # the fits' own error in sin and cos
    assert all(float(dtype(v)) == v for v in (*s, *c))  # representable: the C literals are exact
    p1, p2, p3 = trig_kernel.half_pi_split(precision)
    with mpmath.workdps(50):
        rest = mpmath.pi / 2 - mpmath.mpf(p1) - mpmath.mpf(p2)
        assert abs(mpmath.mpf(p3) - rest) <= float(np.spacing(dtype(abs(p3)))) / 2
    # k P1 and k P2 are exact for every k of the reduced range
    k_max = int(trig_kernel.REDUCE_MAX * 2 / np.pi) + 1
    for part in (p1, p2):
        m, e = np.frexp(part)
        assert float(np.ldexp(np.round(np.ldexp(m, bits)), e - bits)) == part
        assert bits + k_max.bit_length() <= np.finfo(dtype).nmant + 1


def test_sincos_is_sin_and_cos(trig):
    """``OMIP_SINCOS`` (what the generated functions call) gives omip_sin and omip_cos bit for
    bit, in the domain and outside it."""
    lib, dtype, hi = trig
    ctype = PRECISIONS["single" if dtype is np.float32 else "double"][1]
    s, c = ctype(), ctype()
    x = np.concatenate([np.random.default_rng(9).uniform(-20, 20, 1000), _points(dtype, hi)[-11:],
                        [2.0, -7.0, 1e30]]).astype(dtype)
    for v in x:
        lib.k_sincos(float(v), ctypes.byref(s), ctypes.byref(c))
        assert (s.value, c.value) == (lib.k_sin(float(v)), lib.k_cos(float(v)))


def test_sin_cos_pairs_become_one_sincos_call():
    import sympy as sp  # noqa: PLC0415

    from derive.codegen.to_c import body  # noqa: PLC0415

    a, b = sp.symbols("a b", real=True)
    code = body([sp.sin(a) * sp.cos(a) + sp.sin(b), sp.cos(a) ** 2],
                {a: "x[0]", b: "x[1]"}, ["y[0]", "y[1]"])
    assert code.count("OMIP_SINCOS(x[0], &") == 1
    assert "OMIP_SIN(x[1])" in code
    assert "OMIP_SIN(x[0])" not in code
    assert "OMIP_COS(x[0])" not in code
