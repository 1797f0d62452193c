"""What every backend generates: the functions' ports, parameter tuples and expressions.

One backend-neutral description, SymPy only: the CasADi backend
(:mod:`derive.codegen.casadi_functions`), the C library (:mod:`derive.codegen.c_library`),
the firmware's controller (:mod:`derive.codegen.controller_c`), the fixed-point firmware
(:mod:`derive.codegen.fixed_point`) and the golden vectors (:mod:`derive.codegen.golden`)
all read the model from here, and none from another backend.

Names, argument order and sizes are public API (see ``generated/manifest.json``):

* ``planar_dynamics(q[2]=(x, alpha), dq[2], F, p=(M, m, l, g)) -> ddq[2]``   Eqs. 12-13
* ``planar_dynamics_full(q[2], dq[2], F, p=(M, m, l, g, I, c, k)) -> ddq[2]`` Eqs. 10-11
* ``omip_dynamics(q[4]=(x, y, alpha, beta), dq[4], F[2], p=(M, m, l, g, I, c, k)) -> ddq[4]``
* ``wheel_forces(F[3]=(F_bx, F_by, N_z), L) -> F_w[n]``, ``platform_force(F_w[n], L) -> F[3]``
  (the robot's n wheels, body frame); ``platform_motion(F[3], psi, I_z) -> (F[2], psiddot)``
* ``world_to_body(F[2], psi) -> F_b[2]``; ``yaw_control(s[2]=(psi, psidot), psi_r,
  p=(I_z, yaw_wn, yaw_zeta)) -> N_z``
* ``backstepping(s[3]=(alpha, alpha', lhat), r[3]=(alpha_r, alpha_r', alpha_r''),
  p=(M, m, g, K1, K2, lambda)) -> (F, lhat', x_e, e_b)``                     Eqs. 29, 43, 45
* ``linearization_planar(p=(M, m, l, g, I, c, k)) -> (A, B)``, ``linearization_3d(p) -> (A, B)``
* ``sensor_angle(V, V_min, V_max) -> angle``                                  Eq. 46
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp

from derive.control import backstepping as BS
from derive.control import feedback_linearization as FL
from derive.control import lqr
from derive.model import coupled, linearize, motor, planar, platform
from derive.model import scenario as SC
from derive.model import symbols as S
from derive.model.robot import Robot
from derive.symbolic.tidy import tidy


@dataclass(frozen=True)
class Port:
    """One input or output: name, shape (rows, cols), meaning, unit(s) and element names.

    ``elements`` names the entries of a parameter vector in order (empty for other ports);
    the manifest carries them, and the runtime builds its parameter vectors from them.
    """

    name: str
    shape: tuple[int, int]
    meaning: str
    units: tuple[str, ...]
    elements: tuple[str, ...] = ()


@dataclass(frozen=True)
class Spec:
    """A generated function: its name, what it computes, and its ports (every backend's)."""

    name: str
    doc: str
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]


PLANAR_P = (S.M, S.m, S.l, S.g)
"""Parameters of the paper's planar model (Eqs. 12-13)."""
FULL_P = (*PLANAR_P, S.I, S.c, S.k)
"""Parameters of the models with rod inertia and frictions (planar Eqs. 10-11, 3-D) and of
the linearizations."""
CONTROL_P = (S.M, S.m, S.g, S.K1, S.K2, S.lam)
"""Parameters of one plane's backstepping law (its model and gains; l is estimated)."""
CLOSED_LOOP_P = (S.M, S.m, S.l, S.g, S.K1, S.K2, S.lam)
"""Parameters of the jointly simplified closed loop of one plane."""


def _pport(params: tuple, what: str = "parameters") -> Port:
    names = tuple(S.describe(s).name for s in params)
    return Port("p", (len(params), 1), f"{what} ({', '.join(names)})",
                tuple(S.describe(s).unit for s in params), names)



@cache  # pure; shared by the CasADi, C and golden generators
def planar_expressions(full: bool) -> tuple[tuple[sp.Expr, ...], tuple[sp.Symbol, ...]]:
    """``(xddot, alphaddot)`` and the states ``(x, alpha, xdot, alphadot)``, plain symbols.

    Shared by the CasADi and the C generators.
    """
    mdl = planar.derive("xz") if full else planar.paper_model("xz")
    reps, z = linearize.plain_states((S.x, S.alpha))
    return tuple(tidy(S.replace(mdl.accelerations[v.diff(S.t, 2)], reps))
                 for v in (S.x, S.alpha)), z


