"""Fixed-point values and the walk that builds them: formats, intervals, error bounds.

:class:`Q` is one value (its C expression, binary point, exact interval and error bound);
:class:`Builder` walks a computation once, emitting C lines and carrying every bound
(:data:`LIMIT`, :data:`MUL_ULPS` ... are the arithmetic's constants).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import sympy as sp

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
robot's own value (:func:`derive.codegen.spec.defaults`); a function: of those values."""

NEWTON_TARGET = 2.0**-30
SEGMENT_RATIO = 1.06
"""The ratio of a reciprocal's guess segments (:func:`~derive.codegen.fixed_point.
approximations.reciprocal`): fine enough that one Newton step reaches the products' rounding
(a guess within 2.2e-4, a step within 5e-8), so each reciprocal takes one step, two products
fewer than at 1.35's two, for a few more comparisons (the segment by halving)."""
COARSE_SEGMENT_RATIO = 1.2
"""The saturation's reciprocal's: its divisor spans a factor of some 76, 74 segments at
:data:`SEGMENT_RATIO` against 24 here (2 KB less of the ATmega's flash, for about 160 cycles
on the paper's robot: a second Newton step)."""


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
            prod = (f"omip_q_sq({a.c})" if a is b and not self.fast
                    else f"omip_q_mul{'_fast' if self.fast else ''}({a.c}, {b.c})")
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
        if len(bits) == 2 and x != moved.c:  # the shifted operand once, then 2^b1 from 2^b0
            x = self.var(x, f, moved.lo, moved.hi, e / num, "shifted").c
        if len(bits) == 2 and bits[0]:
            t = self.var(_shl(x, bits[0]), f, moved.lo * 2**bits[0], moved.hi * 2**bits[0],
                         e / num * 2**bits[0], "shifted").c
            expr = f"{t} + {_shl(t, bits[1] - bits[0])}"
        else:
            expr = " + ".join(_shl(x, b) for b in bits)
        if k < 0:
            expr = f"-({expr})"
        return self.var(expr, f, lo, hi, e, what)

    def _scale(self, a: Q, k: int, negate: bool) -> Q:
        """``a 2^-k`` (a shift of the binary point: exact), negated if asked."""
        lo, hi = a.lo * 2.0**-k, a.hi * 2.0**-k
        q = Q(a.c, a.f + k, lo, hi, a.e * 2.0**-k)
        return self.neg(q) if negate else q

    def abs(self, a: Q) -> Q:
        """``|a|`` (exact; 1-Lipschitz, so the error stays ``a``'s)."""
        lo = 0.0 if a.lo <= 0.0 <= a.hi else min(abs(a.lo), abs(a.hi))
        return self.var(f"({a.c} < 0 ? -{a.c} : {a.c})", a.f, lo, a.amax, a.e, "absolute value")

    def negate_if(self, a: Q, x: Q) -> Q:
        """``a`` negated where ``x < 0``: ``|x| y`` from the product ``x y`` (exact).

        With ``a`` the computed ``x y``, the result is ``|x~| y~`` up to ``a``'s rounding,
        whose distance from ``|x| y`` is within the product's bound (``||x~| - |x|| <=
        |x~ - x|``): the error stays ``a``'s.
        """
        return self.var(f"({x.c} < 0 ? -{a.c} : {a.c})", a.f, -a.amax, a.amax, a.e,
                        "conditional negation")

    def clip(self, a: Q, low: Fraction | None, high: Fraction | None) -> Q:
        """``a`` clamped to ``[low, high]``.

        The bounds are constants representable at ``a``'s point; either may be None. Clamping
        never moves two values apart, so the error stays ``a``'s.
        """
        bounds = []
        for v in (low, high):
            if v is None:
                bounds.append(None)
                continue
            raw = v * 2**a.f
            if raw.denominator != 1:
                raise ArithmeticError(f"fixed point: the bound {v} is not a value at 2^-{a.f}")
            bounds.append(int(raw))
        lo, hi = a.lo, a.hi
        if low is not None:
            lo, hi = max(lo, float(low)), max(hi, float(low))
        if high is not None:
            lo, hi = min(lo, float(high)), min(hi, float(high))
        if bounds[0] is not None and bounds[1] is not None:
            expr = f"omip_q_clamp({a.c}, INT32_C({bounds[0]}), INT32_C({bounds[1]}))"
        elif bounds[0] is not None:
            expr = f"({a.c} < INT32_C({bounds[0]}) ? INT32_C({bounds[0]}) : {a.c})"
        else:
            expr = f"({a.c} > INT32_C({bounds[1]}) ? INT32_C({bounds[1]}) : {a.c})"
        return self.var(expr, a.f, lo, hi, a.e, "clamp")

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
