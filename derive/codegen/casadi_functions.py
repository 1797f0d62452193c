"""The CasADi backend: one CasADi Function per spec of :mod:`derive.codegen.spec`.

Names, argument order and sizes are public API (the specs; ``generated/manifest.json``);
this module only builds each function's outputs from the spec's expressions, translated
node by node (:mod:`derive.codegen.to_casadi`).
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import sympy as sp

from derive.codegen import spec as SP
from derive.codegen.to_casadi import translate
from derive.control import closed_loop, yaw
from derive.model import linearize
from derive.model import symbols as S
from derive.model.robot import Robot

Builder = Callable[[list[ca.SX]], list[ca.SX]]
"""The outputs of one function from its symbolic inputs, in the spec's port order."""


def _map(symbols: tuple, sx: ca.SX) -> dict:
    return {s: sx[i] for i, s in enumerate(symbols)}


def _planar(full: bool) -> Callable[[list[ca.SX]], list[ca.SX]]:
    def build(args: list[ca.SX]) -> list[ca.SX]:
        q, dq, F, p = args
        accs, z = SP.planar_expressions(full)
        env = {**_map(z[:2], q), **_map(z[2:], dq), S.F_x: F[0],
               **_map(SP.FULL_P if full else SP.PLANAR_P, p)}
        return [ca.vertcat(*translate(accs, env))]
    return build


def _omip(args: list[ca.SX]) -> list[ca.SX]:
    q, dq, F, p = args
    exprs, z = SP.omip_expressions()
    env = {**_map(z[:4], q), **_map(z[4:], dq), S.F_x: F[0], S.F_y: F[1], **_map(SP.FULL_P, p)}
    out = translate(exprs, env)
    mass = ca.reshape(ca.vertcat(*out[:16]), 4, 4)  # symmetric: row/column order moot
    return [ca.solve(mass, ca.vertcat(*out[16:]))]


def _wheel_forces(robot: Robot) -> Callable[[list[ca.SX]], list[ca.SX]]:
    def build(args: list[ca.SX]) -> list[ca.SX]:
        F, L = args
        alloc, _ = SP.wheel_expressions(robot)
        return [ca.vertcat(*translate(list(alloc), {S.F_bx: F[0], S.F_by: F[1], S.N_z: F[2],
                                                    S.L: L}))]
    return build


def _platform_force(robot: Robot) -> Callable[[list[ca.SX]], list[ca.SX]]:
    def build(args: list[ca.SX]) -> list[ca.SX]:
        fw, L = args
        _, net = SP.wheel_expressions(robot)
        n = robot.layout().count
        env = {**_map(SP.wheel_symbols(n), fw), S.L: L}
        return [ca.vertcat(*translate(list(net), env))]
    return build


def _platform_motion(args: list[ca.SX]) -> list[ca.SX]:
    F, psi, I_z = args
    env = {S.F_bx: F[0], S.F_by: F[1], S.N_z: F[2], sp.Symbol("psi", real=True): psi,
           S.I_z: I_z}
    out = translate(list(SP.motion_expressions()), env)
    return [ca.vertcat(out[0], out[1]), out[2]]


def _motor(robot: Robot, inverse: bool) -> Callable[[list[ca.SX]], list[ca.SX]]:
    def build(args: list[ca.SX]) -> list[ca.SX]:
        given, v, psi, psid, p = args
        me = SP.motor_expressions(robot)
        env = {**_map(me.motion, ca.vertcat(v, psi, psid)), **_map(SP.MOTOR_P, p)}
        if inverse:
            clipped = ca.fmin(ca.fmax(given, -1), 1)
            return [ca.vertcat(*translate(list(me.force), {**env, **_map(me.duties, clipped)}))]
        raw = ca.vertcat(*translate(list(me.duty), {**env, **_map(me.forces, given)}))
        saturated = ca.mmax(ca.fabs(raw)) > 1
        return [ca.fmin(ca.fmax(raw, -1), 1), saturated]
    return build


