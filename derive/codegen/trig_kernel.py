"""The generated C's sine and cosine on the model's domain |x| <= pi/2.

Every function of the model takes sin and cos of the tilt angles, and the closed loop and the
controller are only defined for |alpha|, |beta| < pi/2 (they divide by cos). There one odd
polynomial gives both, with no call::

    sin x = x + x u Q(u),  u = x^2,  Q(u) = (sin(sqrt u)/sqrt u - 1)/u,  0 <= u <= (pi/2)^2
    cos x = sin y,  y = pi/2 - |x| = (hi - |x|) + lo,  with pi/2 = hi + lo in two numbers

``Q`` is a Chebyshev fit (:func:`coefficients`, mpmath at 50 digits) of degree 7 in double
precision and 4 in single precision; its error in sin (about 1e-18 and 1e-10) is far below
one ulp. It is evaluated by Estrin's scheme (short dependency chains). For |x| in
[pi/4, pi/2] the subtraction ``hi - |x|`` is exact (Sterbenz), so cos is accurate to a few
ulp even next to its zero. Outside |x| <= hi, and for NaN and infinities, the functions call
libm (``sin``/``cos``, ``sinf``/``cosf``), so nothing changes there; ``-DOMIP_LIBM_TRIG``
calls libm everywhere. ``omip_sincos`` (``OMIP_SINCOS``, which ``derive.codegen.to_c`` emits
wherever a function needs both of one argument) runs the polynomial on x and y as two lanes of
a loop, which gcc -O2 turns into one vector evaluation. The tests bound the error against 50-digit
mpmath and check that ``omip_sincos`` equals ``omip_sin`` and ``omip_cos`` bit for bit.
"""

from __future__ import annotations

import struct
from functools import cache

import mpmath

# precision -> (C type, degree of Q)
PRECISIONS = {"double": ("double", 7), "single": ("float", 4)}


def _q(u):
    if u == 0:
        return mpmath.mpf(-1) / 6
    r = mpmath.sqrt(u)
    return (mpmath.sin(r) / r - 1) / u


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
            return text + "f"
    raise ValueError(x)  # unreachable: 9 significant digits always round-trip


@cache
def coefficients(precision: str = "double") -> tuple[tuple[float, ...], float]:
    """The coefficients of ``Q`` and the fit's error.

    Returns ``(c, err)``: ``c[k]`` multiplies ``u^k`` (rounded to ``precision``); ``err``
    bounds the fit's error in ``sin`` on [0, pi/2] (``|x|^3`` times the error in ``Q``).
    """
    degree = PRECISIONS[precision][1]
    with mpmath.workdps(50):
        half_pi = mpmath.pi / 2
        coef, err = mpmath.chebyfit(_q, [0, half_pi**2], degree + 1, error=True)
        return (tuple(_round(c, precision) for c in reversed(coef)),
                float(err * half_pi**3))


def half_pi_split(precision: str = "double") -> tuple[float, float]:
    """``(hi, lo)``: ``hi`` the number nearest pi/2, ``lo`` the one nearest pi/2 - hi."""
    with mpmath.workdps(50):
        hi = _round(mpmath.pi / 2, precision)
        return hi, _round(mpmath.pi / 2 - mpmath.mpf(hi), precision)


def _estrin(c: list[str], real: str) -> list[str]:
    """C lines computing ``q = sum c[k] u^k`` by Estrin's scheme (``u``, ``u2``, ... given)."""
    lines, terms = [], []
    for k in range(0, len(c), 2):
        pair = f"{c[k]} + {c[k + 1]} * u" if k + 1 < len(c) else c[k]
        lines.append(f"    const {real} q{k} = {pair};")
        terms.append(f"q{k}")
    power = 2
    while len(terms) > 1:
        terms = [f"({terms[i]} + u{power} * {terms[i + 1]})" if i + 1 < len(terms)
                 else terms[i] for i in range(0, len(terms), 2)]
        power *= 2
    lines.append(f"    const {real} q = {terms[0].removeprefix('(').removesuffix(')')};")
    return lines


def _powers(degree: int) -> str:
    """C declarators of ``u = x^2`` and of the squarings ``u2``, ``u4`` ... Estrin needs."""
    names, prev, power = ["u = x * x"], "u", 2
    while power <= degree:
        names.append(f"u{power} = {prev} * {prev}")
        prev, power = f"u{power}", 2 * power
    return ", ".join(names)


def _kernel(precision: str) -> str:
    """The precision's constants and polynomial (``omip_sin_kernel``)."""
    real, degree = PRECISIONS[precision]
    c = [_literal(v, precision) for v in coefficients(precision)[0]]
    hi, lo = (_literal(v, precision) for v in half_pi_split(precision))
    body = "\n".join(_estrin(c, real))
    return f"""\
#define OMIP_HALF_PI_HI {hi}
#define OMIP_HALF_PI_LO {lo}

static inline {real} omip_sin_kernel({real} x)
{{
    const {real} {_powers(degree)};
{body}
    return x + x * u * q;
}}"""


def c_source() -> str:
    """The C99 text of both precisions' ``omip_sin_kernel`` and constants.

    The template ``omip.h.in`` wraps it in ``omip_sin``, ``omip_cos`` and ``omip_sincos``.
    """
    return f"""\
/* sin and cos for |x| <= pi/2 from one polynomial, no call (derive/codegen/trig_kernel.py); libm
 * elsewhere and for NaN and infinities. sin x = x + x u Q(u), u = x^2, Q by Estrin's
 * scheme; cos x = sin(pi/2 - |x|), with pi/2 = HI + LO split in two numbers. */
#ifdef OMIP_SINGLE
{_kernel("single")}
#else
{_kernel("double")}
#endif"""
