"""A vectorized Monte Carlo kernel: several runs per instruction, structure of arrays.

:func:`kernel_source` writes the C of a CasADi ``SXFunction`` (the sampled robot's step,
:func:`omip.run.batch.step`) from its instruction list, once per operation for ``lanes`` runs at
a time: with ``lanes = 8`` every variable is a GCC vector of eight doubles (AVX-512), with 4
of four (AVX2), with 1 a plain ``double``. The same emitted operations run in every width:
IEEE arithmetic is exact per lane, the compiler may not fuse a multiply and an add
(``-ffp-contract=off``), comparisons and selections are bit masks, and ``floor``, ``trunc``,
``sqrt`` and ``copysign`` are exact, so a run's numbers do not depend on the width or on
which lane it sits in: the 8- and 4-lane kernels are bit-identical to the 1-lane one (tested
on runs that fall, trip the guard and settle).

Sine and cosine are the one place where a lane cannot call libm: they are a Cody-Waite
reduction by pi/2 (three parts) and the generator's double-precision polynomials on
|r| <= pi/4 (the coefficients of ``generated/c/omip_internal.h``, within 3 ulp of the true
values over the reduced range; read from there, hash-checked), evaluated branch-free in
every width. So this kernel's physics equals the CasADi kernel's (:mod:`omip.run.batch`, libm's
sine) to within those ulps per evaluation; its runs are not bit-identical to that kernel's
(a 10-bit ADC turns a last-bit difference into a different code now and then), and the
tests compare the two statistically. Beyond 8192 rad the reduction loses accuracy (the
rod has long fallen by then; the run ends at the envelope).

:data:`DRIVER` keeps ``lanes`` runs in flight: every state, parameter and noise entry is laid
out lane-minor (``x[i * lanes + j]``), and per run it records what :mod:`omip.run.batch`'s driver
records (the status of the event that ended it, the time alive, the peak |wheel force|). A
run ends at its first event, as there, and its lane takes the next run at once: a study with
many falls costs only the samples its runs lived.
"""

from __future__ import annotations

import ctypes
import math
import re
from functools import cache
from pathlib import Path

import casadi as ca

from omip.core import artifacts
from omip.core.jit import shared_library

__all__ = ["DRIVER", "LANES", "best_lanes", "flags", "function_source", "kernel_source",
           "library", "preamble"]

LANES = (1, 4, 8)
"""The widths: a plain ``double``, AVX2 (4 doubles), AVX-512 (8 doubles)."""

_FLAGS = {1: (), 4: ("-mavx2",), 8: ("-mavx512f",)}
_CPU = {4: "avx2", 8: "avx512f"}
_SCHEDULE = ("-fschedule-insns", "-fsched-pressure")
"""Schedule before register allocation, minding register pressure: the step is one basic block
of some 2,000 vector operations in CasADi's order, and ordered for 16 registers it spills
less (1.2 to 1.4x the runs per second of plain ``-O2`` here; the arithmetic is unchanged)."""

_OPS = {getattr(ca, name): name for name in dir(ca) if name.startswith("OP_")}
_BINARY = {"OP_ADD": "{a} + {b}", "OP_SUB": "{a} - {b}", "OP_MUL": "{a} * {b}",
           "OP_DIV": "{a} / {b}", "OP_LT": "BOOL({a} < {b})", "OP_LE": "BOOL({a} <= {b})",
           "OP_EQ": "BOOL({a} == {b})", "OP_NE": "BOOL({a} != {b})",
           "OP_AND": "BOOL(({a} != 0.0) & ({b} != 0.0))",
           "OP_OR": "BOOL(({a} != 0.0) | ({b} != 0.0))",
           "OP_IF_ELSE_ZERO": "SEL({a} != 0.0, {b}, B(0.0))",
           "OP_FMIN": "SEL({a} < {b}, {a}, {b})", "OP_FMAX": "SEL({a} > {b}, {a}, {b})"}
_UNARY = {"OP_NEG": "-{a}", "OP_SQ": "{a} * {a}", "OP_TWICE": "{a} * 2.0",
          "OP_FABS": "VABS({a})", "OP_SQRT": "VSQRT({a})", "OP_SIN": "VSIN({a})",
          "OP_COS": "VCOS({a})", "OP_FLOOR": "VFLOOR({a})", "OP_NOT": "BOOL({a} == 0.0)",
          "OP_ASSIGN": "{a}", "OP_INV": "1.0 / {a}"}

