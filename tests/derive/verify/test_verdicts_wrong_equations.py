"""The verdict machinery says "does not hold" for deliberately wrong printed equations.

For every printed equation (Eqs. 1-47, both readings of Eqs. 19-20) and every relation it
prints (the exact forms and the '~=' forms), wrong variants are made: one term's sign
flipped, one term's coefficient doubled (or a term added where a side is 0), the left side's
first term negated (where the left side is a sum), and one sine swapped for a cosine (or
back). Each replaces the printed relation in ``derive.verify.paper`` for
one call of the check, without any regeneration, and must come out "does not hold" with a
correct form and a counterexample.
"""

from __future__ import annotations

import dataclasses

import pytest
import sympy as sp

from derive.verify import checks_control, checks_model, paper
from derive.verify.verdict import Kind, same_equation, same_system
from tests.tiers import first_of_each

CHECKS = {**checks_model.CHECKS, **checks_control.CHECKS}


def _terms_side(eq: sp.Eq) -> str:
    """The side to mutate: the right side unless it is 0 and the left is a sum."""
    if eq.rhs == 0:
        return "lhs"
    return "rhs"


def _replace(eq: sp.Eq, side: str, new: sp.Expr) -> sp.Eq:
    return sp.Eq(new, eq.rhs, evaluate=False) if side == "lhs" else sp.Eq(eq.lhs, new,
                                                                         evaluate=False)


def flip_sign(eq: sp.Eq) -> sp.Eq:
    """Negate the first term of a sum (or the whole side when it is one term)."""
    side = _terms_side(eq)
    expr = getattr(eq, side)
    if expr.is_Add:
        first, *rest = expr.args
        return _replace(eq, side, sp.Add(-first, *rest))
    if side == "lhs":  # one term equal to 0: make the right side nonzero instead
        return sp.Eq(eq.lhs, 1, evaluate=False)
    return _replace(eq, side, -expr)


def double_term(eq: sp.Eq) -> sp.Eq:
    """Double the last term of a sum (or add 1 where a side is a single term set to 0)."""
    side = _terms_side(eq)
    expr = getattr(eq, side)
    if expr.is_Add:
        *rest, last = expr.args
        return _replace(eq, side, sp.Add(*rest, 2 * last))
    if side == "lhs":
        return sp.Eq(eq.lhs, eq.lhs + 1, evaluate=False)
    return _replace(eq, side, 2 * expr)


def flip_left(eq: sp.Eq) -> sp.Eq | None:
    """Negate the first term of the left side when it is a sum (the others mutate the right)."""
    if eq.rhs == 0 or not eq.lhs.is_Add:
        return None
    first, *rest = eq.lhs.args
    return sp.Eq(sp.Add(-first, *rest), eq.rhs, evaluate=False)


def swap_trig(eq: sp.Eq) -> sp.Eq | None:
    """Swap the first sine for a cosine (or the first cosine for a sine); None if neither."""
    atoms = sorted(sp.Tuple(eq.lhs, eq.rhs).atoms(sp.sin, sp.cos), key=sp.default_sort_key)
    if not atoms:
        return None
    a = atoms[0]
    b = (sp.cos if isinstance(a, sp.sin) else sp.sin)(a.args[0])
    return sp.Eq(eq.lhs.xreplace({a: b}), eq.rhs.xreplace({a: b}), evaluate=False)


MUTATORS = {"sign": flip_sign, "coefficient": double_term, "left-sign": flip_left,
            "sin-cos": swap_trig}


def variants() -> list[tuple[str, str, paper.Printed]]:
    """(key, label, wrong Printed) for every printed equation, relation and mutator."""
    out = []
    for key, printed in paper.PRINTED.items():
        for field in ("eqs", "approx"):
            rels = getattr(printed, field)
            for i, rel in enumerate(rels):
                for name, mutate in MUTATORS.items():
                    wrong = mutate(rel)
                    if wrong is None:
                        continue
                    assert sp.srepr(wrong) != sp.srepr(rel), (key, field, i, name)
                    new = (*rels[:i], wrong, *rels[i + 1:])
                    out.append((key, f"{field}{i + 1}-{name}",
                                dataclasses.replace(printed, **{field: new})))
    return out


