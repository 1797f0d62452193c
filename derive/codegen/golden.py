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

from derive.codegen import spec as SP
from derive.codegen.banner import banner
from derive.control import lqr, yaw
from derive.model import symbols as S
from derive.model.robot import Robot

ROWS = 16
DIGITS = 30

WRITER = banner("derive/codegen/golden.py")
"""The banner of the golden vectors and their C check."""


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
            return f(*(_mpf(v) for v in values))
    return call


def _table(columns: list[str], rows: list[list[sp.Expr]]) -> bytes:
    lines = [f"# {WRITER}", ",".join(columns)]
    lines += [",".join(_fmt(v) for v in row) for row in rows]
    return ("\n".join(lines) + "\n").encode()


def _vector(name: str, size: int) -> list[str]:
    return [f"{name}[{i}]" for i in range(size)]


def _planar(rng: random.Random, robot: Robot) -> bytes:
    accs, z = SP.planar_expressions(full=False)
    par = SP.PLANAR_P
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
    exprs, z = SP.omip_expressions()
    par = SP.FULL_P
    tab = robot.symbol_values()
    f = _mp((*z, S.F_x, S.F_y, *par), exprs)
    rows = []
    for _ in range(ROWS // 2):  # the 3-D model is slow to evaluate at 30 digits
        st = [_draw(rng, -2, 2), _draw(rng, -2, 2), _draw(rng, -1.4, 1.4),
              _draw(rng, -1.4, 1.4), *(_draw(rng, -3, 3) for _ in range(4))]
        F = [_draw(rng, -20, 20), _draw(rng, -20, 20)]
        p = [*(sp.Rational(tab[s]) for s in SP.PLANAR_P),  # and nonzero I, c, k:
             sp.Rational(3, 1000), sp.Rational(1, 100), sp.Rational(1, 20)]
        vals = f(*st, *F, *p)
        with mpmath.workdps(DIGITS):
            ddq = mpmath.lu_solve(mpmath.matrix([vals[4 * i:4 * i + 4] for i in range(4)]),
                                  mpmath.matrix(vals[16:]))
        rows.append([*st, *F, *p, *ddq])
    return _table([*_vector("q", 4), *_vector("dq", 4), *_vector("F", 2), *_vector("p", len(par)),
                   *_vector("ddq", 4)], rows)


def _backstepping(rng: random.Random, robot: Robot) -> bytes:
    exprs, state, ref = SP.backstepping_expressions()
    par = SP.CONTROL_P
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
    alloc = lay.allocation_for_evaluation(DIGITS)
    rows = []
    for _ in range(ROWS):
        F = [_draw(rng, -20, 20), _draw(rng, -20, 20), _draw(rng, -2, 2)]
        L = _draw(rng, 0.05, 0.5)
        rows.append([*F, L, *(alloc * sp.Matrix([F[0], F[1], F[2] / L]))])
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
               **dict(zip(SP.YAW_P, p, strict=True))}
        rows.append([*st, ref, *p, law.moment.subs(env)])
    return _table([*_vector("s", 2), "psi_r", *_vector("p", 3), "N_z"], rows)


def _motor_command(rng: random.Random, robot: Robot) -> bytes:
    me = SP.motor_expressions(robot)
    n = len(me.duty)
    p = [robot.symbol_values()[s] for s in SP.MOTOR_P]
    # mpmath, not subs: one compiled evaluation instead of SymPy rebuilding each tree
    f = _mp((*me.forces, *me.motion, *SP.MOTOR_P), me.duty)
    rows = []
    for _ in range(ROWS):
        fw = [_draw(rng, -8, 8) for _ in range(n)]
        motion = [_draw(rng, -0.8, 0.8), _draw(rng, -0.8, 0.8), _draw(rng, -3.5, 3.5),
                  _draw(rng, -2, 2)]
        raw = f(*fw, *motion, *p)
        duty = [max(-1, min(1, d)) for d in raw]
        rows.append([*fw, *motion, *p, *duty, int(any(abs(d) > 1 for d in raw))])
    return _table([*_vector("F_w", n), *_vector("v", 2), "psi", "psidot", *_vector("p", 7),
                   *_vector("duty", n), "saturated"], rows)


