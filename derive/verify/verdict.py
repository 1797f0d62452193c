"""Verdicts and the mathematical comparisons behind them.

What each verdict claims, and why the check decides it
------------------------------------------------------
A printed relation is compared through its residual ``r = lhs - rhs``. The *unknowns* of a
residual are everything in it that is not a model constant
(:data:`derive.model.symbols.PARAMETERS`): coordinates, rates, accelerations, forces,
reactions, inputs, wheel forces, sensor voltages, controller signals. Every identity below
is decided by the project's zero test
(:func:`derive.symbolic.exact_zero.zero_check`), which says how it decided: "reduces to 0" is an
exact reduction; otherwise it reports the 50-digit evaluation it used (never a proof).

*holds exactly*
    The printed relation has the same solution set in its unknowns as the derived one, for
    every value of the parameters where the derived relation is regular. One of three tests
    decides it, each a sufficient and necessary condition for that:

    - **explicit value** (``checks_*._zero``): the printed residual, with each quantity the
      derivation defines (``u``, ``phi``, ``x_e``, a wheel force ...) replaced by its derived
      expression, is identically zero in the remaining unknowns.
    - **one equation** (:func:`same_equation`): ``r_printed = c r_derived`` with ``c`` a
      nonzero function of the parameters alone. ``c`` is the cancelled ratio; every partial
      derivative of ``c`` in every unknown is decided zero (then ``c`` is constant on the
      connected domain), and ``c`` is decided not zero. A ratio that contains an unknown (a
      wheel force, an angle) fails, whatever shape it has.
    - **a system linear in its unknowns** (:func:`same_system`): each system's general
      (parametric) solution is substituted into the other system, and every row is decided
      zero. Derived implies printed and printed implies derived: the solution sets are
      equal. Matching equations one by one up to factors is not enough and is not used.
*holds under assumption A*
    The same test against the derived model specialized by ``A`` (e.g. ``I = c = k = 0``);
    where the method says "fails with the assumption lifted", the test against the general
    model was run and failed. Assumptions that are readings of the paper (its Fig. 3, the
    sensor's travel printed inside Eq. 46) are named as such.
*holds to first order*
    With the small quantities scaled by ``eps``, the printed-minus-derived error has zero
    Taylor coefficients through ``eps^1`` (each coefficient decided by the zero test).
*does not hold*
    A test above found a nonzero remainder or a counterexample. The verdict carries the
    derived (correct) form and a numeric counterexample: values of the unknowns at which the
    derived relation holds and the printed one does not (or, for explicit values, at which
    printed minus derived is not 0).
"""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from functools import cache

import sympy as sp

from derive.model import symbols as S
from derive.model import wheels
from derive.symbolic.exact_zero import ZeroCheck, is_zero, surely_nonzero, to_plain, zero_check
from derive.symbolic.series import taylor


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
    "fig3": (f"(Fig. 3, as read) wheels at {wheels.angles_text()} deg, drive directions "
             "counter-clockwise: a reading of the figure, not a printed equation"),
    "travel": ("(Eq. 46, as read) the potentiometer's travel V_min..V_max spans pi/3 rad "
               "(+-30 deg), upright at mid-travel: read off the printed equation itself, so "
               "the check is one of consistency under that reading, not independent"),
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


@dataclass(frozen=True)
class Comparison:
    """Outcome of :func:`same_equation` or :func:`same_system`.

    ``ok`` is True when the printed and derived relations have the same solution set;
    ``how`` says what was shown (the ratio, or the two implications), ``counterexample``
    gives values of the unknowns that satisfy the derived relation but not the printed one.
    """

    ok: bool
    how: str
    checks: tuple[ZeroCheck, ...] = ()
    counterexample: str = ""
    ratio: sp.Expr | None = None

    @property
    def methods(self) -> str:
        """The zero test's methods used, e.g. 'reduces to 0 (exact ...)'."""
        return ", ".join(sorted({c.method for c in self.checks if c.zero}))


Check = Callable[[], "Verdict"]


