"""Sines and cosines of the angles as polynomial variables, with ``s^2 + c^2 = 1``.

Shared by the exact zero test (:mod:`derive.symbolic.exact_zero`), the radicals
(:mod:`derive.symbolic.radicals`) and the rewrites before code generation
(:mod:`derive.symbolic.tidy`).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

TRIG = (sp.sin, sp.cos, sp.tan, sp.cot, sp.sec, sp.csc)


@dataclass(frozen=True)
class CircleVariables:
    """``sin a, cos a`` of every angle ``a`` as polynomial variables ``s, c``.

    ``forward`` maps the trigonometric atoms to rational expressions in ``s, c``; ``back``
    maps ``s, c`` to ``sin a, cos a``; :meth:`reduce` divides a polynomial by every
    ``c^2 + s^2 - 1`` (``c^2 -> 1 - s^2``, leaving ``c`` at most linear).
    """

    forward: dict
    back: dict
    pairs: tuple

    def reduce(self, poly: sp.Expr) -> sp.Expr:
        """The remainder of ``poly`` modulo every ``c^2 + s^2 - 1`` (``c^2 -> 1 - s^2``)."""
        for sn, cs in self.pairs:
            if poly.has(cs):
                poly = sp.rem(poly, cs**2 + sn**2 - 1, cs)
        return poly

    def to_cosines(self, poly: sp.Expr) -> sp.Expr:
        """The other normal form, ``s^2 -> 1 - c^2`` (squares of cosines stay visible)."""
        for sn, cs in self.pairs:
            if poly.has(sn):
                poly = sp.rem(poly, sn**2 + cs**2 - 1, sn)
        return sp.expand(poly)

    @property
    def sines(self) -> frozenset:
        """The sine variables."""
        return frozenset(sn for sn, _ in self.pairs)

    @property
    def cosines(self) -> frozenset:
        """The cosine variables."""
        return frozenset(cs for _, cs in self.pairs)


def circle_variables(expr: sp.Expr, cos_positive: bool = False) -> CircleVariables:
    """Circle variables for the angles of the trigonometric atoms of ``expr``.

    ``cos_positive`` declares the cosines positive (the domain ``|angles| < pi/2``), so that
    SymPy takes ``sqrt(cos^2) = cos``.
    """
    angles = sorted({f.args[0] for f in expr.atoms(*TRIG)}, key=sp.default_sort_key)
    fwd, back, pairs = {}, {}, []
    for i, a in enumerate(angles):
        sn = sp.Dummy(f"s{i}", real=True)
        cs = sp.Dummy(f"c{i}", positive=True) if cos_positive else sp.Dummy(f"c{i}", real=True)
        fwd.update({sp.sin(a): sn, sp.cos(a): cs, sp.tan(a): sn / cs, sp.cot(a): cs / sn,
                    sp.sec(a): 1 / cs, sp.csc(a): 1 / sn})
        back.update({sn: sp.sin(a), cs: sp.cos(a)})
        pairs.append((sn, cs))
    return CircleVariables(fwd, back, tuple(pairs))