_VECTOR = r"""
#include <immintrin.h>
typedef double vr __attribute__((vector_size(OMIP_LANES * 8)));
typedef long long vm __attribute__((vector_size(OMIP_LANES * 8)));
static inline vr B(double x) { return x - (vr){0}; }
static inline vr SEL(vm m, vr a, vr b) { return (vr)(((vm)a & m) | ((vm)b & ~m)); }
static inline vr BOOL(vm m) { return (vr)((vm)B(1.0) & m); }
static inline vr VABS(vr a) { return (vr)((vm)a & ~(vm)B(-0.0)); }
static inline vr VCOPYSIGN(vr mag, vr sgn)
{
    const vm s = (vm)B(-0.0);
    return (vr)(((vm)mag & ~s) | ((vm)sgn & s));
}
#if OMIP_LANES == 8
static inline vr VFLOOR(vr a) { return (vr)_mm512_roundscale_pd((__m512d)a, 0x09); }
static inline vr VTRUNC(vr a) { return (vr)_mm512_roundscale_pd((__m512d)a, 0x0B); }
static inline vr VSQRT(vr a) { return (vr)_mm512_sqrt_pd((__m512d)a); }
#else
static inline vr VFLOOR(vr a) { return (vr)_mm256_round_pd((__m256d)a, 0x09); }
static inline vr VTRUNC(vr a) { return (vr)_mm256_round_pd((__m256d)a, 0x0B); }
static inline vr VSQRT(vr a) { return (vr)_mm256_sqrt_pd((__m256d)a); }
#endif
#define LOAD(v, p) memcpy(&(v), (p), sizeof(vr))
#define STORE(p, v) memcpy((p), &(v), sizeof(vr))
"""

_SCALAR = r"""
typedef double vr;
typedef int vm;
static inline vr B(double x) { return x; }
static inline vr SEL(vm m, vr a, vr b) { return m ? a : b; }
static inline vr BOOL(vm m) { return m ? 1.0 : 0.0; }
static inline vr VABS(vr a) { return fabs(a); }
static inline vr VCOPYSIGN(vr mag, vr sgn) { return copysign(mag, sgn); }
static inline vr VFLOOR(vr a) { return floor(a); }
static inline vr VTRUNC(vr a) { return trunc(a); }
static inline vr VSQRT(vr a) { return sqrt(a); }
#define LOAD(v, p) ((v) = *(p))
#define STORE(p, v) (*(p) = (v))
"""

_TRIG = r"""
/* sin and cos together, branch-free: k = round(x 2/pi) half away from zero, r = x - k pi/2
 * in three parts, the polynomials on |r| <= pi/4, the quadrant k mod 4 by selection. Always
 * inlined: a call would spill every live vector register around it (the ABI saves none), and
 * inlined, the sine and cosine of one argument are computed once */
static inline __attribute__((always_inline)) void VSINCOS(vr x, vr *s, vr *c)
{
    const vr kf = VTRUNC(x * OMIP_TWO_OVER_PI + VCOPYSIGN(B(0.5), x));
    const vr r = ((x - kf * OMIP_PIO2_1) - kf * OMIP_PIO2_2) - kf * OMIP_PIO2_3;
    const vr u = r * r;
    const vr sr = OMIP_SIN_POLY;
    const vr cr = OMIP_COS_POLY;
    const vr q = kf - 4.0 * VFLOOR(kf * 0.25);
    const vm odd = (q == 1.0) | (q == 3.0);
    const vr ss = SEL(odd, cr, sr), cc = SEL(odd, sr, cr);
    *s = SEL(q >= 2.0, -ss, ss);
    *c = SEL((q == 1.0) | (q == 2.0), -cc, cc);
}
static inline vr VSIN(vr x) { vr s, c; VSINCOS(x, &s, &c); return s; }
static inline vr VCOS(vr x) { vr s, c; VSINCOS(x, &s, &c); return c; }
"""