LAW_NAMES = ("adaptive", "lqr", "outer")
"""``omip_params.law``'s values by name (``OMIP_LAW_ADAPTIVE``, ``_LQR``, ``_OUTER``)."""


def _mpf(v) -> mpmath.mpf:
    """An exact rational (or an mpmath number) at the working precision."""
    return mpmath.mpf(v.p) / v.q if isinstance(v, sp.Rational) else mpmath.mpf(v)


def _forces(params: dict, state: list, ref: list, dt: sp.Rational, law: str,
            platform: list, filt: list) -> tuple:
    """Both planes' forces, l^ rates and the outer loop's next filter state, by the law."""
    exprs, st_sym, ref_sym = SP.backstepping_expressions()
    law_p = [params[f] for f in ("M", "m", "g", "K1", "K2", "lambda")]
    plane = _mp((*st_sym, *ref_sym, *SP.CONTROL_P), exprs[:2])
    alpha, alphadot, beta, betadot = state[:4]
    lo, hi = params["l_min"], params["l_max"]
    lx, ly = min(max(state[4], lo), hi), min(max(state[5], lo), hi)
    rx = ry = 0
    nxt = [0] * 4
    if law == "lqr":
        with mpmath.workdps(DIGITS):  # every number at the working precision, whatever mp's
            gain = [_mpf(params[f"lqr_{n}"]) for n in lqr.LQR_GAINS]
            fx = lqr.lqr_force(gain, *(_mpf(v) for v in (platform[0], alpha, platform[2],
                                                           alphadot)))
            fy = lqr.lqr_force(gain, *(_mpf(v) for v in (platform[1], beta, platform[3],
                                                           betadot)))
    elif law == "outer":
        with mpmath.workdps(DIGITS):
            k = [_mpf(params[f"outer_{n}"]) for n in lqr.OUTER]
            r_x, nx = lqr.outer_filter(*k, *(_mpf(v) for v in (platform[0], platform[2],
                                                                 filt[0], filt[1], dt)))
            r_y, ny = lqr.outer_filter(*k, *(_mpf(v) for v in (platform[1], platform[3],
                                                                 filt[2], filt[3], dt)))
        fx, _ = plane(alpha, alphadot, params["l"], *r_x,
                      *law_p)
        fy, _ = plane(beta, betadot, params["l"], *r_y, *law_p)
        nxt = [*nx, *ny]
    else:
        fx, rx = plane(alpha, alphadot, lx, *ref[0:3], *law_p)
        fy, ry = plane(beta, betadot, ly, *ref[3:6], *law_p)
    return fx, fy, rx, ry, lx, ly, nxt


