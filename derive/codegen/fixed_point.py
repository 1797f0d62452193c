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
"""

from __future__ import annotations

import itertools
import json
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
import sympy as sp

from derive.codegen import c_library, controller_c
from derive.codegen.banner import BANNER
from derive.control import lqr
from derive.model.robot import Robot
from derive.symbolic.exact_zero import is_zero

LIMIT = 2**31 - 64
"""Largest magnitude a value may reach (in its own scale): headroom for every floor."""

MUL_ULPS = 2
"""``omip_q_mul(a, b)`` is within ``(a b 2^-32 - 2, a b 2^-32 + 2]``: :data:`MUL_DOC`."""

MUL_FAST_CENTRE = 510
"""What ``omip_q_mul_fast`` adds to centre the ten dropped byte products' share."""

MUL_FAST_ULPS = 511
"""``omip_q_mul_fast(a, b)``, from the six byte products with ``i + j >= 4`` plus 510: within
``(a b 2^-32 - 511, a b 2^-32 + 511)`` (the ten dropped are below ``1019.0000001 2^32``; 256
above on average for random operands). For the products whose rounding does not matter:
:attr:`Builder.fast`."""

MUL_DOC = """\
omip_q_mul(a, b): the upper word of the product a b, from the byte products a_i b_j with
i + j >= 3 only (ten of the sixteen, as unsigned bytes), plus 2, and the two sign
corrections -(a < 0) b - (b < 0) a; the six dropped products are below 2.99 2^32 together,
so the floor alone is within (a b 2^-32 - 4, a b 2^-32], and the 2 centres that range:
within (a b 2^-32 - 2, a b 2^-32 + 2] (0.76 above on average for random operands, against
1.25 below without it). The same integer on every target: AVR assembly (the ATmega's MUL)
on __AVR__, the same byte sums in C elsewhere."""

ENVELOPE = {
    "angle": ("angle_limit", "rad", "the tilts and their references"),
    "rate": (10.0, "rad/s", "the tilt rates and their references"),
    "accel": (100.0, "rad/s^2", "the tilt accelerations' references"),
    "lhat": (10.0, "m", "projected into [l_min, l_max] first"),
    "psi": (100.0, "rad", "a firmware unwinds psi and psi_r by the same 2 pi k"),
    "psidot": (20.0, "rad/s", "the heading rate"),
    "velocity": (5.0, "m/s", "the world-frame platform velocity"),
    "dt": (0.1, "s", "the period"),
    "position": (10.0, "m", "the platform's position from its setpoint (the LQR)"),
    "filter_angle": (lambda v: 2 * v["outer_limit"], "rad",
                     "the outer loop's reference, 2 limit (the filter keeps +-limit)"),
    "filter_rate": (lambda v: 2 * v["outer_limit"] * v["outer_wn"], "rad/s",
                    "its rate, 2 limit wn (the filter keeps 0.74 limit wn)"),
}
"""The fixed-point step's input ranges: ``|v| <= bound`` (``dt`` in ``[0, bound]``); the
guard refuses an input outside (``OMIP_FAULT_ENVELOPE``, zero command). A name as bound: the
robot's own value (:func:`derive.codegen.c_library.defaults`); a function: of those values."""

NEWTON_TARGET = 2.0**-30
SEGMENT_RATIO = 1.35


def frac_for(mag: float) -> int:
    """The largest binary point at which ``mag`` stays below :data:`LIMIT` (at most 60)."""
    if mag <= 0:
        return 30
    return min(60, math.floor(math.log2(LIMIT / mag)))


def _ulp(f: int) -> float:
    return 2.0**-f


@dataclass
class Q:
    """One fixed-point value: C expression, binary point, exact interval, error bound."""

    c: str
    f: int
    lo: float
    hi: float
    e: float
    const: Fraction | None = None
    room: int = 0
    """Bits the value could move left (a product's headroom): taken when a product uses it
    (:meth:`Builder.normal`), not by sums, which need no more than the bits it has."""

    @property
    def mag(self) -> float:
        """A bound on the computed value's magnitude."""
        return max(abs(self.lo), abs(self.hi)) + self.e

    @property
    def amax(self) -> float:
        """A bound on the exact value's magnitude."""
        return max(abs(self.lo), abs(self.hi))


def _check(q: Q, what: str) -> Q:
    if q.mag * 2.0**q.f >= LIMIT or q.lo > q.hi or not math.isfinite(q.e):
        raise OverflowError(f"fixed point: {what} does not fit at 2^-{q.f} "
                            f"(|v| <= {q.mag:g})")
    return q


def _pad(lo: float, hi: float) -> tuple[float, float]:
    s = 1e-12 * max(abs(lo), abs(hi)) + 1e-300
    return lo - s, hi + s


def _shift(c: str, k: int, left: bool) -> str:
    """``c << k`` (``left``) or ``c >> k``.

    The left shift goes through ``uint32_t`` (:data:`_RUNTIME`'s ``omip_q_shl``), the right
    one is arithmetic (the floor of ``c 2^-k``). Beyond 8 bits the whole bytes first (byte
    moves), then the rest (floors compose).
    """
    if k == 0:
        return c
    plain = f"omip_q_shl({c}, {k})" if left else f"({c} >> {k})"
    if k > 8 and k % 8 and not c.startswith("INT32_C("):
        return _shift(_shift(c, k - k % 8, left), k % 8, left)
    return f"omip_q_as{'l' if left else 'r'}({c}, {k})" if _unrolled(c, k) else plain


def _shr(c: str, k: int) -> str:
    """``c >> k``: :func:`_shift`."""
    return _shift(c, k, left=False)


def _shl(c: str, k: int) -> str:
    """``c << k``: :func:`_shift`."""
    return _shift(c, k, left=True)


def _unrolled(c: str, k: int) -> bool:
    """Whether a shift goes through ``omip_q_asr`` / ``omip_q_asl``.

    They are unrolled on the ATmega, where avr-gcc's size-optimized loop takes 7 cycles a
    bit: counts 2 to 5 (4 cycles a bit) and 6, 7 (a byte move and 2 or 1 shifts the other
    way) of a value that is not a constant (the compiler folds those); counts 1 and 8 are
    cheap already. About 700 B of flash on the ATmega328P for about 700 cycles a period.
    """
    return k in UNROLLED and not c.startswith("INT32_C(")


UNROLLED = (2, 3, 4, 5, 6, 7)
"""The shift counts :func:`_unrolled` writes out."""


@dataclass
class Builder:
    """Emits C statements and carries every value's interval, error bound and format."""

    lines: list[str] = field(default_factory=list)
    consts: dict[tuple[Fraction, int], str] = field(default_factory=dict)
    count: int = 0
    muls: int = 0
    seen: dict[str, str] = field(default_factory=dict)
    scaled: dict = field(default_factory=dict)
    rounding: bool = False
    """Products rounded to nearest (``omip_q_mul_round``: half a unit, no bias) instead of
    :data:`MUL_DOC`'s: for what l^ integrates, where a bias would drift."""
    prescale: dict[tuple[str, str], int] = field(default_factory=dict)
    """``(constant, operand) -> k``: a product whose every use shifts it right by ``k`` (found
    by :func:`_prescales` on an earlier walk) takes the constant ``k`` bits coarser, so that it
    lands where its uses want it: no shift at run time."""
    const_products: dict[str, tuple[str, str]] = field(default_factory=dict)
    """The local of each product with a constant: ``(constant, operand)``."""
    fast: bool = False
    """Products from six byte products (``omip_q_mul_fast``, :data:`MUL_FAST_ULPS`): where the
    caller has shown that their rounding is far below the error already there."""

    def var(self, expr: str, f: int, lo: float, hi: float, e: float, what: str) -> Q:
        """A new ``int32_t`` local holding ``expr`` (the same C expression: the same local)."""
        if expr in self.seen:
            name = self.seen[expr]
        else:
            name = f"v{self.count}"
            self.count += 1
            self.lines.append(f"const int32_t {name} = {expr};")
            self.seen[expr] = name
        q = _check(Q(name, f, *_pad(lo, hi), e), what)
        q.room = max(0, frac_for(q.mag) - f)
        return q

    def constant(self, value: Fraction | float | sp.Expr, f: int | None = None) -> Q:
        """A constant at the best binary point (or ``f``), with its rounding error."""
        irrational = isinstance(value, sp.Expr) and not sp.sympify(value).is_Rational
        exact = _fraction(value) if isinstance(value, sp.Expr) else Fraction(value)
        f = frac_for(abs(float(exact))) if f is None else f
        raw = round(exact * 2**f)
        e = abs(float(Fraction(raw, 2**f) - exact)) + (1e-38 if irrational else 0.0)
        v = float(exact)
        return _check(Q(f"INT32_C({raw})", f, v, v, e, exact), f"constant {v!r}")

    def mul(self, a: Q, b: Q, what: str = "product", prescale: bool = True) -> Q:
        """``a b``: :data:`MUL_DOC`, then a right shift if the range needs it.

        A constant is taken at its :attr:`prescale` point, unless ``prescale`` is false.
        """
        for x, y in ((a, b), (b, a)):
            if x.const is not None and x.const != 0:
                k = Fraction(abs(x.const))
                if (x.e == 0 and not k.denominator & (k.denominator - 1)
                        and bin(k.numerator).count("1") <= 2):
                    return self._dyadic(y, x.const, what)
                j = math.floor(math.log2(k))
                key = (y.c, y.f, k / Fraction(2) ** j)
                if key in self.scaled:  # y c' done: y c = (y c') 2^j' (exact, a sign free)
                    prev, jp, neg = self.scaled[key]
                    return self._scale(prev, jp - j, neg != (x.const < 0))
                pkey = (x.c, y.c)
                if prescale and self.prescale.get(pkey):  # rounded at the coarser point
                    xq = self.constant(x.const, x.f - self.prescale[pkey])
                    a, b = (xq, y) if x is a else (y, xq)
                out = self._mul(a, b, what)
                self.const_products[out.c] = pkey
                self.scaled[key] = (out, j, x.const < 0)
                return out
        return self._mul(a, b, what)

    def _mul(self, a: Q, b: Q, what: str) -> Q:
        if a is b:
            lo, hi = (0.0 if a.lo <= 0 <= a.hi else min(a.lo**2, a.hi**2)), a.amax**2
        else:
            p = (a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi)
            lo, hi = min(p), max(p)
        e = a.amax * b.e + b.amax * a.e + a.e * b.e
        return self.product(a, b, lo, hi, e, what)

    def product(self, a: Q, b: Q, lo: float, hi: float, e: float, what: str,
                f: int | None = None) -> Q:
        """The C of ``a b`` with exact interval ``[lo, hi]`` and carried error ``e``.

        The product's rounding is added, then it is shifted to ``f`` (default: the finest the
        range allows; a left shift is exact and keeps the next products' bits, a right shift adds
        its rounding).
        """
        a, b = self.normal(a), self.normal(b)
        fp = a.f + b.f - 32
        e += self.ulps() * _ulp(fp)
        if f is None:  # the finest point, but never a left shift here: see Q.room
            f = min(frac_for(max(abs(lo), abs(hi)) + e + _ulp(fp)), fp)
        if f < fp:
            e += (0.5 if self.rounding else 1.0) * _ulp(f)
        self.muls += 1
        if self.rounding:
            prod = f"omip_q_mul_round({a.c}, {b.c})"
            c = prod if f >= fp else _shr(f"({prod} + INT32_C({1 << (fp - f - 1)}))", fp - f)
        else:
            prod = f"omip_q_mul{'_fast' if self.fast else ''}({a.c}, {b.c})"
            c = _shr(prod, fp - f) if f <= fp else prod
        if f > fp:
            c = _shl(c, f - fp)
        return self.var(c, f, lo, hi, e, what)

    def ulps(self) -> float:
        """The rounding of the products now emitted, in units of their last place."""
        return 0.5 if self.rounding else (MUL_FAST_ULPS if self.fast else MUL_ULPS)

    def normal(self, a: Q) -> Q:
        """``a`` moved left by its :attr:`Q.room` (exact; one local however often used)."""
        if a.room <= 0:
            return a
        return self.var(_shl(a.c, a.room), a.f + a.room, a.lo, a.hi, a.e,
                        "normalized")

    def _dyadic(self, a: Q, k: Fraction, what: str) -> Q:
        """``a k`` for ``k = +-(2^i + 2^j)/2^s`` (``K1 = 5``, ``1/2``, ``24``), no product.

        The binary point moves by ``s``, then at most two shifts and an addition.
        """
        num, den = abs(k.numerator), k.denominator
        lo, hi = sorted((a.lo * float(k), a.hi * float(k)))
        moved = Q(a.c, a.f + int(math.log2(den)), a.lo / den, a.hi / den, a.e / den)
        bits = [i for i in range(num.bit_length()) if num >> i & 1]
        f = min(moved.f, frac_for(max(abs(lo), abs(hi)) + moved.e * num + _ulp(moved.f) * num))
        e = (moved.e + (_ulp(f) if f < moved.f else 0.0)) * num
        x = _shr(moved.c, moved.f - f)
        terms = [_shl(x, b) for b in bits]
        expr = " + ".join(terms)
        if k < 0:
            expr = f"-({expr})"
        return self.var(expr, f, lo, hi, e, what)

    def _scale(self, a: Q, k: int, negate: bool) -> Q:
        """``a 2^-k`` (a shift of the binary point: exact), negated if asked."""
        lo, hi = a.lo * 2.0**-k, a.hi * 2.0**-k
        q = Q(a.c, a.f + k, lo, hi, a.e * 2.0**-k)
        return self.neg(q) if negate else q

    def neg(self, a: Q) -> Q:
        """``-a`` (exact: no value reaches ``INT32_MIN``)."""
        return self.var(f"-{a.c}", a.f, -a.hi, -a.lo, a.e, "negation")

    def add(self, a: Q, b: Q, sign: int = 1, what: str = "sum") -> Q:
        """``a + sign b`` at the finer of the two points the sum's range allows."""
        lo = a.lo + (b.lo if sign > 0 else -b.hi)
        hi = a.hi + (b.hi if sign > 0 else -b.lo)
        f0 = min(a.f, b.f)
        e = a.e + b.e
        f = min(f0, frac_for(max(abs(lo), abs(hi), a.amax, b.amax) + e + 2 * _ulp(f0)))
        e += (_ulp(f) if a.f > f else 0.0) + (_ulp(f) if b.f > f else 0.0)
        op = "+" if sign > 0 else "-"
        return self.var(f"{_shr(a.c, a.f - f)} {op} {_shr(b.c, b.f - f)}", f, lo, hi, e, what)

    def at(self, a: Q, f: int) -> Q:
        """``a`` at binary point ``f`` (a right shift adds its floor; a left shift is exact)."""
        if f == a.f:
            return a
        if f < a.f:
            return self.var(_shr(a.c, a.f - f), f, a.lo, a.hi, a.e + _ulp(f), "rescale")
        return self.var(_shl(a.c, f - a.f), f, a.lo, a.hi, a.e, "rescale")

    def raw(self, value: float, f: int, up: bool) -> int:
        """The integer of ``value`` at point ``f``, rounded inwards of a range."""
        x = Fraction(value) * 2**f
        return math.floor(x) if up else math.ceil(x)


