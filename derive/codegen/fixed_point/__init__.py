"""The controller in fixed point, for microcontrollers without a floating-point unit.

On the ATmega328P a single-precision multiplication costs about 135 cycles, an addition 105
and a division 480 (avr-libc's soft float); a whole control period (``omip_period``) about
27,000. Integers cost a fraction of that: a 32-bit addition is 4 cycles, and the signed
32 x 32 product's upper word (:data:`MUL_DOC`) about 70 with the AVR's 8 x 8 multiplier. This
module writes ``omip_fixed.c`` / ``omip_fixed.h``: the same derived expressions as
``omip_period`` (the two planes' adaptive law, the heading moment, the turn into the body
frame, the wheel allocation, the saturation, the l^ update and the motor duty cycles), with the
robot's parameters fixed at generation time, in 32-bit two's-complement integers, and a bound
on the error of every output, derived here.

Every value ``v`` is an ``int32_t`` ``V`` with a binary point ``f`` of its own: ``v = V 2^-f``.
The generator walks the computation once (:class:`Builder`), and for each value keeps

- the interval of its exact value (interval arithmetic from the declared input ranges,
  :data:`ENVELOPE`: the firmware's guard refuses anything outside them);
- a bound ``e`` on ``|computed - exact|``: the inputs' errors carried through (first order
  plus the product of errors, so it is a bound, not an estimate), each operation's rounding
  (a floor: under one unit of the last place; the product: two, centred, :data:`MUL_ULPS`),
  each constant's rounding, and the approximation error of the reciprocal and of the sine and
  cosine (below);
- ``f``, the largest that keeps ``|exact| + e`` below ``2^31 - 64`` in ``f`` (so nothing
  overflows for any input in range; checked for every value).

Where the float C divides, here one reciprocal per plane: ``1/cos`` and ``1/(M + m sin^2)``
both come from ``y = 1/D``, ``D = cos (M + m sin^2)`` (checked by the project's zero test,
:func:`derive.symbolic.exact_zero.is_zero`). ``y`` is a
linear guess from a few geometric segments of ``D``'s interval, then Newton's
``y (2 - D y)``: with ``r = 1 - D y`` the relative error, one step gives ``r^2`` plus the
step's rounding, so the bound follows ``r`` through the steps (:func:`reciprocal`). Sine and
cosine: ``n = round(x 2/pi)``, ``r = x - n pi/2`` in two parts (the first exact), odd and even
polynomials on ``|r| <= pi/4`` fitted here, their error bounded on a fine grid with the second
derivative's bound between the points (:func:`fit`), then the quadrant ``n mod 4``.

For speed on the ATmega (about 11,700 cycles a period in the worst case seen): a cheaper
product (:data:`MUL_FAST_ULPS`) where its rounding is shown negligible (:attr:`Builder.fast`),
constants pre-shifted where a product is only ever shifted right (:attr:`Builder.prescale`, a
second walk), and alignment shifts unrolled (:func:`_unrolled`); every bound follows.

The C relies on two implementation-defined behaviours, both two's complement on gcc and clang:
right shifts of negative numbers (the file refuses to compile where they are not arithmetic)
and conversions of unsigned values beyond ``INT32_MAX`` to ``int32_t`` (the left shifts and
``2 - d y`` go through ``uint32_t``). So it gives the same bits on every target; the tests
compare the ATmega328P's bits with the host's, and the host's values with the
double-precision ``omip_period`` within the bounds.

The package, in the order of the work: :mod:`~derive.codegen.fixed_point.arithmetic` (the
values and the walk), :mod:`~derive.codegen.fixed_point.approximations` (reciprocal, sine,
cosine), :mod:`~derive.codegen.fixed_point.translation` (derived expressions into
operations), :mod:`~derive.codegen.fixed_point.period` (each law's design) and
:mod:`~derive.codegen.fixed_point.emission` (the files, from ``templates/omip_fixed*.in``).
"""

from derive.codegen.fixed_point.approximations import (
    COS_DEGREE,
    SIN_DEGREE,
    Fit,
    fit,
    reciprocal,
    sincos,
)
from derive.codegen.fixed_point.arithmetic import (
    ENVELOPE,
    LIMIT,
    MUL_DOC,
    MUL_FAST_CENTRE,
    MUL_FAST_ULPS,
    MUL_ULPS,
    Builder,
    Q,
    frac_for,
)
from derive.codegen.fixed_point.emission import render
from derive.codegen.fixed_point.period import (
    Design,
    Output,
    design,
    envelope,
    lqr_design,
    outer_design,
    values,
)
from derive.codegen.fixed_point.translation import Y_SYM, one_reciprocal, translate

__all__ = [
    "COS_DEGREE",
    "ENVELOPE",
    "LIMIT",
    "MUL_DOC",
    "MUL_FAST_CENTRE",
    "MUL_FAST_ULPS",
    "MUL_ULPS",
    "SIN_DEGREE",
    "Y_SYM",
    "Builder",
    "Design",
    "Fit",
    "Output",
    "Q",
    "design",
    "envelope",
    "fit",
    "frac_for",
    "lqr_design",
    "one_reciprocal",
    "outer_design",
    "reciprocal",
    "render",
    "sincos",
    "translate",
    "values",
]