def control_step_reference(robot: Robot, params: dict, state: list, ref: list,
                           dt: sp.Rational, law: str = "adaptive", platform: list | None = None,
                           filt: list | None = None) -> list:
    """``omip_control_step`` from the derivation at 30 digits: status, then the command.

    Parameters
    ----------
    robot : Robot
        The robot (its wheels).
    params : dict
        ``omip_params``' real fields to exact values.
    state : list
        ``alpha, alphadot, beta, betadot, lhat_x, lhat_y, psi, psidot``.
    ref : list
        ``alpha_r[3], beta_r[3], psi_r``.
    dt : sympy.Rational
        The period [s].
    law : str, optional
        One of :data:`LAW_NAMES`.
    platform : list, optional
        ``x, y, xdot, ydot`` (the LQR and the outer loop).
    filt : list, optional
        ``ref_x, refdot_x, ref_y, refdot_y`` (the outer loop).

    Returns
    -------
    list
        ``status, F_x, F_y, N_z, F_w[n], lhat_x, lhat_y`` (the guard's branches of the C;
        inputs inside the envelope and finite, as the golden rows are drawn), then with a
        ``platform`` the filter's next ``ref_x, refdot_x, ref_y, refdot_y``.
    """
    yl = yaw.derive()
    lay = robot.layout()
    psi, psid = state[6:8]
    lo, hi = params["l_min"], params["l_max"]
    projected = law == "adaptive" and not (lo <= state[4] <= hi and lo <= state[5] <= hi)
    status = 32 if projected else 0
    fx, fy, rx, ry, lx, ly, nxt = _forces(params, state, ref, dt, law,
                                          platform or [0] * 4, filt or [0] * 4)
    with mpmath.workdps(DIGITS):
        env = {yl.state[0]: psi, yl.state[1]: psid, S.psi_r: ref[6], S.I_z: params["I_z"],
               S.yaw_wn: params["yaw_wn"], S.yaw_zeta: params["yaw_zeta"]}
        nz = mpmath.mpf(sp.N(yl.moment.subs(env), DIGITS))
        c, s_ = mpmath.cos(_mpf(psi)), mpmath.sin(_mpf(psi))
        body = [c * fx + s_ * fy, -s_ * fx + c * fy]
        alloc = [[mpmath.mpf(sp.N(v, DIGITS)) for v in row]
                 for row in lay.allocation_for_evaluation(DIGITS).tolist()]
        L = _mpf(params["L"])
        fw = [a[0] * body[0] + a[1] * body[1] + a[2] * nz / L for a in alloc]
        worst, fmax = max(abs(f) for f in fw), _mpf(params["force_max"])
        if worst > fmax:
            k = fmax / worst
            fx, fy, nz = fx * k, fy * k, nz * k
            fw = [min(max(f * k, -fmax), fmax) for f in fw]
            status |= 4
        dtm = _mpf(dt)
        new = [min(max(_mpf(lh) + dtm * r, _mpf(lo)), _mpf(hi)) for lh, r in ((lx, rx), (ly, ry))]
    out = [sp.Integer(status), fx, fy, nz, *fw, *new]
    return out if platform is None else [*out, *nxt]


_STEP_COLUMNS = ["alpha", "alphadot", "beta", "betadot", "lhat_x", "lhat_y", "psi", "psidot"]
_PLATFORM_COLUMNS = ["x", "y", "xdot", "ydot", "ref_x", "refdot_x", "ref_y", "refdot_y"]


def _step_table(rng: random.Random, robot: Robot, law: str) -> bytes:

    params = {f: sp.Rational(str(v)) for f, v in SP.defaults(robot).items()}
    n = robot.layout().count
    rows = []
    for k in range(ROWS):
        state = [_draw(rng, -1.0, 1.0), _draw(rng, -3, 3), _draw(rng, -1.0, 1.0),
                 _draw(rng, -3, 3), _draw(rng, 0.0, 2.5), _draw(rng, 0.02, 2.2),
                 _draw(rng, -3.5, 3.5), _draw(rng, -2, 2)]
        ref = [_draw(rng, -0.2, 0.2) if k % 2 else sp.Integer(0) for _ in range(7)]
        dt = sp.Rational(1, 100)
        if law == "adaptive":
            out = control_step_reference(robot, params, state, ref, dt)
            rows.append([*state, *ref, dt, *out])
            continue
        # small states in even rows (inside the force limit), large in odd (saturated)
        big = 10 if k % 2 else 1
        platform = [_draw(rng, -0.5 * big, 0.5 * big) for _ in range(4)]
        filt = [_draw(rng, -0.1, 0.1), _draw(rng, -0.5, 0.5), _draw(rng, -0.1, 0.1),
                _draw(rng, -0.5, 0.5)]
        out = control_step_reference(robot, params, state, ref, dt, law, platform, filt)
        rows.append([*state, *platform, *filt, *ref, dt, *out])
    head = [*_STEP_COLUMNS, *([] if law == "adaptive" else _PLATFORM_COLUMNS),
            *_vector("alpha_r", 3), *_vector("beta_r", 3), "psi_r", "dt", "status",
            "F_x", "F_y", "N_z", *_vector("F_w", n), "lhat_x_new", "lhat_y_new"]
    if law != "adaptive":
        head += [f"{c}_new" for c in _PLATFORM_COLUMNS[4:]]
    return _table(head, rows)


def _control_step(rng: random.Random, robot: Robot) -> bytes:
    return _step_table(rng, robot, "adaptive")


