"""The fixed-point kernels at every input format, not only the paper's robot's: the sine and
cosine, the reciprocal and the rounded product, each built alone by the generator's
:class:`Builder`, compiled with the generated runtime and run here on edge and random inputs.

Each output must be within its derived error bound of the exact value and inside its
declared interval. A robot with other envelopes puts the kernels at other binary points (the
paper's has a few); an argument reduction or a shift that is right only at some points is
seen here.
"""

from __future__ import annotations

import ctypes
import math
import subprocess
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp

from derive.codegen.c_library import STRICT_CFLAGS
from derive.codegen.fixed_point import approximations as A
from derive.codegen.fixed_point.arithmetic import Builder, frac_for
from derive.codegen.fixed_point.emission import _runtime


def _library(src: str, tmp_path, name: str) -> ctypes.CDLL:
    """``src`` compiled by gcc under the strict flags, loaded."""
    c, so = tmp_path / f"{name}.c", tmp_path / f"{name}.so"
    c.write_text(src)
    subprocess.run(["gcc", *STRICT_CFLAGS, "-Wno-unused-function", "-O1", "-fPIC", "-shared",
                    str(c), "-o", str(so)], check=True)
    return ctypes.CDLL(str(so))


def _compile(bld: Builder, outs, tmp_path, name: str, pairs: bool = False):
    """``void k(const int32_t *xs, int32_t *out, int n)``: the kernel on ``n`` inputs ``x``
    (or, with ``pairs``, ``n`` pairs ``(x, y)``)."""
    body = "\n        ".join(bld.lines)
    stores = " ".join(f"out[{len(outs)} * i + {j}] = {q.c};" for j, q in enumerate(outs))
    read = ("const int32_t x = xs[2 * i], y = xs[2 * i + 1];" if pairs
            else "const int32_t x = xs[i];")
    src = (f"#include <stdint.h>\n{_runtime(fast=True)}\n"
           "void k(const int32_t *xs, int32_t *out, int n);\n"
           "void k(const int32_t *xs, int32_t *out, int n)\n{\n    int i;\n"
           f"    for (i = 0; i < n; ++i) {{\n        {read}\n"
           f"        {body}\n        {stores}\n    }}\n}}\n")
    lib = _library(src, tmp_path, name)

    def run(raw: np.ndarray) -> np.ndarray:
        xs = np.ascontiguousarray(raw, dtype=np.int32)
        out = np.zeros(len(xs) * len(outs), dtype=np.int32)
        lib.k(xs.ctypes.data_as(ctypes.c_void_p), out.ctypes.data_as(ctypes.c_void_p),
              ctypes.c_int(len(xs)))
        return out.reshape(len(xs), len(outs)).astype(float)

    return run


def _inputs(f: int, lo: float, hi: float, seed: int) -> np.ndarray:
    """The raw integers of ``[lo, hi]`` at ``2^-f``: both ends, one unit inside them, zero's
    neighbours if inside, and random ones."""
    a, b = math.ceil(lo * 2**f), math.floor(hi * 2**f)
    edge = [a, a + 1, b - 1, b, *(v for v in (-1, 0, 1) if a <= v <= b)]
    rng = np.random.default_rng(seed)
    return np.r_[edge, rng.integers(a, b, 4000, endpoint=True)].astype(np.int64)


def _within(got: np.ndarray, want: np.ndarray, q, what: str) -> None:
    err = np.abs(got - want)
    assert err.max() <= q.e, f"{what}: error {err.max():.3g} over its bound {q.e:.3g}"
    assert np.all(got >= q.lo - q.e), f"{what}: below its interval"
    assert np.all(got <= q.hi + q.e), f"{what}: above its interval"


# the argument's magnitude [rad], how many bits below the finest point it sits and the error
# it carries in: the reduction by 2 pi differs for |x| < 3 pi/4 (comparisons), by the
# product's point (above or at 2^-16, where the AVR's byte moves come first), by odd and even
# formats, and by the reduced argument's point (2^-31, or 2^-30 when x carries an error
# near the largest the fits take: |r| < 1)
TRIG_CASES = [(0.5, 0, 0.0), (2.0, 0, 0.0), (2.0, 3, 0.0), (10.0, 0, 0.0), (10.0, 1, 0.0),
              (100.0, 2, 0.0), (1000.0, 1, 0.0), (9000.0, 0, 0.0), (16000.0, 0, 0.0),
              (30000.0, 0, 0.0), (2.0, 0, 0.214), (2.0, 1, 0.214)]


@pytest.mark.parametrize(("mag", "coarser", "carried"), TRIG_CASES)
def test_sine_and_cosine_hold_their_bound_at_every_format(tmp_path, mag, coarser, carried):
    """``carried``: the error ``x`` is declared to carry in, which the bound must include and
    the reduction's format must leave room for (the comparison is with the sine of the
    integer given)."""
    bld = Builder()
    f = frac_for(mag + carried) - coarser
    x = bld.var("x", f, -mag, mag, carried, "x")
    s, c = A.sincos(bld, x, "t")
    run = _compile(bld, (s, c), tmp_path, "trig")
    raw = _inputs(f, -mag, mag, seed=int(mag) + coarser)
    out = run(raw)
    xv = [Fraction(int(v), 2**f) for v in raw]
    _within(out[:, 0] / 2.0**s.f, np.array([math.sin(v) for v in xv]), s, f"sin at Q{f}")
    _within(out[:, 1] / 2.0**c.f, np.array([math.cos(v) for v in xv]), c, f"cos at Q{f}")