def register(table: dict[str, Check], key: str) -> Callable[[Check], Check]:
    """Decorator: add a check to ``table`` under the equation key ``key``, cached.

    The one way a check is registered (``checks_model``, ``checks_control``): checks are
    pure, so the report, the gate and the tests share one evaluation; ``__wrapped__`` is
    the uncached check (the wrong-equation tests call it on their variants).
    """
    def add(fn: Check) -> Check:
        table[key] = cache(fn)
        return fn
    return add


def residual(eq: sp.Eq) -> sp.Expr:
    """``lhs - rhs`` of an equation."""
    return eq.lhs - eq.rhs


def time_dependent(expr: sp.Expr) -> bool:
    """True when ``expr`` contains a function of time."""
    return any(f.args == (S.t,) for f in expr.atoms(sp.Function)) or bool(
        expr.atoms(sp.Derivative))


def _plain(*exprs: sp.Expr) -> tuple[list[sp.Expr], list[sp.Symbol]]:
    """``exprs`` with functions of time as plain real symbols, and their unknowns."""
    plain, mapping = to_plain(sp.Tuple(*exprs))
    # readable names (alpha, alphadot ...) so that methods and counterexamples read as such
    plain = plain.xreplace({v: sp.Symbol(_display_name(k), real=True)
                            for k, v in mapping.items()})
    unknowns = sorted((s for s in plain.free_symbols if s not in S.PARAMETERS), key=str)
    return list(plain), unknowns


def _display_name(atom: sp.Basic) -> str:
    if isinstance(atom, sp.Derivative):
        return f"{atom.expr.func}" + "d" * atom.derivative_count + "ot"
    return str(atom.func)


def show_point(point: dict) -> str:
    """``name = value, ...`` of a counterexample point, by name."""
    return ", ".join(f"{s} = {sp.sstr(v)}"
                     for s, v in sorted(point.items(), key=lambda kv: str(kv[0])))


def counterexample_text(chk: ZeroCheck, what: str = "printed residual") -> str:
    """``at name = value, ...: what = v`` of a failed zero test (its method when exact only)."""
    if chk.point is None:
        return chk.method
    return f"at {show_point(chk.point)}: {what} = {_show_value(chk.value)}"


def _show_value(value: sp.Expr) -> str:
    return sp.sstr(sp.N(value, 6)) if value is not None and value.is_number else str(value)


def solve_linear(expr: sp.Expr, sym: sp.Symbol) -> sp.Expr | None:
    """The value of ``sym`` that solves ``expr = 0`` if ``expr`` is linear in it, else None."""
    d1 = expr.diff(sym)
    if d1 == 0 or d1.has(sym):
        return None
    sol = sp.cancel(-expr.subs(sym, 0) / d1)
    return None if sol.has(sp.zoo, sp.nan) else sol


def _linear_solution(expr: sp.Expr, unknowns: list[sp.Symbol]) -> tuple | None:
    """``(u, value)`` solving ``expr = 0`` for an unknown it is linear in, else ``None``.

    Accelerations come first (``alphaddot`` ...), then rates, then the rest.
    """
    def rank(s: sp.Symbol) -> tuple[int, str]:
        name = str(s)
        return (0 if name.endswith("ddot") else 1 if name.endswith("dot") else 2), name

    for u in sorted(unknowns, key=rank):
        sol = solve_linear(expr, u) if u in expr.free_symbols else None
        if sol is not None:
            return u, sol
    return None


def residuals_vanish(key: str, exprs: list[sp.Expr], what: str, correct: str,
                     kind: Kind = Kind.EXACT, assumption: str = "", detail: str = ""
                     ) -> Verdict:
    """Verdict from printed residuals with the derived quantities substituted.

    The explicit-value test of the module docstring: each residual must be decided zero.
    """
    checks = tuple(zero_check(e) for e in exprs)
    bad = next((c for c in checks if not c.zero), None)
    if bad is not None:
        return Verdict(key, Kind.FAILS, f"{what}: counterexample", checks=checks,
                       correct=correct, counterexample=counterexample_text(bad))
    methods = ", ".join(sorted({c.method for c in checks}))
    return Verdict(key, kind, f"{what}: printed residual {methods}", assumption=assumption,
                   detail=detail, checks=checks)


