"""The generated C's sine and cosine: two short polynomials on |r| <= pi/4, Cody-Waite reduced.

The tilt angles of the controller stay within its envelope (|alpha|, |beta| <= angle_limit
<= 1.5 rad), and the heading is any angle, so the C has its own sine and cosine instead of
libm's (which, on a microcontroller without a floating-point unit, takes about 1,750 cycles
per call; the pair below about a third of that)::

    |x| <= pi/4:   sin x = x + x u S(u),  cos x = 1 - u/2 + u^2 C(u),  u = x^2
    |x| <= 8192:   k = round(x 2/pi), r = ((x - k P1) - k P2) - k P3,  P1 + P2 + P3 = pi/2,
                   (sin x, cos x) = the quadrant k mod 4's turn of (sin r, cos r)

``S`` and ``C`` are Chebyshev fits (:func:`coefficients`, mpmath at 50 digits) on
0 <= u <= (pi/4)^2, of the lowest degree whose error is below a tenth of an ulp (2 and 2 in
single precision, 5 and 5 in double). ``P1`` and ``P2`` have few significant bits
(:func:`half_pi_split`), so ``k P1`` and ``k P2`` are exact for every k of the reduced range,
and the reduction loses nothing; ``P3`` carries the rest of pi/2. Beyond 8192 rad, and for NaN
and infinities, the functions call libm (``sin``/``cos``, ``sinf``/``cosf``);
``-DOMIP_LIBM_TRIG`` calls libm everywhere. ``omip_sincos`` (``OMIP_SINCOS``, which
``derive.codegen.to_c`` emits wherever a function needs both of one argument) shares the
reduction and ``u``. The tests bound the error against 50-digit mpmath (3 ulp) and check that
``omip_sincos`` equals ``omip_sin`` and ``omip_cos`` bit for bit.
"""

from __future__ import annotations

import struct
from functools import cache

import mpmath

# precision -> (C type, degree of S, degree of C, significant bits of P1 and P2)
PRECISIONS = {"double": ("double", 5, 5, 40), "single": ("float", 2, 2, 11)}
REDUCE_MAX = 8192.0
"""Largest |x| the C reduces itself; libm beyond."""


def _s(u):
    if u == 0:
        return mpmath.mpf(-1) / 6
    r = mpmath.sqrt(u)
    return (mpmath.sin(r) / r - 1) / u


def _c(u):
    if u == 0:
        return mpmath.mpf(1) / 24
    r = mpmath.sqrt(u)
    return (mpmath.cos(r) - 1 + u / 2) / u**2


def _round(x, precision: str) -> float:
    """``x`` rounded to the nearest number of ``precision`` (returned as a Python float)."""
    x = float(x)
    return struct.unpack("f", struct.pack("f", x))[0] if precision == "single" else x


def _literal(x: float, precision: str) -> str:
    """The shortest C literal that reads back as ``x`` in ``precision``."""
    if precision == "double":
        return repr(x)
    for digits in range(6, 10):
        text = f"{x:.{digits}g}"
        if _round(float(text), "single") == x:
            return text + ("f" if any(ch in text for ch in ".en") else ".0f")
    raise ValueError(x)  # unreachable: 9 significant digits always round-trip


@cache
def coefficients(precision: str = "double") -> tuple[tuple[float, ...], tuple[float, ...],
                                                     float]:
    """The coefficients of ``S`` and ``C`` and the fits' error.

    Returns ``(s, c, err)``: ``s[k]`` and ``c[k]`` multiply ``u^k`` (rounded to
    ``precision``); ``err`` bounds either fit's error in sin or cos on [0, pi/4]
    (``|x|^3`` times the error in ``S``, ``x^4`` times the error in ``C``).
    """
    _, ds, dc, _ = PRECISIONS[precision]
    with mpmath.workdps(50):
        q = mpmath.pi / 4
        s, es = mpmath.chebyfit(_s, [0, q**2], ds + 1, error=True)
        c, ec = mpmath.chebyfit(_c, [0, q**2], dc + 1, error=True)
        return (tuple(_round(v, precision) for v in reversed(s)),
                tuple(_round(v, precision) for v in reversed(c)),
                float(max(es * q**3, ec * q**4)))


def _bits(x, bits: int):
    """``x`` rounded to ``bits`` significant bits."""
    e = mpmath.floor(mpmath.log(abs(x), 2))
    scale = mpmath.mpf(2) ** (bits - 1 - e)
    return mpmath.nint(x * scale) / scale


@cache
def half_pi_split(precision: str = "double") -> tuple[float, float, float]:
    """``(P1, P2, P3)``: pi/2 in three numbers; P1 and P2 of few bits (exact products)."""
    bits = PRECISIONS[precision][3]
    with mpmath.workdps(60):
        p1 = _bits(mpmath.pi / 2, bits)
        p2 = _bits(mpmath.pi / 2 - p1, bits)
        p3 = _round(mpmath.pi / 2 - p1 - p2, precision)
        return float(p1), float(p2), p3


def _horner(c: list[str]) -> str:
    """``c[0] + u (c[1] + u (...))``."""
    text = c[-1]
    for v in reversed(c[:-1]):
        text = f"{v} + u * ({text})"
    return text


def _kernel(precision: str) -> str:
    """The precision's constants and the two polynomials (``omip_trig_poly``)."""
    real = PRECISIONS[precision][0]
    s, c, _ = coefficients(precision)
    sl = [_literal(v, precision) for v in s]
    cl = [_literal(v, precision) for v in c]
    p = [_literal(v, precision) for v in half_pi_split(precision)]
    half = _literal(0.5, precision)
    one = _literal(1.0, precision)
    with mpmath.workdps(60):  # pi to 60 digits, whatever the caller's mpmath precision
        quarter = _literal(_round(mpmath.pi / 4, precision), precision)
        two_over = _literal(_round(2 / mpmath.pi, precision), precision)
    return f"""\
#define OMIP_QUARTER_PI {quarter}
#define OMIP_TWO_OVER_PI {two_over}
#define OMIP_PIO2_1 {p[0]}
#define OMIP_PIO2_2 {p[1]}
#define OMIP_PIO2_3 {p[2]}
#define OMIP_REDUCE_MAX {_literal(REDUCE_MAX, precision)}

/* sin and cos of |r| <= pi/4 (a little beyond: the reduction's rounding) */
static inline void omip_trig_poly({real} r, {real} *s, {real} *c)
{{
    const {real} u = r * r;
    *s = r + r * u * ({_horner(sl)});
    *c = ({one} - {half} * u) + u * u * ({_horner(cl)});
}}"""


def c_source() -> str:
    """The C99 text of both precisions' ``omip_trig_poly`` and constants.

    The template ``omip_internal.h.in`` wraps it in ``omip_sincos``, ``omip_sin`` and
    ``omip_cos`` (the reduction and the quadrants).
    """
    return f"""\
/* sin and cos from two polynomials on |r| <= pi/4 (derive/codegen/trig_kernel.py), after a
 * Cody-Waite reduction r = x - k pi/2 for |x| <= OMIP_REDUCE_MAX; libm beyond and for NaN
 * and infinities. */
#ifdef OMIP_SINGLE
{_kernel("single")}
#else
{_kernel("double")}
#endif"""
