"""The designs that are not the paper's: the per-axis LQR and the outer platform loop.

Both are designed here once, for the robot generated for, so that the firmware's defaults
(``OMIP_ROBOT_DEFAULTS``) and the fixed-point controller, whose gains are fixed at
generation, carry them; the manifest's ``designs`` gives the same numbers to the runtime,
which redesigns the LQR with python-control for any other model (``omip.lqr_gain``; the tests
hold the two designs equal).

LQR: per axis, state ``(s, angle, s', angle')`` of the planar linearization about upright
with the rod's inertia and the frictions (:func:`derive.model.linearize.planar_linearization`,
``I, c, k`` the robot's), ``F = -K (s, angle, s', angle')``. Weights by Bryson's rule,
``Q = diag(1/s_max^2, 1/angle_max^2, 1/v_max^2, 1/rate_max^2)``, ``R = 1/F_max^2``, each bound
a dimensionless number (:data:`BRYSON`) times the robot's own scale (:func:`scales`): a
dynamically similar robot gets the similar design.

Outer loop: the angle reference ``alpha_r = -(k_p s + k_v s')`` clipped to ``+-limit`` through
a critically damped second-order filter (:data:`OUTER`); the firmware integrates the filter by
forward Euler over its period (:func:`outer_filter`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import mpmath
import sympy as sp

from derive.model import linearize
from derive.model import symbols as S
from derive.model.robot import Robot

BRYSON = {"s_max": 5 / 3, "angle_max": 0.05, "v_max": 0.5 / math.sqrt(9.81 * 0.3),
          "rate_max": 0.5 / math.sqrt(9.81 / 0.3), "force_max": 2.0 / (0.6 * 9.81)}
"""The Bryson bounds in dimensionless form: travel per ``l``, speed per ``sqrt(g l)``, rate per
``sqrt(g / l)``, force per ``(M + m) g`` (chosen on the paper's robot: 0.5 m, 0.05 rad,
0.5 m/s, 0.5 rad/s and 2 N there)."""

LQR_GAINS = ("k_s", "k_angle", "k_v", "k_rate")
"""The per-axis gain's entries, in the state's order."""

OUTER = {"k_p": 0.03, "k_v": 0.08, "wn": 4.0, "zeta": 1.0, "limit": 0.1}
"""The outer loop's gains: position [rad/m] and velocity [rad s/m] feedback, the reference
filter's natural frequency [rad/s] and damping ratio, the angle command's limit [rad]. To
first order ``s'' = -g (k_p s + k_v s')``: ``omega = sqrt(g k_p) = 0.54 rad/s`` and damping
``g k_v / (2 omega) = 0.72`` with the paper's g, slower than the inner loop and the filter."""


def scales(values: dict[str, float]) -> dict[str, float]:
    """The robot's own scale of each Bryson bound.

    Parameters
    ----------
    values : dict
        ``M``, ``m``, ``l``, ``g`` by name.

    Returns
    -------
    dict
        Bound name to its scale (:data:`BRYSON`'s keys).
    """
    M, m, l, g = (values[n] for n in ("M", "m", "l", "g"))
    return {"s_max": l, "angle_max": 1.0, "v_max": math.sqrt(g * l),
            "rate_max": math.sqrt(g / l), "force_max": (M + m) * g}


@dataclass(frozen=True)
class LqrDesign:
    """The per-axis LQR of one robot.

    Attributes
    ----------
    bounds : dict
        The Bryson bounds in the robot's units (:data:`BRYSON` times :func:`scales`).
    gain : tuple of float
        ``K`` in the order of :data:`LQR_GAINS`.
    poles : tuple of complex
        The closed loop's poles on the linearization.
    """

    bounds: dict
    gain: tuple
    poles: tuple


DIGITS = (40, 80, 160)
"""Working precisions of the Riccati solution, tried in turn until the closed loop is stable
(mpmath: the same digits on every machine, so the generated gains are the same bytes
everywhere). A stiff robot (a tiny rod with a large joint friction: eigenvalues ten orders
apart) needs more than 40."""


def _care(A: mpmath.matrix, B: mpmath.matrix, Q: mpmath.matrix, r: mpmath.mpf) -> mpmath.matrix:
    """The stabilizing solution of ``A'X + XA - X B B' X / r + Q = 0``.

    From the Hamiltonian ``[[A, -B B'/r], [-Q, -A']]``: the eigenvectors of its eigenvalues
    with negative real part span ``[U1; U2]``, and ``X = U2 U1^-1``.
    """
    n = A.rows
    H = mpmath.zeros(2 * n, 2 * n)
    G = B * B.T / r
    for i in range(n):
        for j in range(n):
            H[i, j], H[i, n + j] = A[i, j], -G[i, j]
            H[n + i, j], H[n + i, n + j] = -Q[i, j], -A[j, i]
    E, V = mpmath.eig(H)
    stable = [k for k in range(2 * n) if mpmath.re(E[k]) < 0]
    if len(stable) != n:
        raise ArithmeticError("the Hamiltonian has eigenvalues on the imaginary axis")
    U1, U2 = mpmath.zeros(n, n), mpmath.zeros(n, n)
    for c, k in enumerate(stable):
        for i in range(n):
            U1[i, c], U2[i, c] = V[i, k], V[n + i, k]
    X = U2 * mpmath.inverse(U1)
    return X.apply(mpmath.re)


def plant(robot: Robot) -> tuple[sp.Matrix, sp.Matrix]:
    """The robot's planar linearization ``(A, B)`` about upright, exact.

    With the robot's own ``M, m, l, g, I, c, k``: what the LQR is designed on.

    Parameters
    ----------
    robot : Robot
        The robot.

    Returns
    -------
    tuple of sympy.Matrix
        ``A`` (4x4) and ``B`` (4x1) for the state ``(s, angle, s', angle')``.
    """
    lin = linearize.planar_linearization("xz", paper_assumption=False)
    tab = robot.symbol_values()
    sub = {s: tab[s] for s in (S.M, S.m, S.l, S.g, S.I, S.c, S.k)}
    return lin.A.subs(sub), lin.B.subs(sub)


@cache
def design(robot: Robot) -> LqrDesign:
    """The LQR of the robot's planar linearization (the Riccati equation at 40 digits or more).

    Parameters
    ----------
    robot : Robot
        The robot (its M, m, l, g, I, c, k).

    Returns
    -------
    LqrDesign
        The bounds, the gain and the closed-loop poles.

    Raises
    ------
    ArithmeticError
        When the Riccati equation has no stabilizing solution.
    """
    A, B = plant(robot)
    tab = robot.symbol_values()
    scale = scales({S.describe(s).name: float(tab[s]) for s in (S.M, S.m, S.l, S.g)})
    bounds = {k: BRYSON[k] * scale[k] for k in BRYSON}
    for digits in DIGITS:
        gain, poles = _solve(A, B, bounds, digits)
        if all(math.isfinite(g) for g in gain) and all(p.real < 0 for p in poles):
            return LqrDesign(bounds, gain, poles)
    raise ArithmeticError(f"no stabilizing LQR for the robot {robot.name} at "
                          f"{DIGITS[-1]} digits")


def _solve(A_exact: sp.Matrix, B_exact: sp.Matrix, bounds: dict,
           digits: int) -> tuple[tuple, tuple]:
    """The gain and the closed-loop poles at ``digits`` digits."""
    with mpmath.workdps(digits):
        A = mpmath.matrix([[mpmath.mpmathify(sp.N(v, digits)) for v in row]
                           for row in A_exact.tolist()])
        B = mpmath.matrix([[mpmath.mpmathify(sp.N(v, digits))] for v in B_exact])
        Q = mpmath.diag([1 / mpmath.mpf(bounds[k]) ** 2
                         for k in ("s_max", "angle_max", "v_max", "rate_max")])
        r = 1 / mpmath.mpf(bounds["force_max"]) ** 2
        try:
            X = _care(A, B, Q, r)
        except ArithmeticError:
            return (math.nan,), ()
        K = (B.T * X) / r
        poles = mpmath.eig(A - B * K, left=False, right=False)
        return (tuple(float(K[0, j]) for j in range(K.cols)),
                tuple(complex(p) for p in poles))


def defaults(robot: Robot) -> dict[str, float]:
    """The designs' values of the firmware's ``omip_params`` (``lqr_k_*``, ``outer_*``).

    Parameters
    ----------
    robot : Robot
        The robot generated for.

    Returns
    -------
    dict
        Range key (:data:`derive.model.scenario.RANGES`) to value.
    """
    gains = dict(zip((f"lqr_{n}" for n in LQR_GAINS), design(robot).gain, strict=True))
    return {**gains, **{f"outer_{n}": v for n, v in OUTER.items()}}


def manifest_entry(robot: Robot) -> dict:
    """The designs as JSON data for the manifest's ``designs``.

    Parameters
    ----------
    robot : Robot
        The robot generated for.

    Returns
    -------
    dict
        ``lqr`` (the dimensionless Bryson bounds, the robot's bounds, the gain and the
        closed-loop poles) and ``outer`` (the gains).
    """
    d = design(robot)
    return {"lqr": {"bryson": dict(BRYSON), "bounds": d.bounds,
                    "gain": dict(zip(LQR_GAINS, d.gain, strict=True)),
                    "poles": [[p.real, p.imag] for p in d.poles]},
            "outer": dict(OUTER)}


def lqr_force(gain: tuple, s: sp.Expr, angle: sp.Expr, v: sp.Expr, rate: sp.Expr) -> sp.Expr:
    """``F = -K (s, angle, s', angle')``: one axis's LQR force.

    Parameters
    ----------
    gain : tuple
        The four gains (:data:`LQR_GAINS`), symbols or numbers.
    s, angle, v, rate : sympy.Expr
        The platform's position and velocity, the angle and its rate on that axis.

    Returns
    -------
    sympy.Expr
        The force [N].
    """
    return -(gain[0] * s + gain[1] * angle + gain[2] * v + gain[3] * rate)


def outer_filter(k_p, k_v, wn, zeta, limit, s, v, ref, refdot, dt, clip=None):
    """The outer loop's reference and the filter's next state after ``dt`` (forward Euler).

    Parameters
    ----------
    k_p, k_v, wn, zeta, limit : sympy.Expr or number
        The gains (:data:`OUTER`).
    s, v : sympy.Expr or number
        The platform's position and velocity on the axis.
    ref, refdot : sympy.Expr or number
        The filter's state: the angle reference and its rate.
    dt : sympy.Expr or number
        The period [s].
    clip : callable, optional
        ``clip(x, lo, hi)`` for the command (default: ``min(max(x, lo), hi)``).

    Returns
    -------
    reference : tuple
        ``(alpha_r, alpha_r', alpha_r'')`` for the backstepping law.
    following : tuple
        ``(ref, refdot)`` after ``dt``.
    """
    clip = clip or (lambda x, lo, hi: min(max(x, lo), hi))
    cmd = clip(-(k_p * s + k_v * v), -limit, limit)
    refddot = wn**2 * (cmd - ref) - 2 * zeta * wn * refdot
    return (ref, refdot, refddot), (ref + dt * refdot, refdot + dt * refddot)
