"""Verdicts and the mathematical comparisons behind them."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import sympy as sp

from derive import symbols as S
from derive.identity import ZeroCheck, is_zero, zero_check
from derive.series import taylor


class Kind(Enum):
    """The four possible verdicts of a printed equation."""

    EXACT = "holds exactly"
    ASSUMPTION = "holds under assumption"
    FIRST_ORDER = "holds to first order"
    FAILS = "does not hold"


ASSUMPTIONS = {
    "1": "(1) alpha, beta << 1",
    "2": "(2) mass concentrated at the COG",
    "3": "(3) no friction, no rod inertia about the COG (I = c = k = 0)",
}


@dataclass(frozen=True)
class Verdict:
    """The verdict on one printed equation.

    ``assumption`` names what "holds under assumption" needs (a key of ``ASSUMPTIONS`` or
    a sentence); ``correct`` is the correct form and ``counterexample`` a numeric
    counterexample when the equation does not hold.
    """

    key: str
    kind: Kind
    method: str
    assumption: str = ""
    detail: str = ""
    correct: str = ""
    counterexample: str = ""
    checks: tuple[ZeroCheck, ...] = field(default=(), repr=False)

    @property
    def label(self) -> str:
        """The verdict in words, e.g. 'holds under assumption (3) ...'."""
        if self.kind is Kind.ASSUMPTION:
            return f"holds under assumption {ASSUMPTIONS.get(self.assumption, self.assumption)}"
        return self.kind.value


def residual(eq: sp.Eq) -> sp.Expr:
    """``lhs - rhs`` of an equation."""
    return eq.lhs - eq.rhs


def time_dependent(expr: sp.Expr) -> bool:
    """True when ``expr`` contains a function of time."""
    return any(f.args == (S.t,) for f in expr.atoms(sp.Function)) or bool(
        expr.atoms(sp.Derivative))


def proportional(r_printed: sp.Expr, r_derived: sp.Expr) -> tuple[bool, sp.Expr]:
    """Whether two residuals define the same equation: their ratio is a nonzero constant.

    "Constant" means free of the state (time functions); a factor such as ``l m`` is allowed.
    """
    ratio = sp.simplify(sp.cancel(sp.together(r_printed / r_derived)))
    ok = ratio != 0 and ratio.is_finite is not False and not time_dependent(ratio)
    return ok, ratio


def small_angle_order(expr: sp.Expr, small: tuple = (S.alpha, S.beta), max_order: int = 4
                      ) -> int | None:
    """Lowest order in ``eps`` of ``expr`` with small angles and their rates scaled by eps.

    ``None`` when zero through ``max_order``.
    """
    eps = sp.Symbol("eps", positive=True)
    reps = {}
    for f in small:
        for n in (2, 1):
            reps[f.diff(S.t, n)] = eps * sp.Symbol(f"_{f.func}d{n}", real=True)
        reps[f] = eps * sp.Symbol(f"_{f.func}", real=True)
    e = expr
    for old in sorted(reps, key=lambda o: -(o.derivative_count if isinstance(o, sp.Derivative)
                                            else 0)):
        e = e.subs(old, reps[old])
    for n, coeff in enumerate(taylor(e, eps, max_order)):
        if not is_zero(coeff):
            return n
    return None


__all__ = ["ASSUMPTIONS", "Kind", "Verdict", "proportional", "residual", "small_angle_order",
           "zero_check"]