def _ratio_points(expr: sp.Expr, unknowns: list[sp.Symbol], seed: int):
    """Points for the candidate ratio: angles 0 first (exact trig values), then random."""
    angles = {a for f in expr.atoms(sp.sin, sp.cos, sp.tan) for a in f.free_symbols}
    yield dict.fromkeys(unknowns, sp.S.Zero)
    yield {u: sp.S.Zero if u in angles else sp.S.One for u in unknowns}
    rng = random.Random(seed)
    for _ in range(20):
        yield {u: sp.Rational(rng.randint(-90, 90), 97) for u in unknowns}


def same_equation(r_printed: sp.Expr, r_derived: sp.Expr, seed: int = 0) -> Comparison:
    """Whether two residuals define the same equation (see the module docstring).

    ``r_printed = c r_derived`` with ``c`` free of every unknown and not zero. The candidate
    ``c`` is the ratio with every unknown set to a random rational value (exact), so a
    function of the parameters alone; then ``r_printed - c r_derived`` is decided by the zero
    test. If the true ratio is free of the unknowns it equals ``c`` everywhere and the test
    finds 0; if not, ``r_printed - c r_derived`` is not identically 0. So the test decides.
    """
    (rp, rd), unknowns = _plain(r_printed, r_derived)
    if not surely_nonzero(rd) and zero_check(rd).zero:
        raise ValueError("the derived residual is identically zero: nothing to compare with")
    for point in _ratio_points(sp.Tuple(rp, rd), unknowns, seed):
        num, den = rp.xreplace(point).doit(), rd.xreplace(point).doit()
        if surely_nonzero(den) or not zero_check(den).zero:
            break
    else:  # pragma: no cover - rd vanishes at 20 random points but not identically
        raise ValueError("no regular point found for the ratio")
    c = sp.factor(sp.cancel(sp.together(num / den)))
    chk = zero_check(rp - c * rd)
    if chk.zero and not zero_check(c).zero:
        return Comparison(True, f"printed residual = ({c}) x derived residual, "
                          "a factor free of every unknown", (chk,), ratio=c)
    # for the message only: cancelled, not factored (factoring the whole ratio took seconds)
    ratio = sp.cancel(sp.together(rp / rd))
    why = "zero" if zero_check(c).zero else "depends on the unknowns"
    # a solution of the derived equation that violates the printed one, or the other way
    # round (the printed one may have extra solutions: F1 (F2 - F_x) = 0 against F2 = F_x)
    cex = _counterexample(rp, [rd]) or _counterexample(rd, [rp], "printed", "derived residual")
    return Comparison(False, f"ratio printed/derived = {ratio}: {why}", (chk,), cex)


def _counterexample(r_printed: sp.Expr, derived: list[sp.Expr], holds: str = "derived",
                    fails: str = "printed residual") -> str:
    """Values of the unknowns that satisfy the ``derived`` residuals, not ``r_printed``."""
    reps: dict = {}
    for row in derived:
        rd = row.xreplace(reps)
        unknowns = [s for s in rd.free_symbols if s not in S.PARAMETERS and s not in reps]
        found = _linear_solution(rd, unknowns)
        if found is None:
            return ""
        reps = {k: v.xreplace({found[0]: found[1]}) for k, v in reps.items()}
        reps[found[0]] = found[1]
    return _violation(r_printed.xreplace(reps), reps, holds, fails)


def _violation(expr: sp.Expr, reps: dict, holds: str = "derived",
               fails: str = "printed residual") -> str:
    """Where ``expr`` (a row with the ``holds`` system's solution ``reps`` in it) is not 0."""
    chk = zero_check(expr)
    if chk.zero or chk.point is None:
        return ""
    solved = "; ".join(f"{u} = {_show_value(v.xreplace(chk.point))}"
                       for u, v in reps.items())
    where = show_point(chk.point)
    return (f"at {where}" + (f" and {solved} (the {holds} relations hold)" if solved else "")
            + f": {fails} = {_show_value(chk.value)}")


