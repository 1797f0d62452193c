"""Each Monte Carlo run's sensor noise from its own stream, drawn in compiled C.

Run ``k`` of a study with ``seed`` draws its standard normals from its own generator: the
state of a xoshiro256** generator is four outputs of SplitMix64 started at
``mix(mix(seed) + k)`` (``mix`` is SplitMix64's finalizer), and each normal comes from the
ziggurat method of Marsaglia and Tsang (2000) with 256 layers: the low 8 bits of a 64-bit
draw pick the layer, bit 8 the sign, the top 53 bits the position (so no bit is used twice),
with the exponential tail beyond ``R`` and the wedge test on ``exp(-x^2/2)``. So a run's
numbers depend only on ``(seed, k)``: not on the chunking, the threads or the machine's
count of workers. The layers are computed once, in Python (:func:`_layers`, libm's ``exp``,
``log`` and ``sqrt`` through :mod:`math`), and handed to the C, so both draw from the same
table; the tail and wedge tests use libm's ``exp`` and ``log``, like numpy's own generators.

:func:`normals` is the same algorithm in Python (exact integers; the same libm through
:mod:`math`): the reference the tests hold the C to, and the path without a compiler
(:func:`runs` then calls it per run, slowly).
"""

from __future__ import annotations

import ctypes
import math
import threading
from functools import cache

import numpy as np

from omip.core.jit import shared_library

__all__ = ["LAYERS", "SOURCE", "R", "V", "normals", "runs"]

LAYERS = 256
"""Layers of the ziggurat."""

R = 3.6541528853610088
"""Where the tail begins: the right edge of the base layer's rectangle part."""

V = 4.92867323399e-3
"""The area of each layer (under the unnormalized density ``exp(-x^2/2)``)."""

_MASK = (1 << 64) - 1

SOURCE = r"""
/* omip noise (omip/run/noise.py): per-run xoshiro256** streams, 256-layer ziggurat normals */
#include <math.h>
#include <stdint.h>
#include <string.h>
#define OMIP_LAYERS 256
static double xs[OMIP_LAYERS + 1], fs[OMIP_LAYERS + 1];

static uint64_t mix(uint64_t z)
{
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
static uint64_t next(uint64_t* s)
{
    const uint64_t out = rotl(s[1] * 5, 7) * 9, t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return out;
}
static double unit(uint64_t* s) { return (double)(next(s) >> 11) * 0x1.0p-53; }  /* [0, 1) */
static double density(double x) { return exp(-0.5 * x * x); }

/* the layers' edges and their densities, from omip/run/noise.py's _layers */
void omip_noise_init(const double* x, const double* f)
{
    memcpy(xs, x, sizeof xs);
    memcpy(fs, f, sizeof fs);
}

static double normal(uint64_t* s)
{
    for (;;) {
        const uint64_t u = next(s);
        const int i = (int)(u & 0xFF);
        const double sign = (u & 0x100) ? -1.0 : 1.0;
        const double x = (double)(u >> 11) * 0x1.0p-53 * xs[i];
        if (x < xs[i + 1]) return sign * x;
        if (i == 0) {  /* the tail beyond r, from two exponentials */
            double a, b;
            do {
                a = -log(1.0 - unit(s)) / xs[1];
                b = -log(1.0 - unit(s));
            } while (b + b < a * a);
            return sign * (xs[1] + a);
        }
        if (fs[i] + unit(s) * (fs[i + 1] - fs[i]) < density(x)) return sign * x;
    }
}

/* runs first .. first + n - 1: count normals each, times sigma[j], into out + j * count */
int omip_noise_runs(uint64_t seed, long long first, long long n, long long count,
                    const double* sigma, double* out)
{
    long long j, i;
    for (j = 0; j < n; ++j) {
        uint64_t t = mix(mix(seed) + (uint64_t)(first + j)), s[4];
        for (i = 0; i < 4; ++i) {
            t += 0x9E3779B97F4A7C15ull;
            s[i] = mix(t);
        }
        for (i = 0; i < count; ++i) out[j * count + i] = sigma[j] * normal(s);
    }
    return 0;
}
"""


def _mix(z: int) -> int:
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
    return z ^ (z >> 31)


def _rotl(x: int, k: int) -> int:
    return ((x << k) | (x >> (64 - k))) & _MASK


def _density(x: float) -> float:
    return math.exp(-0.5 * x * x)


