"""Truncated power series in one small parameter, by arithmetic on coefficient lists.

``taylor(expr, eps, order)`` returns the coefficients ``[c_0, ..., c_order]`` of the Taylor
expansion of ``expr`` in ``eps`` at 0. It walks the expression tree once and combines
truncated series of the children (sum, product, integer and rational powers, and the
elementary functions the model uses), instead of differentiating the whole expression
``order`` times; on the model's Lagrangian that is the difference between seconds and tens of
seconds. The result is the same mathematics as ``sympy.series`` (tested against it), which in
SymPy 1.14 also silently drops velocity cross terms of that Lagrangian at order 4.
"""

from __future__ import annotations

import sympy as sp

Series = list  # [c_0, ..., c_N] of sympy expressions


def _mul(a: Series, b: Series, n: int) -> Series:
    return [sp.Add(*(a[i] * b[k - i] for i in range(k + 1))) for k in range(n + 1)]


def _compose(coeffs: list[sp.Expr], r: Series, n: int) -> Series:
    """``sum_j coeffs[j] r^j`` for a series ``r`` without constant term."""
    out = [sp.S.Zero] * (n + 1)
    power = [sp.S.One] + [sp.S.Zero] * n
    for j, cj in enumerate(coeffs[: n + 1]):
        if j:
            power = _mul(power, r, n)
        if cj != 0:
            out = [o + cj * p for o, p in zip(out, power, strict=True)]
    return out


def _split(a: Series) -> tuple[sp.Expr, Series]:
    return a[0], [sp.S.Zero, *a[1:]]


def _pow(a: Series, p: sp.Expr, n: int) -> Series:
    """``a^p``: repeated products for natural ``p``, else the binomial series."""
    if p.is_Integer and p >= 0:
        out = [sp.S.One] + [sp.S.Zero] * n
        for _ in range(int(p)):
            out = _mul(out, a, n)
        return out
    c0, r = _split(a)
    if c0 == 0:
        raise ValueError("series of a negative or fractional power of a term that vanishes "
                         "at eps = 0")
    rel = [sp.S.Zero, *(ri / c0 for ri in r[1:])]
    coeffs = [sp.binomial(p, j) for j in range(n + 1)]
    return [c0**p * c for c in _compose(coeffs, rel, n)]


def _function(f: sp.Function, a: Series, n: int) -> Series:
    c0, r = _split(a)
    if f in (sp.sin, sp.cos):
        sin_r = _compose([_sin_coeff(j) for j in range(n + 1)], r, n)
        cos_r = _compose([_cos_coeff(j) for j in range(n + 1)], r, n)
        s0, k0 = sp.sin(c0), sp.cos(c0)
        if f is sp.sin:
            return [s0 * cr + k0 * sr for sr, cr in zip(sin_r, cos_r, strict=True)]
        return [k0 * cr - s0 * sr for sr, cr in zip(sin_r, cos_r, strict=True)]
    if f is sp.tan:
        return _mul(_function(sp.sin, a, n), _pow(_function(sp.cos, a, n), sp.S.NegativeOne, n),
                    n)
    if f is sp.exp:
        e_r = _compose([1 / sp.factorial(j) for j in range(n + 1)], r, n)
        return [sp.exp(c0) * c for c in e_r]
    raise NotImplementedError(f"no series rule for {f}")


def _sin_coeff(j: int) -> sp.Expr:
    return sp.S.Zero if j % 2 == 0 else sp.S.NegativeOne ** ((j - 1) // 2) / sp.factorial(j)


def _cos_coeff(j: int) -> sp.Expr:
    return sp.S.Zero if j % 2 else sp.S.NegativeOne ** (j // 2) / sp.factorial(j)


def taylor(expr: sp.Expr, eps: sp.Symbol, order: int) -> list[sp.Expr]:
    """Coefficients ``[c_0, ..., c_order]`` of ``expr`` in ``eps`` at 0, each expanded."""
    memo: dict[sp.Basic, Series] = {}
    zero = [sp.S.Zero] * order

    def walk(e: sp.Basic) -> Series:
        if e in memo:
            return memo[e]
        if not e.has(eps):
            out = [e, *zero]
        elif e == eps:
            out = [sp.S.Zero, sp.S.One, *zero[1:]] if order else [sp.S.Zero]
        elif e.is_Add:
            parts = [walk(a) for a in e.args]
            out = [sp.Add(*c) for c in zip(*parts, strict=True)]
        elif e.is_Mul:
            out = [sp.S.One, *zero]
            for a in e.args:
                out = _mul(out, walk(a), order)
        elif e.is_Pow:
            if e.exp.has(eps):
                raise NotImplementedError(f"no series rule for eps in an exponent: {e}")
            out = _pow(walk(e.base), e.exp, order)
        elif isinstance(e, sp.Function) and len(e.args) == 1:
            out = _function(e.func, walk(e.args[0]), order)
        else:
            raise NotImplementedError(f"no series rule for {type(e).__name__}: {e}")
        memo[e] = out
        return out

    return [sp.expand(c) for c in walk(sp.sympify(expr))]