def test_the_trig_cases_reach_every_branch_of_the_reduction():
    points = set()
    for mag, coarser, carried in TRIG_CASES:
        f = frac_for(mag + carried) - coarser
        n_max = math.floor((mag + carried) * 2 / math.pi + 0.5 + 1e-6)
        points.add(("compare" if n_max <= 1 else "multiply >16" if f - 1 > 16
                    else "multiply <=16", f % 2,
                    frac_for(math.pi / 4 * 1.001 + carried)))
    assert {p[0] for p in points} == {"compare", "multiply >16", "multiply <=16"}
    assert {p[1] for p in points} == {0, 1}
    assert {p[2] for p in points if p[1]} == {30, 31}  # odd formats at both reduced points


@pytest.mark.parametrize(("lo", "hi", "coarser"), [(0.5, 0.6, 0), (0.05, 2.0, 0), (1.0, 40.0, 2),
                                                   (0.3, 500.0, 0), (0.001, 0.01, 1),
                                                   (7.0, 7.5, 3)])
def test_the_reciprocal_holds_its_bound_at_every_format(tmp_path, lo, hi, coarser):
    bld = Builder()
    f = frac_for(hi) - coarser
    d = bld.var("x", f, lo, hi, 0.0, "d")
    y = A.reciprocal(bld, d, "r")
    run = _compile(bld, (y,), tmp_path, "recip")
    raw = _inputs(f, lo, hi, seed=int(1000 * lo) + coarser)
    want = np.array([float(1 / Fraction(int(v), 2**f)) for v in raw])
    _within(run(raw)[:, 0] / 2.0**y.f, want, y, f"1/d on [{lo}, {hi}] at Q{f}")


@pytest.mark.parametrize(("mag", "k", "f_out"), [(3.0, 0.7, None), (3.0, 0.7, 20),
                                                 (50.0, 1.3, 12), (0.2, 5.0, 25)])
def test_the_rounded_product_is_within_half_a_unit(tmp_path, mag, k, f_out):
    """The products rounded to nearest (what l^ integrates) at their own point and shifted
    to a coarser one."""
    bld = Builder(rounding=True)
    f = frac_for(mag)
    x = bld.var("x", f, -mag, mag, 0.0, "x")
    kq = bld.var(f"INT32_C({round(k * 2**28)})", 28, k, k, 0.0, "k")
    p = bld.product(x, kq, -abs(k) * mag, abs(k) * mag, 0.0, "x k", f_out)
    run = _compile(bld, (p,), tmp_path, "prod")
    raw = _inputs(f, -mag, mag, seed=f)
    want = np.array([float(Fraction(int(v), 2**f) * Fraction(round(k * 2**28), 2**28))
                     for v in raw])
    got = run(raw)[:, 0] / 2.0**p.f
    _within(got, want, p, f"rounded product at Q{p.f}")
    if f_out is not None and f_out < f + 28 - 32:
        assert np.abs(got - want).max() <= 0.5 * 2.0**-f_out + 0.5 * 2.0**-(f + 28 - 32)


F_S, W_S = sp.symbols("F w")
DUTIES = {  # a motor's duty in the gearbox's form, and forms the one product must not take
    "gearbox": (5 * F_S / 304 + F_S * sp.Abs(W_S) / 2432 + 9 * sp.Abs(F_S) * W_S / 2432
                - 19 * W_S / 18),
    "no braking": F_S / 40 + F_S * sp.Abs(W_S) / 512 + W_S / 3,
    "braking only": 3 * sp.Abs(F_S) * W_S / 1000 + F_S / 70,
    "another speed": F_S / 50 + sp.Abs(F_S) * W_S ** 2 / 300 - W_S / 7,
    "not linear in F": F_S / 60 + F_S * sp.Abs(F_S) / 9000 + W_S / 5,
}


@pytest.mark.parametrize("form", DUTIES)
def test_a_wheels_duty_holds_its_bound_where_the_signs_flip(tmp_path, form):
    """The duty's force terms as one product ``F T`` (:func:`period._wheel_duty`): the
    computed force and speed each carry an error, so near zero their signs may be the wrong
    ones (``T``'s constant chosen by them). The exact ``(F, w)`` at the integers given and at
    the corners of their carried errors must each be within the output's bound, the sign flips
    included (edge and small integers among them); a form not linear in ``F`` (``F |F|``) must
    go term by term."""
    from derive.codegen.fixed_point.period import _wheel_duty  # noqa: PLC0415

    e_f, e_w = 3e-3, 2e-6
    bld = Builder()
    fq = bld.var("x", 24, -100.0, 100.0, e_f, "F")
    wq = bld.var("y", 30, -1.0, 1.0, e_w, "w")
    out = _wheel_duty(bld, DUTIES[form], F_S, {F_S: fq, W_S: wq}, {}, "duty")
    run = _compile(bld, (out,), tmp_path, "duty", pairs=True)
    rng = np.random.default_rng(7)
    near = [(f, w) for f in (-2, -1, 0, 1, 2, 100, -100) for w in (-3, 0, 3, 1 << 29)]
    pairs = np.r_[near, np.c_[rng.integers(-100 << 24, 100 << 24, 3000),
                              rng.integers(-1 << 30, 1 << 30, 3000)],
                  np.c_[rng.integers(-(1 << 16), 1 << 16, 1000),
                        rng.integers(-(1 << 12), 1 << 12, 1000)]].astype(np.int64)
    got = run(pairs)[:, 0] / 2.0**out.f
    fn = sp.lambdify((F_S, W_S), DUTIES[form], "numpy")
    for df, dw in ((0.0, 0.0), (e_f, e_w), (-e_f, -e_w), (e_f, -e_w), (-e_f, e_w)):
        want = fn(pairs[:, 0] / 2.0**24 + df, pairs[:, 1] / 2.0**30 + dw)
        err = np.abs(got - want)
        assert err.max() <= out.e, f"{form}: error {err.max():.3g} over its bound {out.e:.3g}"