def same_system(printed: list[sp.Expr], derived: list[sp.Expr]) -> Comparison:
    """Whether two systems of residuals, linear in their unknowns, have one solution set.

    Each system's general solution (``sympy.linsolve``) is substituted into the other; both
    substitutions must be identically zero (see the module docstring). Raises
    ``ValueError`` when a system is not linear in its unknowns.
    """
    n = len(printed)
    plain, unknowns = _plain(*printed, *derived)
    rows = {"printed": plain[:n], "derived": plain[n:]}
    checks: list[ZeroCheck] = []
    for src, dst in (("derived", "printed"), ("printed", "derived")):
        try:
            sol = sp.linsolve(rows[src], unknowns)
        except sp.polys.polyerrors.PolyNonlinearError as exc:
            raise ValueError(f"the {src} system is not linear in {unknowns}") from exc
        if sol == sp.EmptySet:
            return Comparison(False, f"the {src} system has no solution", tuple(checks))
        reps = {u: v for u, v in zip(unknowns, next(iter(sol)), strict=True) if u != v}
        for i, row in enumerate(rows[dst]):
            chk = zero_check(row.xreplace(reps))
            checks.append(chk)
            if not chk.zero:
                return Comparison(
                    False, f"the {src} system's solution does not satisfy {dst} row {i + 1}",
                    tuple(checks), _violation(row.xreplace(reps), reps, src,
                                              f"{dst} row {i + 1} residual"))
    return Comparison(True, "the general solution of each system satisfies the other "
                      "(same solution set)", tuple(checks))


def small_angle_leading(expr: sp.Expr, small: tuple = (S.alpha, S.beta), max_order: int = 4
                        ) -> tuple[int | None, sp.Expr]:
    """Lowest order in ``eps`` of ``expr`` with small angles and their rates scaled by eps.

    Returns the order and its coefficient (for display: at ``eps = 1``, the small quantities
    as plain symbols ``alpha``, ``alphadot`` ...); ``(None, 0)`` when zero through
    ``max_order``.
    """
    eps = sp.Symbol("eps", positive=True)
    reps, pretty = {}, {}
    for f in small:
        for n in (2, 1):
            sym = sp.Symbol(f"_{f.func}d{n}", real=True)
            reps[f.diff(S.t, n)] = eps * sym
            pretty[sym] = sp.Symbol(f"{f.func}{'d' * n}ot")
        reps[f] = eps * sp.Symbol(f"_{f.func}", real=True)
        pretty[reps[f] / eps] = sp.Symbol(str(f.func))
    e = expr
    for old in sorted(reps, key=lambda o: -(o.derivative_count if isinstance(o, sp.Derivative)
                                            else 0)):
        e = e.subs(old, reps[old])
    for n, coeff in enumerate(taylor(e, eps, max_order)):
        if not is_zero(coeff):
            return n, sp.factor(coeff).xreplace(pretty)
    return None, sp.S.Zero


def small_angle_order(expr: sp.Expr, small: tuple = (S.alpha, S.beta), max_order: int = 4
                      ) -> int | None:
    """The order of :func:`small_angle_leading` alone."""
    return small_angle_leading(expr, small, max_order)[0]


def same_sign(a: sp.Expr, b: sp.Expr, seed: int = 0) -> bool:
    """Whether ``a`` and ``b`` have one sign at a random point of the domain.

    With ``a^2 = b^2`` identically and ``b`` continuous and nonzero on a connected domain,
    ``a = s b`` for one constant sign ``s``: one point decides it.
    """
    (pa, pb), _ = _plain(a, b)
    rng = random.Random(seed)
    free = sorted(sp.Tuple(pa, pb).free_symbols, key=str)
    point = {s: sp.Rational(rng.randint(5, 50), 100) for s in free}
    va, vb = (sp.N(e.xreplace(point), 30) for e in (pa, pb))
    return bool(va * vb > 0)


__all__ = [
    "ASSUMPTIONS",
    "Comparison",
    "Kind",
    "Verdict",
    "residual",
    "same_equation",
    "same_sign",
    "same_system",
    "show_point",
    "small_angle_leading",
    "small_angle_order",
    "zero_check",
]