def _fraction(e: sp.Expr) -> Fraction:
    """``e`` as a fraction: exact if rational, else its 40-digit decimal.

    The decimal is off by under 1e-38, which :meth:`Builder.constant` adds to the error.
    """
    e = sp.sympify(e)
    if e.is_Rational:
        return Fraction(int(e.p), int(e.q))
    return Fraction(str(sp.N(e, 40)))


# ---------------------------------------------------------------- approximations


def _segments(lo: float, hi: float) -> list[tuple[float, float]]:
    n = max(1, math.ceil(math.log(hi / lo) / math.log(SEGMENT_RATIO)))
    edges = [lo * (hi / lo) ** (i / n) for i in range(n + 1)]
    edges[-1] = hi
    return list(itertools.pairwise(edges))


def _linear_guess(a: float, b: float) -> tuple[float, float]:
    """``(c0, c1)`` of the linear guess ``c0 + c1 d`` of ``1/d`` on ``[a, b]``.

    Its relative error ``1 - d (c0 + c1 d)`` equioscillates at ``a``, ``(a + b)/2``, ``b``.
    """
    c1 = -2.0 / (a * b + (a + b) ** 2 / 4)
    return -c1 * (a + b), c1


def _quad_max(c0: float, c1: float, a: float, b: float) -> float:
    """``max |1 - c0 d - c1 d^2|`` over ``[a, b]`` (endpoints and vertex: exact)."""
    pts = [a, b]
    v = -c0 / (2 * c1)
    if a < v < b:
        pts.append(v)
    return max(abs(1 - c0 * d - c1 * d * d) for d in pts)


def _guess(bld: Builder, d: Q, dlo: float, dhi: float, what: str) -> tuple[Q, float]:
    """The first ``y ~ 1/d`` and ``r``, a bound of ``|1 - d y|``.

    The segment of ``d`` comes from comparisons, then ``y = c0 + c1 d``; ``r`` is the largest
    over the segments (exact: a quadratic), plus the roundings. ``c0`` is written at ``y``'s
    own point (no shift at run time, and half a unit instead of a floor's one).
    """
    segs = _segments(dlo, dhi)
    guesses = [_linear_guess(a, b) for a, b in segs]
    f1 = frac_for(max(abs(g[1]) for g in guesses))
    c1s = [bld.constant(Fraction(c1), f1) for _, c1 in guesses]
    name = f"y{bld.count}"
    bld.count += 1
    edges = [bld.raw(b, d.f, up=True) for _, b in segs[:-1]]
    bld.lines.append(f"int32_t {name}c0, {name}c1;")
    at = len(bld.lines)  # the segments' lines go here, once c0's point is known
    k1 = Q(f"{name}c1", f1, min(g[1] for g in guesses), max(g[1] for g in guesses),
           max(q.e for q in c1s))
    # the segment is chosen by the computed d: the exact d may lie a unit and d's error
    # beyond it
    h = _ulp(d.f) + d.e
    E = max(_quad_max(c0, c1, max(a - h, dlo), min(b + h, dhi))
            for (a, b), (c0, c1) in zip(segs, guesses, strict=True))
    corners = (k1.lo * dlo, k1.hi * dhi, k1.lo * dhi, k1.hi * dlo)
    # fast where its rounding is below a sixteenth of the guess's own error
    bld.fast = MUL_FAST_ULPS * _ulp(k1.f + d.f + d.room - 32) * dhi <= E / 16
    prod = bld.product(k1, d, min(corners), max(corners),
                       k1.amax * d.e + dhi * k1.e + k1.e * d.e, f"{what}: guess")
    bld.fast = False
    fy = min(frac_for(max(abs(g[0]) for g in guesses)), prod.f,
             frac_for((1 + E) / dlo * 1.01))
    c0s = [bld.constant(Fraction(c0), fy) for c0, _ in guesses]
    sets = [f"{name}c0 = {q0.c}; {name}c1 = {q1.c};" for q0, q1 in zip(c0s, c1s, strict=True)]
    bld.lines[at:at] = _bisect(d.c, edges, sets, 0, len(sets) - 1, "")
    # y0's error against c0 + c1 d (exact d), then r0 = |1 - d y0^| <= E + d_max e(y0)
    e_y0 = max(q.e for q in c0s) + prod.e + (_ulp(fy) if prod.f > fy else 0)
    r = E + dhi * e_y0
    y = bld.var(f"{name}c0 + {_shr(prod.c, prod.f - fy)}", fy, (1 - r) / dhi,
                (1 + r) / dlo, 0.0, f"{what}: guess")
    return y, r


def _bisect(x: str, edges: Sequence[int], sets: Sequence[str], lo: int, hi: int,
            indent: str) -> list[str]:
    """C choosing ``sets[i]`` for ``edges[i-1] < x <= edges[i]`` (``lo <= i <= hi``).

    By halving: ``ceil(log2 n)`` comparisons for ``n`` segments.
    """
    if lo == hi:
        return [indent + sets[lo]]
    mid = (lo + hi) // 2
    inner = indent + "    "
    return [f"{indent}if ({x} <= INT32_C({edges[mid]})) {{",
            *_bisect(x, edges, sets, lo, mid, inner), f"{indent}}} else {{",
            *_bisect(x, edges, sets, mid + 1, hi, inner), f"{indent}}}"]


def reciprocal(bld: Builder, d: Q, what: str) -> Q:
    """``1/d`` for ``d`` of positive interval: segment guess, then Newton steps.

    With ``r = |1 - d y|`` for the exact ``d`` and the computed ``y``, one step
    ``y' = y (2 - d^ y)`` (``d^`` the computed ``d``) gives
    ``r' <= r^2 + (1 + r) e_d |y| + (1 + r) eta_1 + d_max eta_2``, ``eta_1``, ``eta_2`` the two
    products' rounding; the result's error is ``r / d_min``.
    """
    dlo, dhi = d.lo - d.e, d.hi + d.e
    if dlo <= 0:
        raise ArithmeticError(f"fixed point: {what}: the divisor's range [{dlo}, {dhi}] "
                              "reaches zero")
    y, r = _guess(bld, d, dlo, dhi, what)
    while r > NEWTON_TARGET:
        ymax = (1 + r) / dlo
        span = r + d.e * ymax + 1e-9  # |1 - d^ y| <= r + e_d |y|
        fq = min(30, frac_for(1 + span))
        fy = frac_for((1 + 2 * r) / dlo * 1.01)
        # the step's roundings at the products' points (the operands as the products take
        # them, moved left by their room): to decide whether it is worth taking
        fp = d.f + d.room + y.f + y.room - 32
        eta1 = MUL_ULPS * _ulp(fp) + (_ulp(fq) if fq < fp else 0.0)
        fp2 = y.f + y.room + fq - 32
        eta2 = MUL_ULPS * _ulp(fp2) + (_ulp(fy) if fy < fp2 else 0.0)
        if r * r + (1 + r) * (d.e * ymax + eta1) + dhi * eta2 > r / 2:
            break  # at the rounding's floor: one more step would not halve r
        # a step whose r^2 is at least the fast products' rounding takes them: its r at most
        # doubles, and the next step squares it
        fast = (1 + r) * MUL_FAST_ULPS * _ulp(fp) + dhi * MUL_FAST_ULPS * _ulp(fp2)
        bld.fast = fast <= r * r
        p = bld.product(d, y, 1 - span, 1 + span, 0.0, f"{what}: d y", fq)
        eta1 = p.e  # the product's own rounding, as emitted
        two = (f"(int32_t)(UINT32_C({1 << (fq + 1)}) - (uint32_t){p.c})")
        q = bld.var(two, fq, 1 - span - eta1, 1 + span + eta1, 0.0, f"{what}: 2 - d y")
        r_new = r * r + (1 + r) * d.e * ymax + (1 + r) * eta1
        y_new = bld.product(y, q, (1 - 2 * r) / dhi, (1 + 2 * r) / dlo, 0.0,
                            f"{what}: Newton step", fy)
        bld.fast = False
        r_new += dhi * y_new.e
        y = Q(y_new.c, y_new.f, (1 - r_new) / dhi, (1 + r_new) / dlo, 0.0)
        r = r_new
    if r > 1e-3:
        raise ArithmeticError(f"fixed point: {what}: Newton's steps stop at r = {r:.3g}")
    return _check(Q(y.c, y.f, *_pad(1 / d.hi, 1 / d.lo), r / dlo), what)


