"""``Clip(x, low, high)``: ``x`` held in ``[low, high]``, left unevaluated for a symbolic ``x``.

The gearbox's regime clamps the rim speed and its inverse splits the lossless force by sign
(:mod:`derive.model.motor`). Written with ``Min`` and ``Max``, every rebuild of such an
expression (``subs``, ``xreplace``, the generators' rewrites) has SymPy compare the arguments
pairwise to drop the redundant ones, which for a speed of trigonometric terms asks the
assumptions system at length (most of a generation's time for a robot with four wheels).
``Clip`` has constant bounds and never compares: it folds only for a number, and each
translator (CasADi, C, the fixed point, mpmath) writes it as one or two of its own min/max.
"""

from __future__ import annotations

import sympy as sp


class Clip(sp.Function):
    """``min(max(x, low), high)`` with constant bounds ``low < high`` (either may be infinite).

    Parameters
    ----------
    x : sympy.Expr
        The value.
    low, high : sympy.Expr
        Its bounds: rational numbers, ``-oo`` or ``oo``.
    """

    nargs = 3

    @classmethod
    def eval(cls, x, low, high):  # noqa: D102 - SymPy's hook
        for bound in (low, high):
            if not (bound.is_Rational or bound in (sp.oo, -sp.oo)):
                raise ValueError(f"Clip: the bound {bound} is not a rational number or +-oo")
        if not low < high:
            raise ValueError(f"Clip: the bounds [{low}, {high}] are empty or a point")
        if x.is_Number:
            return sp.Min(sp.Max(x, low), high)
        return None

    @property
    def value(self) -> sp.Expr:
        """The clipped expression."""
        return self.args[0]

    @property
    def bounds(self) -> tuple[sp.Expr, sp.Expr]:
        """``(low, high)``."""
        return self.args[1], self.args[2]

    def _eval_is_real(self):
        return self.args[0].is_real

    def _eval_rewrite_as_Max(self, x, low, high, **kwargs):  # noqa: ARG002 - SymPy's signature
        return sp.Min(sp.Max(x, low), high)

    def _minmax(self, printer) -> str:
        x, low, high = (printer._print(a) for a in self.args)
        return f"min(max({x}, {low}), {high})"

    _mpmathcode = _pythoncode = _minmax  # lambdify's printers (mpmath numbers order)

    def _numpycode(self, printer) -> str:
        x, low, high = (printer._print(a) for a in self.args)
        return f"{printer._module_format('numpy.clip')}({x}, {low}, {high})"

    def fdiff(self, argindex=1):
        """``d Clip / d x``: 1 strictly inside the bounds, 0 outside (at a bound: 0)."""
        if argindex != 1:
            raise sp.ArgumentIndexError(self, argindex)
        x, low, high = self.args
        return sp.Piecewise((1, sp.And(x > low, x < high)), (0, True))


def clip(x: sp.Expr, low: sp.Expr, high: sp.Expr) -> sp.Expr:
    """``Clip(x, low, high)`` (sympified bounds).

    Parameters
    ----------
    x : sympy.Expr
        The value.
    low, high : number or sympy.Expr
        The bounds (rational, or ``-oo`` / ``oo``).

    Returns
    -------
    sympy.Expr
        The clipped value (a number for a number).
    """
    return Clip(sp.sympify(x), sp.sympify(low), sp.sympify(high))
