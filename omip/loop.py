"""Closed-loop building blocks as CasADi SX expressions over the generated functions.

The plant, the controller and the wheel allocation are compositions of the functions in
``generated/casadi``; nothing here re-derives a model. The closed-loop state is the
manifest's ``state_order['closed_loop']``: the 3-D state, ``lhat_x, lhat_y``, and the outer
loop's reference filter ``ref_x, refdot_x, ref_y, refdot_y``.

Parameter vector ``P`` of every builder (see :func:`param_vector` and :data:`SLOTS`)::

    plant      M, m, l, g, I, c, k            (the true rod)
    model      M_c, m_c, g_c, K1, K2, lambda  (the controller's model)
               l_known, l_min, l_max          (fixed l of `backstepping*`; projection bounds)
    wheels     L, force_max, saturate (0/1)
    guard      angle_limit
    outer      k_p, k_v, wn, zeta, limit      (omip.designs.OuterLoop)
    lqr        k_s, k_angle, k_v, k_rate      (omip.designs.lqr_gain)
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from omip import artifacts
from omip.designs import OuterLoop, lqr_gain
from omip.integrate import all_finite
from omip.params import ParameterError, Params

__all__ = ["CONTROLLERS", "N_PARAM", "PLANTS", "SIGNALS", "SLOTS", "LoopSpec", "all_finite",
           "joint_applies", "param_vector"]

PLANTS = ("decoupled", "coupled")
"""``decoupled``: the paper's two planes (Eqs. 12-15 or, with I, c, k, Eqs. 10-11);
``coupled``: the 3-D rod on the universal joint."""

CONTROLLERS = ("backstepping", "adaptive", "adaptive-projection", "backstepping-outer", "lqr")
"""Known-l backstepping, the paper's adaptive law, the adaptive law with l^ projected onto
[l_min, l_max], known-l backstepping with the outer platform loop, and LQR."""

SIGNALS = ("F_x", "F_y", "F1", "F2", "F3", "N_z", "x_e_x", "e_b_x", "x_e_y", "e_b_y")
"""Per-step outputs besides the state: commanded platform forces, wheel forces (after
saturation), yaw moment, and each plane's tracking and backstepping errors (for LQR: the
angle and its rate)."""

SLOTS = {"plant": slice(0, 7), "model": slice(7, 13), "l_known": 13, "l_min": 14,
         "l_max": 15, "L": 16, "force_max": 17, "saturate": 18, "angle_limit": 19,
         "outer": slice(20, 25), "lqr": slice(25, 29)}
N_PARAM = 29

_AXES = (("x", "alpha", "xdot", "alphadot", "lhat_x", "ref_x", "refdot_x"),
         ("y", "beta", "ydot", "betadot", "lhat_y", "ref_y", "refdot_y"))


def param_vector(params: Params, *, saturate: bool = False,
                 controller_params: Params | None = None, outer: OuterLoop | None = None,
                 lqr: list[float] | None = None, controller: str = "lqr") -> list[float]:
    """``P`` for ``params`` (the plant) and ``controller_params`` (default: the same).

    The LQR gain defaults to :func:`omip.designs.lqr_gain` of the controller's model; it is
    designed only when ``controller`` is ``"lqr"`` (zeros otherwise, where it is unused), so
    a design that fails for extreme parameters cannot stop another controller's run.
    """
    c = controller_params or params
    if lqr is None:
        lqr = lqr_gain(c) if controller == "lqr" else [0.0] * 4
    gain = list(lqr)
    return [*params.plant_vector(), c.M, c.m, c.g, c.K1, c.K2, c.lam, c.l, c.l_min, c.l_max,
            params.L, params.force_max, float(saturate), params.angle_limit,
            *(outer or OuterLoop()).vector(), *gain]


def _idx() -> dict[str, int]:
    return {name: i for i, name in enumerate(artifacts.state_order("closed_loop"))}


def joint_applies(params: Params, controller_params: Params | None, plant: str,
                  saturate: bool, controller: str = "adaptive") -> bool:
    """Whether the jointly simplified closed loop (``closed_loop_planar``) is exact here.

    It is for the backstepping family without the outer loop when the plant is the paper's
    (decoupled, ``I = c = k = 0``), the controller's ``M, m, g`` are the plant's and the
    wheels are not saturated.
    """
    c = controller_params or params
    return (controller in CONTROLLERS[:3] and plant == "decoupled" and not saturate
            and params.I == params.c == params.k == 0
            and (c.M, c.m, c.g) == (params.M, params.m, params.g))


@dataclass(frozen=True)
class LoopSpec:
    """Which plant and controller; builds the SX pieces.

    ``joint=True`` uses the generated, jointly simplified ``closed_loop_planar`` for the
    dynamics (see :func:`joint_applies` for when that is exact); the signals are the same.
    Besides :data:`PLANTS`, ``plant='paper'`` is the decoupled plant of Eqs. 12-13 alone
    (``I = c = k = 0`` whatever ``P`` says), used where the caller guarantees that.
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
        if self.joint and self.controller not in CONTROLLERS[:3]:
            raise ParameterError(f"the joint closed loop does not cover {self.controller}")

    def acceleration(self, z: ca.SX, force: ca.SX, P: ca.SX) -> ca.SX:
        """``(xddot, yddot, alphaddot, betaddot)`` of the plant under ``force = (F_x, F_y)``."""
        i = _idx()
        pp = P[SLOTS["plant"]]
        q = ca.vertcat(*(z[i[n]] for n in ("x", "y", "alpha", "beta")))
        dq = ca.vertcat(*(z[i[n]] for n in ("xdot", "ydot", "alphadot", "betadot")))
        if self.plant == "coupled":
            return artifacts.function("omip_dynamics")(q, dq, force, pp)
        if self.plant == "paper":  # Eqs. 12-13 only: I, c, k are taken as zero
            planar, pp = artifacts.function("planar_dynamics"), pp[0:4]
        else:
            planar = artifacts.function("planar_dynamics_full")
        out = [planar(ca.vertcat(q[k], q[2 + k]), ca.vertcat(dq[k], dq[2 + k]), force[k], pp)
               for k in (0, 1)]
        return ca.vertcat(out[0][0], out[1][0], out[0][1], out[1][1])

    def _lhat_rate(self, est: ca.SX, ld: ca.SX, P: ca.SX) -> ca.SX:
        if self.controller not in ("adaptive", "adaptive-projection"):
            return ca.SX(0)
        if self.controller == "adaptive-projection":
            stop = ca.logic_or(ca.logic_and(est <= P[SLOTS["l_min"]], ld < 0),
                               ca.logic_and(est >= P[SLOTS["l_max"]], ld > 0))
            return ca.if_else(stop, 0, ld)
        return ld

    def _reference(self, z: ca.SX, axis: tuple[str, ...], P: ca.SX) -> tuple[ca.SX, ca.SX]:
        """``(alpha_r, alpha_r', alpha_r'')`` and the filter's ``(ref', refdot')``."""
        i = _idx()
        if self.controller != "backstepping-outer":
            return ca.DM.zeros(3), ca.DM.zeros(2)
        k_p, k_v, wn, zeta, limit = (P[SLOTS["outer"]][j] for j in range(5))
        pos, vel, ref, refdot = (z[i[axis[j]]] for j in (0, 2, 5, 6))
        cmd = ca.fmin(ca.fmax(-(k_p * pos + k_v * vel), -limit), limit)
        refddot = wn**2 * (cmd - ref) - 2 * zeta * wn * refdot
        return ca.vertcat(ref, refdot, refddot), ca.vertcat(refdot, refddot)

    def control(self, z: ca.SX, angles: ca.SX, rates: ca.SX,
                P: ca.SX) -> tuple[ca.SX, dict[str, ca.SX], ca.SX]:
        """Forces ``(F_x, F_y)``, the controller states' rates by name, and the errors.

        ``angles``, ``rates`` are what the controller sees (the state, or measurements).
        """
        i = _idx()
        forces, rates_c, errors = [], {}, []
        for k, axis in enumerate(_AXES):
            pos, _, vel, _, est_name, ref_name, refdot_name = axis
            if self.controller == "lqr":
                g = P[SLOTS["lqr"]]
                f = -(g[0] * z[i[pos]] + g[1] * angles[k] + g[2] * z[i[vel]] + g[3] * rates[k])
                ld, xe, eb, filt = ca.SX(0), angles[k], rates[k], ca.DM.zeros(2)
            else:
                r, filt = self._reference(z, axis, P)
                est = (P[SLOTS["l_known"]] if self.controller.startswith("backstepping")
                       else z[i[est_name]])
                f, ld, xe, eb = artifacts.function("backstepping")(
                    ca.vertcat(angles[k], rates[k], est), r, P[SLOTS["model"]])
                ld = self._lhat_rate(est, ld, P)
            forces.append(f)
            errors += [xe, eb]
            rates_c.update({est_name: ld, ref_name: filt[0], refdot_name: filt[1]})
        return ca.vertcat(*forces), rates_c, ca.vertcat(*errors)

    @staticmethod
    def actuate(force: ca.SX, P: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Applied ``(F_x, F_y)``, wheel forces ``F123`` and yaw moment through the wheels.

        The command is allocated to the three wheels (Eqs. 17-20), optionally saturated at
        ``force_max``, and mapped back to the platform (Eqs. 16, 18).
        """
        L, fmax, sat = P[SLOTS["L"]], P[SLOTS["force_max"]], P[SLOTS["saturate"]]
        f123 = artifacts.function("wheel_forces")(force)
        clipped = ca.fmin(ca.fmax(f123, -fmax), fmax)
        f123 = ca.if_else(sat > 0, clipped, f123)
        net = artifacts.function("platform_force")(f123, L)
        return net[0:2], f123, net[2]

    def _joint_rhs(self, z: ca.SX, P: ca.SX) -> tuple[ca.SX, ca.SX]:
        i = _idx()
        law = artifacts.function("closed_loop_planar")
        model = P[SLOTS["model"]]
        p7 = ca.vertcat(model[0], model[1], P[2], model[2], model[3], model[4], model[5])
        dz = [ca.SX(0)] * z.numel()
        forces, errors = [], []
        for pos, ang, vel, rate, est, _, _ in _AXES:
            lhat = P[SLOTS["l_known"]] if self.controller == "backstepping" else z[i[est]]
            s = ca.vertcat(z[i[pos]], z[i[ang]], z[i[vel]], z[i[rate]], lhat)
            ds, f, xe, eb = law(s, ca.DM.zeros(3), p7)
            for j, name in enumerate((pos, ang, vel, rate)):
                dz[i[name]] = ds[j]
            dz[i[est]] = self._lhat_rate(lhat, ds[4], P)
            forces.append(f)
            errors += [xe, eb]
        force = ca.vertcat(*forces)
        _, f123, nz = self.actuate(force, P)
        return ca.vertcat(*dz), ca.vertcat(force, f123, nz, *errors)

    def rhs(self, z: ca.SX, P: ca.SX) -> tuple[ca.SX, ca.SX]:
        """Continuous closed loop: ``z'`` and the signal vector :data:`SIGNALS`."""
        if self.joint:
            return self._joint_rhs(z, P)
        i = _idx()
        angles = ca.vertcat(z[i["alpha"]], z[i["beta"]])
        rates = ca.vertcat(z[i["alphadot"]], z[i["betadot"]])
        force, rates_c, errors = self.control(z, angles, rates, P)
        applied, f123, nz = self.actuate(force, P)
        ddq = self.acceleration(z, applied, P)
        names = artifacts.state_order("closed_loop")
        dz = ca.vertcat(z[4:8], ddq, *(rates_c[n] for n in names[8:]))
        return dz, ca.vertcat(force, f123, nz, errors)

    @staticmethod
    def within_envelope(z: ca.SX, P: ca.SX) -> ca.SX:
        """1 while |alpha| and |beta| are below ``angle_limit`` and the state is finite."""
        i = _idx()
        lim = P[SLOTS["angle_limit"]]
        inside = ca.logic_and(ca.fabs(z[i["alpha"]]) < lim, ca.fabs(z[i["beta"]]) < lim)
        return ca.logic_and(inside, all_finite(z))
