"""Derived SymPy expressions into fixed-point operations (:func:`translate`).

Sums are aligned, products grouped, and the one reciprocal each plane needs is found
(:func:`one_reciprocal`).
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from derive.codegen.fixed_point.arithmetic import Builder, Q, _fraction
from derive.symbolic.clip import Clip
from derive.symbolic.exact_zero import is_zero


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
    elif isinstance(e, sp.Abs):
        out = bld.abs(translate(bld, e.args[0], env, memo, what))
    elif isinstance(e, Clip):  # constant bounds (:mod:`derive.symbolic.clip`)
        low, high = (None if b in (sp.oo, -sp.oo) else _fraction(b) for b in e.bounds)
        out = bld.clip(translate(bld, e.value, env, memo, what), low, high)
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
    absolute = [a for a in e.args if isinstance(a, sp.Abs) and not a.is_number]
    if absolute:  # |x| y = sign(x) (x y): one product shared with x |y| and x y
        plain = sp.Mul(*(a.args[0] if a in absolute else a for a in e.args))
        out = translate(bld, plain, env, memo, what)
        for a in absolute:
            out = bld.negate_if(out, translate(bld, a.args[0], env, memo, what))
        return out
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
