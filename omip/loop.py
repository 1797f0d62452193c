"""Closed-loop building blocks as CasADi SX expressions over the generated functions.

The plant, the controller and the wheel allocation are compositions of the functions in
``generated/casadi``; nothing here re-derives a model. The closed-loop state is the
manifest's ``state_order['closed_loop']``: ``(x, y, alpha, beta, xdot, ydot, alphadot,
betadot, lhat_x, lhat_y)``.

Parameter vector ``P`` of every builder (see :func:`param_vector`)::

    plant      M, m, l, g, I, c, k            (the true rod)
    controller M_c, m_c, g_c, K1, K2, lambda  (the controller's model)
               l_known, l_min, l_max          (fixed l of `backstepping`; projection bounds)
    wheels     L, force_max, saturate (0/1)
    guard      angle_limit
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from omip import artifacts
from omip.params import ParameterError, Params

__all__ = ["CONTROLLERS", "N_PARAM", "PLANTS", "SIGNALS", "LoopSpec", "all_finite",
           "joint_applies", "param_vector"]

PLANTS = ("decoupled", "coupled")
"""``decoupled``: the paper's two planes (Eqs. 12-15 or, with I, c, k, Eqs. 10-11);
``coupled``: the 3-D rod on the universal joint."""

CONTROLLERS = ("backstepping", "adaptive", "adaptive-projection")
"""Known-l backstepping, the paper's adaptive law, and the adaptive law with l^ projected
onto [l_min, l_max]."""

SIGNALS = ("F_x", "F_y", "F1", "F2", "F3", "N_z", "x_e_x", "e_b_x", "x_e_y", "e_b_y")
"""Per-step outputs besides the state: commanded platform forces, wheel forces (after
saturation), yaw moment, and each plane's tracking and backstepping errors."""

N_PARAM = 20


def param_vector(params: Params, *, saturate: bool = False,
                 controller_params: Params | None = None) -> list[float]:
    """``P`` for ``params`` (the plant) and ``controller_params`` (default: the same)."""
    c = controller_params or params
    return [*params.plant_vector(), c.M, c.m, c.g, c.K1, c.K2, c.lam, c.l, c.l_min, c.l_max,
            params.L, params.force_max, float(saturate), params.angle_limit]


def _idx() -> dict[str, int]:
    return {name: i for i, name in enumerate(artifacts.state_order("closed_loop"))}


def all_finite(v: ca.SX) -> ca.SX:
    """1 when every element of ``v`` is finite."""
    ok = ca.SX(1)
    for i in range(v.numel()):
        ok = ca.logic_and(ok, ca.fabs(v[i]) < ca.inf)
    return ok


def joint_applies(params: Params, controller_params: Params | None, plant: str,
                  saturate: bool) -> bool:
    """Whether the jointly simplified closed loop (``closed_loop_planar``) is exact here.

    It is when the plant is the paper's (decoupled, ``I = c = k = 0``), the controller's
    ``M, m, g`` are the plant's and the wheels are not saturated.
    """
    c = controller_params or params
    return (plant == "decoupled" and not saturate and params.I == params.c == params.k == 0
            and (c.M, c.m, c.g) == (params.M, params.m, params.g))