@dataclass(frozen=True)
class Fit:
    """A polynomial in ``u = r^2`` and its proven error bound on ``|r| <= R``."""

    coefficients: tuple[float, ...]
    bound: float


def fit(func: Callable, odd: bool, degree: int, R: float, points: int = 200_001) -> Fit:
    """A polynomial for ``func`` on ``|r| <= R``, with a proven bound on its error.

    Least squares on Chebyshev nodes, then ``max |p - func|`` on a grid of ``points`` plus
    ``h^2/8 max |(p - func)''|`` (the error between grid points, bounded by the second
    derivative: ``|p''|`` summed term by term, ``|func''| <= 1``).
    """
    k = np.arange(4 * degree + 8)
    r = R * np.cos(np.pi * (k + 0.5) / len(k))
    powers = [2 * i + (1 if odd else 0) for i in range(degree // 2 + 1)]
    A = np.stack([r**p for p in powers], axis=1)
    # the leading coefficient is 1 (sin r ~ r, cos r ~ 1): an exact constant in the C
    c = np.linalg.lstsq(A[:, 1:], func(r) - A[:, 0], rcond=None)[0]
    c = np.concatenate([[1.0], c])
    grid = np.linspace(-R, R, points)
    err = np.abs(sum(ci * grid**p for ci, p in zip(c, powers, strict=True)) - func(grid))
    h = grid[1] - grid[0]
    second = sum(abs(ci) * p * (p - 1) * R ** max(p - 2, 0) for ci, p in
                 zip(c, powers, strict=True)) + 1.0
    return Fit(tuple(float(x) for x in c), float(err.max() * (1 + 1e-9)
                                                + h * h / 8 * second + 1e-17))


SIN_DEGREE, COS_DEGREE = 7, 6


def _poly(bld: Builder, r: Q, u: Q, p: Fit, odd: bool, what: str) -> Q:
    """``p(r)`` by Horner in ``u = r^2``: ``c0 + u (c1 + u (c2 + ...))`` (times ``r`` if odd).

    A step's product is :attr:`Builder.fast` where its rounding, times what the later steps
    multiply it by, is below a sixteenth of the fit's own error bound.
    """
    coeffs = p.coefficients
    acc = bld.constant(Fraction(coeffs[-1]))
    for k, c in enumerate(reversed(coeffs[:-1])):
        later = u.amax ** (len(coeffs) - 2 - k) * (r.amax if odd else 1.0)
        fp = acc.f + acc.room + u.f + u.room - 32

        def fast(shift: int, fp: int = fp, later: float = later) -> bool:
            return MUL_FAST_ULPS * _ulp(fp - shift) * later <= p.bound / 16
        pre = bld.prescale.get((acc.c, u.c), 0)  # a constant's coarser point (first step)
        keep = fast(pre) or not fast(0)  # fast, or the shift saved: whichever both allow
        bld.fast = fast(pre if keep else 0)
        prod = bld.mul(acc, u, what, prescale=keep)
        bld.fast = False
        acc = bld.add(prod, bld.constant(Fraction(c)), what=what)
    return bld.mul(acc, r, what) if odd else acc


def _trig_interval(lo: float, hi: float, fn: Callable) -> tuple[float, float]:
    if hi - lo >= 2 * math.pi:
        return -1.0, 1.0
    xs = [lo, hi] + [k * math.pi / 2 for k in range(math.ceil(lo / (math.pi / 2)),
                                                    math.floor(hi / (math.pi / 2)) + 1)]
    vals = [fn(x) for x in xs]
    return min(vals), max(vals)


def sincos(bld: Builder, x: Q, what: str) -> tuple[Q, Q]:
    """``(sin x, cos x)`` in fixed point, with their error bound.

    ``n = round(x 2/pi)`` (two comparisons when ``|x| < 3 pi/4``), ``r = (x - n P1) - n P2``,
    the fitted polynomials on ``r``, the quadrant ``n mod 4``.
    """
    two_pi = bld.constant(Fraction(2 / math.pi), 31)
    fp = x.f + two_pi.f - 32
    n_max = math.floor(x.mag * 2 / math.pi + 0.5 + 1e-6)
    tag = f"n{bld.count}"
    bld.count += 1
    if n_max <= 1:  # |x| < 3 pi/4: n by two comparisons with pi/4
        quarter = math.floor(math.pi / 4 * 2**x.f)
        bld.lines.append(f"const int32_t {tag} = ({x.c} > INT32_C({quarter})) - "
                         f"({x.c} < -INT32_C({quarter}));")
        slack = _ulp(x.f)
    else:
        t = f"omip_q_mul({x.c}, {two_pi.c})"
        if fp > 16:  # the same integer: (t + 2^(fp-1)) >> fp, with the AVR's byte moves first
            inner = f"(({t} >> 16) + INT32_C({1 << (fp - 17)}))"
            bld.lines.append(f"const int32_t {tag} = {_shr(inner, fp - 16)};")
        else:
            half = f"({t} + INT32_C({1 << (fp - 1)}))"
            bld.lines.append(f"const int32_t {tag} = {_shr(half, fp)};")
        bld.muls += 1
        slack = math.pi / 2 * (x.mag * two_pi.e + MUL_ULPS * _ulp(fp))
    fr = frac_for(math.pi / 4 * 1.001 + x.e)
    p1 = round(Fraction(math.pi / 2) * 2**x.f)
    exact_half_pi = Fraction(str(sp.N(sp.pi / 2, 40)))
    p2 = round((exact_half_pi - Fraction(p1, 2**x.f)) * 2**fr)
    delta = abs(float(Fraction(p1, 2**x.f) + Fraction(p2, 2**fr) - exact_half_pi))
    if n_max * p1 >= LIMIT:
        raise OverflowError(f"fixed point: {what}: n P1 does not fit")
    # |x^ 2/pi - n| <= 1/2 + |x| e(2/pi) + 4 ulp(fp): r beyond pi/4 by that times pi/2, by
    # x's own error (the exact r is x - n pi/2) and by n's share of P1 + P2's rounding
    R = math.pi / 4 + slack + x.e + n_max * delta + 1e-12
    if fr < x.f:
        raise OverflowError(f"fixed point: {what}: the argument is finer than 2^-30")
    turn = (f"({tag} > 0 ? {x.c} - INT32_C({p1}) : ({tag} < 0 ? {x.c} + INT32_C({p1}) : "
            f"{x.c}))" if n_max <= 1 else f"({x.c} - {tag} * INT32_C({p1}))")
    r1 = _shl(turn, fr - x.f)
    rr = bld.var(f"{r1} - {tag} * INT32_C({p2})" if p2 else r1, fr, -R, R,
                 x.e + n_max * delta, f"{what}: reduced argument")
    u = bld.mul(rr, rr, f"{what}: r^2")
    sfit = fit(np.sin, True, SIN_DEGREE, R)
    cfit = fit(np.cos, False, COS_DEGREE, R)
    s = _poly(bld, rr, u, sfit, True, f"{what}: sine")
    c = _poly(bld, rr, u, cfit, False, f"{what}: cosine")
    f = min(s.f, c.f, 30)
    s, c = bld.at(s, f), bld.at(c, f)
    out_s, out_c = f"s{bld.count}", f"c{bld.count}"
    bld.count += 1
    bld.lines += [f"int32_t {out_s}, {out_c};",
                  f"switch ({tag} & 3) {{",
                  f"case 0: {out_s} = {s.c}; {out_c} = {c.c}; break;",
                  f"case 1: {out_s} = {c.c}; {out_c} = -{s.c}; break;",
                  f"case 2: {out_s} = -{s.c}; {out_c} = -{c.c}; break;",
                  f"default: {out_s} = -{c.c}; {out_c} = {s.c}; break;",
                  "}"]
    e = max(s.e + sfit.bound, c.e + cfit.bound)  # x's own error is in r's
    slo, shi = _trig_interval(x.lo, x.hi, math.sin)
    clo, chi = _trig_interval(x.lo, x.hi, math.cos)
    return (_check(Q(out_s, f, *_pad(slo, shi), e), f"{what}: sin"),
            _check(Q(out_c, f, *_pad(clo, chi), e), f"{what}: cos"))


# ---------------------------------------------------------------- the derived expressions


def translate(bld: Builder, e: sp.Expr, env: dict, memo: dict, what: str) -> Q:
    """The fixed-point value of the SymPy expression ``e``.

    Symbols (and ``sin``/``cos`` of an angle) come from ``env``, numbers are constants, sums
    and products go pairwise (a negative coefficient a subtraction, terms of one coefficient
    sharing its product: :func:`_grouped`), integer powers are products.
    """
    e = sp.sympify(e)
    if e in memo:
        return memo[e]
    if e in env:
        out = env[e]
    elif e.is_Number or (e.is_number and not e.free_symbols):
        out = bld.constant(e)
    elif e.is_Add:
        out = _sum(bld, e, env, memo, what)
    elif e.is_Mul:
        out = _product(bld, e, env, memo, what)
    elif e.is_Pow and e.exp.is_Integer and e.exp > 0:
        base = translate(bld, e.base, env, memo, what)
        out = base
        for _ in range(int(e.exp) - 1):
            out = bld.mul(out, base, what)
    else:
        raise NotImplementedError(f"fixed point: {what}: no rule for {e}")
    memo[e] = out
    return out


def _sum(bld: Builder, e: sp.Add, env: dict, memo: dict, what: str) -> Q:
    grouped = _grouped(e)
    if grouped is not None:
        parts = [translate(bld, t, env, memo, what) for t in grouped]
        out = parts[0]
        for q in parts[1:]:
            out = bld.add(out, q, 1, what)
        return out
    terms = sorted(e.args, key=sp.default_sort_key)
    first = next((t for t in terms if not t.could_extract_minus_sign()), None)
    if first is None:
        return bld.neg(translate(bld, -e, env, memo, what))
    out = translate(bld, first, env, memo, what)
    for t in terms:
        if t is not first:
            neg = t.could_extract_minus_sign()
            out = bld.add(out, translate(bld, -t if neg else t, env, memo, what),
                          -1 if neg else 1, what)
    return out


def _equals(k: sp.Expr, value: int) -> bool:
    """Whether the number ``k`` is ``value``: a Float too (SymPy: ``Float(1.0) != 1``)."""
    return bool((k - value).is_zero)


def _product(bld: Builder, e: sp.Mul, env: dict, memo: dict, what: str) -> Q:
    coeff = sp.Mul(*(a for a in e.args if a.is_number))
    if not _equals(coeff, 1):
        inner = translate(bld, sp.Mul(*(a for a in e.args if not a.is_number)), env, memo,
                          what)
        return (bld.neg(inner) if _equals(coeff, -1)
                else bld.mul(bld.constant(coeff), inner, what))
    factors = sorted(e.args, key=sp.default_sort_key)
    out = translate(bld, factors[0], env, memo, what)
    for fac in factors[1:]:
        out = bld.mul(out, translate(bld, fac, env, memo, what), what)
    return out


def _grouped(e: sp.Add) -> list[sp.Expr] | None:
    """The terms of ``e`` with one coefficient (up to sign) as one product ``k (a - b ...)``.

    The inner sum's sign is made positive; ``None`` when no two terms share a coefficient.
    """
    groups: dict = {}
    for t in e.args:
        num = sp.Mul(*(a for a in sp.Mul.make_args(t) if a.is_number))
        groups.setdefault(abs(num), []).append(t)
    if not any(len(ts) > 1 and not _equals(k, 1) for k, ts in groups.items()):
        return None
    out = []
    for k, ts in groups.items():
        if len(ts) == 1 or _equals(k, 1):
            out.extend(ts)
            continue
        inner = sp.Add(*(t / k for t in ts))
        sign = -1 if inner.could_extract_minus_sign() else 1
        out.append(sp.Mul(sign * k, sign * inner, evaluate=False))
    return out


Y_SYM = sp.Symbol("Y_inv", positive=True)


def one_reciprocal(exprs: Sequence[sp.Expr]) -> tuple[sp.Expr | None, list[sp.Expr]]:
    """``(D, exprs')``: one reciprocal for every division in ``exprs``.

    Every ``1/d_i`` is written ``Y prod_{j != i} d_j`` with ``Y = 1/D``, ``D = prod d_i``
    (``None`` and ``exprs`` when nothing divides). Checked: ``Y = 1/D`` gives back ``exprs``
    exactly.
    """
    dens = sorted({p.base for e in exprs for p in sp.sympify(e).atoms(sp.Pow)
                   if p.exp == -1}, key=sp.default_sort_key)
    if not dens:
        return None, list(exprs)
    D = sp.Mul(*dens)
    repl = {d**-1: Y_SYM * sp.Mul(*(o for o in dens if o != d)) for d in dens}
    out = [sp.sympify(e).xreplace(repl) for e in exprs]
    for a, b in zip(out, exprs, strict=True):
        if not is_zero(a.subs(Y_SYM, 1 / D) - b):
            raise ArithmeticError("fixed point: the one reciprocal does not give the law back")
        if any(p.exp.is_negative for p in a.atoms(sp.Pow)):
            raise NotImplementedError(f"fixed point: a division left in {a}")
    return D, out


def values(robot: Robot) -> dict:
    """The robot's parameters (exact) by ``omip_params`` field, and its guard's values."""
    return {k: Fraction(str(v)) for k, v in c_library.defaults(robot).items()}


def envelope(robot: Robot) -> dict[str, float]:
    """:data:`ENVELOPE`'s bounds, the robot's own where named."""
    vals = values(robot)
    return {k: float(vals[b]) if isinstance(b, str) else float(b(vals)) if callable(b)
            else float(b) for k, (b, _, _) in ENVELOPE.items()}


@dataclass
class Output:
    """One output of the fixed-point step: C field, binary point, error bound, unit."""

    field: str
    frac: int
    bound: float
    unit: str
    meaning: str


@dataclass
class Design:
    """The fixed-point step: its C pieces and every input's and output's format."""

    inputs: dict[str, tuple[int, float, float]]
    outputs: list[Output]
    plane: Builder
    period: Builder
    notes: list[str]
    accel_frac: int = 0
    """The outer loop's acceleration reference's binary point (``plane_law_known``'s
    ``r[2]``)."""


def _symbol_values(robot: Robot) -> dict:
    vals = values(robot)
    return {sym: sp.Rational(str(vals[name])) for sym, name in controller_c.FIELDS.items()}


STATE_INPUTS = (("alpha", "angle"), ("alphadot", "rate"), ("beta", "angle"),
                ("betadot", "rate"), ("lhat_x", "lhat"), ("lhat_y", "lhat"), ("psi", "psi"),
                ("psidot", "psidot"))
REFERENCE_INPUTS = (("alpha_r[0]", "angle"), ("alpha_r[1]", "rate"), ("alpha_r[2]", "accel"),
                    ("beta_r[0]", "angle"), ("beta_r[1]", "rate"), ("beta_r[2]", "accel"),
                    ("psi_r", "psi"))
OTHER_INPUTS = (("velocity[0]", "velocity"), ("velocity[1]", "velocity"), ("dt", "dt"))
"""The step's inputs (C field, :data:`ENVELOPE` key), in ``omip_q_state``,
``omip_q_reference`` and the arguments."""

PLATFORM_INPUTS = (("x", "position"), ("y", "position"), ("xdot", "velocity"),
                   ("ydot", "velocity"))
"""The LQR's further inputs, ``omip_q_platform``'s fields."""

LQR_INPUTS = (*(i for i in STATE_INPUTS if not i[0].startswith("lhat")), ("psi_r", "psi"),
              *PLATFORM_INPUTS)
"""What ``omip_q_lqr_period`` reads (the guard's inputs): the tilts, their rates, the
heading, the reference heading, the platform's position and velocity."""

FILTER_INPUTS = (("ref_x", "filter_angle"), ("refdot_x", "filter_rate"),
                 ("ref_y", "filter_angle"), ("refdot_y", "filter_rate"))
"""The outer loop's filter, ``omip_q_filter``'s fields."""

OUTER_INPUTS = (*LQR_INPUTS, *FILTER_INPUTS, ("dt", "dt"))
"""What ``omip_q_outer_period`` reads."""


def _input_format(bound: float) -> int:
    return min(30, frac_for(bound * (1 + 1e-9)))


@dataclass
class _Period:
    """What the period's pieces share: the builder, the robot's values, the blocks."""

    bld: Builder
    vals: dict
    env: dict
    fmt: dict
    table: controller_c.Constants
    parts: dict
    subs: dict

    def law(self, e: sp.Expr) -> sp.Expr:
        """A block's expression in the robot's numbers."""
        return self.table.back(e).xreplace(self.subs)

    def inp(self, c: str, key: str) -> Q:
        """The input ``c`` of :data:`ENVELOPE` class ``key``."""
        lo = 0.0 if key == "dt" else -self.env[key]
        return Q(c, self.fmt[key], lo, self.env[key], 0.0)


def _plane(pd: _Period, known_l: sp.Rational | None = None,
           refs: tuple[Q, Q, Q] | None = None) -> tuple[Builder, Q, Q | None, list[str]]:
    """One plane's law as the body of ``plane_law``: ``(builder, F, lhat_dot, notes)``.

    With ``known_l`` the law at that l (folded into the constants, no l^ rate: the outer
    loop's ``plane_law_known``); ``refs`` are the references ``r[0..2]`` as they come in
    (default: the envelope's inputs).
    """
    blk = pd.parts["plane"]
    inv = {v: k for k, v in blk.names.items()}
    fixed = {} if known_l is None else {inv["lhat"]: known_l}
    defs = [(sym, pd.law(e).xreplace(fixed)) for sym, e in blk.definitions]
    outs_law = [pd.law(e).xreplace(fixed) for e in blk.outputs]
    D, rewritten = one_reciprocal([e for _, e in defs] + outs_law)
    outs = rewritten[len(defs):]
    defs = [(sym, e) for (sym, _), e in zip(defs, rewritten, strict=False)]
    bld = Builder(prescale=pd.bld.prescale)
    f_l = pd.fmt["lhat"]
    names = {inv["angle"]: pd.inp("angle", "angle"), inv["rate"]: pd.inp("rate", "rate"),
             **dict(zip((inv["r[0]"], inv["r[1]"], inv["r[2]"]),
                        refs or (pd.inp("r[0]", "angle"), pd.inp("r[1]", "rate"),
                                 pd.inp("r[2]", "accel")), strict=True))}
    if known_l is None:
        names[inv["lhat"]] = Q("lhat", f_l, float(pd.vals["l_min"]), float(pd.vals["l_max"]),
                               _ulp(f_l))  # projected: the clamp's bounds rounded inwards
    ang = inv["angle"]
    names[sp.sin(ang)], names[sp.cos(ang)] = sincos(bld, names[ang], "the tilt's sine and cosine")
    # cos^2 = 1 - sin^2, exactly: the divisor's sin^2 serves, one product fewer
    pythagoras = {sp.cos(ang) ** 2: 1 - sp.sin(ang) ** 2}
    defs = [(sym, e.xreplace(pythagoras)) for sym, e in defs]
    outs = [e.xreplace(pythagoras) for e in outs]
    memo: dict = {}
    notes = []
    if D is not None:
        d = translate(bld, D, names, memo, "the divisor")
        names[Y_SYM] = reciprocal(bld, d, f"1/({sp.sstr(D)})")
        notes.append(f"one reciprocal, of {sp.sstr(D)} in [{d.lo:.4g}, {d.hi:.4g}]")
    for sym, e in defs:
        names[sym] = translate(bld, e, names, memo, str(sym))
    F = translate(bld, outs[0], names, memo, "F")
    if known_l is not None:
        return bld, F, None, notes
    bld.rounding = True  # l^'s rate: integrated, so rounded to nearest
    rate = translate(bld, outs[1], names, memo, "lhat_dot")
    bld.rounding = False
    return bld, F, rate, notes


def _max_abs(bld: Builder, qs: Sequence[Q], f: int) -> Q:
    name = f"w{bld.count}"
    bld.count += 1
    bld.lines.append(f"int32_t {name} = 0;")
    for q in qs:
        bld.lines.append(f"if (omip_q_abs({q.c}) > {name}) {{ {name} = omip_q_abs({q.c}); }}")
    hi = max(q.amax for q in qs)
    return _check(Q(name, f, 0.0, hi, max(q.e for q in qs)), "the largest wheel force")


def _reach(hb, table, subs, fmax: float) -> list[float]:
    """Bounds of ``|F_x|, |F_y|, |N_z|`` and the wheels' when the largest is ``force_max``.

    The wheels are ``A (F_b0, F_b1, N_z)`` (linear: from the derived allocation), so
    ``(F_b, N_z) = A^+ F_w`` and ``|F| <= |F_b0| + |F_b1|``.
    """
    nz, fb0, fb1 = (sym for sym, _ in hb.definitions)  # N_z, F_b0, F_b1
    wheels = [table.back(e).xreplace(subs) for e in hb.outputs[1:]]
    A = np.array([[float(sp.diff(w, v)) for v in (fb0, fb1, nz)] for w in wheels])
    if np.linalg.matrix_rank(A) < 3:
        raise ArithmeticError("fixed point: the wheels do not determine the force and moment")
    G = np.abs(np.linalg.pinv(A)).sum(axis=1) * (1 + 1e-9)
    return [(G[0] + G[1]) * fmax] * 2 + [G[2] * fmax] + [fmax] * len(wheels)


def _clamp_c(c: str, lo: int, hi: int) -> str:
    return f"omip_q_clamp({c}, INT32_C({lo}), INT32_C({hi}))"


def _heading(pd: _Period, F: Sequence[Q], sc: tuple[Q, Q]) -> tuple[Q, list[Q]]:
    """The heading moment and the wheel forces (the body-frame turn and the allocation)."""
    hb = pd.parts["heading"]
    inv = {v: k for k, v in hb.names.items()}
    names = {inv["psi"]: pd.inp("s->psi", "psi"), inv["psidot"]: pd.inp("s->psidot", "psidot"),
             inv["psi_r"]: pd.inp("ref->psi_r", "psi"), inv["F[0]"]: F[0], inv["F[1]"]: F[1],
             inv["sc[0]"]: sc[0], inv["sc[1]"]: sc[1]}
    memo: dict = {}
    for sym, e in hb.definitions:
        names[sym] = translate(pd.bld, pd.law(e), names, memo, str(sym))
    heads = [translate(pd.bld, pd.law(e), names, memo, t)
             for e, t in zip(hb.outputs, hb.targets, strict=True)]
    return heads[0], heads[1:]


def _saturate(pd: _Period, pre: list[Q]) -> list[Q]:
    """``F, N_z`` and the wheel forces scaled down when a wheel is beyond ``force_max``.

    The scale is ``force_max / (largest wheel force)`` (``OMIP_FAULT_SATURATED``), the
    wheels are clamped to ``+-force_max``.

    The scale's relative error is the reciprocal's ``r`` plus roundings; near ``force_max``
    the two branches can part, by at most ``S e_w / force_max`` (``S`` the output's reach,
    :func:`_reach`).
    """
    bld = pd.bld
    fw = min(w.f for w in pre[3:])
    pre = pre[:3] + [bld.at(w, fw) for w in pre[3:]]
    fmax = float(pd.vals["force_max"])
    worst = _max_abs(bld, pre[3:], fw)
    reach = _reach(pd.parts["heading"], pd.table, pd.subs, fmax)
    outs_c = [f"o{i}" for i in range(len(pre))]
    bld.lines.append(f"int32_t {', '.join(outs_c)};")
    bld.lines.append(f"if ({worst.c} > INT32_C({bld.raw(fmax, fw, up=True)})) {{")
    w_lo = fmax - worst.e
    outer = (dict(bld.seen), dict(bld.scaled))  # the branch's locals are its own
    y = reciprocal(bld, Q(worst.c, fw, w_lo, worst.hi, worst.e), "1/(largest wheel force)")
    fmax_q = bld.constant(pd.vals["force_max"])
    q = bld.product(fmax_q, y, fmax / worst.hi, fmax / w_lo, 0.0, "force_max/largest")
    rho = y.e * (w_lo - worst.e) + fmax_q.e / fmax + q.e / (fmax / worst.hi)
    scaled = [bld.product(x, q, -S, S, q.hi * x.e + S * rho, "saturated")
              for x, S in zip(pre, reach, strict=True)]
    fout = [min(a.f, b.f) for a, b in zip(pre, scaled, strict=True)]
    for i, (v, f) in enumerate(zip(scaled, fout, strict=True)):
        c = bld.at(v, f).c
        lim = bld.raw(fmax, f, up=True)
        bld.lines.append(f"{outs_c[i]} = {_clamp_c(c, -lim, lim) if i >= 3 else c};")
    bld.lines += ["status |= OMIP_FAULT_SATURATED;", "} else {"]
    bld.seen, bld.scaled = dict(outer[0]), dict(outer[1])
    for i, (x, f) in enumerate(zip(pre, fout, strict=True)):
        bld.lines.append(f"{outs_c[i]} = {bld.at(x, f).c};")
    bld.lines.append("}")
    bld.seen, bld.scaled = outer
    final = []
    for i, (a, b, f, S) in enumerate(zip(pre, scaled, fout, reach, strict=True)):
        flip = S * (1 + worst.e / fmax) * worst.e / w_lo
        e = max(a.e + (_ulp(f) if f < a.f else 0), b.e + 2 * _ulp(f)) + flip
        lo, hi = (-fmax, fmax) if i >= 3 else (min(a.lo, -S), max(a.hi, S))
        final.append(_check(Q(outs_c[i], f, lo, hi, e), f"saturated output {i}"))
    return final


def _lhat_update(pd: _Period, rates: Sequence[Q]) -> list[Q]:
    """``clamp(l^ + dt l^', l_min, l_max)`` per plane, with products rounded to nearest.

    The step is clamped to the span first, so that the sum keeps l^'s own binary point (no
    bit of the state lost, nothing biased).
    """
    bld, vals = pd.bld, pd.vals
    f_l = pd.fmt["lhat"]
    lmin, lmax = float(vals["l_min"]), float(vals["l_max"])
    lmin_raw, lmax_raw = bld.raw(lmin, f_l, up=False), bld.raw(lmax, f_l, up=True)
    span = lmax - lmin
    dt = pd.inp("dt", "dt")
    out = []
    bld.rounding = True
    for lq, rq in zip(("lx", "ly"), rates, strict=True):
        inc = bld.mul(dt, rq, "dt lhat_dot")
        lim = bld.raw(span, inc.f, up=True)
        step = bld.at(bld.var(_clamp_c(inc.c, -lim, lim), inc.f, max(inc.lo, -span),
                              min(inc.hi, span), inc.e, "the l^ step"), f_l)
        total = bld.var(f"{lq} + {step.c}", f_l, lmin - span, lmax + span,
                        step.e + _ulp(f_l), "l^ + step")
        out.append(bld.var(_clamp_c(total.c, lmin_raw, lmax_raw), f_l, lmin, lmax,
                           total.e + _ulp(f_l), "the new l^"))
    bld.rounding = False
    return out


def _duty(pd: _Period, sc: tuple[Q, Q], wheels: Sequence[Q]) -> tuple[int, list[Q]]:
    """The motor duty cycles at one binary point, clipped to ``[-1, 1]``."""
    bld = pd.bld
    db = pd.parts["duty"]
    inv = {v: k for k, v in db.names.items()}
    names = {inv["v[0]"]: pd.inp("velocity[0]", "velocity"),
             inv["v[1]"]: pd.inp("velocity[1]", "velocity"),
             inv["psidot"]: pd.inp("s->psidot", "psidot"), inv["sc[0]"]: sc[0],
             inv["sc[1]"]: sc[1], **{inv[f"F_w[{i}]"]: w for i, w in enumerate(wheels)}}
    memo: dict = {}
    duties = [translate(bld, pd.law(e), names, memo, t)
              for e, t in zip(db.outputs, db.targets, strict=True)]
    fd = min(*(q.f for q in duties), 29)
    duties = [bld.at(q, fd) for q in duties]
    one = 1 << fd
    for i, q in enumerate(duties):
        bld.lines.append(f"if ({q.c} > INT32_C({one}) || {q.c} < -INT32_C({one})) {{ "
                         f"duty[{i}] = {q.c} > 0 ? INT32_C({one}) : -INT32_C({one}); "
                         f"status |= OMIP_FAULT_SATURATED; }} else {{ duty[{i}] = {q.c}; }}")
    return fd, duties


def _prescales(blds: Sequence[Builder]) -> dict[tuple[str, str], int]:
    """:attr:`Builder.prescale` for another walk.

    The products with a constant whose every use shifts them right by the same ``k``.
    """
    lines = [line for b in blds for line in b.lines]
    out = {}
    for b in blds:
        for name, key in b.const_products.items():
            uses = [line for line in lines if re.search(rf"\b{name}\b", line)
                    and not line.startswith(f"const int32_t {name} = ")]
            n = sum(len(re.findall(rf"\b{name}\b", line)) for line in uses)
            ks = [int(k1 or k2) for line in uses for k1, k2 in
                  re.findall(rf"omip_q_asr\({name}, (\d+)\)|\({name} >> (\d+)\)", line)]
            if n and len(ks) == n and len(set(ks)) == 1:
                out[key] = ks[0]
    return out


def design(robot: Robot) -> Design:
    """The fixed-point period: analysis and C of ``omip_q_period`` for ``robot``.

    Walked twice: the second walk writes the products that the first one only ever shifted
    right with their constants already shifted (:attr:`Builder.prescale`).
    """
    first = _design(robot, {})
    pre = _prescales([first.plane, first.period])
    return _design(robot, pre) if pre else first


def _design(robot: Robot, prescale: dict) -> Design:
    env = envelope(robot)
    fmt = {k: _input_format(v) for k, v in env.items()}
    table, parts = controller_c.blocks(robot)
    pd = _Period(Builder(prescale=prescale), values(robot), env, fmt, table, parts,
                 _symbol_values(robot))
    plane, F1, R1, notes = _plane(pd)
    bld = pd.bld
    bld.count = plane.count  # the period's locals are numbered after the plane law's
    F = [Q(c, F1.f, F1.lo, F1.hi, F1.e) for c in ("Fx", "Fy")]
    rates = [Q(c, R1.f, R1.lo, R1.hi, R1.e) for c in ("rx", "ry")]
    sc = sincos(bld, pd.inp("s->psi", "psi"), "the heading's sine and cosine")
    Nz, wheels = _heading(pd, F, sc)
    final = _saturate(pd, [*F, Nz, *wheels])
    lhat_new = _lhat_update(pd, rates)
    fd, duties = _duty(pd, sc, final[3:])
    n = len(wheels)
    cmd = ["F_x", "F_y", "N_z", *(f"F_w[{i}]" for i in range(n))]
    bld.lines += [f"cmd->{f} = {q.c};" for f, q in zip(cmd, final, strict=True)]
    bld.lines += [f"cmd->{f} = {q.c};" for f, q in
                  zip(("lhat_x", "lhat_y"), lhat_new, strict=True)]
    units = ["N", "N", "N m", *(["N"] * n)]
    meanings = ["world-frame force, x", "world-frame force, y", "heading moment",
                *(f"wheel {i + 1}'s force" for i in range(n))]
    outputs = [Output(f, q.f, q.e, u, m) for f, q, u, m in
               zip(cmd, final, units, meanings, strict=True)]
    outputs += [Output(f, q.f, q.e, "m", f"the new l^, {ax}-plane") for f, q, ax in
                zip(("lhat_x", "lhat_y"), lhat_new, ("x", "y"), strict=True)]
    outputs += [Output(f"duty[{i}]", fd, q.e, "1", f"motor {i + 1}'s duty cycle")
                for i, q in enumerate(duties)]
    inputs = {}
    for field_, key in (*STATE_INPUTS, *REFERENCE_INPUTS, *OTHER_INPUTS):
        inputs[field_] = (fmt[key], 0.0 if key == "dt" else -env[key], env[key])
    plane.lines += [f"*F = {F1.c};", f"*lhat_dot = {R1.c};"]
    return Design(inputs, outputs, plane, bld, notes)


def lqr_design(robot: Robot) -> Design:
    """The fixed-point LQR period (``omip_q_lqr_period``) for ``robot``.

    Per axis ``F = -K (s, angle, s', angle')`` (:func:`derive.control.lqr.lqr_force`) with the
    robot's designed gain (``OMIP_ROBOT_DEFAULTS``' ``lqr_k_*``), then the same heading,
    allocation, saturation and duty cycles as :func:`design` (the motors' back-EMF at the
    platform's velocity). One walk: no prescaled constants.
    """
    env = envelope(robot)
    fmt = {k: _input_format(v) for k, v in env.items()}
    table, parts = controller_c.blocks(robot)
    pd = _Period(Builder(), values(robot), env, fmt, table, parts, _symbol_values(robot))
    bld = pd.bld
    gain = [sp.Rational(str(pd.vals[f"lqr_{n}"])) for n in lqr.LQR_GAINS]
    sym = sp.symbols("s angle v rate", real=True)
    law = lqr.lqr_force(gain, *sym)
    F = []
    for axis, fields in (("x", ("pl->x", "s->alpha", "pl->xdot", "s->alphadot")),
                         ("y", ("pl->y", "s->beta", "pl->ydot", "s->betadot"))):
        kinds = ("position", "angle", "velocity", "rate")
        env_q = {v: pd.inp(c, k) for v, c, k in zip(sym, fields, kinds, strict=True)}
        F.append(translate(bld, law, env_q, {}, f"F_{axis}"))
    sc = sincos(bld, pd.inp("s->psi", "psi"), "the heading's sine and cosine")
    Nz, wheels = _heading(pd, F, sc)
    final = _saturate(pd, [*F, Nz, *wheels])
    fd, duties = _duty(pd, sc, final[3:])
    n = len(wheels)
    cmd = ["F_x", "F_y", "N_z", *(f"F_w[{i}]" for i in range(n))]
    bld.lines += [f"cmd->{f} = {q.c};" for f, q in zip(cmd, final, strict=True)]
    units = ["N", "N", "N m", *(["N"] * n)]
    meanings = ["world-frame force, x", "world-frame force, y", "heading moment",
                *(f"wheel {i + 1}'s force" for i in range(n))]
    outputs = [Output(f, q.f, q.e, u, m) for f, q, u, m in
               zip(cmd, final, units, meanings, strict=True)]
    outputs += [Output(f"duty[{i}]", fd, q.e, "1", f"motor {i + 1}'s duty cycle")
                for i, q in enumerate(duties)]
    inputs = {f: (fmt[k], -env[k], env[k]) for f, k in LQR_INPUTS}
    return Design(inputs, outputs, Builder(), bld, [])


def _outer_reference(pd: _Period, axis: str) -> tuple[Q, Q, Q]:
    """One axis's ``(ref, refdot, refddot)``.

    The command ``clip(-(k_p s + k_v s'), +-limit)`` and the filter's acceleration
    ``wn^2 (command - ref) - 2 zeta wn refdot``.
    """
    bld, vals = pd.bld, pd.vals
    k_p, k_v, wn, zeta, limit = (sp.Rational(str(vals[f"outer_{n}"])) for n in lqr.OUTER)
    s, v, c, r, rd = sp.symbols("s v c r rd", real=True)
    raw = translate(bld, -(k_p * s + k_v * v), {s: pd.inp(f"pl->{axis}", "position"),
                                              v: pd.inp(f"pl->{axis}dot", "velocity")}, {},
                    "the outer loop's command")
    lim = bld.raw(float(limit), raw.f, up=True)  # rounded inwards: within a unit
    clipped = bld.var(_clamp_c(raw.c, -lim, lim), raw.f, max(raw.lo, -float(limit)),
                      min(raw.hi, float(limit)), raw.e + _ulp(raw.f), "the clipped command")
    ref = pd.inp(f"f->ref_{axis}", "filter_angle")
    refdot = pd.inp(f"f->refdot_{axis}", "filter_rate")
    acc = translate(bld, wn**2 * (c - r) - 2 * zeta * wn * rd,
                    {c: clipped, r: ref, rd: refdot}, {}, "the filter's acceleration")
    return ref, refdot, acc


def _integrated(pd: _Period, x: Q, rate: Q, dt: Q, field_: str) -> Q:
    """``x + dt rate`` at ``x``'s binary point, the product rounded to nearest."""
    bld = pd.bld
    bld.rounding = True
    inc = bld.mul(dt, rate, f"dt {field_}'s rate")
    bld.rounding = False
    step = bld.at(inc, x.f)
    return bld.var(f"{x.c} + {step.c}", x.f, x.lo + inc.lo, x.hi + inc.hi, step.e + x.e,
                   f"the next {field_}")


def outer_design(robot: Robot) -> tuple[Design, Builder]:
    """The fixed-point outer loop (``omip_q_outer_period``) and its plane law.

    Per axis the reference of :func:`_outer_reference` into the backstepping law at the
    robot's known ``l`` (``plane_law_known``: l folded into its constants, no l^ rate), then
    the heading, allocation, saturation and duty cycles of :func:`design`, and the filter's
    states after ``dt`` (forward Euler, as the double's). One walk.
    """
    env = envelope(robot)
    fmt = {k: _input_format(v) for k, v in env.items()}
    table, parts = controller_c.blocks(robot)
    pd = _Period(Builder(), values(robot), env, fmt, table, parts, _symbol_values(robot))
    bld = pd.bld
    axes = {a: _outer_reference(pd, a) for a in ("x", "y")}
    accs = [acc for _, _, acc in axes.values()]
    f_acc = min(q.f for q in accs)
    accel = Q("r[2]", f_acc, min(q.lo for q in accs), max(q.hi for q in accs),
              max(q.e for q in accs) + _ulp(f_acc))
    refs = (pd.inp("r[0]", "filter_angle"), pd.inp("r[1]", "filter_rate"), accel)
    plane, F1, _, notes = _plane(pd, known_l=sp.Rational(str(pd.vals["l"])), refs=refs)
    bld.count = max(bld.count, plane.count)
    calls = {"x": ("s->alpha", "s->alphadot", "Fx"), "y": ("s->beta", "s->betadot", "Fy")}
    for a, (ref, refdot, acc) in axes.items():
        angle, rate, out = calls[a]
        bld.lines.append(f"const int32_t r{a}[3] = {{{ref.c}, {refdot.c}, "
                         f"{bld.at(acc, f_acc).c}}};")
        bld.lines.append(f"plane_law_known({angle}, {rate}, r{a}, &{out});")
    F = [Q(c, F1.f, F1.lo, F1.hi, F1.e) for c in ("Fx", "Fy")]
    sc = sincos(bld, pd.inp("s->psi", "psi"), "the heading's sine and cosine")
    Nz, wheels = _heading(pd, F, sc)
    final = _saturate(pd, [*F, Nz, *wheels])
    dt = pd.inp("dt", "dt")
    nxt = {}
    for a, (ref, refdot, acc) in axes.items():
        nxt[f"ref_{a}"] = _integrated(pd, ref, refdot, dt, f"ref_{a}")
        nxt[f"refdot_{a}"] = _integrated(pd, refdot, acc, dt, f"refdot_{a}")
    fd, duties = _duty(pd, sc, final[3:])
    n = len(wheels)
    cmd = ["F_x", "F_y", "N_z", *(f"F_w[{i}]" for i in range(n))]
    bld.lines += [f"cmd->{f} = {q.c};" for f, q in zip(cmd, final, strict=True)]
    bld.lines += [f"next->{f} = {q.c};" for f, q in nxt.items()]
    units = ["N", "N", "N m", *(["N"] * n)]
    meanings = ["world-frame force, x", "world-frame force, y", "heading moment",
                *(f"wheel {i + 1}'s force" for i in range(n))]
    outputs = [Output(f, q.f, q.e, u, m) for f, q, u, m in
               zip(cmd, final, units, meanings, strict=True)]
    outputs += [Output(f"next.{f}", q.f, q.e, "rad" if f.startswith("ref_") else "rad/s",
                       f"the filter's {f} after dt") for f, q in nxt.items()]
    outputs += [Output(f"duty[{i}]", fd, q.e, "1", f"motor {i + 1}'s duty cycle")
                for i, q in enumerate(duties)]
    plane.lines.append(f"*F = {F1.c};")
    inputs = {f: (fmt[k], 0.0 if k == "dt" else -env[k], env[k]) for f, k in OUTER_INPUTS}
    return Design(inputs, outputs, plane, bld, notes, f_acc), plane


# ---------------------------------------------------------------- C


def _avr_byte(k: int) -> str:
    """The register of byte ``k`` of the product in :func:`_avr_product`.

    The upper word (bytes 4-7) ends in r30, r31, r26, r27; a lower byte shares its register
    with the byte three above it, which starts only once the lower one is done.
    """
    return "r27" if k == 7 else ("r26", "r30", "r31")[k % 3]


def _avr_product(name: str, first: int, centre: int) -> str:
    """The ATmega's routine ``name(a, b)``: the upper word of ``a b`` from some byte products.

    The byte products ``a_i b_j`` with ``i + j >= first``.

    Column by column: a product's low byte into byte ``i + j``, its high byte into the next,
    the carry into the one after (the first product moved, not added), in call-clobbered
    registers only (r26, r27, r30, r31: a call saves nothing), byte 7's register serving as
    the zero until column 5 starts it (then r1, cleared after its MUL). With
    ``first = 0`` byte 3 starts at 0x80 (``+ 2^31``: rounding to nearest), otherwise bytes 4
    and 5 start at ``centre``; then the sign corrections ``-(a < 0) b - (b < 0) a``. The same
    sum as the portable C, so the same integer.
    """
    if centre >> 16:
        raise ValueError("the ATmega product: a centre of two bytes at most")
    reg = _avr_byte

    def value(k: int) -> int:  # what byte k starts at: 2^31 (rounding), or the centre
        if first == 0 and k == 3:
            return 0x80
        return centre >> (8 * (k - 4)) & 0xFF if k >= 4 else 0

    def start(k: int) -> str:
        return f"ldi {reg(k)}, 0x{value(k):02X}" if value(k) else f"clr {reg(k)}"

    held = {k for k in (first, first + 1) if k >= 1 and value(k)}  # bytes holding a value
    ops: list[list[str]] = [["clr r27", *(start(k) for k in sorted(held))]]  # r27: the zero
    for col in range(first, 7):
        if col + 2 < 7:
            ops.append([start(col + 2)])
            held.add(col + 2)
        for n, i in enumerate(range(max(0, col - 3), min(3, col) + 1)):
            line = [f"mul %{'ABCD'[i]}0, %{'ABCD'[col - i]}1"]
            carry = col > 0 and col in held
            if col > 0:  # the low byte: added, or moved into a byte not yet started
                line.append(f"{'add' if carry else 'mov'} {reg(col)}, r0")
            if carry or col + 1 in held:
                line.append(f"{'adc' if carry else 'add'} {reg(col + 1)}, r1")
                if col + 2 < 7:
                    line.append(f"adc {reg(col + 2)}, r27")
                elif col + 2 == 7:  # into byte 7: zero still for the column's first product
                    line += ["adc r27, r27"] if n == 0 else ["clr r1", "adc r27, r1"]
            else:
                line.append(f"mov {reg(col + 1)}, r1")
            held.update((col, col + 1))
            ops.append(line)
    w = [reg(k) for k in range(4, 8)]
    ops.append(["clr r1"])
    for x, y, label in (("%D0", "1", "1"), ("%D1", "0", "2")):
        ops.append([f"sbrs {x}, 7", f"rjmp {label}f"])
        ops.append([f"sub {w[0]}, %A{y}"] + [f"sbc {r}, %{'BCD'[n]}{y}"
                                               for n, r in enumerate(w[1:])])
        ops.append([f"{label}:"])
    ops.append([f"movw %A0, {w[0]}", f"movw %C0, {w[2]}"])
    body = "\n".join("        " + " ".join(f'"{o}\\n\\t"' for o in line) for line in ops)
    return f"""__attribute__((noinline)) static int32_t {name}(int32_t a, int32_t b)
{{
    __asm__(
{body}
        : "+r"(a) : "r"(b) : "r0", "r26", "r27", "r30", "r31");
    return a;
}}"""


def _runtime(fast: bool) -> str:
    """The C helpers before the period.

    :data:`_RUNTIME` with the product's description and the ATmega's product routines in
    place, with ``omip_q_mul_fast`` (:data:`MUL_FAST_ULPS`) if the period uses it.
    """
    avr = [("the ATmega's MUL, column by column in call-clobbered registers",
            _avr_product("omip_q_mul", 3, 2))]
    if fast:
        avr.append((f"the six byte products with i + j >= 4, plus {MUL_FAST_CENTRE}",
                    _avr_product("omip_q_mul_fast", 4, MUL_FAST_CENTRE)))
    avr.append((("all sixteen byte products with 2^31 in byte 3, the upper word, the sign "
                 "corrections:\n * exactly floor((a b + 2^31) / 2^32)"),
                _avr_product("omip_q_mul_round", 0, 0)))
    code = "\n\n".join(f"/* {doc} */\n{fn}" for doc, fn in avr)
    portable = (f"\n/* the six byte products with i + j >= 4, plus {MUL_FAST_CENTRE} */\n"
                "static int32_t omip_q_mul_fast(int32_t a, int32_t b)\n{\n"
                f"    return omip_q_upper(a, b, 4, {MUL_FAST_CENTRE}u);\n}}\n") if fast else ""
    flag = "#define OMIP_Q_MUL_FAST 1 /* omip_q_mul_fast is here */\n" if fast else ""
    return (_RUNTIME.replace("@MUL_DOC@", MUL_DOC.replace("\n", "\n * "))
            .replace("@AVR@", flag + "#if defined(__AVR__) && !defined(OMIP_Q_PORTABLE)\n" + code
                     + "\n")
            .replace("@FAST_PORTABLE@", portable))


_RUNTIME = r"""
/* the C needs arithmetic right shifts of negative numbers (gcc, clang): a compile error
 * otherwise */
typedef char omip_q_arithmetic_shift[((-3 >> 1) == -2) ? 1 : -1];

static int32_t omip_q_abs(int32_t x)
{
    return x < 0 ? -x : x;
}

static int32_t omip_q_clamp(int32_t x, int32_t lo, int32_t hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

/* a left shift as unsigned (defined for negative values; the ranges keep it exact) */
#define omip_q_shl(x, k) ((int32_t)((uint32_t)(x) << (k)))

/* omip_q_asr(x, k), omip_q_asl(x, k): x >> k and omip_q_shl(x, k), for k = 2, 3, 4, 6, 7
 * (no other k). On the ATmega unrolled, 4 cycles a bit (avr-gcc's loop for -Os takes 7), and
 * for k = 6, 7 as 8 - k shifts the other way through a fifth byte, then a byte move: the same
 * integers. */
#if defined(__AVR__) && !defined(OMIP_Q_PORTABLE)
#define omip_q_asr(x, k) __extension__({ int32_t t_ = (x); uint8_t s_; __asm__( \
    ".if " #k " >= 6\n\t" "mov %1, %D0\n\t" "lsl %1\n\t" "sbc %1, %1\n\t" \
    ".rept 8 - " #k "\n\t" "lsl %A0\n\t" "rol %B0\n\t" "rol %C0\n\t" "rol %D0\n\t" "rol %1\n\t" \
    ".endr\n\t" "mov %A0, %B0\n\t" "mov %B0, %C0\n\t" "mov %C0, %D0\n\t" "mov %D0, %1\n\t" \
    ".else\n\t" ".rept " #k "\n\t" "asr %D0\n\t" "ror %C0\n\t" "ror %B0\n\t" "ror %A0\n\t" \
    ".endr\n\t" ".endif" : "+r"(t_), "=&r"(s_)); t_; })
#define omip_q_asl(x, k) __extension__({ int32_t t_ = (x); uint8_t s_; __asm__( \
    ".if " #k " >= 6\n\t" "clr %1\n\t" \
    ".rept 8 - " #k "\n\t" "lsr %D0\n\t" "ror %C0\n\t" "ror %B0\n\t" "ror %A0\n\t" "ror %1\n\t" \
    ".endr\n\t" "mov %D0, %C0\n\t" "mov %C0, %B0\n\t" "mov %B0, %A0\n\t" "mov %A0, %1\n\t" \
    ".else\n\t" ".rept " #k "\n\t" "lsl %A0\n\t" "rol %B0\n\t" "rol %C0\n\t" "rol %D0\n\t" \
    ".endr\n\t" ".endif" : "+r"(t_), "=&r"(s_)); t_; })
#else
#define omip_q_asr(x, k) ((x) >> (k))
#define omip_q_asl(x, k) omip_q_shl(x, k)
#endif

/* @MUL_DOC@ */
@AVR@#else
/* the byte products a_i b_j with i + j >= first, the upper word, plus centre, the sign
 * corrections */
static int32_t omip_q_upper(int32_t a, int32_t b, int first, uint32_t centre)
{
    const uint32_t ua = (uint32_t)a, ub = (uint32_t)b;
    uint64_t s = 0;
    uint32_t hi;
    int i, j;
    for (i = 0; i < 4; ++i) {
        for (j = first - i < 0 ? 0 : first - i; j < 4; ++j) {
            s += (uint64_t)((ua >> (8 * i)) & 0xFFu) * ((ub >> (8 * j)) & 0xFFu) << (8 * (i + j));
        }
    }
    hi = (uint32_t)(s >> 32) + centre;
    if (a < 0) {
        hi -= ub;
    }
    if (b < 0) {
        hi -= ua;
    }
    return (int32_t)hi;
}

static int32_t omip_q_mul(int32_t a, int32_t b)
{
    return omip_q_upper(a, b, 3, 2u);
}
@FAST_PORTABLE@
/* the product's upper word rounded to nearest (half a unit), exact: for what l^ integrates */
static int32_t omip_q_mul_round(int32_t a, int32_t b)
{
    const int64_t p = (int64_t)a * (int64_t)b + (INT64_C(1) << 31);
    return (int32_t)(p >> 32);
}
#endif
"""


def _input_doc(d: Design, told: set | None = None) -> list[str]:
    """One comment line per input: format, range, unit; each range's meaning once."""
    keys = dict((*STATE_INPUTS, *REFERENCE_INPUTS, *OTHER_INPUTS, *PLATFORM_INPUTS,
                 *FILTER_INPUTS))
    told, out = set() if told is None else told, []
    for name, (f, lo, hi) in d.inputs.items():
        key = keys[name]
        _, unit, meaning = ENVELOPE[key]
        line = f" *   {name:<14} Q{f:<3} [{lo:g}, {hi:g}] {unit}"
        out.append(line if key in told else f"{line}: {meaning}")
        told.add(key)
    return out


def _output_doc(d: Design) -> list[str]:
    out = []
    for o in d.outputs:
        unit = "" if o.unit == "1" else f" {o.unit}"
        out.append(f" *   {o.field:<14} Q{o.frac:<3} {o.meaning}, within {o.bound:.3g}{unit}")
    return out


def _guard(d: Design) -> str:
    """The envelope test of every input of ``d`` (true: an input is outside)."""
    guard = []
    for fld, (f, lo, hi) in d.inputs.items():
        c = (f"s->{fld}" if fld in dict(STATE_INPUTS) else
             f"pl->{fld}" if fld in dict(PLATFORM_INPUTS) else
             f"f->{fld}" if fld in dict(FILTER_INPUTS) else
             f"ref->{fld}" if fld in dict(REFERENCE_INPUTS) else fld)
        guard.append(f"{c} < INT32_C({math.ceil(lo * 2**f)}) || {c} > INT32_C("
                     f"{math.floor(hi * 2**f)})")
    return "\n        || ".join(guard)


def _fracs(prefix: str, names) -> str:
    return "\n".join(f"#define {prefix}{k.upper().replace('[', '_').replace(']', '')} {f}"
                     for k, f in names)


def render(robot: Robot) -> dict[str, bytes]:
    """``c/omip_fixed.h``, ``c/omip_fixed.c`` and ``c/omip_fixed.json`` for ``robot``.

    Paths are relative to ``generated/``.
    """
    d = design(robot)
    lq = lqr_design(robot)
    ou, known = outer_design(robot)
    n = sum(1 for o in d.outputs if o.field.startswith("F_w"))
    units = {k: u for k, (_, u, _) in ENVELOPE.items()}
    keys = dict((*STATE_INPUTS, *REFERENCE_INPUTS, *OTHER_INPUTS, *PLATFORM_INPUTS,
                 *FILTER_INPUTS))
    vals = values(robot)
    f_l = d.inputs["lhat_x"][0]
    lmin = math.ceil(float(vals["l_min"]) * 2**f_l)
    lmax = math.floor(float(vals["l_max"]) * 2**f_l)
    told: set = set()
    doc_in, doc_out = _input_doc(d, told), _output_doc(d)
    platform = {k: v for k, v in lq.inputs.items() if k in dict(PLATFORM_INPUTS)}
    doc_lqr_in = _input_doc(Design(platform, [], lq.plane, lq.period, []), told)
    doc_lqr_out = _output_doc(lq)
    filt = {k: v for k, v in ou.inputs.items() if k in dict(FILTER_INPUTS)}
    doc_outer_in = _input_doc(Design(filt, [], ou.plane, ou.period, []), told)
    doc_outer_out = _output_doc(ou)
    fracs = _fracs("OMIP_Q_FRAC_", [(k, f) for k, (f, _, _) in d.inputs.items()]
                   + [(k, f) for k, (f, _, _) in (*platform.items(), *filt.items())])
    ofracs = _fracs("OMIP_Q_FRAC_OUT_", [(o.field, o.frac) for o in d.outputs])
    lfracs = _fracs("OMIP_Q_LQR_FRAC_OUT_", [(o.field, o.frac) for o in lq.outputs])
    lfracs += "\n" + _fracs("OMIP_Q_OUTER_FRAC_OUT_", [(o.field.replace(".", "_"), o.frac)
                                                      for o in ou.outputs])
    header = f"""/* {BANNER} */
/* The controller's period in fixed point (omip_period's derived expressions, for the
 * robot's parameters fixed at generation): 32-bit integers only, for microcontrollers
 * without a floating-point unit. Each value is an int32_t V meaning V 2^-Q.
 *
 * Inputs (Q, the range the guard lets through, unit):
{chr(10).join(doc_in)}
 *
 * Outputs (Q, meaning, and the bound on their distance from the exact law at the same
 * inputs, derived by derive/codegen/fixed_point.py for every input in range):
{chr(10).join(doc_out)}
 *
 * Use: fill the state from the sensors (omip_q_from(x, OMIP_Q_FRAC_...) on a host), call
 * omip_q_period every period, and feed cmd.lhat_x and cmd.lhat_y back into the state.
 * Returns a bitwise OR of OMIP_FAULT_* (omip.h's values): OMIP_FAULT_ENVELOPE alone with a
 * zero command (the l^ held, projected) and zero duty cycles, the motors stopped (the
 * fail-safe of omip_period), when an input is outside its range; OMIP_FAULT_PROJECTED,
 * OMIP_FAULT_SATURATED, OMIP_FAULT_NULL (nothing written).
 *
 * omip_q_lqr_period: the LQR of omip.h's OMIP_LAW_LQR with the robot's designed gain, the
 * same heading law, allocation, saturation and duty cycles (the back-EMF at the platform's
 * velocity pl->xdot, pl->ydot). It reads the state's tilts, rates and heading, ref->psi_r
 * and the platform (further inputs:
{chr(10).join(doc_lqr_in)}
 * ), holds l^ (projected), and writes (Q, meaning, bound):
{chr(10).join(doc_lqr_out)}
 * The guard, the status bits and the zero command are omip_q_period's.
 *
 * omip_q_outer_period: the outer loop of OMIP_LAW_OUTER (the robot's gains and known l): per
 * axis the command clip(-(k_p x + k_v xdot), +-limit) through the critically damped filter
 * into the backstepping law, the heading, allocation, saturation and duty cycles, and the
 * filter after dt in *next (feed it back into f; zeros after a fault). Further inputs:
{chr(10).join(doc_outer_in)}
 * Outputs (Q, meaning, bound):
{chr(10).join(doc_outer_out)}
 */
#ifndef OMIP_FIXED_H
#define OMIP_FIXED_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {{
#endif

#define OMIP_Q_N_WHEELS {n}
{fracs}
{ofracs}
{lfracs}

/* a real number in Q f, rounded to nearest (hosts and tests; a firmware scales its sensors) */
#define omip_q_from(x, f) ((int32_t)((x) * (double)(1ULL << (f)) + ((x) < 0 ? -0.5 : 0.5)))
#define omip_q_to(v, f) ((double)(v) / (double)(1ULL << (f)))

typedef struct {{
    int32_t alpha, alphadot, beta, betadot, lhat_x, lhat_y, psi, psidot;
}} omip_q_state;

typedef struct {{
    int32_t alpha_r[3], beta_r[3], psi_r;
}} omip_q_reference;

typedef struct {{
    int32_t F_x, F_y, N_z, F_w[OMIP_Q_N_WHEELS], lhat_x, lhat_y;
}} omip_q_command;

typedef struct {{
    int32_t x, y, xdot, ydot;
}} omip_q_platform;

typedef struct {{
    int32_t ref_x, refdot_x, ref_y, refdot_y;
}} omip_q_filter;

int omip_q_period(const omip_q_state *s, const omip_q_reference *ref,
                  const int32_t velocity[2], int32_t dt, omip_q_command *cmd,
                  int32_t duty[OMIP_Q_N_WHEELS]);

int omip_q_lqr_period(const omip_q_state *s, const omip_q_platform *pl,
                      const omip_q_reference *ref, omip_q_command *cmd,
                      int32_t duty[OMIP_Q_N_WHEELS]);

int omip_q_outer_period(const omip_q_state *s, const omip_q_platform *pl,
                        const omip_q_filter *f, const omip_q_reference *ref, int32_t dt,
                        omip_q_command *cmd, int32_t duty[OMIP_Q_N_WHEELS],
                        omip_q_filter *next);

#ifdef __cplusplus
}}
#endif

#endif /* OMIP_FIXED_H */
"""
    body_plane = "\n".join("    " + ln for ln in d.plane.lines)
    body = "\n".join("    " + ln for ln in d.period.lines)
    body_lqr = "\n".join("    " + ln for ln in lq.period.lines)
    body_outer = "\n".join("    " + ln for ln in ou.period.lines)
    body_known = "\n".join("    " + ln for ln in known.lines)
    guard_c, guard_lqr, guard_outer = _guard(d), _guard(lq), _guard(ou)
    source = f"""/* {BANNER} */
#include "omip_fixed.h"
#include "omip.h"
{_runtime(any("omip_q_mul_fast(" in x for x in d.plane.lines + d.period.lines
              + lq.period.lines + ou.period.lines + known.lines))}
/* One plane's adaptive law (F and the l^ rate): angle Q{d.inputs["alpha"][0]}, rate
 * Q{d.inputs["alphadot"][0]}, lhat Q{f_l} (projected), r = (angle, rate, acceleration)
 * references. */
static void plane_law(int32_t angle, int32_t rate, int32_t lhat, const int32_t r[3],
                      int32_t *F, int32_t *lhat_dot)
{{
{body_plane}
}}

int omip_q_period(const omip_q_state *s, const omip_q_reference *ref,
                  const int32_t velocity[2], int32_t dt, omip_q_command *cmd,
                  int32_t duty[OMIP_Q_N_WHEELS])
{{
    int32_t Fx, Fy, rx, ry, lx, ly;
    int status = OMIP_OK, i;
    if (s == 0 || ref == 0 || velocity == 0 || cmd == 0 || duty == 0) {{
        return OMIP_FAULT_NULL;
    }}
    lx = omip_q_clamp(s->lhat_x, INT32_C({lmin}), INT32_C({lmax}));
    ly = omip_q_clamp(s->lhat_y, INT32_C({lmin}), INT32_C({lmax}));
    if ({guard_c}) {{ /* the envelope: as omip_period, OMIP_FAULT_ENVELOPE alone */
        cmd->F_x = 0;
        cmd->F_y = 0;
        cmd->N_z = 0;
        for (i = 0; i < OMIP_Q_N_WHEELS; ++i) {{
            cmd->F_w[i] = 0;
            duty[i] = 0;
        }}
        cmd->lhat_x = lx;
        cmd->lhat_y = ly;
        return OMIP_FAULT_ENVELOPE;
    }}
    if (lx != s->lhat_x || ly != s->lhat_y) {{
        status |= OMIP_FAULT_PROJECTED;
    }}
    plane_law(s->alpha, s->alphadot, lx, ref->alpha_r, &Fx, &rx);
    plane_law(s->beta, s->betadot, ly, ref->beta_r, &Fy, &ry);
{body}
    return status;
}}

static void zero_command(omip_q_command *cmd, int32_t duty[OMIP_Q_N_WHEELS])
{{
    int i;
    cmd->F_x = 0;
    cmd->F_y = 0;
    cmd->N_z = 0;
    for (i = 0; i < OMIP_Q_N_WHEELS; ++i) {{
        cmd->F_w[i] = 0;
        duty[i] = 0;
    }}
}}

int omip_q_lqr_period(const omip_q_state *s, const omip_q_platform *pl,
                      const omip_q_reference *ref, omip_q_command *cmd,
                      int32_t duty[OMIP_Q_N_WHEELS])
{{
    int32_t velocity[2];
    int status = OMIP_OK;
    if (s == 0 || pl == 0 || ref == 0 || cmd == 0 || duty == 0) {{
        return OMIP_FAULT_NULL;
    }}
    cmd->lhat_x = omip_q_clamp(s->lhat_x, INT32_C({lmin}), INT32_C({lmax}));
    cmd->lhat_y = omip_q_clamp(s->lhat_y, INT32_C({lmin}), INT32_C({lmax}));
    if ({guard_lqr}) {{
        zero_command(cmd, duty);
        return OMIP_FAULT_ENVELOPE;
    }}
    velocity[0] = pl->xdot;
    velocity[1] = pl->ydot;
{body_lqr}
    return status;
}}

/* One plane's backstepping law at the robot's known l (folded into the constants): the
 * outer loop's. angle, rate as plane_law's; r = (reference, its rate, the filter's
 * acceleration at Q{ou.accel_frac}). */
static void plane_law_known(int32_t angle, int32_t rate, const int32_t r[3], int32_t *F)
{{
{body_known}
}}

int omip_q_outer_period(const omip_q_state *s, const omip_q_platform *pl,
                        const omip_q_filter *f, const omip_q_reference *ref, int32_t dt,
                        omip_q_command *cmd, int32_t duty[OMIP_Q_N_WHEELS],
                        omip_q_filter *next)
{{
    int32_t velocity[2], Fx, Fy;
    int status = OMIP_OK;
    if (s == 0 || pl == 0 || f == 0 || ref == 0 || cmd == 0 || duty == 0 || next == 0) {{
        return OMIP_FAULT_NULL;
    }}
    cmd->lhat_x = omip_q_clamp(s->lhat_x, INT32_C({lmin}), INT32_C({lmax}));
    cmd->lhat_y = omip_q_clamp(s->lhat_y, INT32_C({lmin}), INT32_C({lmax}));
    if ({guard_outer}) {{
        zero_command(cmd, duty);
        next->ref_x = 0;
        next->refdot_x = 0;
        next->ref_y = 0;
        next->refdot_y = 0;
        return OMIP_FAULT_ENVELOPE;
    }}
    velocity[0] = pl->xdot;
    velocity[1] = pl->ydot;
{body_outer}
    return status;
}}
"""
    meta = {"_generated": BANNER,
            "about": "omip_fixed.c: each value an int32_t V meaning V 2^-frac; bound: the "
                     "largest distance of an output from the exact law at the same inputs",
            "inputs": {k: {"frac": f, "low": lo, "high": hi, "unit": units[keys[k]]}
                       for k, (f, lo, hi) in d.inputs.items()},
            "outputs": {o.field: {"frac": o.frac, "bound": o.bound, "unit": o.unit,
                                  "meaning": o.meaning} for o in d.outputs},
            "multiplications": {"plane_law": d.plane.muls, "omip_q_period": d.period.muls,
                                "omip_q_lqr_period": lq.period.muls,
                                "plane_law_known": known.muls,
                                "omip_q_outer_period": ou.period.muls},
            "notes": d.notes,
            "lqr": {"inputs": {k: {"frac": f, "low": lo, "high": hi, "unit": units[keys[k]]}
                               for k, (f, lo, hi) in lq.inputs.items()},
                    "outputs": {o.field: {"frac": o.frac, "bound": o.bound, "unit": o.unit,
                                          "meaning": o.meaning} for o in lq.outputs}},
            "outer": {"inputs": {k: {"frac": f, "low": lo, "high": hi, "unit": units[keys[k]]}
                                 for k, (f, lo, hi) in ou.inputs.items()},
                      "outputs": {o.field: {"frac": o.frac, "bound": o.bound, "unit": o.unit,
                                            "meaning": o.meaning} for o in ou.outputs}}}
    return {"c/omip_fixed.h": header.encode(), "c/omip_fixed.c": source.encode(),
            "c/omip_fixed.json": (json.dumps(meta, indent=2, sort_keys=True) + "\n").encode()}
