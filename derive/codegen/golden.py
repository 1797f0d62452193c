"""Golden vectors for the C functions: ``generated/c/golden/NAME.csv``.

Inputs are drawn from a seeded generator and rounded to 6 decimals (exact decimals);
outputs are the SymPy reference evaluated with 30 significant digits and printed with 17,
so the files are the same on every machine (no libm in the loop). For unit tests on a
target board: feed the inputs, compare the outputs within the error model of the target's
precision.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from decimal import Decimal

import mpmath
import sympy as sp

from derive.codegen import casadi_functions as CF
from derive.codegen.banner import BANNER
from derive.control import yaw
from derive.model import symbols as S
from derive.model.robot import Robot

ROWS = 16
DIGITS = 30


def _draw(rng: random.Random, lo: float, hi: float) -> sp.Rational:
    return sp.Rational(round(rng.uniform(lo, hi) * 10**6), 10**6)


def _fmt(v: sp.Expr) -> str:
    """Inputs (exact decimals) as they are; outputs rounded to 17 significant digits."""
    if isinstance(v, sp.Rational) and 10**6 % int(v.q) == 0:  # an input: exact decimal
        return str(Decimal(int(v.p)) / Decimal(int(v.q)))
    if isinstance(v, sp.Basic):  # exact SymPy result (wheels, sensor)
        v = sp.N(v, DIGITS)
    with mpmath.workdps(DIGITS):
        return mpmath.nstr(mpmath.mpf(v), 17, min_fixed=-4, max_fixed=6)


def _mp(args: tuple, exprs: list[sp.Expr]) -> Callable:
    """Evaluate ``exprs`` with mpmath at ``DIGITS`` digits (fast, and machine independent)."""
    f = sp.lambdify(args, list(exprs), "mpmath")

    def call(*values: sp.Rational) -> list:
        with mpmath.workdps(DIGITS):
            return f(*(mpmath.mpf(v.p) / v.q for v in values))
    return call


def _table(columns: list[str], rows: list[list[sp.Expr]]) -> bytes:
    lines = [f"# {BANNER}", ",".join(columns)]
    lines += [",".join(_fmt(v) for v in row) for row in rows]
    return ("\n".join(lines) + "\n").encode()


def _vector(name: str, size: int) -> list[str]:
    return [f"{name}[{i}]" for i in range(size)]


def _planar(rng: random.Random, robot: Robot) -> bytes:
    accs, z = CF.planar_expressions(full=False)
    par = CF.PLANAR_P
    tab = robot.symbol_values()
    f = _mp((*z, S.F_x, *par), accs)
    rows = []
    for _ in range(ROWS):
        st = [_draw(rng, -2, 2), _draw(rng, -1.4, 1.4), _draw(rng, -3, 3), _draw(rng, -3, 3)]
        F = _draw(rng, -20, 20)
        p = [sp.Rational(tab[s]) for s in par]
        rows.append([*st, F, *p, *f(*st, F, *p)])
    return _table([*_vector("q", 2), *_vector("dq", 2), "F", *_vector("p", len(par)),
                   *_vector("ddq", 2)], rows)


def _omip(rng: random.Random, robot: Robot) -> bytes:
    exprs, z = CF.omip_expressions()
    par = CF.FULL_P
    tab = robot.symbol_values()
    f = _mp((*z, S.F_x, S.F_y, *par), exprs)
    rows = []
    for _ in range(ROWS // 2):  # the 3-D model is slow to evaluate at 30 digits
        st = [_draw(rng, -2, 2), _draw(rng, -2, 2), _draw(rng, -1.4, 1.4),
              _draw(rng, -1.4, 1.4), *(_draw(rng, -3, 3) for _ in range(4))]
        F = [_draw(rng, -20, 20), _draw(rng, -20, 20)]
        p = [*(sp.Rational(tab[s]) for s in CF.PLANAR_P),  # and nonzero I, c, k:
             sp.Rational(3, 1000), sp.Rational(1, 100), sp.Rational(1, 20)]
        vals = f(*st, *F, *p)
        with mpmath.workdps(DIGITS):
            ddq = mpmath.lu_solve(mpmath.matrix([vals[4 * i:4 * i + 4] for i in range(4)]),
                                  mpmath.matrix(vals[16:]))
        rows.append([*st, *F, *p, *ddq])
    return _table([*_vector("q", 4), *_vector("dq", 4), *_vector("F", 2), *_vector("p", len(par)),
                   *_vector("ddq", 4)], rows)


def _backstepping(rng: random.Random, robot: Robot) -> bytes:
    exprs, state, ref = CF.backstepping_expressions()
    par = CF.CONTROL_P
    tab = robot.symbol_values()
    f = _mp((*state, *ref, *par), exprs)
    rows = []
    for _ in range(ROWS):
        s = [_draw(rng, -1.4, 1.4), _draw(rng, -3, 3), _draw(rng, 0.05, 1)]
        r = [_draw(rng, -0.5, 0.5) for _ in range(3)]
        p = [sp.Rational(tab[x]) for x in par]
        rows.append([*s, *r, *p, *f(*s, *r, *p)])
    return _table([*_vector("s", 3), *_vector("r", 3), *_vector("p", len(par)),
                   *_vector("out", 4)], rows)


def _wheels(rng: random.Random, robot: Robot) -> bytes:
    lay = robot.layout()
    rows = []
    for _ in range(ROWS):
        F = [_draw(rng, -20, 20), _draw(rng, -20, 20), _draw(rng, -2, 2)]
        L = _draw(rng, 0.05, 0.5)
        rows.append([*F, L, *lay.wheel_forces(*F).subs(S.L, L)])
    return _table([*_vector("F", 3), "L", *_vector("F_w", lay.count)], rows)


def _platform(rng: random.Random, robot: Robot) -> bytes:
    lay = robot.layout()
    rows = []
    for _ in range(ROWS):
        f = [_draw(rng, -20, 20) for _ in range(lay.count)]
        L = _draw(rng, 0.05, 0.5)
        net = lay.platform_force(sp.Matrix(f)).subs(S.L, L)
        rows.append([*f, L, *net])
    return _table([*_vector("F_w", lay.count), "L", *_vector("F", 3)], rows)


def _world_to_body(rng: random.Random, robot: Robot) -> bytes:
    del robot  # the rotation is the same for every robot
    law = yaw.derive()
    rows = []
    for _ in range(ROWS):
        F, psi = [_draw(rng, -20, 20), _draw(rng, -20, 20)], _draw(rng, -3.5, 3.5)
        rows.append([*F, psi, *law.body_force.subs({S.F_x: F[0], S.F_y: F[1],
                                                    law.state[0]: psi})])
    return _table([*_vector("F", 2), "psi", *_vector("F_b", 2)], rows)


def _yaw_control(rng: random.Random, robot: Robot) -> bytes:
    law = yaw.derive()
    p = [robot.value(k) for k in ("platform.I_z", "control.yaw_wn", "control.yaw_zeta")]
    rows = []
    for _ in range(ROWS):
        st, ref = [_draw(rng, -1, 1), _draw(rng, -5, 5)], _draw(rng, -1, 1)
        env = {**dict(zip(law.state, st, strict=True)), S.psi_r: ref,
               **dict(zip(CF.YAW_P, p, strict=True))}
        rows.append([*st, ref, *p, law.moment.subs(env)])
    return _table([*_vector("s", 2), "psi_r", *_vector("p", 3), "N_z"], rows)


def _motor_command(rng: random.Random, robot: Robot) -> bytes:
    me = CF.motor_expressions(robot)
    n = len(me.duty)
    p = [robot.symbol_values()[s] for s in CF.MOTOR_P]
    rows = []
    for _ in range(ROWS):
        fw = [_draw(rng, -8, 8) for _ in range(n)]
        motion = [_draw(rng, -0.8, 0.8), _draw(rng, -0.8, 0.8), _draw(rng, -3.5, 3.5),
                  _draw(rng, -2, 2)]
        env = {**dict(zip(me.forces, fw, strict=True)),
               **dict(zip(me.motion, motion, strict=True)),
               **dict(zip(CF.MOTOR_P, p, strict=True))}
        raw = [sp.N(d.subs(env), DIGITS) for d in me.duty]
        duty = [max(-1, min(1, d)) for d in raw]
        rows.append([*fw, *motion, *p, *duty, int(any(abs(d) > 1 for d in raw))])
    return _table([*_vector("F_w", n), *_vector("v", 2), "psi", "psidot", *_vector("p", 7),
                   *_vector("duty", n), "saturated"], rows)


def _sensor(rng: random.Random, robot: Robot) -> bytes:
    e = CF.sensor_expression(robot)
    rows = []
    for _ in range(ROWS):
        vmin, vmax = _draw(rng, 0, 1), _draw(rng, 4, 5)
        v = _draw(rng, float(vmin), float(vmax))
        rows.append([v, vmin, vmax, e.subs({S.V_pot: v, S.V_min: vmin, S.V_max: vmax})])
    return _table(["V", "V_min", "V_max", "angle"], rows)


TABLES: dict[str, Callable[[random.Random, Robot], bytes]] = {
    "planar_dynamics": _planar, "omip_dynamics": _omip, "backstepping": _backstepping,
    "wheel_forces": _wheels, "platform_force": _platform, "world_to_body": _world_to_body,
    "yaw_control": _yaw_control, "motor_command": _motor_command, "sensor_angle": _sensor,
}


def render(robot: Robot) -> dict[str, bytes]:
    """``c/golden/NAME.csv`` for each table, each from its own seeded generator.

    Parameters
    ----------
    robot : Robot
        The robot generated for (its parameters and wheel layout).

    Returns
    -------
    dict
        Path (relative to ``generated/``) to bytes.
    """
    return {f"c/golden/{name}.csv": make(random.Random(f"omip-golden-{name}"), robot)
            for name, make in TABLES.items()}