@dataclass(frozen=True)
class LoopSpec:
    """Which plant and controller; builds the SX pieces.

    ``joint=True`` uses the generated, jointly simplified ``closed_loop_planar`` for the
    dynamics (see :func:`joint_applies` for when that is exact); the signals are the same.
    """

    plant: str = "decoupled"
    controller: str = "adaptive"
    joint: bool = False

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise ParameterError(f"plant = {self.plant!r} is not one of {', '.join(PLANTS)}")
        if self.controller not in CONTROLLERS:
            raise ParameterError(f"controller = {self.controller!r} is not one of "
                                 + ", ".join(CONTROLLERS))

    def acceleration(self, z: ca.SX, force: ca.SX, P: ca.SX) -> ca.SX:
        """``(xddot, yddot, alphaddot, betaddot)`` of the plant under ``force = (F_x, F_y)``."""
        i = _idx()
        pp = P[0:7]
        q = ca.vertcat(*(z[i[n]] for n in ("x", "y", "alpha", "beta")))
        dq = ca.vertcat(*(z[i[n]] for n in ("xdot", "ydot", "alphadot", "betadot")))
        if self.plant == "coupled":
            return artifacts.function("omip_dynamics")(q, dq, force, pp)
        planar = artifacts.function("planar_dynamics_full")
        out = [planar(ca.vertcat(q[k], q[2 + k]), ca.vertcat(dq[k], dq[2 + k]), force[k], pp)
               for k in (0, 1)]
        return ca.vertcat(out[0][0], out[1][0], out[0][1], out[1][1])

    def control(self, angles: ca.SX, rates: ca.SX, lhat: ca.SX,
                P: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Forces ``(F_x, F_y)``, ``lhat'`` (2) and errors ``(x_e_x, e_b_x, x_e_y, e_b_y)``."""
        law = artifacts.function("backstepping")
        pc, l_known = P[7:13], P[13]
        forces, rates_l, errors = [], [], []
        for k in (0, 1):
            est = l_known if self.controller == "backstepping" else lhat[k]
            f, ld, xe, eb = law(ca.vertcat(angles[k], rates[k], est), ca.DM.zeros(3), pc)
            forces.append(f)
            rates_l.append(self._lhat_rate(est, ld, P))
            errors += [xe, eb]
        return ca.vertcat(*forces), ca.vertcat(*rates_l), ca.vertcat(*errors)

    @staticmethod
    def actuate(force: ca.SX, P: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Applied ``(F_x, F_y)``, wheel forces ``F123`` and yaw moment through the wheels.

        The command is allocated to the three wheels (Eqs. 17-20), optionally saturated at
        ``force_max``, and mapped back to the platform (Eqs. 16, 18).
        """
        L, fmax, sat = P[16], P[17], P[18]
        f123 = artifacts.function("wheel_forces")(force)
        clipped = ca.fmin(ca.fmax(f123, -fmax), fmax)
        f123 = ca.if_else(sat > 0, clipped, f123)
        net = artifacts.function("platform_force")(f123, L)
        return net[0:2], f123, net[2]

    def _lhat_rate(self, est: ca.SX, ld: ca.SX, P: ca.SX) -> ca.SX:
        if self.controller == "backstepping":
            return ca.SX(0)
        if self.controller == "adaptive-projection":
            stop = ca.logic_or(ca.logic_and(est <= P[14], ld < 0),
                               ca.logic_and(est >= P[15], ld > 0))
            return ca.if_else(stop, 0, ld)
        return ld

    def _joint_rhs(self, z: ca.SX, P: ca.SX) -> tuple[ca.SX, ca.SX]:
        i = _idx()
        law = artifacts.function("closed_loop_planar")
        p7 = ca.vertcat(P[7], P[8], P[2], P[9], P[10], P[11], P[12])
        dz = [None] * z.numel()
        forces, errors = [], []
        for k, (pos, ang, est) in enumerate((("x", "alpha", "lhat_x"),
                                             ("y", "beta", "lhat_y"))):
            lhat = P[13] if self.controller == "backstepping" else z[i[est]]
            s = ca.vertcat(z[i[pos]], z[i[ang]], z[4 + k], z[6 + k], lhat)
            ds, f, xe, eb = law(s, ca.DM.zeros(3), p7)
            dz[i[pos]], dz[i[ang]], dz[4 + k], dz[6 + k] = ds[0], ds[1], ds[2], ds[3]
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
        lhat = ca.vertcat(z[i["lhat_x"]], z[i["lhat_y"]])
        force, lhat_dot, errors = self.control(angles, rates, lhat, P)
        applied, f123, nz = self.actuate(force, P)
        ddq = self.acceleration(z, applied, P)
        dz = ca.vertcat(z[4:8], ddq, lhat_dot)
        return dz, ca.vertcat(force, f123, nz, errors)

    @staticmethod
    def within_envelope(z: ca.SX, P: ca.SX) -> ca.SX:
        """1 while |alpha| and |beta| are below ``angle_limit`` and the state is finite."""
        i = _idx()
        lim = P[19]
        inside = ca.logic_and(ca.fabs(z[i["alpha"]]) < lim, ca.fabs(z[i["beta"]]) < lim)
        return ca.logic_and(inside, all_finite(z))