@cache  # pure; shared by the CasADi, C and golden generators
def omip_expressions() -> tuple[tuple[sp.Expr, ...], tuple[sp.Symbol, ...]]:
    """The 3-D model's 16 mass-matrix entries (row-major), 4 forcing terms and 8 states.

    All in plain state symbols.
    """
    mdl = coupled.derive()
    reps, z = linearize.plain_states(mdl.q)
    return tuple(S.replace(e, reps) for e in (*mdl.mass_matrix, *mdl.forcing)), z


@cache  # pure; shared by the CasADi, C and golden generators
def sensor_expression(robot: Robot) -> sp.Expr:
    """Eq. 46 with the robot's potentiometer travel (the paper's: pi/3)."""
    from derive.model import sensor  # noqa: PLC0415 - tiny unit, keeps the import list short

    return sensor.angle_from_voltage().subs(S.span, robot.value("sensor.travel_deg")
                                            * sp.pi / 180)


def wheel_symbols(n: int) -> tuple[sp.Symbol, ...]:
    """The drive forces ``F1 ... Fn`` of ``n`` wheels."""
    return tuple(S.wheel_force(i + 1) for i in range(n))


@cache  # pure; shared by the CasADi, C and golden generators
def wheel_expressions(robot: Robot) -> tuple[tuple[sp.Expr, ...], tuple[sp.Expr, ...]]:
    """The robot's allocation ``F_w(F_bx, F_by, N_z, L)`` and balance ``(F_bx, F_by, N_z)(F_w, L)``.

    Exact radicals where the angles give them, else 30-digit constants
    (:meth:`derive.model.wheels.WheelLayout.for_code`).
    """
    lay = robot.layout()
    alloc = lay.allocation_for_code() * sp.Matrix([S.F_bx, S.F_by, S.N_z / S.L])
    forces = sp.Matrix(wheel_symbols(lay.count))
    bal = lay.for_code(lay.balance) * forces
    return tuple(alloc), (bal[0], bal[1], S.L * bal[2])


@cache  # pure; shared by the CasADi, C and golden generators
def motion_expressions() -> tuple[sp.Expr, ...]:
    """``(F_x, F_y, psi'')`` of the body-frame wrench at the heading, plain symbols."""
    mdl = platform.yaw_model()
    psi = sp.Symbol("psi", real=True)
    return tuple(e.subs(S.psi, psi) for e in (*mdl.world_force, mdl.psi_ddot))


YAW_P = (S.I_z, S.yaw_wn, S.yaw_zeta)
"""Parameters of the heading law."""
MOTOR_P = (S.L, S.r_w, S.N_g, S.eta, S.K_t, S.R_a, S.V_s)
"""Parameters of the wheels' DC motors (and the wheel distance of their kinematics)."""


@dataclass(frozen=True)
class MotorExpressions:
    """The motor chain of every wheel of a robot, in plain symbols.

    Attributes
    ----------
    duty : tuple of sympy.Expr
        Each wheel's duty cycle (before saturation) for its force at the platform's motion.
    force : tuple of sympy.Expr
        Each wheel's force for a duty cycle at the platform's motion.
    forces, duties, motion : tuple of sympy.Symbol
        The wheel forces, the duty cycles, and ``(xdot, ydot, psi, psidot)``.
    """

    duty: tuple
    force: tuple
    forces: tuple
    duties: tuple
    motion: tuple


@cache  # pure; shared by the CasADi, C and golden generators
def motor_expressions(robot: Robot) -> MotorExpressions:
    """The robot's motor command and its inverse (:mod:`derive.model.motor`)."""
    lay = robot.layout()
    mc = motor.chain()
    xd, yd, psi, psid = sp.symbols("xdot ydot psi psidot", real=True)
    v_body = platform.rotation(psi).T * sp.Matrix([xd, yd])
    speeds = motor.rim_speeds(lay, v_body, psid)
    if lay.balance.has(sp.sin, sp.cos):  # exact trig values sympy cannot fold: as numbers
        speeds = speeds.evalf(30)
    forces = wheel_symbols(lay.count)
    duties = tuple(sp.Symbol(f"d{i + 1}", real=True) for i in range(lay.count))
    inverse = mc.force_at(sp.Symbol("d", real=True))
    duty = tuple(tidy(mc.duty.subs({mc.force: f, mc.speed: sp_}))
                 for f, sp_ in zip(forces, speeds, strict=True))
    force = tuple(tidy(inverse.subs({sp.Symbol("d", real=True): d, mc.speed: sp_}))
                  for d, sp_ in zip(duties, speeds, strict=True))
    return MotorExpressions(duty, force, forces, duties, (xd, yd, psi, psid))


