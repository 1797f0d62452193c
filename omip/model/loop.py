"""Closed-loop building blocks as CasADi SX expressions over the generated functions.

The plant, the controller and the wheel allocation are compositions of the functions in
``generated/casadi``; nothing here re-derives a model. The closed-loop state is the
manifest's ``state_order['closed_loop']``: the 3-D state, ``lhat_x, lhat_y``, the outer
loop's reference filter ``ref_x, refdot_x, ref_y, refdot_y``, and the heading ``psi,
psidot``.

The wheels are the robot's (any number, ``artifacts.wheel_count()``): the controller's
world-frame force is turned into the body frame at the heading and allocated with the yaw
moment of the heading law (``yaw_hold = 1``), or, as in the paper, commanded as if the body
frame were the world's with no yaw moment (``yaw_hold = 0``). Each wheel's force is scaled by
its ``wheel_gain`` (1: exact; 1.05: a 5 % torque error), and the wheels' body-frame wrench
moves the platform (``platform_motion``: world-frame force and ``I_z psi'' = N_z``).

Parameter vector ``P`` of every builder: :func:`param_layout` names its entries, grouped
(``plant.M``, ``model.K1``, ``outer.k_p`` ...); the groups ``plant`` and ``model`` take their
element names from the manifest's ports of ``omip_dynamics`` and ``backstepping``, so the
order is the generated functions' own::

    plant      M, m, l, g, I, c, k            (the true rod)
    model      M, m, g, K1, K2, lambda        (the controller's model)
    l_known, l_min, l_max                     (fixed l of known-l laws; projection bounds)
    L, force_max, saturate (0/1)              (wheels)
    angle_limit                               (guard)
    I_z, yaw_wn, yaw_zeta, yaw_hold (0/1)     (heading)
    outer      k_p, k_v, wn, zeta, limit      (omip.model.designs.OuterLoop)
    lqr        k_s, k_angle, k_v, k_rate      (omip.model.designs.lqr_gain)
    wheel_gain F1 ... Fn                      (each wheel's force factor)
    motors (0/1); motor L, r_w, N_g, eta, K_t, R_a, V_s   (the plant's DC motors)
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from omip.core import artifacts
from omip.core.params import ParameterError, Params
from omip.model.controllers import CONTROLLER_TABLE, CONTROLLERS, PLANTS, Controller
from omip.model.integrate import all_finite
from omip.model.layout import LQR_GAINS, param_layout

__all__ = ["LoopSpec", "joint_applies"]

_AXES = (("x", "alpha", "xdot", "alphadot", "lhat_x", "ref_x", "refdot_x"),
         ("y", "beta", "ydot", "betadot", "lhat_y", "ref_y", "refdot_y"))


def _port(P: ca.SX, function_name: str, groups: tuple[str, ...] = ("model", "plant")) -> ca.SX:
    """The parameter port of a generated function, taken from ``P`` by element name.

    Each element comes from the first of ``groups`` that has it: by default the controller's
    model, else the plant (the joint closed loop's ``l``).
    """
    layout = param_layout()
    have = dict(layout.groups)
    return ca.vertcat(*(P[layout.index(next(g for g in groups if n in have[g]), n)]
                        for n in artifacts.elements(function_name, "p")))


def _idx() -> dict[str, int]:
    return {name: i for i, name in enumerate(artifacts.state_order("closed_loop"))}


def joint_applies(params: Params, controller_params: Params | None, plant: str,
                  saturate: bool, controller: str = "adaptive", *,
                  yaw_idle: bool = True) -> bool:
    """Whether the jointly simplified closed loop (``closed_loop_planar``) is exact here.

    It is for the controllers whose :data:`CONTROLLER_TABLE` entry says ``joint`` when the
    plant is the paper's (decoupled, ``I = c = k = 0``), the controller's ``M, m, g`` are the
    plant's and the wheels are not saturated.

    Parameters
    ----------
    params : Params
        The plant.
    controller_params : Params or None
        The controller's model (None: the plant's).
    plant : str
        One of :data:`PLANTS`.
    saturate : bool
        Whether the wheel forces are clipped.
    controller : str, optional
        One of :data:`CONTROLLERS`.
    yaw_idle : bool, optional
        Whether the heading stays at rest (it starts at rest and every wheel is exact: the
        allocated forces then give no yaw moment).

    Returns
    -------
    bool
        True when the joint expressions give the same closed loop.
    """
    c = controller_params or params
    return (CONTROLLER_TABLE[controller].joint and plant == "decoupled" and not saturate
            and yaw_idle
            and params.I == params.c == params.k == 0
            and (c.M, c.m, c.g) == (params.M, params.m, params.g))


@dataclass(frozen=True)
class LoopSpec:
    """Which plant and controller; builds the SX pieces.

    ``joint=True`` uses the generated, jointly simplified ``closed_loop_planar`` for the
    dynamics (see :func:`joint_applies` for when that is exact); the signals are the same.
    Besides :data:`PLANTS`, ``plant='paper'`` is the decoupled plant of Eqs. 12-13 alone
    (``I = c = k = 0`` whatever ``P`` says), used where the caller guarantees that.

    Attributes
    ----------
    plant : str
        One of :data:`PLANTS`, or ``"paper"``.
    controller : str
        One of :data:`CONTROLLERS`.
    joint : bool
        Use the jointly simplified closed loop.
    """

    plant: str = "decoupled"
    controller: str = "adaptive"
    joint: bool = False

    def __post_init__(self) -> None:
        if self.plant not in (*PLANTS, "paper"):
            raise ParameterError(f"plant = {self.plant!r} is not one of {', '.join(PLANTS)}")
        if self.controller not in CONTROLLERS:
            raise ParameterError(f"controller = {self.controller!r} is not one of "
                                 + ", ".join(CONTROLLERS))
        if self.joint and not self.info.joint:
            raise ParameterError(f"the joint closed loop does not cover {self.controller}")

    @property
    def info(self) -> Controller:
        """The controller's entry in :data:`CONTROLLER_TABLE`."""
        return CONTROLLER_TABLE[self.controller]

    def acceleration(self, z: ca.SX, force: ca.SX, P: ca.SX) -> ca.SX:
        """The plant's accelerations under a force on the platform.

        Parameters
        ----------
        z : casadi.SX
            The closed-loop state (manifest order).
        force : casadi.SX
            ``(F_x, F_y)`` [N].
        P : casadi.SX
            The parameter vector (:func:`param_layout`).

        Returns
        -------
        casadi.SX
            ``(xddot, yddot, alphaddot, betaddot)``.
        """
        i = _idx()
        pp = P[param_layout()["plant"]]
        q = ca.vertcat(*(z[i[n]] for n in ("x", "y", "alpha", "beta")))
        dq = ca.vertcat(*(z[i[n]] for n in ("xdot", "ydot", "alphadot", "betadot")))
        if self.plant == "coupled":
            return artifacts.function("omip_dynamics")(q, dq, force, pp)
        if self.plant == "paper":  # Eqs. 12-13 only: I, c, k are taken as zero
            planar, pp = (artifacts.function("planar_dynamics"),
                          _port(P, "planar_dynamics", ("plant",)))
        else:
            planar = artifacts.function("planar_dynamics_full")
        out = [planar(ca.vertcat(q[k], q[2 + k]), ca.vertcat(dq[k], dq[2 + k]), force[k], pp)
               for k in (0, 1)]
        return ca.vertcat(out[0][0], out[1][0], out[0][1], out[1][1])

    def _lhat_rate(self, est: ca.SX, ld: ca.SX, P: ca.SX) -> ca.SX:
        if not self.info.adaptive:
            return ca.SX(0)
        if self.info.estimate == "projected":
            layout = param_layout()
            stop = ca.logic_or(ca.logic_and(est <= P[layout["l_min"]], ld < 0),
                               ca.logic_and(est >= P[layout["l_max"]], ld > 0))
            return ca.if_else(stop, 0, ld)
        return ld

    def _reference(self, z: ca.SX, axis: tuple[str, ...], P: ca.SX) -> tuple[ca.SX, ca.SX]:
        """``(alpha_r, alpha_r', alpha_r'')`` and the filter's ``(ref', refdot')``."""
        i = _idx()
        if not self.info.outer:
            return ca.DM.zeros(3), ca.DM.zeros(2)
        layout = param_layout()
        k_p, k_v, wn, zeta, limit = (P[layout.index("outer", n)]
                                     for n in ("k_p", "k_v", "wn", "zeta", "limit"))
        pos, vel, ref, refdot = (z[i[axis[j]]] for j in (0, 2, 5, 6))
        cmd = ca.fmin(ca.fmax(-(k_p * pos + k_v * vel), -limit), limit)
        refddot = wn**2 * (cmd - ref) - 2 * zeta * wn * refdot
        return ca.vertcat(ref, refdot, refddot), ca.vertcat(refdot, refddot)

    def control(self, z: ca.SX, angles: ca.SX, rates: ca.SX,
                P: ca.SX) -> tuple[ca.SX, dict[str, ca.SX], ca.SX]:
        """Forces ``(F_x, F_y)``, the controller states' rates by name, and the errors.

        Parameters
        ----------
        z : casadi.SX
            The closed-loop state.
        angles, rates : casadi.SX
            What the controller sees of ``(alpha, beta)`` and their rates (the state, or
            measurements).
        P : casadi.SX
            The parameter vector.

        Returns
        -------
        force : casadi.SX
            ``(F_x, F_y)``.
        rates : dict
            Controller state name to its rate.
        errors : casadi.SX
            ``(x_e, e_b)`` of each plane (for LQR: the angle and its rate).
        """
        i = _idx()
        forces, rates_c, errors = [], {}, []
        for k, axis in enumerate(_AXES):
            pos, _, vel, _, est_name, ref_name, refdot_name = axis
            if self.info.law == "lqr":
                k_s, k_angle, k_v, k_rate = (P[param_layout().index("lqr", n)]
                                             for n in LQR_GAINS)
                f = -(k_s * z[i[pos]] + k_angle * angles[k] + k_v * z[i[vel]]
                      + k_rate * rates[k])
                ld, xe, eb, filt = ca.SX(0), angles[k], rates[k], ca.DM.zeros(2)
            else:
                r, filt = self._reference(z, axis, P)
                est = (P[param_layout()["l_known"]] if self.info.estimate == "known"
                       else z[i[est_name]])
                f, ld, xe, eb = artifacts.function("backstepping")(
                    ca.vertcat(angles[k], rates[k], est), r, _port(P, "backstepping"))
                ld = self._lhat_rate(est, ld, P)
            forces.append(f)
            errors += [xe, eb]
            rates_c.update({est_name: ld, ref_name: filt[0], refdot_name: filt[1]})
        return ca.vertcat(*forces), rates_c, ca.vertcat(*errors)

    @staticmethod
    def actuate(force: ca.SX, z: ca.SX, P: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """The wheel forces produced for a world-frame command.

        :meth:`allocate`, then the motors (:meth:`drive`; :meth:`duty` for the flag).

        Parameters
        ----------
        force : casadi.SX
            The commanded ``(F_x, F_y)`` [N], world frame.
        z : casadi.SX
            The closed-loop state.
        P : casadi.SX
            The parameter vector.

        Returns
        -------
        F_w : casadi.SX
            The wheel forces the wheels produce.
        N_z : casadi.SX
            The commanded yaw moment.
        motor_saturated : casadi.SX
            1 where a motor needs more than its supply voltage (with ``motors``), else 0.
        """
        fw, nz = LoopSpec.allocate(force, z, P)
        _, motor_sat = LoopSpec.duty(fw, z, P)
        return LoopSpec.drive(fw, z, P), nz, motor_sat

    @staticmethod
    def allocate(force: ca.SX, z: ca.SX, P: ca.SX) -> tuple[ca.SX, ca.SX]:
        """The wheel forces for a world-frame command, and the commanded yaw moment.

        With ``yaw_hold``, the command is turned into the body frame at the heading and the
        heading law adds its yaw moment; without, the command goes to the wheels as it is
        with no yaw moment (the paper's controller). The minimum-norm allocation gives the
        wheel forces, optionally saturated at ``force_max``.

        Parameters
        ----------
        force : casadi.SX
            The commanded ``(F_x, F_y)`` [N], world frame.
        z : casadi.SX
            The closed-loop state (its heading).
        P : casadi.SX
            The parameter vector.

        Returns
        -------
        F_w : casadi.SX
            The allocated wheel forces.
        N_z : casadi.SX
            The commanded yaw moment.
        """
        i, layout = _idx(), param_layout()
        L, fmax, sat = P[layout["L"]], P[layout["force_max"]], P[layout["saturate"]]
        hold = P[layout["yaw_hold"]] > 0
        psi, psidot = z[i["psi"]], z[i["psidot"]]
        body = ca.if_else(hold, artifacts.function("world_to_body")(force, psi), force)
        yaw_p = ca.vertcat(*(P[layout[n]] for n in ("I_z", "yaw_wn", "yaw_zeta")))
        nz = ca.if_else(hold, artifacts.function("yaw_control")(
            ca.vertcat(psi, psidot), P[layout["psi_ref"]], yaw_p), 0)
        fw = artifacts.function("wheel_forces")(ca.vertcat(body, nz), L)
        clipped = ca.fmin(ca.fmax(fw, -fmax), fmax)
        return ca.if_else(sat > 0, clipped, fw), nz

    @staticmethod
    def duty(fw: ca.SX, z: ca.SX, P: ca.SX) -> tuple[ca.SX, ca.SX]:
        """The motors' duty cycles for wheel forces at the platform's motion in ``z``.

        Parameters
        ----------
        fw : casadi.SX
            The wheel forces wanted [N].
        z : casadi.SX
            The closed-loop state (the platform's velocity and heading).
        P : casadi.SX
            The parameter vector.

        Returns
        -------
        duty : casadi.SX
            The duty cycles, clipped to [-1, 1].
        saturated : casadi.SX
            1 where one was clipped and ``motors`` is on, else 0.
        """
        i, layout = _idx(), param_layout()
        v = ca.vertcat(z[i["xdot"]], z[i["ydot"]])
        duty, sat = artifacts.function("motor_command")(fw, v, z[i["psi"]], z[i["psidot"]],
                                                        P[layout["motor"]])
        return duty, ca.if_else(P[layout["motors"]] > 0, sat, 0)

    @staticmethod
    def drive(fw: ca.SX, z: ca.SX, P: ca.SX) -> ca.SX:
        """The forces the wheels produce, each scaled by its ``wheel_gain``.

        With ``motors`` each wheel's force is what its motor can give at the wheel's present
        speed: the allocated force, within the forces of full reverse and full forward duty
        (``motor_force`` at -1 and 1; a current-controlled driver, whose voltage the supply
        and the back-EMF bound). Without, the allocated force.

        Parameters
        ----------
        fw : casadi.SX
            The allocated wheel forces [N].
        z : casadi.SX
            The closed-loop state now (the back-EMF follows the platform's motion).
        P : casadi.SX
            The parameter vector.

        Returns
        -------
        casadi.SX
            The wheel forces [N].
        """
        i, layout = _idx(), param_layout()
        v = ca.vertcat(z[i["xdot"]], z[i["ydot"]])
        full = ca.DM.ones(fw.numel())
        at = [artifacts.function("motor_force")(d, v, z[i["psi"]], z[i["psidot"]],
                                                P[layout["motor"]]) for d in (-full, full)]
        limited = ca.fmin(ca.fmax(fw, at[0]), at[1])
        return ca.if_else(P[layout["motors"]] > 0, limited, fw) * P[layout["wheel_gain"]]

    @staticmethod
    def wheel_speeds(z: ca.SX, P: ca.SX) -> ca.SX:
        """The wheels' speeds at the platform's motion in ``z`` (what encoders read).

        By virtual power, a wheel's rim speed is what its unit force contributes to the
        body's wrench, dotted with the body's twist: the transpose of ``platform_force``'s
        (linear) map applied to the body-frame velocity (``world_to_body``) and the heading
        rate, over the wheel radius. Nothing here re-derives the wheels' geometry.

        Parameters
        ----------
        z : casadi.SX
            The closed-loop state (the platform's velocity and heading).
        P : casadi.SX
            The parameter vector (its ``L`` and the motors' ``r_w``).

        Returns
        -------
        casadi.SX
            One speed per wheel [rad/s], counter-clockwise positive as the wheel forces.
        """
        i, layout = _idx(), param_layout()
        n = artifacts.wheel_count()
        fw, length = ca.SX.sym("F_w", n), ca.SX.sym("L")
        wrench_map = ca.Function("wrench_map", [fw, length], [ca.jacobian(
            artifacts.function("platform_force")(fw, length), fw)])
        v = artifacts.function("world_to_body")(ca.vertcat(z[i["xdot"]], z[i["ydot"]]),
                                                z[i["psi"]])
        twist = ca.vertcat(v, z[i["psidot"]])
        G = wrench_map(ca.DM.zeros(n), P[layout["L"]])
        return ca.mtimes(G.T, twist) / P[layout.index("motor", "r_w")]

    @staticmethod
    def platform(fw: ca.SX, z: ca.SX, P: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """What the wheel forces do to the platform at its heading.

        Parameters
        ----------
        fw : casadi.SX
            The wheel forces [N].
        z : casadi.SX
            The closed-loop state (its heading).
        P : casadi.SX
            The parameter vector.

        Returns
        -------
        applied : casadi.SX
            The net ``(F_x, F_y)``, world frame.
        N_z : casadi.SX
            The wheels' yaw moment.
        psiddot : casadi.SX
            The heading acceleration.
        """
        layout = param_layout()
        wrench = artifacts.function("platform_force")(fw, P[layout["L"]])
        applied, psiddot = artifacts.function("platform_motion")(wrench, z[_idx()["psi"]],
                                                                 P[layout["I_z"]])
        return applied, wrench[2], psiddot

    def _joint_rhs(self, z: ca.SX, P: ca.SX) -> tuple[ca.SX, ca.SX]:
        i = _idx()
        law = artifacts.function("closed_loop_planar")
        p_joint = _port(P, "closed_loop_planar")  # the plant's l, the controller's M, m, g
        dz = [ca.SX(0)] * z.numel()
        forces, errors = [], []
        for pos, ang, vel, rate, est, _, _ in _AXES:
            lhat = (P[param_layout()["l_known"]] if self.info.estimate == "known"
                    else z[i[est]])
            s = ca.vertcat(z[i[pos]], z[i[ang]], z[i[vel]], z[i[rate]], lhat)
            ds, f, xe, eb = law(s, ca.DM.zeros(3), p_joint)
            for j, name in enumerate((pos, ang, vel, rate)):
                dz[i[name]] = ds[j]
            dz[i[est]] = self._lhat_rate(lhat, ds[4], P)
            forces.append(f)
            errors += [xe, eb]
        force = ca.vertcat(*forces)
        # what actuate and platform give where the joint loop is exact (joint_applies): the
        # heading at rest at zero (the body frame is the world's, no yaw moment is commanded),
        # no motors, no saturation, every wheel_gain 1; built without their unused branches
        L = P[param_layout()["L"]]
        fw = artifacts.function("wheel_forces")(ca.vertcat(force, 0), L)
        nz = artifacts.function("platform_force")(fw, L)[2]  # zero up to rounding
        return ca.vertcat(*dz), ca.vertcat(force, fw, nz, 0, *errors)

    def rhs(self, z: ca.SX, P: ca.SX) -> tuple[ca.SX, ca.SX]:
        """Continuous closed loop: ``z'`` and the signal vector :func:`signals`.

        Parameters
        ----------
        z : casadi.SX
            The closed-loop state.
        P : casadi.SX
            The parameter vector.

        Returns
        -------
        dz : casadi.SX
            The state's rate.
        signals : casadi.SX
            The signals of :func:`signals`.
        """
        if self.joint:
            return self._joint_rhs(z, P)
        i = _idx()
        angles = ca.vertcat(z[i["alpha"]], z[i["beta"]])
        rates = ca.vertcat(z[i["alphadot"]], z[i["betadot"]])
        force, rates_c, errors = self.control(z, angles, rates, P)
        fw, _, msat = self.actuate(force, z, P)
        applied, nz, psiddot = self.platform(fw, z, P)
        ddq = self.acceleration(z, applied, P)
        rates_c.update({"psi": z[i["psidot"]], "psidot": psiddot})
        dz = ca.vertcat(*(z[i[n]] for n in ("xdot", "ydot", "alphadot", "betadot")), ddq,
                        *(rates_c[n] for n in artifacts.state_order("closed_loop")
                          if n not in artifacts.state_order("omip")))
        return dz, ca.vertcat(force, fw, nz, msat, errors)

    @staticmethod
    def within_envelope(z: ca.SX, P: ca.SX) -> ca.SX:
        """1 while ``|alpha|`` and ``|beta|`` are below ``angle_limit`` and the state is finite.

        Parameters
        ----------
        z : casadi.SX
            The closed-loop state.
        P : casadi.SX
            The parameter vector.

        Returns
        -------
        casadi.SX
            1 inside the envelope, else 0.
        """
        i = _idx()
        lim = P[param_layout()["angle_limit"]]
        inside = ca.logic_and(ca.fabs(z[i["alpha"]]) < lim, ca.fabs(z[i["beta"]]) < lim)
        return ca.logic_and(inside, all_finite(z))