def _world_to_body(args: list[ca.SX]) -> list[ca.SX]:
    F, psi = args
    law = yaw.derive()
    return [ca.vertcat(*translate(list(law.body_force), {S.F_x: F[0], S.F_y: F[1],
                                                        law.state[0]: psi}))]


def _yaw_control(args: list[ca.SX]) -> list[ca.SX]:
    s, psi_r, p = args
    law = yaw.derive()
    env = {**_map(law.state, s), S.psi_r: psi_r, **_map(SP.YAW_P, p)}
    return translate([law.moment], env)


def _backstepping(args: list[ca.SX]) -> list[ca.SX]:
    s, r, p = args
    st = closed_loop.staged_controller()  # = backstepping_expressions(), in stages (tested)
    env = {**_map(st.state, s), **_map(st.reference, r),
           **_map(SP.CONTROL_P, p)}
    return translate(list(st.outputs), env, definitions=st.definitions)


def _closed_loop(args: list[ca.SX]) -> list[ca.SX]:
    s, r, p = args
    st = closed_loop.staged_closed_loop()
    env = {**_map(st.state, s), **_map(st.reference, r),
           **_map(SP.CLOSED_LOOP_P, p)}
    out = translate(list(st.outputs), env, definitions=st.definitions)
    return [ca.vertcat(*out[:5]), *out[5:]]


def _linearization(three_d: bool) -> Callable[[list[ca.SX]], list[ca.SX]]:
    def build(args: list[ca.SX]) -> list[ca.SX]:
        (p,) = args
        lin = (linearize.coupled_linearization(paper_assumption=False) if three_d
               else linearize.planar_linearization("xz", paper_assumption=False))
        env = _map(SP.FULL_P, p)
        n, m = lin.B.shape
        a = translate(list(lin.A.T), env, cse=False)  # column-major for reshape
        b = translate(list(lin.B.T), env, cse=False)
        return [ca.reshape(ca.vertcat(*a), n, n), ca.reshape(ca.vertcat(*b), n, m)]
    return build


def _sensor(robot: Robot) -> Callable[[list[ca.SX]], list[ca.SX]]:
    def build(args: list[ca.SX]) -> list[ca.SX]:
        v, vmin, vmax = args
        return translate([SP.sensor_expression(robot)], {S.V_pot: v, S.V_min: vmin,
                                                      S.V_max: vmax})
    return build


def builders(robot: Robot) -> dict[str, Builder]:
    """The builder of every spec of :func:`derive.codegen.spec.specs`, by name.

    Parameters
    ----------
    robot : Robot
        The robot generated for.

    Returns
    -------
    dict
        Function name to its builder.
    """
    return {
        "planar_dynamics": _planar(full=False), "planar_dynamics_full": _planar(full=True),
        "omip_dynamics": _omip, "wheel_forces": _wheel_forces(robot),
        "platform_force": _platform_force(robot), "platform_motion": _platform_motion,
        "motor_command": _motor(robot, inverse=False),
        "motor_force": _motor(robot, inverse=True), "world_to_body": _world_to_body,
        "yaw_control": _yaw_control, "backstepping": _backstepping,
        "closed_loop_planar": _closed_loop,
        "linearization_planar": _linearization(three_d=False),
        "linearization_3d": _linearization(three_d=True), "sensor_angle": _sensor(robot),
    }


def build(spec: SP.Spec, robot: Robot) -> ca.Function:
    """The CasADi Function of ``spec`` for ``robot``.

    Parameters
    ----------
    spec : Spec
        One of :func:`derive.codegen.spec.specs` of ``robot``.
    robot : Robot
        The robot generated for.

    Returns
    -------
    casadi.Function
        Named as the spec, its inputs and outputs named as its ports.
    """
    args = [ca.SX.sym(port.name, *port.shape) for port in spec.inputs]
    outs = builders(robot)[spec.name](args)
    return ca.Function(spec.name, args, outs, [p.name for p in spec.inputs],
                       [p.name for p in spec.outputs])