def _control_step_lqr(rng: random.Random, robot: Robot) -> bytes:
    return _step_table(rng, robot, "lqr")


def _control_step_outer(rng: random.Random, robot: Robot) -> bytes:
    return _step_table(rng, robot, "outer")


def _sensor(rng: random.Random, robot: Robot) -> bytes:
    e = SP.sensor_expression(robot)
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
    "control_step": _control_step, "control_step_lqr": _control_step_lqr,
    "control_step_outer": _control_step_outer,
}


def _input_glue(spec: SP.Spec) -> tuple[list[str], list[str]]:
    """Declarations that copy a row's inputs, and the call's input arguments."""
    decl, args, pos = [], [], 0
    for k, port in enumerate(spec.inputs):
        size = port.shape[0] * port.shape[1]
        if size == 1:
            args.append(f"(omip_real)x[{pos}]")
        else:
            decl.append(f"omip_real in{k}[{size}];")
            decl += [f"in{k}[{j}] = (omip_real)x[{pos + j}];" for j in range(size)]
            args.append(f"in{k}")
        pos += size
    return decl, args


def _output_glue(spec: SP.Spec, where: dict) -> tuple[list[str], list[str], list[str]]:
    """Declarations of the outputs, the call's output arguments, the outputs in CSV order."""
    decl, args, outs = [], [], []
    if any(where.values()):
        decl.append(f"omip_real out[{sum(1 for v in where.values() if v)}];")
    for k, port in enumerate(spec.outputs):  # the order of c_library._c_arguments
        if port.name in where:
            outs.append(where[port.name] or "got")
            if where[port.name] and "out" not in args[-1:]:
                args.append("out")
        else:
            size = port.shape[0] * port.shape[1]
            decl.append(f"omip_real o{k}[{size}];")
            outs += [f"o{k}[{j}]" for j in range(size)]
            args.append(f"o{k}")
    return decl, args, outs


def _c_glue(name: str, robot: Robot) -> tuple[str, list[str]]:
    """The call of model function ``name`` on row ``x``, and its outputs' C names in order."""
    from derive.codegen import c_library  # noqa: PLC0415 - the C arguments of a spec

    spec = SP.spec(name, robot)
    where = c_library.output_names(spec)
    in_decl, in_args = _input_glue(spec)
    out_decl, out_args, outs = _output_glue(spec, where)
    ret = "got = " if "" in where.values() else ""
    c_name = name if name.startswith("omip_") else f"omip_{name}"
    call = f"{ret}{c_name}({', '.join([*in_args, *out_args])});"
    return "\n".join([*(["omip_real got;"] if ret else []), *in_decl, *out_decl, call]), outs