DRIVER = r"""
/* omip SIMD batch driver (omip/run/simd.py): OMIP_LANES runs at a time, lane-minor arrays. A run
 * ends at its first event (a status that is not 0) or after the last sample; its lane then
 * takes the next run, so a lane never idles while runs remain. A lane with no run left keeps
 * stepping its last state on zero noise, and nothing of it is recorded. */
static void omip_lane_load(int j, long long k, const double* w0, const double* P,
                           const double* H, double* w, double* p, double* h,
                           long long* s, long long* alive, double* peak)
{
    enum { L = OMIP_LANES };
    int i;
    for (i = 0; i < OMIP_NW; ++i) w[i * L + j] = w0[k * OMIP_NW + i];
    for (i = 0; i < OMIP_NP; ++i) p[i * L + j] = P[k * OMIP_NP + i];
    for (i = 0; i < OMIP_NH; ++i) h[i * L + j] = H[k * OMIP_NH + i];
    s[j] = alive[j] = 0;
    peak[j] = 0.0;
}

int omip_batch(long long n_runs, long long samples, double ts, const double* w0,
               const double* P, const double* H, const double* noise, double* final,
               double* info)
{
    enum { L = OMIP_LANES };
    double w[OMIP_NW * L], wn[OMIP_NW * L], p[OMIP_NP * L], h[OMIP_NH * L], e[2 * L];
    double y[OMIP_NY * L], peak[L];
    long long run[L], s[L], alive[L], next = 0;
    int j, i, busy = 0;
    if (samples < 1) return 1;  /* a run is at least one sample */
    if (n_runs < 1) return 0;
    for (j = 0; j < L; ++j) {  /* lanes past the last run start as copies of the first */
        run[j] = next < n_runs ? next++ : -1;
        busy += run[j] >= 0;
        omip_lane_load(j, run[j] >= 0 ? run[j] : 0, w0, P, H, w, p, h, s, alive, peak);
    }
    while (busy) {
        for (j = 0; j < L; ++j) {
            const long long at = 2 * (run[j] * samples + s[j]);
            e[j] = run[j] >= 0 ? noise[at] : 0.0;
            e[L + j] = run[j] >= 0 ? noise[at + 1] : 0.0;
        }
        omip_step_lanes(w, p, h, e, wn, y);
        memcpy(w, wn, sizeof w);
        for (j = 0; j < L; ++j) {
            const long long k = run[j];
            const double status = y[(OMIP_NY - 1) * L + j];
            if (k < 0) continue;
            for (i = 0; i < OMIP_NY - 1; ++i) {
                const double a = fabs(y[i * L + j]);
                if (a > peak[j]) peak[j] = a;
            }
            if (status == 0.0) ++alive[j];
            if (status == 0.0 && ++s[j] < samples) continue;
            for (i = 0; i < OMIP_NW; ++i) final[k * OMIP_NW + i] = w[i * L + j];
            info[3 * k] = status;
            info[3 * k + 1] = (double)alive[j] * ts;
            info[3 * k + 2] = peak[j];
            run[j] = next < n_runs ? next++ : -1;  /* the lane's next run */
            if (run[j] < 0) {
                --busy;
                continue;
            }
            omip_lane_load(j, run[j], w0, P, H, w, p, h, s, alive, peak);
        }
    }
    return 0;
}
"""


def _constant(value: float) -> str:
    if math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "INFINITY" if value > 0 else "-INFINITY"
    return repr(value)


def _power(a: str, exponent: float) -> str:
    """``a ** exponent`` for a whole or half-whole constant exponent.

    From products and one square root (a lane cannot call libm's ``pow``); within an ulp or
    two of it.
    """
    twice = 2 * exponent
    if twice != round(twice) or abs(exponent) > 8:
        raise NotImplementedError(f"no SIMD form of a constant power {exponent!r}")
    whole, half = divmod(abs(round(twice)), 2)
    factors = [a] * whole + ([f"VSQRT({a})"] if half else [])
    product = " * ".join(factors) if factors else "B(1.0)"
    return f"B(1.0) / ({product})" if exponent < 0 else f"({product})"


def _body(fun: ca.Function) -> list[str]:
    """One C statement per instruction of ``fun``, on ``w<k>`` variables of type ``vr``."""
    lines = []
    constant: dict[int, float] = {}  # which work variables hold a constant now
    for k in range(fun.n_instructions()):
        op = _OPS[fun.instruction_id(k)]
        o, i = fun.instruction_output(k), fun.instruction_input(k)
        if op == "OP_INPUT":
            lines.append(f"LOAD(w{o[0]}, in{i[0]} + {i[1]} * OMIP_LANES);")
        elif op == "OP_OUTPUT":
            lines.append(f"STORE(out{o[0]} + {o[1]} * OMIP_LANES, w{i[0]});")
            continue
        elif op == "OP_CONST":
            value = float(fun.instruction_constant(k))
            lines.append(f"w{o[0]} = B({_constant(value)});")
            constant[o[0]] = value
            continue
        elif op in _BINARY:
            lines.append(f"w{o[0]} = " + _BINARY[op].format(a=f"w{i[0]}", b=f"w{i[1]}") + ";")
        elif op in _UNARY:
            lines.append(f"w{o[0]} = " + _UNARY[op].format(a=f"w{i[0]}") + ";")
        elif op == "OP_CONSTPOW" and i[1] in constant:
            lines.append(f"w{o[0]} = {_power(f'w{i[0]}', constant[i[1]])};")
        else:
            raise NotImplementedError(f"{fun.name()}: no SIMD form of {op}")
        constant.pop(o[0], None)
    return lines


