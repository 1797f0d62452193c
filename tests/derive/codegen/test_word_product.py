"""The word product (``OMIP_Q_WIDE_MUL``, a core's 32 x 32 -> 64 multiply) against the byte
sums it replaces: the same integer for every pair, ``omip_q_mul`` and ``omip_q_mul_fast``.

Three implementations: the generated runtime built with the word product, the same runtime
built with the byte sums (the portable C every target without a word multiply runs), and the
formula itself in Python's integers, written here from ``MUL_DOC`` (the upper word of the byte
products ``a_i b_j`` with ``i + j >= first``, plus the centre, less the sign corrections).
The Cortex-M4F's own word products are compared with the host's byte sums in
``test_on_target_fixed.py``.
"""

from __future__ import annotations

import ctypes
import subprocess

import numpy as np
import pytest

from derive.codegen.c_library import STRICT_CFLAGS
from derive.codegen.fixed_point.arithmetic import MUL_FAST_CENTRE
from derive.codegen.fixed_point.emission import _runtime

KERNELS = {"omip_q_mul": (3, 2), "omip_q_mul_fast": (4, MUL_FAST_CENTRE)}
"""``name -> (first byte column kept, centre)``."""


def _library(tmp_path, wide: int):
    """``products(a, b, out, n)``: each kernel of :data:`KERNELS` on ``n`` pairs."""
    calls = " ".join(f"out[{len(KERNELS)} * i + {k}] = {name}(a[i], b[i]);"
                     for k, name in enumerate(KERNELS))
    src = (f"#include <stdint.h>\n{_runtime(fast=True)}\n"
           "void products(const int32_t *a, const int32_t *b, int32_t *out, int n);\n"
           "void products(const int32_t *a, const int32_t *b, int32_t *out, int n)\n{\n"
           f"    int i;\n    for (i = 0; i < n; ++i) {{\n        {calls}\n    }}\n}}\n")
    c, so = tmp_path / f"wide{wide}.c", tmp_path / f"wide{wide}.so"
    c.write_text(src)
    subprocess.run(["gcc", *STRICT_CFLAGS, "-Wno-unused-function", "-O2", "-fPIC", "-shared",
                    f"-DOMIP_Q_WIDE_MUL={wide}", str(c), "-o", str(so)], check=True)
    lib = ctypes.CDLL(str(so))

    def run(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        a, b = (np.ascontiguousarray(v, dtype=np.int32) for v in (a, b))
        out = np.zeros((len(a), len(KERNELS)), dtype=np.int32)
        lib.products(a.ctypes.data_as(ctypes.c_void_p), b.ctypes.data_as(ctypes.c_void_p),
                     out.ctypes.data_as(ctypes.c_void_p), ctypes.c_int(len(a)))
        return out

    return run


def _formula(a: int, b: int, first: int, centre: int) -> int:
    """The byte sums' integer in Python's integers (two's complement, 32 bits)."""
    ua, ub = a & 0xFFFFFFFF, b & 0xFFFFFFFF
    kept = sum(((ua >> 8 * i) & 0xFF) * ((ub >> 8 * j) & 0xFF) << 8 * (i + j)
               for i in range(4) for j in range(4) if i + j >= first)
    hi = ((kept >> 32) + centre - (a < 0) * ub - (b < 0) * ua) & 0xFFFFFFFF
    return hi - (1 << 32) if hi >> 31 else hi


def _pairs(n_random: int, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Every pair of edge words (bytes at 0x00, 0x01, 0x7F, 0x80, 0xFF: every carry and
    borrow of the byte sums, both signs, the extremes) and random words."""
    edges = sorted({int(np.int32(np.uint32(v))) for v in (
        0, 1, 0xFF, 0x100, 0xFFFF, 0x10000, 0xFFFFFF, 0x1000000, 0x7FFFFFFF, 0x80000000,
        0x80000001, 0xFFFFFFFF, 0xFFFFFF00, 0xFF00FF00, 0x00FF00FF, 0x7F7F7F7F, 0x80808080,
        0x01010101, 0xFEFEFEFE, 0x7FFF8000, 0x8000FFFF, 0xFF000000, 0x00FFFFFF)})
    ea, eb = np.meshgrid(edges, edges)
    rng = np.random.default_rng(seed)
    ra = rng.integers(-(2**31), 2**31, n_random, dtype=np.int64)
    rb = rng.integers(-(2**31), 2**31, n_random, dtype=np.int64)
    return np.r_[ea.ravel(), ra], np.r_[eb.ravel(), rb]


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wide")
    return _library(tmp, 1), _library(tmp, 0)


def test_the_word_product_gives_the_byte_sums_integers(both):
    """Two million pairs and every pair of edge words: equal, kernel by kernel."""
    wide, byte = both
    a, b = _pairs(2_000_000)
    got, want = wide(a, b), byte(a, b)
    for k, name in enumerate(KERNELS):
        bad = np.flatnonzero(got[:, k] != want[:, k])
        assert bad.size == 0, (name, int(a[bad[0]]), int(b[bad[0]]))


def test_both_give_the_formulas_integer(both):
    """The formula written out in Python on the edge pairs and some random ones: the C is
    not merely self-consistent."""
    wide, byte = both
    a, b = _pairs(3000, seed=11)
    got, want = wide(a, b), byte(a, b)
    for k, (first, centre) in enumerate(KERNELS.values()):
        exact = [_formula(int(x), int(y), first, centre) for x, y in zip(a, b, strict=True)]
        assert got[:, k].tolist() == exact
        assert want[:, k].tolist() == exact


def test_the_dropped_bytes_change_the_integer(both):
    """The word product alone, ``floor(a b / 2^32)`` plus the centre, is not the formula: so
    agreeing with the byte sums is a claim about the dropped bytes (a word product that forgot
    them would disagree here)."""
    wide, _ = both
    a, b = _pairs(10_000, seed=5)
    got = wide(a, b)
    for k, (_, centre) in enumerate(KERNELS.values()):
        alone = [((int(x) * int(y)) >> 32) + centre for x, y in zip(a, b, strict=True)]
        alone = np.array([(v + 2**31) % 2**32 - 2**31 for v in alone])
        assert np.mean(got[:, k] != alone) > 0.3