@cache  # pure; shared by the CasADi, C and golden generators
def backstepping_expressions() -> tuple[tuple[sp.Expr, ...], tuple, tuple]:
    """(F, lhat', x_e, e_b) in plain symbols; the state and reference symbols."""
    des = BS.derive()
    fl = FL.derive()
    a, ad, lh = sp.symbols("alpha alphadot lhat", real=True)
    r0, r1, r2 = sp.symbols("alpha_r alphadot_r alphaddot_r", real=True)
    t = S.t
    plain = {S.x_r.diff(t, 2): r2, S.x_r.diff(t): r1, S.x_r: r0,
             S.alpha.diff(t): ad, S.alpha: a, S.l_hat: lh}
    force = fl.force_law.subs(fl.u_sym, BS.in_state(des.u_adaptive, des))
    exprs = [force, BS.in_state(des.lhat_dot, des), des.x_e, des.e_b]
    # tidy, not simplify: simplify takes seconds here and leaves double angles (more trig)
    return tuple(tidy(e.subs(plain)) for e in exprs), (a, ad, lh), (r0, r1, r2)


_Q2 = Port("q", (2, 1), "planar coordinates (x, alpha)", ("m", "rad"))
_DQ2 = Port("dq", (2, 1), "their rates (xdot, alphadot)", ("m/s", "rad/s"))
_DDQ2 = Port("ddq", (2, 1), "accelerations (xddot, alphaddot)", ("m/s^2", "rad/s^2"))
_F1 = Port("F", (1, 1), "control force on the platform, F_x", ("N",))
_F2 = Port("F", (2, 1), "control forces on the platform (F_x, F_y)", ("N", "N"))
_A4 = Port("A", (4, 4), "state matrix, states (x, alpha, xdot, alphadot)", ())
_B4 = Port("B", (4, 1), "input matrix, input F_x", ())
_A8 = Port("A", (8, 8), "state matrix, states (x, y, alpha, beta, xdot, ydot, alphadot, "
           "betadot)", ())
_B8 = Port("B", (8, 2), "input matrix, inputs (F_x, F_y)", ())
_VOLT = ("V",)

def _wheel_specs(robot: Robot) -> tuple[Spec, ...]:
    n = robot.layout().count
    units = ("N",) * n
    deg = ", ".join(sp.sstr(a) for a in robot.angles_deg)
    fw = Port("F_w", (n, 1), f"drive forces of wheels 1-{n} at {deg} deg (counter-clockwise "
              "positive)", units)
    wrench = Port("F", (3, 1), "(F_bx, F_by, N_z): force in the body frame and yaw moment",
                  ("N", "N", "N m"))
    length = Port("L", (1, 1), "wheel distance from the platform centre", ("m",))
    return (
        Spec("wheel_forces", f"minimum-norm forces of the {n} wheels for a body-frame force "
             "and yaw moment (Eqs. 17-20 for the paper's three wheels at zero moment)",
             (wrench, length), (fw,)),
        Spec("platform_force", f"net body-frame force and yaw moment of the {n} wheel forces "
             "(Eqs. 16, 18 for the paper's three)", (fw, length), (wrench,)),
        Spec("platform_motion", "world-frame force and heading acceleration of the wheels' "
             "body-frame wrench (I_z psi'' = N_z)",
             (wrench, Port("psi", (1, 1), "heading", ("rad",)),
              Port("I_z", (1, 1), "platform inertia about the vertical", ("kg m^2",))),
             (Port("F_world", (2, 1), "(F_x, F_y) in the world frame", ("N", "N")),
              Port("psiddot", (1, 1), "heading acceleration", ("rad/s^2",)))),
        Spec("motor_command", f"duty cycles of the {n} wheels' DC motors for their forces at "
             "the platform's motion (back-EMF from the wheel speeds), clipped to [-1, 1]",
             (fw, Port("v", (2, 1), "platform velocity (xdot, ydot), world frame",
                       ("m/s", "m/s")), Port("psi", (1, 1), "heading", ("rad",)),
              Port("psidot", (1, 1), "heading rate", ("rad/s",)), _pport(MOTOR_P)),
             (Port("duty", (n, 1), f"PWM duty cycles of motors 1-{n}, in [-1, 1]",
                   ("",) * n),
              Port("saturated", (1, 1), "1 when a duty cycle was clipped, else 0", ("",)))),
        Spec("motor_force", f"the forces the {n} wheels' DC motors give for duty cycles at the "
             "platform's motion (the duty cycles clipped to [-1, 1]: the voltage limit)",
             (Port("duty", (n, 1), f"PWM duty cycles of motors 1-{n}", ("",) * n),
              Port("v", (2, 1), "platform velocity (xdot, ydot), world frame",
                   ("m/s", "m/s")), Port("psi", (1, 1), "heading", ("rad",)),
              Port("psidot", (1, 1), "heading rate", ("rad/s",)), _pport(MOTOR_P)),
             (fw,)),
        Spec("world_to_body", "a world-frame force in the body frame at the heading psi",
             (_F2, Port("psi", (1, 1), "heading", ("rad",))),
             (Port("F_b", (2, 1), "(F_bx, F_by) in the body frame", ("N", "N")),)),
        Spec("yaw_control", "heading law: I_z psi'' = N_z with poles at yaw_wn, damping "
             "yaw_zeta",
             (Port("s", (2, 1), "heading state (psi, psidot)", ("rad", "rad/s")),
              Port("psi_r", (1, 1), "reference heading", ("rad",)), _pport(YAW_P)),
             (Port("N_z", (1, 1), "yaw moment", ("N m",)),)),
    )