def function_source(fun: ca.Function, name: str) -> str:
    """``static void name(in0, ..., out0, ...)``: ``fun`` for ``OMIP_LANES`` at a time.

    Every argument is lane-minor (entry ``i`` of lane ``j`` at ``[i * OMIP_LANES + j]``); the
    C needs :func:`preamble` before it.

    Parameters
    ----------
    fun : casadi.Function
        An SX function.
    name : str
        The C function's name.

    Returns
    -------
    str
        Its C.
    """
    body = _body(fun)
    used = sorted({int(m) for line in body for m in re.findall(r"\bw(\d+)\b", line)})
    args = ", ".join([*(f"const double* restrict in{k}" for k in range(fun.n_in())),
                      *(f"double* restrict out{k}" for k in range(fun.n_out()))])
    return (f"static void {name}({args})\n{{\n"
            f"    vr {', '.join(f'w{k}' for k in used)};\n"
            + "".join(f"    {line}\n" for line in body) + "}\n")


def preamble(lanes: int) -> str:
    """The C every :func:`function_source` needs: the lane type, its helpers, the sine.

    Parameters
    ----------
    lanes : int
        One of :data:`LANES`.

    Returns
    -------
    str
        The C (``OMIP_LANES`` defined).
    """
    if lanes not in LANES:
        raise ValueError(f"lanes = {lanes!r} is not one of {', '.join(map(str, LANES))}")
    return (f"#include <math.h>\n#include <string.h>\n#define OMIP_LANES {lanes}\n"
            + (_SCALAR if lanes == 1 else _VECTOR) + _trig_constants() + _TRIG)


def flags(lanes: int) -> tuple[str, ...]:
    """The compiler flags of a ``lanes``-wide kernel (the same arithmetic in every width).

    Parameters
    ----------
    lanes : int
        One of :data:`LANES`.

    Returns
    -------
    tuple of str
        The flags.
    """
    return ("-ffp-contract=off", "-fno-trapping-math", *_SCHEDULE, *_FLAGS[lanes])


@artifacts.cached
def _trig_constants() -> str:
    """The double-precision reduction constants and polynomials of the generated header."""
    text = artifacts.text("c/omip_internal.h")
    double = text[text.index("#else\n#define OMIP_QUARTER_PI"):]
    defines = re.findall(r"#define (OMIP_TWO_OVER_PI|OMIP_PIO2_[123]) (\S+)", double)
    s_poly = re.search(r"\*s = (.*);", double).group(1)
    c_poly = re.search(r"\*c = (.*);", double).group(1)
    lines = [f"#define {name} {value}" for name, value in defines]
    return "\n".join([*lines, f"#define OMIP_SIN_POLY ({s_poly})",
                      f"#define OMIP_COS_POLY ({c_poly})"]) + "\n"


def kernel_source(fun: ca.Function, lanes: int) -> str:
    """The C of ``fun`` for ``lanes`` runs at a time, with :data:`DRIVER`.

    Parameters
    ----------
    fun : casadi.Function
        An SX function ``(w, P, H, noise) -> (w_next, y)`` (the batch step).
    lanes : int
        One of :data:`LANES`.

    Returns
    -------
    str
        The C source (``omip_batch`` as :mod:`omip.run.batch`'s driver).
    """
    head = preamble(lanes)
    step = function_source(fun, "omip_step_lanes")
    sizes = {"NW": fun.nnz_in(0), "NP": fun.nnz_in(1), "NH": fun.nnz_in(2),
             "NY": fun.nnz_out(1)}
    return ("/* generated by omip/run/simd.py from the CasADi step's instructions */\n"
            + head + "".join(f"#define OMIP_{k} {v}\n" for k, v in sizes.items())
            + step + DRIVER)


@cache
def best_lanes() -> int:
    """The widest of :data:`LANES` this CPU runs (``/proc/cpuinfo``'s flags; 1 elsewhere).

    Returns
    -------
    int
        8 with AVX-512F, 4 with AVX2, else 1.
    """
    try:
        flags = set(re.findall(r"^flags\s*:(.*)$", Path("/proc/cpuinfo").read_text(),
                               flags=re.M)[0].split())
    except (OSError, IndexError):
        return 1
    return next((n for n in (8, 4) if _CPU[n] in flags), 1)


def library(fun: ca.Function, lanes: int) -> ctypes.CDLL | None:
    """:func:`kernel_source` compiled (cached, verified) and loaded.

    Parameters
    ----------
    fun : casadi.Function
        The batch step.
    lanes : int
        One of :data:`LANES`.

    Returns
    -------
    ctypes.CDLL or None
        The library, or None where :func:`omip.core.jit.shared_library` gives none.

    Raises
    ------
    ValueError
        For a width this CPU does not run.
    """
    if lanes not in LANES:
        raise ValueError(f"lanes = {lanes!r} is not one of {', '.join(map(str, LANES))}")
    if lanes > best_lanes():  # its instructions would stop the process (SIGILL)
        raise ValueError(f"lanes = {lanes}: this CPU has no {_CPU[lanes]}; at most "
                         f"{best_lanes()} here")
    path = shared_library(f"{fun.name()}_simd{lanes}", kernel_source(fun, lanes),
                          extra_flags=flags(lanes))
    return None if path is None else ctypes.CDLL(str(path))