@cache
def _layers() -> tuple[tuple[float, ...], tuple[float, ...]]:
    xs = [V / _density(R), R]
    for i in range(1, LAYERS - 1):
        xs.append(math.sqrt(-2.0 * math.log(V / xs[i] + _density(xs[i]))))
    xs.append(0.0)
    return tuple(xs), tuple(_density(x) for x in xs)


def _check(seed: int, first: int) -> None:
    if not 0 <= seed < 1 << 64:
        raise ValueError(f"seed = {seed} is outside [0, 2**64)")
    if not 0 <= first < 1 << 63:
        raise ValueError(f"run index {first} is outside [0, 2**63)")


def normals(seed: int, k: int, count: int) -> np.ndarray:
    """Run ``k``'s first ``count`` standard normals, in Python (the reference of the C).

    Parameters
    ----------
    seed : int
        The study's seed, in [0, 2**64).
    k : int
        The run's index, in [0, 2**63).
    count : int
        How many.

    Returns
    -------
    numpy.ndarray
        The normals, in the order the run uses them.
    """
    _check(seed, k)
    xs, fs = _layers()
    t, s = _mix((_mix(seed) + k) & _MASK), []
    for _ in range(4):
        t = (t + 0x9E3779B97F4A7C15) & _MASK
        s.append(_mix(t))

    def draw() -> int:
        out, t17 = (_rotl((s[1] * 5) & _MASK, 7) * 9) & _MASK, (s[1] << 17) & _MASK
        s[2] ^= s[0]
        s[3] ^= s[1]
        s[1] ^= s[2]
        s[0] ^= s[3]
        s[2] ^= t17
        s[3] = _rotl(s[3], 45)
        return out

    def unit() -> float:
        return (draw() >> 11) * 2.0 ** -53

    def normal() -> float:
        while True:
            u = draw()
            i, sign = u & 0xFF, -1.0 if u & 0x100 else 1.0
            x = (u >> 11) * 2.0 ** -53 * xs[i]
            if x < xs[i + 1]:
                return sign * x
            if i == 0:
                while True:
                    a = -math.log(1.0 - unit()) / xs[1]
                    b = -math.log(1.0 - unit())
                    if not b + b < a * a:
                        return sign * (xs[1] + a)
            if fs[i] + unit() * (fs[i + 1] - fs[i]) < _density(x):
                return sign * x

    return np.array([normal() for _ in range(count)])


_LOCK = threading.Lock()


@cache
def _library() -> ctypes.CDLL | None:
    # no fused multiply-add on any machine: the numbers are the Python reference's anywhere
    path = shared_library("omip_noise", SOURCE, extra_flags=("-ffp-contract=off",))
    if path is None:
        return None
    lib = ctypes.CDLL(str(path))
    ptr, size = ctypes.c_void_p, ctypes.c_longlong
    lib.omip_noise_init.argtypes = [ptr, ptr]
    lib.omip_noise_init.restype = None
    lib.omip_noise_runs.argtypes = [ctypes.c_uint64, size, size, size, ptr, ptr]
    lib.omip_noise_runs.restype = ctypes.c_int
    xs, fs = (np.array(t) for t in _layers())  # once, before any caller can draw
    lib.omip_noise_init(xs.ctypes.data, fs.ctypes.data)
    return lib


def runs(seed: int, first: int, sigma: np.ndarray, count: int) -> np.ndarray:
    """The normals of runs ``first, first + 1, ...`` times each run's ``sigma``.

    Parameters
    ----------
    seed : int
        The study's seed, in [0, 2**64).
    first : int
        The first run's index.
    sigma : numpy.ndarray
        One standard deviation per run.
    count : int
        Normals per run.

    Returns
    -------
    numpy.ndarray
        ``(len(sigma), count)``: row ``j`` is run ``first + j``'s.
    """
    sigma = np.ascontiguousarray(sigma, dtype=float)
    _check(seed, first)
    _check(seed, first + max(len(sigma) - 1, 0))
    out = np.empty((len(sigma), count))
    with _LOCK:  # the first call loads and fills the layers for every thread
        lib = _library()
    if lib is None:
        for j, v in enumerate(sigma):
            out[j] = v * normals(seed, first + j, count)
        return out
    lib.omip_noise_runs(seed, first, len(sigma), count, sigma.ctypes.data, out.ctypes.data)
    return out
