"""The generated C's sine and cosine on the model's domain |x| <= pi/2 (double precision).

Every function of the model takes sin and cos of the tilt angles, and the closed loop and the
controller are only defined for |alpha|, |beta| < pi/2 (they divide by cos). There one odd
polynomial gives both, with no call::

    sin x = x + x u Q(u),  u = x^2,  Q(u) = (sin(sqrt u)/sqrt u - 1)/u,  0 <= u <= (pi/2)^2
    cos x = sin y,  y = pi/2 - |x| = (hi - |x|) + lo,  with pi/2 = hi + lo in two doubles

``Q`` is the degree-7 Chebyshev fit of :func:`coefficients` (mpmath, 50 digits: its error in
sin is about 1e-18, far below one ulp), evaluated by Estrin's scheme (short dependency
chains). For |x| in [pi/4, pi/2] the subtraction ``hi - |x|`` is exact (Sterbenz), so cos is
accurate to a few ulp even next to its zero. Outside |x| <= pi/2, and for NaN and infinities,
the functions call libm, so nothing changes there; ``-DOMIP_LIBM_TRIG`` uses libm
everywhere, and the single-precision build (``-DOMIP_SINGLE``) uses ``sinf``/``cosf``. The
tests bound the error against 50-digit mpmath.
"""

from __future__ import annotations

from functools import cache

import mpmath

DEGREE = 7  # of Q in u; 6 would err by ~7e-16 in sin, which is more than an ulp


def _q(u):
    if u == 0:
        return mpmath.mpf(-1) / 6
    r = mpmath.sqrt(u)
    return (mpmath.sin(r) / r - 1) / u


@cache
def coefficients() -> tuple[tuple[float, ...], float]:
    """The coefficients of ``Q`` and the fit's error.

    Returns ``(c, err)``: ``c[k]`` multiplies ``u^k`` (rounded to double); ``err`` bounds the
    fit's error in ``sin`` on [0, pi/2] (``|x|^3`` times the error in ``Q``).
    """
    with mpmath.workdps(50):
        half_pi = mpmath.pi / 2
        coef, err = mpmath.chebyfit(_q, [0, half_pi**2], DEGREE + 1, error=True)
        return tuple(float(c) for c in reversed(coef)), float(err * half_pi**3)


def half_pi_split() -> tuple[float, float]:
    """``(hi, lo)``: ``hi`` the double nearest pi/2, ``lo`` the double nearest pi/2 - hi."""
    with mpmath.workdps(50):
        hi = float(mpmath.pi / 2)
        return hi, float(mpmath.pi / 2 - mpmath.mpf(hi))


def c_source() -> str:
    """The C99 text of ``omip_sin`` and ``omip_cos`` (static inline, double)."""
    c = [repr(v) for v in coefficients()[0]]
    hi, lo = (repr(v) for v in half_pi_split())
    return f"""\
/* sin and cos for |x| <= pi/2 from one polynomial, no call (derive/trig_kernel.py); libm
 * elsewhere and for NaN and infinities. sin x = x + x u Q(u), u = x^2, Q of degree 7 by
 * Estrin's scheme; cos x = sin(pi/2 - |x|), with pi/2 = HI + LO in two doubles. */
#define OMIP_HALF_PI_HI {hi}
#define OMIP_HALF_PI_LO {lo}

static inline double omip_sin_kernel(double x)
{{
    const double u = x * x, u2 = u * u, u4 = u2 * u2;
    const double q01 = {c[0]} + {c[1]} * u;
    const double q23 = {c[2]} + {c[3]} * u;
    const double q45 = {c[4]} + {c[5]} * u;
    const double q67 = {c[6]} + {c[7]} * u;
    const double q = (q01 + u2 * q23) + u4 * (q45 + u2 * q67);
    return x + x * u * q;
}}

static inline double omip_sin(double x)
{{
    return fabs(x) <= OMIP_HALF_PI_HI ? omip_sin_kernel(x) : sin(x);
}}

static inline double omip_cos(double x)
{{
    const double a = fabs(x);
    return a <= OMIP_HALF_PI_HI ? omip_sin_kernel((OMIP_HALF_PI_HI - a) + OMIP_HALF_PI_LO)
                                : cos(x);
}}"""
