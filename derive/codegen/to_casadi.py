"""SymPy to CasADi translation, with common subexpressions shared.

:func:`translate` walks the SymPy tree of each expression and builds the CasADi ``SX``
graph node by node. Expressions are first passed through ``sympy.cse`` so that every
common subexpression becomes one CasADi node, used wherever it appears.

Supported: symbols, integers, rationals, floats, pi, E, +, *, powers (integer powers as
repeated products, ``1/2`` as sqrt), sin, cos, tan, asin, acos, atan, atan2, exp, log, Abs,
sign, sinh, cosh, tanh, Min, Max, Clip (:mod:`derive.symbolic.clip`). Anything
else raises ``TypeError`` naming the node.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import casadi as ca
import sympy as sp

from derive.symbolic.clip import Clip

_UNARY = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.asin: ca.asin, sp.acos: ca.acos,
    sp.atan: ca.atan, sp.exp: ca.exp, sp.log: ca.log, sp.Abs: ca.fabs, sp.sign: ca.sign,
    sp.sinh: ca.sinh, sp.cosh: ca.cosh, sp.tanh: ca.tanh,
}


def _power(base: ca.SX, exp: sp.Expr, conv) -> ca.SX:  # noqa: PLR0911 - one return a case
    if exp.is_Integer:
        n = int(exp)
        if n == 0:
            return ca.SX(1)
        if abs(n) <= 4:  # small integer powers: products (exact, cheap)
            out = base
            for _ in range(abs(n) - 1):
                out = out * base
            return out if n > 0 else 1 / out
        return ca.constpow(base, n)
    if exp == sp.S.Half:
        return ca.sqrt(base)
    if exp == -sp.S.Half:
        return 1 / ca.sqrt(base)
    if exp.is_Rational:
        return ca.power(base, float(exp))
    return ca.power(base, conv(exp))


def _bounded(e: sp.Expr, conv) -> ca.SX:
    """``Clip`` as one or two of ``fmax``/``fmin``, ``Min``/``Max`` pairwise.

    ``Min``/``Max`` of n arguments go pairwise in SymPy's order.
    """
    if e.func is Clip:
        out, (low, high) = conv(e.value), e.bounds
        out = out if low == -sp.oo else ca.fmax(out, float(low))
        return out if high == sp.oo else ca.fmin(out, float(high))
    pair = ca.fmin if e.func is sp.Min else ca.fmax
    args = [conv(a) for a in e.args]
    out = args[0]
    for a in args[1:]:
        out = pair(out, a)
    return out


def translate(exprs: Iterable[sp.Expr], mapping: Mapping[sp.Symbol, ca.SX],
              cse: bool = True,
              definitions: Sequence[tuple[sp.Symbol, sp.Expr]] = ()) -> list[ca.SX]:
    """Translate ``exprs`` to CasADi, replacing each symbol by ``mapping[symbol]``.

    Parameters
    ----------
    exprs : iterable of sympy.Expr
        The expressions.
    mapping : mapping from sympy.Symbol to casadi.SX
        Every free symbol must be present.
    cse : bool
        Extract common subexpressions first (default).
    definitions : sequence of (sympy.Symbol, sympy.Expr)
        Named intermediates used by ``exprs`` (and by later definitions); translated once,
        where first needed, sharing subexpressions with everything else.
    """
    exprs = [sp.sympify(e) for e in exprs]
    env: dict[sp.Basic, ca.SX] = dict(mapping)
    cache: dict[sp.Basic, ca.SX] = {}
    pending: dict[sp.Basic, sp.Expr] = {}  # named intermediates, converted on first use

    def conv(e: sp.Basic) -> ca.SX:
        if e in env:
            return env[e]
        if e in cache:
            return cache[e]
        out = _convert(e)
        cache[e] = out
        return out

    def _convert(e: sp.Basic) -> ca.SX:  # noqa: PLR0911, PLR0912 - one branch per node type
        if e.is_Symbol:
            if e in pending:
                env[e] = conv(pending.pop(e))
                return env[e]
            raise KeyError(f"no CasADi value for symbol {e}")
        if e.is_Integer or e.is_Rational or e.is_Float:
            return ca.SX(float(e))
        if e is sp.pi:
            return ca.SX(float(sp.pi))
        if e is sp.E:
            return ca.SX(float(sp.E))
        if e.is_Add:
            terms = [conv(a) for a in e.args]
            out = terms[0]
            for term in terms[1:]:
                out = out + term
            return out
        if e.is_Mul:
            num, den = [], []
            for a in e.args:  # collect negative integer powers into one division
                if a.is_Pow and a.exp.is_Integer and a.exp < 0:
                    den.append(_power(conv(a.base), -a.exp, conv))
                else:
                    num.append(conv(a))
            out = num[0] if num else ca.SX(1)
            for f in num[1:]:
                out = out * f
            if den:
                d = den[0]
                for f in den[1:]:
                    d = d * f
                out = out / d
            return out
        if e.is_Pow:
            return _power(conv(e.base), e.exp, conv)
        if e.func in _UNARY:
            return _UNARY[e.func](conv(e.args[0]))
        if e.func is sp.atan2:
            return ca.atan2(conv(e.args[0]), conv(e.args[1]))
        if e.func in (Clip, sp.Min, sp.Max):
            return _bounded(e, conv)
        raise TypeError(f"cannot translate {e.func.__name__} node to CasADi: {e}")

    defs = list(definitions)
    exprs = [e for _, e in defs] + exprs
    if cse:
        replacements, exprs = sp.cse(exprs, symbols=sp.numbered_symbols("_cse"),
                                     optimizations="basic")
        pending.update(replacements)
    pending.update((sym, e) for (sym, _), e in zip(defs, exprs, strict=False))
    return [conv(e) for e in exprs[len(defs):]]
