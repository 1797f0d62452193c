r"""Omni-wheel platform: force and moment balance of three wheels 120 degrees apart (Eqs. 16-20).

Top view (the paper's Fig. 3): wheel 1 sits on the +y axis, wheels 2 and 3 at -30 and
210 degrees. Each omni-wheel pushes only along its drive direction, the counter-clockwise
tangent ``(-sin phi_i, cos phi_i)`` of the circle of radius ``L`` (its rollers let it slide
freely along the axle)::

                 y
          <-F1   1          F1 > 0 points along -x
                 |
                 O------ x
               /   \
             3       2      wheel 2 at -30 deg, wheel 3 at 210 deg
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache, cached_property

import sympy as sp

from derive.model import symbols as S

WHEEL_ANGLES = (sp.pi / 2, -sp.pi / 6, sp.pi + sp.pi / 6)
"""Angular positions phi_i of wheels 1, 2, 3, counter-clockwise from +x."""


def angles_text() -> str:
    """The wheel angles in degrees as reports write them.

    Returns
    -------
    str
        E.g. ``"90, -30, 210"`` for :data:`WHEEL_ANGLES`.
    """
    return ", ".join(sp.sstr(sp.nsimplify(a * 180 / sp.pi)) for a in WHEEL_ANGLES)


@dataclass(frozen=True)
class WheelModel:
    """The linear maps between wheel forces and the platform's net force and yaw moment.

    Attributes
    ----------
    balance : sympy.Matrix
        3x3 matrix ``B`` with ``(F_x, F_y, N_z / L) = B (F1, F2, F3)``.
    allocation : sympy.Matrix
        3x2 matrix ``A`` with ``(F1, F2, F3) = A (F_x, F_y)`` for zero yaw moment.
    """

    balance: sp.Matrix
    allocation: sp.Matrix

    def platform_force(self, f123: sp.Matrix) -> sp.Matrix:
        """``(F_x, F_y, N_z)`` from the three wheel forces (``N_z`` the yaw moment about O)."""
        out = self.balance * f123
        return sp.Matrix([out[0], out[1], S.L * out[2]])

    def wheel_forces(self, fx: sp.Expr, fy: sp.Expr) -> sp.Matrix:
        """Wheel forces that produce ``(fx, fy)`` with no yaw moment."""
        return self.allocation * sp.Matrix([fx, fy])


@dataclass(frozen=True)
class GenericMaps:
    """The balance and allocation on one symbol per sine and cosine: ``A = B^T adj / det``.

    ``adj`` and ``det`` are the adjugate and the determinant of ``G = B B^T``, polynomials
    in the symbols. Every identity of the maps follows from ``G adj = adj G = det I`` (true
    for every value of the symbols, hence for the exact sines and cosines): decided as a
    polynomial identity it takes a second, on the nested trig values minutes.

    Attributes
    ----------
    balance : sympy.Matrix
        ``B``, 3 x n, on the symbols.
    adjugate : sympy.Matrix
        ``adj(B B^T)``, 3 x 3.
    det : sympy.Expr
        ``det(B B^T)``.
    values : dict
        Each symbol to its exact sine or cosine.
    """

    balance: sp.Matrix
    adjugate: sp.Matrix
    det: sp.Expr
    values: dict


def drive_direction(phi: sp.Expr) -> sp.Matrix:
    """Unit drive direction of a wheel at angular position ``phi`` (CCW tangent)."""
    return sp.Matrix([-sp.sin(phi), sp.cos(phi)])


@cache
def derive() -> WheelModel:
    """Balance of forces (x, y) and of the moment about O, and its inverse at zero moment."""
    rows_x, rows_y, rows_n = [], [], []
    for phi in WHEEL_ANGLES:
        pos = S.L * sp.Matrix([sp.cos(phi), sp.sin(phi)])
        u = drive_direction(phi)
        rows_x.append(u[0])
        rows_y.append(u[1])
        rows_n.append(sp.simplify((pos[0] * u[1] - pos[1] * u[0]) / S.L))  # (r x u)_z / L
    B = sp.Matrix([rows_x, rows_y, rows_n]).applyfunc(sp.nsimplify)
    A = sp.simplify(B.inv()[:, :2])
    return WheelModel(balance=B, allocation=A)


class LayoutError(ValueError):
    """A wheel layout that cannot produce every planar force and yaw moment (the reason)."""


@dataclass(frozen=True)
class WheelLayout:
    """The force balance of ``n`` omni-wheels at any angles, and its minimum-norm inverse.

    Every wheel sits on the circle of radius ``L`` at its angle ``phi_i`` (counter-clockwise
    from the body's x axis) and pushes along its counter-clockwise tangent, as in the paper.

    Attributes
    ----------
    angles : tuple of sympy.Expr
        The wheels' angular positions [rad], exact.
    balance : sympy.Matrix
        3 x n matrix ``B`` with ``(F_x, F_y, N_z / L) = B f`` (body frame).
    exact : sympy.Matrix or None
        The allocation as given (None: computed from ``generic`` when first asked for, see
        :attr:`allocation`).
    generic : GenericMaps or None
        The same maps on one symbol per sine and cosine, for angles whose sines and cosines
        are not radicals (None for those that are).
    """

    angles: tuple
    balance: sp.Matrix
    exact: sp.Matrix | None = None
    generic: GenericMaps | None = None

    def __post_init__(self) -> None:
        if self.exact is None and self.generic is None:
            raise ValueError("a wheel layout needs its allocation or its generic maps")

    @cached_property
    def allocation(self) -> sp.Matrix:
        """The n x 3 matrix ``A = B^T (B B^T)^-1`` with ``f = A (F_x, F_y, N_z / L)``.

        Of all wheel forces that produce the wrench, the one of least Euclidean norm
        (``A = B^-1`` for three wheels). For a generic layout its exact entries (nested trig
        values) take long to build, so they are built here, once, when asked for; code
        generation takes :meth:`allocation_for_code` instead.
        """
        if self.exact is not None:
            return self.exact
        g = self.generic
        return (g.balance.T * g.adjugate).applyfunc(
            lambda e: sp.expand(e) / g.det).xreplace(g.values)

    def allocation_for_code(self) -> sp.Matrix:
        """:attr:`allocation` as code generation takes it (:meth:`for_code`).

        For a generic layout ``B^T adj / det`` in 30-digit numbers, without building the
        exact entries.
        """
        if self.generic is None:
            return self.for_code(self.allocation)
        return self.allocation_for_evaluation(30)

    def allocation_for_evaluation(self, digits: int) -> sp.Matrix:
        """:attr:`allocation` to evaluate at ``digits`` digits (``digits`` < 50).

        The exact entries where the sines and cosines are radicals; for a generic layout
        ``B^T adj / det`` with each sine and cosine at :data:`WORKING_DIGITS`, rounded to
        ``digits`` (evaluating the exact nested entries takes minutes; the condition floor
        keeps the cancellation far below the digits kept).
        """
        if self.generic is None:
            return self.allocation
        g = self.generic
        values = {s: sp.Float(v.evalf(WORKING_DIGITS), WORKING_DIGITS)
                  for s, v in g.values.items()}
        B, adj = g.balance.xreplace(values), g.adjugate.xreplace(values)
        return (B.T * adj / g.det.xreplace(values)).evalf(digits)

    @property
    def count(self) -> int:
        """The number of wheels."""
        return len(self.angles)

    def platform_force(self, forces: sp.Matrix) -> sp.Matrix:
        """``(F_x, F_y, N_z)`` of the wheel forces, in the body frame."""
        out = self.balance * forces
        return sp.Matrix([out[0], out[1], S.L * out[2]])

    def wheel_forces(self, fx: sp.Expr, fy: sp.Expr, nz: sp.Expr) -> sp.Matrix:
        """The minimum-norm wheel forces for the body-frame wrench ``(fx, fy, nz)``."""
        return self.allocation * sp.Matrix([fx, fy, nz / S.L])

    def for_code(self, matrix: sp.Matrix) -> sp.Matrix:
        """``matrix`` as code generation takes it.

        Exact radicals stay as they are; other exact trig values (which sympy cannot fold)
        become 30-digit numbers (the allocation of a generic layout: take
        :meth:`allocation_for_code`, which never builds its exact entries). Each sine and
        cosine is evaluated once, to :data:`WORKING_DIGITS`, before the matrix's arithmetic
        (evaluating the exact entries recursively took minutes for irregular layouts); the
        layout's condition floor keeps the cancellation far below the 30 digits kept.
        """
        if not matrix.has(sp.sin, sp.cos):
            return matrix
        trig = {e: sp.Float(e.evalf(WORKING_DIGITS), WORKING_DIGITS)
                for e in matrix.atoms(sp.sin, sp.cos)}
        return matrix.xreplace(trig).evalf(30)


def degrees(angle: sp.Expr) -> sp.Expr:
    """An exact angle in degrees (e.g. ``pi/4`` -> ``45``).

    Parameters
    ----------
    angle : sympy.Expr
        The angle [rad], exact.

    Returns
    -------
    sympy.Expr
        The same angle in degrees.
    """
    return sp.nsimplify(angle * 180 / sp.pi)


WORKING_DIGITS = 60
"""Digits of the sines and cosines :meth:`WheelLayout.for_code` computes with (30 are kept)."""

CONDITION_FLOOR = 1e-6
"""A layout is rejected when ``det(B B^T) / trace(B B^T)^3`` falls below this (a layout
nearly unable to produce some wrench needs huge wheel forces for it; three wheels evenly
spaced give ``1/32``)."""


def _ill_conditioned(angles: tuple) -> str:
    deg = ", ".join(sp.sstr(degrees(a)) for a in angles)
    return (f"the wheels at {deg} deg all sit close to one side of the platform: their forces "
            "can barely produce some combination of force and yaw moment (det(B B^T) / "
            f"trace(B B^T)^3 below {CONDITION_FLOOR:g}; three wheels 120 deg apart give 1/32)")


def layout(angles: tuple) -> WheelLayout:
    """The balance of omni-wheels at ``angles`` and its minimum-norm allocation.

    Parameters
    ----------
    angles : tuple of sympy.Expr
        The wheels' angular positions [rad], exact; at least three, no two the same.

    Returns
    -------
    WheelLayout
        The maps between wheel forces and the body-frame wrench.

    Raises
    ------
    LayoutError
        With the reason, for fewer than three wheels, two at one place, or a layout that
        cannot produce every planar force and yaw moment.
    """
    return _layout(tuple(_exact_angle(a) for a in angles))


def _exact_angle(angle: sp.Expr) -> sp.Expr:
    """``angle`` exact: a rational multiple of pi as it is, else :func:`sympy.nsimplify`'s.

    nsimplify's search on some rational multiples of pi takes long.
    """
    angle = sp.sympify(angle)
    return angle if (angle / sp.pi).is_rational else sp.nsimplify(angle)


@cache
def _layout(angles: tuple) -> WheelLayout:
    """:func:`layout` of exact angles, computed once per layout."""
    if len(angles) < 3:
        raise LayoutError(f"{len(angles)} wheels cannot produce a planar force and a yaw "
                          "moment: at least three are needed")
    turns = [sp.nsimplify(a / (2 * sp.pi)) % 1 for a in angles]
    for i in range(len(angles)):
        for j in range(i):
            if turns[i] == turns[j]:
                raise LayoutError(f"wheels {j + 1} and {i + 1} sit at the same angle "
                                  f"({degrees(angles[i])} and {degrees(angles[j])} deg)")
    cols = []
    for phi in angles:
        pos = S.L * sp.Matrix([sp.cos(phi), sp.sin(phi)])
        u = drive_direction(phi)
        cols.append([u[0], u[1], sp.trigsimp((pos[0] * u[1] - pos[1] * u[0]) / S.L)])
    B = sp.Matrix(cols).T
    # the inverse of B B^T by its adjugate: B A = I is then a polynomial identity in the
    # sines and cosines. Angles whose sines and cosines are radicals (multiples of 15 deg,
    # 18 deg, ...) are tidied to radicals; for others the algebra runs on one symbol per
    # sine and cosine (SymPy's determinant of nested radicals and unexpanded trig values
    # takes minutes), and their exact values go in at the end
    if not any(e.has(sp.sin, sp.cos) for e in B):
        tidy = lambda e: sp.radsimp(sp.expand(e))  # noqa: E731 - the radical case's tidy-up
        gram = (B * B.T).applyfunc(tidy)
        det = tidy(gram.det())
        _condition(angles, float(det), float(gram.trace()))
        A = (B.T * gram.adjugate()).applyfunc(lambda e: tidy(tidy(e) / det))
        return WheelLayout(angles=angles, balance=B, exact=A)
    sin = [sp.Symbol(f"s_{i}", real=True) for i in range(len(angles))]
    cos = [sp.Symbol(f"c_{i}", real=True) for i in range(len(angles))]
    # the moment arm of each wheel, (r x u)_z / L = c^2 + s^2, is 1
    arm = [sp.expand(c * c + s * s).subs(c**2, 1 - s**2) for s, c in zip(sin, cos, strict=True)]
    Bs = sp.Matrix([[-s for s in sin], cos, arm])
    gram = (Bs * Bs.T).applyfunc(sp.expand)
    det = sp.expand(gram.det(method="berkowitz"))
    exact = {**dict(zip(sin, (sp.sin(a) for a in angles), strict=True)),
             **dict(zip(cos, (sp.cos(a) for a in angles), strict=True))}
    _condition(angles, float(det.xreplace(exact)), float(gram.trace().xreplace(exact)))
    adj = gram.adjugate(method="berkowitz").applyfunc(sp.expand)
    return WheelLayout(angles=angles, balance=Bs.xreplace(exact),
                       generic=GenericMaps(Bs, adj, det, exact))


def _condition(angles: tuple, det: float, trace: float) -> None:
    """Refuse a layout whose ``det(B B^T) / trace(B B^T)^3`` is below the floor."""
    if abs(det) < CONDITION_FLOOR * trace**3:
        raise LayoutError(_ill_conditioned(angles))
