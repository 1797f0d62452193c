"""The reciprocal, the sine and the cosine in fixed point, with their error bounds.

A reciprocal is a linear guess on geometric segments, then Newton steps
(:func:`reciprocal`); sine and cosine are fitted polynomials on the reduced argument with
the quadrant restored (:func:`fit`, :func:`sincos`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction

import mpmath
import numpy as np
import sympy as sp

from derive.codegen.fixed_point.arithmetic import (
    LIMIT,
    MUL_FAST_ULPS,
    MUL_ULPS,
    NEWTON_TARGET,
    SEGMENT_RATIO,
    Builder,
    Q,
    _check,
    _pad,
    _shl,
    _shr,
    _ulp,
    frac_for,
)


def _segments(lo: float, hi: float, ratio: float) -> list[tuple[float, float]]:
    n = max(1, math.ceil(math.log(hi / lo) / math.log(ratio)))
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


def _guess(bld: Builder, d: Q, dlo: float, dhi: float, what: str,
           ratio: float) -> tuple[Q, float]:
    """The first ``y ~ 1/d`` and ``r``, a bound of ``|1 - d y|``.

    The segment of ``d`` comes from comparisons, then ``y = c0 + c1 d``; ``r`` is the largest
    over the segments (exact: a quadratic), plus the roundings. ``c0`` is written at ``y``'s
    own point (no shift at run time, and half a unit instead of a floor's one).
    """
    segs = _segments(dlo, dhi, ratio)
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
    # the analysis takes each segment apart, and each again into pieces (an interval Newton
    # step over a whole segment loses y ~ 1/d)
    n = max(1, math.ceil(math.log(ratio) / math.log(ANALYSIS_PIECE_RATIO) - 1e-9))
    pieces = [e0 + (e1 - e0) * k // n
              for e0, e1 in itertools.pairwise([bld.raw(dlo, d.f, up=False), *edges,
                                                bld.raw(dhi, d.f, up=True)])
              for k in range(1, n)]
    bld.lines[at:at] = [*analysis_split(d.c, [*edges, *pieces], "<="),
                        *_bisect(d.c, edges, sets, 0, len(sets) - 1, "")]
    # y0's error against c0 + c1 d (exact d), then r0 = |1 - d y0^| <= E + d_max e(y0)
    e_y0 = max(q.e for q in c0s) + prod.e + (_ulp(fy) if prod.f > fy else 0)
    r = E + dhi * e_y0
    y = bld.var(f"{name}c0 + {_shr(prod.c, prod.f - fy)}", fy, (1 - r) / dhi,
                (1 + r) / dlo, 0.0, f"{what}: guess")
    return y, r


ANALYSIS_PIECE = math.pi / 64
"""The widest piece of an angle's range [rad] an analysis takes apart (:func:`analysis_split`):
the tilts' polynomials, evaluated by intervals over one piece, stay within the headroom their
formats leave."""

ANALYSIS_MARGIN = 1 / 16
"""Around each point where the heading's quadrant ``n`` changes, a piece of this fraction of
a quadrant either way: there ``n`` is one of two, and ``x - n pi/2`` stays within
``pi/4 (1 + 2 ANALYSIS_MARGIN)``; elsewhere ``n`` is one value."""


ANALYSIS_PIECE_RATIO = 1.08
"""The widest ratio of a piece of a reciprocal's divisor an analysis takes apart: each guess
segment in as many pieces as it takes (one at :data:`~derive.codegen.fixed_point.arithmetic.
SEGMENT_RATIO`, three at :data:`~derive.codegen.fixed_point.arithmetic.COARSE_SEGMENT_RATIO`):
over one, Eva's interval Newton step keeps ``y ~ 1/d``."""


def analysis_split(x: str, points: Sequence[int], op: str = "<") -> list[str]:
    """ACSL ``split`` annotations (comments to a compiler), three a line.

    Frama-C's Eva analyses each piece of ``x``'s range between two ``points`` apart (``x op
    point`` for each point), so that an interval evaluation over one piece keeps what is true
    of it. They must come before a statement.
    """
    notes = [f"/*@ split {x} {op} {p}; */" for p in sorted(set(points))]
    return [" ".join(notes[i:i + 3]) for i in range(0, len(notes), 3)]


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


def reciprocal(bld: Builder, d: Q, what: str, ratio: float = SEGMENT_RATIO) -> Q:
    """``1/d`` for ``d`` of positive interval: segment guess, then Newton steps.

    With ``r = |1 - d y|`` for the exact ``d`` and the computed ``y``, one step
    ``y' = y (2 - d^ y)`` (``d^`` the computed ``d``) gives
    ``r' <= r^2 + (1 + r) e_d |y| + (1 + r) eta_1 + d_max eta_2``, ``eta_1``, ``eta_2`` the two
    products' rounding; the result's error is ``r / d_min``. ``ratio``: of the guess's
    segments (finer: more comparisons and code, fewer steps).
    """
    dlo, dhi = d.lo - d.e, d.hi + d.e
    if dlo <= 0:
        raise ArithmeticError(f"fixed point: {what}: the divisor's range [{dlo}, {dhi}] "
                              "reaches zero")
    y, r = _guess(bld, d, dlo, dhi, what, ratio)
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


def _taylor(grid: np.ndarray, odd: bool) -> np.ndarray:
    """``sin`` (odd) or ``cos`` on ``|grid| < 1`` by their Taylor series to the 26th power.

    Only IEEE products and sums, element by element: the same bits with any numpy, BLAS or
    CPU (numpy's own ``sin`` differs in the last bits between versions and SIMD widths). The
    series' truncation is below 1e-26 here; its rounding a few ulps, as libm's.
    """
    u = grid * grid
    terms = [(-1) ** k / math.factorial(2 * k + (1 if odd else 0)) for k in range(14)]
    acc = np.full_like(grid, terms[-1])
    for t in reversed(terms[:-1]):
        acc = acc * u + t
    return acc * grid if odd else acc


def fit(odd: bool, degree: int, R: float, points: int = 200_001) -> Fit:
    """A polynomial for ``sin`` (odd) or ``cos`` on ``|r| <= R``, with a proven error bound.

    Least squares on Chebyshev nodes (in mpmath at 40 digits), then ``max |p - func|`` on a
    grid of ``points`` plus ``h^2/8 max |(p - func)''|`` (the error between grid points,
    bounded by the second derivative: ``|p''|`` summed term by term, ``|func''| <= 1``). Every
    step is exact or an IEEE operation (:func:`_taylor`), so the bits do not depend on the
    numerical libraries installed: the generated tree is the same wherever it is made.
    """
    if not 0 < R < 1:
        raise ArithmeticError(f"fixed point: a fit on |r| <= {R!r} is outside (0, 1)")
    n = 4 * degree + 8
    powers = [2 * i + (1 if odd else 0) for i in range(degree // 2 + 1)]
    with mpmath.workdps(40):
        nodes = [mpmath.mpf(float(R * mpmath.cos(mpmath.pi * (k + 0.5) / n))) for k in range(n)]
        func = mpmath.sin if odd else mpmath.cos
        # the leading coefficient is 1 (sin r ~ r, cos r ~ 1): an exact constant in the C
        A = mpmath.matrix([[r**p for p in powers[1:]] for r in nodes])
        b = mpmath.matrix([func(r) - r ** powers[0] for r in nodes])
        c = [1.0, *(float(v) for v in mpmath.qr_solve(A, b)[0])]
    grid = np.linspace(-R, R, points)
    u = grid * grid
    power, poly = (grid.copy() if odd else np.ones_like(grid)), np.zeros_like(grid)
    for ci in c:
        poly = poly + ci * power
        power = power * u
    err = np.abs(poly - _taylor(grid, odd))
    h = grid[1] - grid[0]
    second = sum(abs(ci) * p * (p - 1) * R ** max(p - 2, 0) for ci, p in
                 zip(c, powers, strict=True)) + 1.0
    return Fit(tuple(c), float(err.max() * (1 + 1e-9) + h * h / 8 * second + 1e-17))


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


def _angle_pieces(x: Q, n_max: int) -> list[int]:
    """Where an analysis takes the range of :func:`sincos`'s argument apart.

    Within ``3 pi/4`` (``n`` by comparisons): at ``+-pi/4`` and every :data:`ANALYSIS_PIECE`.
    Wider: either side of each point where ``n`` changes, :data:`ANALYSIS_MARGIN` of a quadrant
    away, so that ``n`` is one value in each piece or one of two in a narrow one.
    """
    lo_raw, hi_raw = math.ceil(x.lo * 2**x.f), math.floor(x.hi * 2**x.f)
    if n_max <= 1:
        quarter = math.floor(math.pi / 4 * 2**x.f)
        pieces = math.ceil((x.hi - x.lo) / ANALYSIS_PIECE)
        return [-quarter, quarter + 1, *(lo_raw + (hi_raw - lo_raw) * k // pieces
                                         for k in range(1, pieces))]
    turns = [(k + 0.5 + side * ANALYSIS_MARGIN) * math.pi / 2 * 2**x.f
             for k in range(-n_max - 1, n_max + 1) for side in (-1, 1)]
    return [round(p) for p in turns if lo_raw < p < hi_raw]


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
        n_c = f"({x.c} > INT32_C({quarter})) - ({x.c} < -INT32_C({quarter}))"
        slack = _ulp(x.f)
    else:
        t = f"omip_q_mul({x.c}, {two_pi.c})"
        if fp > 16:  # the same integer: (t + 2^(fp-1)) >> fp, with the AVR's byte moves first
            inner = f"(({t} >> 16) + INT32_C({1 << (fp - 17)}))"
            n_c = _shr(inner, fp - 16)
        else:
            n_c = _shr(f"({t} + INT32_C({1 << (fp - 1)}))", fp)
        bld.muls += 1
        slack = math.pi / 2 * (x.mag * two_pi.e + MUL_ULPS * _ulp(fp))
    if x.c.isidentifier():  # the function's argument: the analysis takes its range apart
        bld.lines += [f"int32_t {tag};", *analysis_split(x.c, _angle_pieces(x, n_max)),
                      f"{tag} = {n_c};"]
    else:
        bld.lines.append(f"const int32_t {tag} = {n_c};")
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
    sfit = fit(True, SIN_DEGREE, R)
    cfit = fit(False, COS_DEGREE, R)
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
