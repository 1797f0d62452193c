"""Deciding whether an expression is identically zero: proof first, numbers second.

``zero_check`` tries exact simplification; if that does not reach 0 it evaluates the
expression at random points with 50 significant digits. The result records which of the two
settled it, so the verification report can say how each equation was checked.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

import sympy as sp
from sympy.physics.mechanics import dynamicsymbols

DIGITS = 50
ZERO_TOL = sp.Float(10) ** -35


@dataclass(frozen=True)
class ZeroCheck:
    """Outcome of :func:`zero_check`.

    ``proved`` is True when simplification reached 0; ``zero`` is True when the expression is
    zero (proved, or zero to ``ZERO_TOL`` at every sample); ``point`` and ``value`` give a
    counterexample when it is not.
    """

    zero: bool
    proved: bool
    method: str
    point: dict | None = None
    value: sp.Expr | None = None


def _sample_point(free: list[sp.Basic], rng: random.Random) -> dict:
    point = {}
    for s in free:
        lo, hi = (0.05, 2.0) if getattr(s, "is_positive", False) else (-1.2, 1.2)
        point[s] = sp.Rational(round(rng.uniform(lo, hi) * 10**6), 10**6)
    return point


def to_plain(expr: sp.Expr) -> tuple[sp.Expr, dict]:
    """Replace functions of time and their derivatives by plain symbols (for numerics)."""
    reps: dict = {}
    atoms = sorted(expr.atoms(sp.Derivative), key=lambda d: -sum(c for _, c in d.variable_count))
    for i, dv in enumerate(atoms):
        reps[dv] = sp.Symbol(f"_d{i}_{dv.expr.func}", real=True)
    expr = expr.subs(reps)
    funcs = {f for f in expr.atoms(sp.Function) if f.args and f.args[0] == dynamicsymbols._t}
    freps = {f: sp.Symbol(f"_f_{f.func}", real=True) for f in funcs}
    return expr.subs(freps), {**reps, **freps}


def evaluate(expr: sp.Expr, point: dict) -> sp.Expr:
    """Evaluate with ``DIGITS`` significant digits."""
    return sp.N(expr.subs(point), DIGITS)


def zero_check(expr: sp.Expr, samples: int = 6, seed: int = 0, simplify: bool = True) -> ZeroCheck:
    """Decide whether ``expr`` is identically zero."""
    expr = sp.sympify(expr)
    if simplify:
        s = sp.simplify(expr)
        if s == 0:
            return ZeroCheck(zero=True, proved=True, method="simplifies to 0")
        expr_n = s
    else:
        expr_n = expr
    plain, _ = to_plain(expr_n)
    free = sorted(plain.free_symbols, key=str)
    rng = random.Random(seed)
    for _ in range(samples):
        pt = _sample_point(free, rng)
        val = evaluate(plain, pt)
        if not val.is_number or abs(val) > ZERO_TOL:
            return ZeroCheck(zero=False, proved=False, method="counterexample",
                             point=pt, value=val)
    return ZeroCheck(zero=True, proved=False,
                     method=f"zero to 1e-35 at {samples} random points ({DIGITS} digits)")