@cache
def specs(robot: Robot) -> tuple[Spec, ...]:
    """Every generated function for ``robot`` (only the wheel maps depend on it).

    Parameters
    ----------
    robot : Robot
        The robot generated for.

    Returns
    -------
    tuple of Spec
        The functions, in the manifest's order.
    """
    return (
        Spec("planar_dynamics", "planar cart-pendulum, Eqs. 12-13 (assumption 3)",
             (_Q2, _DQ2, _F1, _pport(PLANAR_P)), (_DDQ2,)),
        Spec("planar_dynamics_full", "planar cart-pendulum with rod inertia and frictions, "
             "Eqs. 10-11", (_Q2, _DQ2, _F1, _pport(FULL_P)), (_DDQ2,)),
        Spec("omip_dynamics", "coupled 3-D model (rod on a universal joint, Lagrange)",
             (Port("q", (4, 1), "coordinates (x, y, alpha, beta)", ("m", "m", "rad", "rad")),
              Port("dq", (4, 1), "their rates", ("m/s", "m/s", "rad/s", "rad/s")), _F2,
              _pport(FULL_P)),
             (Port("ddq", (4, 1), "accelerations", ("m/s^2", "m/s^2", "rad/s^2", "rad/s^2")),)),
        *_wheel_specs(robot),
        Spec("backstepping", "adaptive backstepping of one plane, Eqs. 29, 43, 45 (known l: hold "
             "lhat = l)",
             (Port("s", (3, 1), "state (alpha, alphadot, lhat)", ("rad", "rad/s", "m")),
              Port("r", (3, 1), "reference (alpha_r, alphadot_r, alphaddot_r)",
                   ("rad", "rad/s", "rad/s^2")),
              _pport(CONTROL_P)),
             (Port("F", (1, 1), "force on the platform", ("N",)),
              Port("lhat_dot", (1, 1), "rate of the estimate lhat", ("m/s",)),
              Port("x_e", (1, 1), "tracking error", ("rad",)),
              Port("e_b", (1, 1), "backstepping error", ("rad/s",)))),
        Spec("closed_loop_planar", "paper plant + adaptive backstepping of one plane, simplified "
             "jointly (alpha'' = u/l + phi; controller M, m, g = plant's, assumption 3)",
             (Port("s", (5, 1), "state (x, alpha, xdot, alphadot, lhat)",
                   ("m", "rad", "m/s", "rad/s", "m")),
              Port("r", (3, 1), "reference (alpha_r, alphadot_r, alphaddot_r)",
                   ("rad", "rad/s", "rad/s^2")),
              _pport(CLOSED_LOOP_P)),
             (Port("ds", (5, 1), "state rates", ("m/s", "rad/s", "m/s^2", "rad/s^2", "m/s")),
              Port("F", (1, 1), "force on the platform", ("N",)),
              Port("x_e", (1, 1), "tracking error", ("rad",)),
              Port("e_b", (1, 1), "backstepping error", ("rad/s",)))),
        Spec("linearization_planar", "planar linearization about upright, with rod inertia and "
             "frictions (Eqs. 10-11)", (_pport(FULL_P),), (_A4, _B4)),
        Spec("linearization_3d", "3-D linearization about upright, with rod inertia and "
             "frictions", (_pport(FULL_P),), (_A8, _B8)),
        Spec("sensor_angle", "potentiometer angle, Eq. 46 (travel "
             f"{sp.sstr(robot.value('sensor.travel_deg'))} deg)",
             (Port("V", (1, 1), "potentiometer voltage", _VOLT),
              Port("V_min", (1, 1), "voltage at one end stop", _VOLT),
              Port("V_max", (1, 1), "voltage at the other end stop", _VOLT)),
             (Port("angle", (1, 1), "projection angle", ("rad",)),)),
    )


