"""Cheap, predictable, exact rewriting of expressions before code generation.

``sympy.simplify`` is slow (seconds per expression here) and optimizes a measure that is not
the cost of the generated code: on the controller it turned ``sin(alpha)`` and ``cos(alpha)``
into double angles, so the C needed more transcendental calls. Instead:

* :func:`tidy`: ``expand_trig`` (only sines and cosines of the angles themselves remain: one
  ``sin`` and one ``cos`` per angle in the generated code), and in every denominator
  ``cos(a)^2 -> 1 - sin(a)^2``, expanded, with common factors pulled out:
  ``-2 M + 2 m cos(a)^2 - 2 m`` becomes ``-2 (M + m sin(a)^2)``, the physical form;
* :func:`trig_cancel`: one fraction reduced modulo ``sin^2 + cos^2 = 1`` and cancelled (for
  the solved accelerations of the derivation);
* :func:`collect_in`: numerator and denominator collected in the state quantities, so that
  parameter combinations stay grouped.
"""

from __future__ import annotations

import sympy as sp

from derive.symbolic.circle import circle_variables


def tidy(expr: sp.Expr) -> sp.Expr:
    """The rewritten ``expr`` (mathematically identical; see the module docstring)."""
    expr = sp.expand_trig(sp.sympify(expr))
    cos2 = {sp.cos(f.args[0]) ** 2: 1 - sp.sin(f.args[0]) ** 2 for f in expr.atoms(sp.cos)}

    def clean(p: sp.Pow) -> sp.Expr:
        return sp.factor_terms(sp.expand(p.base.subs(cos2))) ** p.exp

    return expr.replace(lambda e: e.is_Pow and e.exp.is_negative, clean)


def trig_cancel(expr: sp.Expr) -> sp.Expr:
    """One fraction, reduced modulo ``sin^2 + cos^2 = 1``, with common factors cancelled.

    With ``s = sin a`` and ``c = cos a`` for every angle ``a``, numerator and denominator
    become polynomials in which ``c^2 -> 1 - s^2`` leaves ``c`` at most linear; the fraction
    is then cancelled and mapped back. Much cheaper than ``simplify`` on the model's solved
    accelerations, and exact.
    """
    expr = sp.expand_trig(sp.sympify(expr))
    circ = circle_variables(expr)
    num, den = sp.fraction(sp.together(expr.xreplace(circ.forward)))
    num, den = sp.fraction(sp.cancel(circ.reduce(num) / circ.reduce(den)))
    return (sp.factor_terms(num) / sp.factor_terms(den)).xreplace(circ.back)


def collect_in(expr: sp.Expr, atoms: list[sp.Expr]) -> sp.Expr:
    """One fraction whose numerator and denominator are collected in ``atoms``.

    Each coefficient (free of the atoms: parameters only, when the atoms are the state and
    the intermediates) has its common factors pulled out, so that parameter combinations
    such as ``K1 + K2`` or ``M + m`` are computed once instead of multiplying out.
    """
    num, den = sp.fraction(sp.together(sp.sympify(expr)))
    return (sp.collect(sp.expand(num), atoms, func=sp.factor_terms)
            / sp.collect(sp.expand(den), atoms, func=sp.factor_terms))
