"""SymPy to C99: one function body per expression list, common subexpressions shared.

The emitted code uses the type ``omip_real`` and the macros ``OMIP_SIN`` ... from
``omip.h`` so that one source builds in double (default) or single precision
(``-DOMIP_SINGLE``). ``OMIP_SIN``, ``OMIP_COS`` and ``OMIP_SINCOS`` (emitted once for every
argument whose sine and cosine are both needed) are the header's own kernel
(``derive.codegen.trig_kernel``) unless built with ``-DOMIP_LIBM_TRIG``. Integer powers up to 4
become products; numbers are cast to ``omip_real``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import sympy as sp
from sympy.printing.c import C99CodePrinter

from derive.symbolic.clip import Clip

_FUNCS = {"sin": "OMIP_SIN", "cos": "OMIP_COS", "tan": "OMIP_TAN", "sqrt": "OMIP_SQRT",
          "atan": "OMIP_ATAN", "atan2": "OMIP_ATAN2", "fabs": "OMIP_FABS",
          "exp": "OMIP_EXP", "log": "OMIP_LOG", "asin": "OMIP_ASIN", "acos": "OMIP_ACOS"}


class _Printer(C99CodePrinter):
    """C99 printer with omip_real literals, macro math and products for small powers."""

    def __init__(self, names: Mapping[sp.Symbol, str]) -> None:
        super().__init__({"user_functions": {}})
        self.math_macros = {}  # M_SQRT1_2 and the like are POSIX, not C99: print numbers
        self.known_functions = {k: v for k, v in _FUNCS.items() if k != "fabs"}
        self.known_functions["Abs"] = "OMIP_FABS"
        self._names = dict(names)

    def _print_Symbol(self, expr: sp.Symbol) -> str:
        return self._names.get(expr, super()._print_Symbol(expr))

    def _print_Float(self, expr: sp.Float) -> str:
        return f"OMIP_R({float(expr)!r})"

    def _print_Rational(self, expr: sp.Rational) -> str:
        return f"(OMIP_R({float(expr.p)!r})/OMIP_R({float(expr.q)!r}))"

    def _print_Integer(self, expr: sp.Integer) -> str:
        return f"OMIP_R({float(expr)!r})"

    def _print_Pi(self, expr: sp.Expr) -> str:
        del expr
        return "OMIP_PI"

    def _print_Pow(self, expr: sp.Pow) -> str:
        base, exp = expr.base, expr.exp
        b = self.parenthesize(base, 100)
        if exp.is_Integer and 0 < abs(int(exp)) <= 4:
            prod = "*".join([b] * abs(int(exp)))
            return f"({prod})" if exp > 0 else f"(OMIP_R(1.0)/({prod}))"
        if exp == sp.S.Half:
            return f"OMIP_SQRT({self._print(base)})"
        if exp == -sp.S.Half:
            return f"(OMIP_R(1.0)/OMIP_SQRT({self._print(base)}))"
        return f"OMIP_POW({self._print(base)}, {self._print(exp)})"

    def _print_Function(self, expr: sp.Function) -> str:
        name = expr.func.__name__
        if name in _FUNCS:
            args = ", ".join(self._print(a) for a in expr.args)
            return f"{_FUNCS[name]}({args})"
        raise TypeError(f"no C translation for {name}")

    def _print_Abs(self, expr: sp.Abs) -> str:
        return f"OMIP_FABS({self._print(expr.args[0])})"

    def _print_Clip(self, expr: Clip) -> str:
        out, (low, high) = self._print(expr.value), expr.bounds
        out = out if low == -sp.oo else f"OMIP_FMAX({out}, {self._print(low)})"
        return out if high == sp.oo else f"OMIP_FMIN({out}, {self._print(high)})"

    def _print_Min(self, expr: sp.Min) -> str:
        return self._pairwise("OMIP_FMIN", expr.args)

    def _print_Max(self, expr: sp.Max) -> str:
        return self._pairwise("OMIP_FMAX", expr.args)

    def _pairwise(self, name: str, args: Sequence[sp.Expr]) -> str:
        out = self._print(args[0])
        for a in args[1:]:
            out = f"{name}({out}, {self._print(a)})"
        return out


def _trig_pairs(exprs: Sequence[sp.Expr]) -> list[tuple[sp.Symbol, sp.Expr]]:
    """Temporaries for the sine and cosine of every argument that has both in ``exprs``.

    Returns ``(sin_i, sin(a_i))`` and ``(cos_i, cos(a_i))`` entries, in a fixed order.
    """
    found = set().union(*(sp.sympify(e).atoms(sp.sin, sp.cos) for e in exprs))
    both = ({f.args[0] for f in found if isinstance(f, sp.sin)}
            & {f.args[0] for f in found if isinstance(f, sp.cos)})
    out = []
    for i, arg in enumerate(sorted(both, key=sp.default_sort_key)):
        out += [(sp.Symbol(f"sin{i}", real=True), sp.sin(arg)),
                (sp.Symbol(f"cos{i}", real=True), sp.cos(arg))]
    return out


def _sincos_partner(expr: sp.Expr, pending: Sequence[tuple[sp.Symbol, sp.Expr]]) -> int | None:
    """Index in ``pending`` of the other half of a sin(a), cos(a) pair, if any.

    Such a pair becomes one ``OMIP_SINCOS`` call.
    """
    if not isinstance(expr, (sp.sin, sp.cos)):
        return None
    want = (sp.cos if isinstance(expr, sp.sin) else sp.sin)(expr.args[0])
    return next((i for i, (_, e) in enumerate(pending) if e == want), None)


def body(exprs: Sequence[sp.Expr], names: Mapping[sp.Symbol, str],
         outputs: Sequence[str], indent: str = "    ",
         definitions: Sequence[tuple[sp.Symbol, sp.Expr]] = ()) -> str:
    """C statements computing ``outputs[i] = exprs[i]``, after ``sympy.cse``.

    ``definitions`` are named intermediates ``(symbol, expression)`` that the expressions
    (and later definitions) use; each becomes a ``const`` temporary named after its symbol,
    placed after what it depends on.
    """
    defs = list(definitions)
    every = [e for _, e in defs] + list(exprs)
    trig = _trig_pairs(every)  # sin(a) and cos(a) both used: one OMIP_SINCOS call
    subs = {f: sym for sym, f in trig}
    replacements, reduced = sp.cse([e.xreplace(subs) for e in every],
                                   symbols=sp.numbered_symbols("t"), optimizations="basic")
    names = dict(names)
    pending = trig + list(replacements) + [(sym, e) for (sym, _), e in
                                           zip(defs, reduced, strict=False)]
    for sym, _ in pending:
        names[sym] = str(sym)
    lines = []
    while pending:  # dependency order, otherwise as listed (deterministic)
        k = next(i for i, (_, e) in enumerate(pending)
                 if not (e.free_symbols & {s for s, _ in pending}))
        sym, sub = pending.pop(k)
        partner = _sincos_partner(sub, pending)
        if partner is None:
            lines.append(f"{indent}const omip_real {sym} = {_Printer(names).doprint(sub)};")
            continue
        other, _ = pending.pop(partner)
        s, c = (sym, other) if isinstance(sub, sp.sin) else (other, sym)
        lines += [f"{indent}omip_real {s}, {c};",
                  f"{indent}OMIP_SINCOS({_Printer(names).doprint(sub.args[0])}, &{s}, &{c});"]
    printer = _Printer(names)
    for out, e in zip(outputs, reduced[len(defs):], strict=True):
        lines.append(f"{indent}{out} = {printer.doprint(e)};")
    return "\n".join(lines)