def spec(name: str, robot: Robot) -> Spec:
    """The spec called ``name`` for ``robot``.

    Parameters
    ----------
    name : str
        A generated function's name.
    robot : Robot
        The robot generated for.

    Returns
    -------
    Spec
        Its spec.
    """
    return next(s for s in specs(robot) if s.name == name)


def port_data(port: Port) -> dict:
    """Manifest entry of a port."""
    data = {"name": port.name, "shape": list(port.shape), "meaning": port.meaning,
            "units": list(port.units)}
    if port.elements:
        data["elements"] = list(port.elements)
    return data


# ---------------------------------------------------------------- the firmware's parameters

PARAMS_FIELDS = (
    # C field, range key, meaning (the order is the struct's, and the simulator's initializer)
    ("M", "M", "platform mass"), ("m", "m", "rod mass"), ("g", "g", "gravity"),
    ("K1", "K1", "backstepping gain of x_e"), ("K2", "K2", "backstepping gain of e_b"),
    ("lambda", "lambda", "adaptation gain"), ("l_min", "l_min", "lower bound of lhat"),
    ("l_max", "l_max", "upper bound of lhat"),
    ("angle_limit", "angle_limit", "envelope of |alpha|, |beta|"),
    ("force_max", "force_max", "largest wheel force"),
    ("L", "L", "wheel distance from the platform centre"),
    ("I_z", "I_z", "platform inertia about the vertical"),
    ("yaw_wn", "yaw_wn", "natural frequency of the heading loop"),
    ("yaw_zeta", "yaw_zeta", "damping ratio of the heading loop"),
    ("r_w", "r_w", "omni-wheel radius"), ("N_g", "N_g", "gear ratio"),
    ("eta", "eta", "gearbox efficiency"), ("K_t", "K_t", "motor torque constant"),
    ("R_a", "R_a", "motor winding resistance"), ("V_s", "V_s", "motor supply voltage"),
    ("l", "l", "rod COG distance, of the known-l law"),
    ("lqr_k_s", "lqr_k_s", "LQR gain of the position"),
    ("lqr_k_angle", "lqr_k_angle", "LQR gain of the angle"),
    ("lqr_k_v", "lqr_k_v", "LQR gain of the velocity"),
    ("lqr_k_rate", "lqr_k_rate", "LQR gain of the angular rate"),
    ("outer_k_p", "outer_k_p", "outer loop's position gain"),
    ("outer_k_v", "outer_k_v", "outer loop's velocity gain"),
    ("outer_wn", "outer_wn", "outer loop filter's natural frequency"),
    ("outer_zeta", "outer_zeta", "outer loop filter's damping ratio"),
    ("outer_limit", "outer_limit", "outer loop's angle command limit"),
)
"""The real fields of ``omip_params``, then ``law`` (:data:`LAWS`); their ranges are
:data:`derive.model.scenario.RANGES`."""

LAWS = ("OMIP_LAW_ADAPTIVE", "OMIP_LAW_LQR", "OMIP_LAW_OUTER")
"""The values of ``omip_params.law``, in order (0, 1, 2): the controller ``omip_init`` picks;
``OMIP_ROBOT_DEFAULTS`` has the first, the paper's."""


def defaults(robot: Robot) -> dict[str, float]:
    """The robot's value of every field of ``omip_params`` (``OMIP_ROBOT_DEFAULTS``).

    Parameters
    ----------
    robot : Robot
        The robot generated for.

    Returns
    -------
    dict
        Field name to value, in :data:`PARAMS_FIELDS`' order.
    """
    values = {S.describe(sym).name: float(v) for sym, v in robot.symbol_values().items()}
    values.update({k: float(robot.value(path)) for k, path in (
        ("I_z", "platform.I_z"), ("yaw_wn", "control.yaw_wn"),
        ("yaw_zeta", "control.yaw_zeta"), ("force_max", "motors.force_max"))})
    values.update({k: float(SC.CHOICES[k][0]) for k in ("l_min", "l_max", "angle_limit")})
    values.update(lqr.defaults(robot))
    return {field: values[key] for field, key, _ in PARAMS_FIELDS}
