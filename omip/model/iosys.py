"""python-control interop: the plant, the controller and the closed loop as I/O systems.

Each is a :class:`control.NonlinearIOSystem` whose update and output functions call the
generated CasADi functions, with python-control's signal order ``(t, x, u, params)``.
``params`` may override fields of :class:`omip.core.params.Params` by name, e.g.
``control.input_output_response(sys, T, U, X0, params={"l": 0.35})``.

Signal names come from the manifest (``state_order``)::

    plant       states  x, y, alpha, beta, xdot, ydot, alphadot, betadot
                inputs  F_x, F_y                     outputs  the states
    controller  states  lhat_x, lhat_y, ref_x, refdot_x, ref_y, refdot_y
                inputs  the plant states          outputs F_x, F_y
    closed loop states  the closed-loop order: the plant's 8, then the controller's 6 (14)
                inputs  d_x, d_y (force disturbances)  outputs  states, F_x, F_y
"""

from __future__ import annotations

import casadi as ca
import control
import numpy as np

from omip.core import artifacts
from omip.core.params import Params
from omip.model.designs import gains_for
from omip.model.layout import param_layout, param_vector
from omip.model.loop import LoopSpec

__all__ = ["closed_loop_iosys", "controller_iosys", "plant_iosys"]

def _split() -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The systems' states: the 3-D (plant) state first, then the controller's.

    The heading is not among them: these systems hold it at rest (``psi = 0``), where the
    body frame is the world's.
    """
    return artifacts.state_order("omip"), artifacts.state_order("controller")


def _embed(z: ca.SX, names: tuple[str, ...]) -> ca.SX:
    """The closed-loop state of the runtime with ``z`` (named ``names``), zero elsewhere."""
    return ca.vertcat(*(z[names.index(n)] if n in names else ca.SX(0)
                        for n in artifacts.state_order("closed_loop")))


def _pick(z: ca.SX, names: tuple[str, ...], *which: str) -> ca.SX:
    return ca.vertcat(*(z[names.index(n)] for n in which))


@artifacts.cached
def _plant_fn(plant: str) -> ca.Function:
    spec = LoopSpec(plant, "adaptive")
    mech, _ctrl = _split()
    x, u = ca.SX.sym("x", len(mech)), ca.SX.sym("u", 2)
    P = ca.SX.sym("P", param_layout().size)
    z = _embed(x, mech)
    rates = _pick(x, mech, "xdot", "ydot", "alphadot", "betadot")
    return ca.Function("plant", [x, u, P], [ca.vertcat(rates, spec.acceleration(z, u, P))])


@artifacts.cached
def _controller_fn(controller: str) -> ca.Function:
    spec = LoopSpec("decoupled", controller)
    mech, ctrl = _split()
    xc, y = ca.SX.sym("xc", len(ctrl)), ca.SX.sym("y", len(mech))
    P = ca.SX.sym("P", param_layout().size)
    z = _embed(ca.vertcat(y, xc), (*mech, *ctrl))
    force, rates_c, _ = spec.control(z, _pick(y, mech, "alpha", "beta"),
                                     _pick(y, mech, "alphadot", "betadot"), P)
    return ca.Function("controller", [xc, y, P],
                       [ca.vertcat(*(rates_c[n] for n in ctrl)), force])


@artifacts.cached
def _loop_fn(plant: str, controller: str) -> ca.Function:
    spec = LoopSpec(plant, controller)
    names = artifacts.state_order("closed_loop")
    z, d = ca.SX.sym("z", len(names)), ca.SX.sym("d", 2)
    P = ca.SX.sym("P", param_layout().size)
    force, rates_c, _ = spec.control(z, _pick(z, names, "alpha", "beta"),
                                     _pick(z, names, "alphadot", "betadot"), P)
    applied, _, psiddot = spec.platform(spec.actuate(force, z, P)[0], z, P)
    rates = {**dict(zip(artifacts.state_order("omip"),
                        ca.vertsplit(ca.vertcat(
                            _pick(z, names, "xdot", "ydot", "alphadot", "betadot"),
                            spec.acceleration(z, applied + d, P))), strict=True)),
             **rates_c, "psi": z[names.index("psidot")], "psidot": psiddot}
    return ca.Function("loop", [z, d, P], [ca.vertcat(*(rates[n] for n in names)), force])


def _vector(base: Params, overrides: dict | None, controller: str = "adaptive") -> list[float]:
    p = base.with_(**overrides) if overrides else base
    return param_vector(p, controller=controller, lqr=gains_for(controller, p))


def plant_iosys(params: Params | None = None, plant: str = "decoupled",
                name: str = "omip_plant") -> control.NonlinearIOSystem:
    """The plant ``(F_x, F_y) -> state`` as a python-control system.

    Parameters
    ----------
    params : Params, optional
        The plant (default Table 1).
    plant : str, optional
        ``"decoupled"`` (the paper's planes) or ``"coupled"`` (the 3-D rod).
    name : str, optional
        The system's name.

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``F_x, F_y``; states and outputs: the 3-D state (8).
    """
    base = params or Params.paper()
    fn = _plant_fn(plant)

    def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict | None) -> np.ndarray:  # noqa: ARG001
        return np.asarray(fn(x, u, _vector(base, params))).ravel()

    states = artifacts.state_order("omip")
    return control.NonlinearIOSystem(
        updfcn, None, inputs=("F_x", "F_y"), outputs=states, states=states, name=name)


def controller_iosys(params: Params | None = None, controller: str = "adaptive",
                     name: str = "omip_controller") -> control.NonlinearIOSystem:
    """Both planes' controller as a python-control system: the plant state in, forces out.

    Parameters
    ----------
    params : Params, optional
        The controller's model (default Table 1).
    controller : str, optional
        One of :data:`omip.model.controllers.CONTROLLERS`.
    name : str, optional
        The system's name.

    Returns
    -------
    control.NonlinearIOSystem
        Inputs: the 3-D state (8); states: the estimates and the reference filter (6);
        outputs ``F_x, F_y``.
    """
    base = params or Params.paper()
    fn = _controller_fn(controller)

    def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict | None) -> np.ndarray:  # noqa: ARG001
        return np.asarray(fn(x, u, _vector(base, params, controller))[0]).ravel()

    def outfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict | None) -> np.ndarray:  # noqa: ARG001
        return np.asarray(fn(x, u, _vector(base, params, controller))[1]).ravel()

    return control.NonlinearIOSystem(
        updfcn, outfcn, inputs=artifacts.state_order("omip"), outputs=("F_x", "F_y"),
        states=artifacts.state_order("controller"), name=name)


def closed_loop_iosys(params: Params | None = None, plant: str = "decoupled",
                      controller: str = "adaptive",
                      name: str = "omip_closed_loop") -> control.NonlinearIOSystem:
    """Plant and controller in one system, with force disturbances ``(d_x, d_y)`` as inputs.

    Parameters
    ----------
    params : Params, optional
        Plant and controller model (default Table 1).
    plant : str, optional
        ``"decoupled"`` or ``"coupled"``.
    controller : str, optional
        One of :data:`omip.model.controllers.CONTROLLERS`.
    name : str, optional
        The system's name.

    Returns
    -------
    control.NonlinearIOSystem
        16 states: the manifest's ``state_order['closed_loop']`` (the 3-D state, ``lhat_x``,
        ``lhat_y``, the outer loop's reference filter, which stays at rest for the other
        controllers, and the heading); inputs ``d_x, d_y`` (world-frame force disturbances);
        outputs the state and ``F_x, F_y``.
    """
    base = params or Params.paper()
    fn = _loop_fn(plant, controller)
    states = artifacts.state_order("closed_loop")

    def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict | None) -> np.ndarray:  # noqa: ARG001
        return np.asarray(fn(x, u, _vector(base, params, controller))[0]).ravel()

    def outfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict | None) -> np.ndarray:  # noqa: ARG001
        return np.concatenate([x, np.asarray(fn(x, u, _vector(base, params, controller))[1])
                               .ravel()])

    return control.NonlinearIOSystem(
        updfcn, outfcn, inputs=("d_x", "d_y"), outputs=(*states, "F_x", "F_y"), states=states,
        name=name)