VARIANTS = variants()
EQUIVALENT = {
    # Eq. 18 fixes F1 = 0 through rows 1 and 3 together: changing the F1 coefficient of one
    # of them leaves the solution set unchanged, and the system test says so (sound: the
    # equations are the same, though no row is a multiple of the one it replaced)
    ("18", "eqs1-sign"), ("18", "eqs3-coefficient"),
}


def _id(v: tuple) -> str:
    num, _, reading = v[0].partition(":")
    return f"eq{int(num):02d}" + (f"-{reading}" if reading else "") + f"-{v[1]}"


def test_every_printed_equation_has_wrong_variants():
    assert {key for key, _, _ in VARIANTS} == set(paper.PRINTED) == set(CHECKS)
    assert len(VARIANTS) >= 2 * len(paper.PRINTED)


@pytest.mark.parametrize("variant", first_of_each(VARIANTS, lambda v: v[0], _id))
def test_wrong_variant_does_not_hold(variant, monkeypatch):
    """Every wrong variant (the fast tier: the first of each equation) does not hold."""
    key, label, wrong = variant
    monkeypatch.setitem(paper.PRINTED, key, wrong)
    verdict = CHECKS[key].__wrapped__()  # the check itself, past the cache of the true one
    if (key, label) in EQUIVALENT:
        assert verdict.kind is Kind.ASSUMPTION, verdict
        return
    assert verdict.kind is Kind.FAILS, verdict
    assert verdict.correct, verdict
    assert verdict.counterexample, verdict


def test_the_true_equations_are_restored():
    """The cached verdicts are those of the printed equations (no variant leaks)."""
    assert CHECKS["16"]().kind is Kind.ASSUMPTION
    assert CHECKS["27"]().kind is Kind.EXACT


F1, F2, FX = sp.symbols("F1 F2 F_x", real=True)


def test_a_system_with_fewer_solutions_is_not_the_same_system():
    """Printed implies derived here, derived does not imply printed: both ways are needed."""
    cmp = same_system([F1 - 1, F2 - 2], [F1 - 1, 0 * F2])
    assert not cmp.ok
    assert "derived system's solution does not satisfy printed row 2" in cmp.how
    assert cmp.counterexample


def test_a_system_with_more_solutions_is_not_the_same_system():
    cmp = same_system([F1 - 1, 0 * F2], [F1 - 1, F2 - 2])
    assert not cmp.ok
    assert "printed system's solution does not satisfy derived row 2" in cmp.how


def test_an_inconsistent_system_is_not_the_same_system():
    assert not same_system([F1 - 1, F1 - 2], [F1 - 1, F2]).ok


def test_rows_scaled_and_mixed_are_the_same_system():
    """Row operations keep the solution set: no row needs to match a row of the other."""
    derived = [F1 + F2 - FX, F1 - F2]
    printed = [2 * F1 - FX, 3 * F1 + 3 * F2 - 3 * FX]
    assert same_system(printed, derived).ok


def test_a_ratio_with_an_unknown_is_not_the_same_equation():
    """F1 (F2 - F_x) is F1 times F2 - F_x: not the same equation in (F1, F2, F_x)."""
    cmp = same_equation(F1 * (F2 - FX), F2 - FX)
    assert not cmp.ok
    assert cmp.counterexample
    assert same_equation(-3 * (F2 - FX), F2 - FX).ok


def test_a_tiny_exact_error_is_reported_without_a_sample_point(monkeypatch):
    """Off by 1e-40: exact reduction says not 0 though every sample is below 1e-35."""
    p = paper.PRINTED["27"]
    eq = p.eqs[0]
    tiny = sp.Eq(eq.lhs, eq.rhs * (1 + sp.Rational(1, 10**40)), evaluate=False)
    monkeypatch.setitem(paper.PRINTED, "27", dataclasses.replace(p, eqs=(tiny,)))
    verdict = CHECKS["27"].__wrapped__()
    assert verdict.kind is Kind.FAILS
    assert verdict.counterexample.startswith("not zero (exact)")