def check_program(robot: Robot, tables: dict[str, bytes]) -> str:
    """``c/omip_check.c``: every golden table compiled in, run on the host by ``make check``.

    Parameters
    ----------
    robot : Robot
        The robot generated for.
    tables : dict
        The golden tables, by function name (the CSV bytes of :func:`render`).

    Returns
    -------
    str
        The C program: exit status 0 when every output is within the tolerance.
    """
    lines = [f"/* {WRITER} */",
             ("/* The golden vectors (generated/c/golden, one CSV per function) compiled in: "
              "each row's inputs"),
             " * through the C function, its outputs against the 30-digit reference. Tolerance",
             " * relative to the row's largest output: 1e-9 in double precision, 2e-3 with",
             " * -DOMIP_SINGLE (float rounding through the longest expressions). */",
             "#include <math.h>", "#include <stdio.h>", '#include "omip.h"',
             '#include "omip_model.h"', "",
             "#ifdef OMIP_SINGLE", "#define TOL 2e-3", "#else", "#define TOL 1e-9", "#endif",
             "", "/* Outputs against the row's references; one line per miss. */",
             "static int compare(const char *name, int r, const double *got, const double *want,",
             "                   int n)", "{", "    double scale = 1.0;", "    int k, bad = 0;",
             "    for (k = 0; k < n; ++k) {",
             "        scale = fabs(want[k]) > scale ? fabs(want[k]) : scale;", "    }",
             "    for (k = 0; k < n; ++k) {",
             "        if (!(fabs(got[k] - want[k]) <= TOL * scale)) {",
             '            printf("%s row %d output %d: %.17g, want %.17g\\n", name, r, k, got[k],',
             "                   want[k]);", "            ++bad;", "        }", "    }",
             "    return bad;", "}", ""]
    mains = []
    for name, data in tables.items():
        text = data.decode().splitlines()
        columns = text[1].split(",")
        rows = [r.split(",") for r in text[2:]]
        body, outs = (_step_glue(robot, name) if name.startswith("control_step")
                      else _c_glue(name, robot))
        n_out = len(outs)
        n_in = len(columns) - n_out
        lines += [f"static int check_{name}(void)", "{",
                  f"    static const double rows[{len(rows)}][{len(columns)}] = {{"]
        lines += ["        {" + ", ".join(rows[r]) + "}," for r in range(len(rows))]
        lines += ["    };", "    int r, bad = 0;", f"    for (r = 0; r < {len(rows)}; ++r) {{",
                  "        const double *x = rows[r];"]
        lines += [f"        {ln}" for ln in body.splitlines()]
        lines += [f"        const double outs[{n_out}] = {{"
                  + ", ".join(f"(double){o}" for o in outs) + "};",
                  f'        bad += compare("{name}", r, outs, x + {n_in}, {n_out});', "    }",
                  f'    printf("{name}: %d rows, %s\\n", {len(rows)}, bad ? "FAILED" : "ok");',
                  "    return bad;", "}", ""]
        mains.append(f"    bad += check_{name}();")
    lines += ["int main(void)", "{", "    int bad = 0;", *mains, "    return bad ? 1 : 0;", "}",
              ""]
    return "\n".join(lines)


def _step_glue(robot: Robot, table: str) -> tuple[str, list[str]]:
    """The call of ``omip_control_step`` on a golden row.

    The robot's defaults, with the law of the table ``control_step[_lqr|_outer]``.
    """
    n = robot.layout().count
    law = table.removeprefix("control_step").removeprefix("_") or "adaptive"
    extra = law != "adaptive"
    at = 16 if extra else 8  # where the references start
    body = ["omip_real got;", "omip_params p = OMIP_ROBOT_DEFAULTS;",
            "omip_state s = {0};", "omip_reference ref;", "omip_command c;", "int k, status;",
            f"p.law = {c_law(law)};",
            "s.alpha = (omip_real)x[0]; s.alphadot = (omip_real)x[1];",
            "s.beta = (omip_real)x[2]; s.betadot = (omip_real)x[3];",
            "s.lhat_x = (omip_real)x[4]; s.lhat_y = (omip_real)x[5];",
            "s.psi = (omip_real)x[6]; s.psidot = (omip_real)x[7];"]
    if extra:
        body += [f"s.{f} = (omip_real)x[{8 + j}];" for j, f in enumerate(_PLATFORM_COLUMNS)]
    body += ["for (k = 0; k < 3; ++k) {", f"    ref.alpha_r[k] = (omip_real)x[{at} + k];",
             f"    ref.beta_r[k] = (omip_real)x[{at + 3} + k];", "}",
             f"ref.psi_r = (omip_real)x[{at + 6}];",
             f"status = omip_control_step(&p, &s, &ref, (omip_real)x[{at + 7}], &c);",
             "got = (omip_real)status;"]
    outs = ["got", "c.F_x", "c.F_y", "c.N_z", *(f"c.F_w[{i}]" for i in range(n)),
            "c.lhat_x", "c.lhat_y"]
    if extra:
        outs += [f"c.{f}" for f in _PLATFORM_COLUMNS[4:]]
    return "\n".join(body), outs


def c_law(name: str) -> str:
    """The C constant of the law ``name`` (:data:`LAW_NAMES`)."""
    return SP.LAWS[LAW_NAMES.index(name)]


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
    tables = {name: make(random.Random(f"omip-golden-{name}"), robot)
              for name, make in TABLES.items()}
    return {**{f"c/golden/{name}.csv": data for name, data in tables.items()},
            "c/omip_check.c": check_program(robot, tables).encode()}
