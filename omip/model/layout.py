"""The parameter vector ``P`` every builder takes, and the per-step signals.

:func:`param_layout` names ``P``'s entries, grouped (``plant.M``, ``model.K1``,
``outer.k_p`` ...); the groups ``plant`` and ``model`` take their element names from the
manifest's ports of ``omip_dynamics`` and ``backstepping``, so the order is the generated
functions' own (the table is in :mod:`omip.model.loop`). :func:`param_vector` packs one: it
designs nothing (the caller passes the LQR gain, :func:`omip.model.designs.gains_for`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from omip.core import artifacts
from omip.core.params import ParameterError, Params, check_named
from omip.model.controllers import CONTROLLER_TABLE
from omip.model.designs import OuterLoop

__all__ = ["LQR_GAINS", "ParamLayout", "param_layout", "param_vector", "signals", "wheel_names"]

def wheel_names() -> tuple[str, ...]:
    """The wheel forces' names, ``F1 ... Fn`` for the robot's ``n`` wheels.

    Returns
    -------
    tuple of str
        One name per wheel.
    """
    return tuple(f"F{i + 1}" for i in range(artifacts.wheel_count()))


@artifacts.cached
def signals() -> tuple[str, ...]:
    """Per-step outputs besides the state.

    Returns
    -------
    tuple of str
        The commanded world-frame forces ``F_x, F_y``, the wheel forces (after saturation,
        the motors and the wheels' gains), the yaw moment ``N_z`` the wheels produce, 1 where
        a motor needs more than its supply voltage (with ``motors``), and each plane's
        tracking and backstepping errors (for LQR: the angle and its rate).
    """
    return ("F_x", "F_y", *wheel_names(), "N_z", "motor_saturated", "x_e_x", "e_b_x", "x_e_y",
            "e_b_y")


_SCALARS = ("l_known", "l_min", "l_max", "L", "force_max", "saturate", "angle_limit", "I_z",
            "yaw_wn", "yaw_zeta", "yaw_hold", "psi_ref", "motors")
LQR_GAINS = ("k_s", "k_angle", "k_v", "k_rate")
"""The per-axis LQR gain's entries (:func:`omip.model.designs.lqr_gain`)."""


@dataclass(frozen=True)
class ParamLayout:
    """The entries of the parameter vector ``P``, by group.

    Attributes
    ----------
    groups : tuple of (str, tuple of str)
        Each group's name and its element names (empty for a scalar entry), in order.
    """

    groups: tuple[tuple[str, tuple[str, ...]], ...]

    @property
    def names(self) -> tuple[str, ...]:
        """Every entry's name (``group.element``, or the group's name for a scalar)."""
        return tuple(f"{g}.{e}" if elems else g for g, elems in self.groups
                     for e in (elems or ("",)))

    @property
    def size(self) -> int:
        """The length of ``P``."""
        return len(self.names)

    def __getitem__(self, group: str) -> int | slice:
        """The index of a scalar entry or the slice of a group."""
        start = 0
        for name, elems in self.groups:
            if name == group:
                return slice(start, start + len(elems)) if elems else start
            start += len(elems) or 1
        raise KeyError(f"no parameter group {group!r}; known: "
                       + ", ".join(g for g, _ in self.groups))

    def index(self, group: str, element: str) -> int:
        """The index of one element of a group, e.g. ``index("plant", "l")``.

        Parameters
        ----------
        group : str
            A group with elements (``plant``, ``model``, ``outer``, ``lqr``).
        element : str
            One of its element names.

        Returns
        -------
        int
            The position in ``P``.
        """
        span = self[group]
        return span.start + dict(self.groups)[group].index(element)


@artifacts.cached
def param_layout() -> ParamLayout:
    """The layout of ``P``, with the model groups' element names from the manifest.

    Returns
    -------
    ParamLayout
        The groups ``plant``, ``model``, the scalars, ``outer``, ``lqr`` and
        ``wheel_gain``.
    """
    return ParamLayout((("plant", artifacts.elements("omip_dynamics", "p")),
                        ("model", artifacts.elements("backstepping", "p")),
                        *((name, ()) for name in _SCALARS),
                        ("outer", tuple(f.name for f in fields(OuterLoop))),
                        ("lqr", LQR_GAINS), ("wheel_gain", wheel_names()),
                        ("motor", artifacts.elements("motor_command", "p"))))


def param_vector(params: Params, *, saturate: bool = False,
                 controller_params: Params | None = None, outer: OuterLoop | None = None,
                 lqr: list[float] | None = None, controller: str = "adaptive",
                 yaw_hold: bool = True, wheel_gain: tuple[float, ...] | None = None,
                 motors: bool = False, psi_ref: float = 0.0) -> list[float]:
    """``P`` for ``params`` (the plant) and ``controller_params`` (default: the same).

    Parameters
    ----------
    params : Params
        The plant (and the wheels, the guard and, by default, the controller's model).
    saturate : bool, optional
        Whether the wheel forces are clipped at ``force_max``.
    controller_params : Params, optional
        The controller's model and gains when they differ from the plant.
    outer : OuterLoop, optional
        Gains of the outer platform loop (default :class:`omip.model.designs.OuterLoop`).
    lqr : list of float, optional
        The per-axis LQR gain, four gains (:data:`LQR_GAINS`): needed when ``controller`` is
        ``"lqr"`` (:func:`omip.model.designs.gains_for` designs it); zeros by default, where
        it is unused. Packing designs nothing.
    controller : str, optional
        The controller the vector is for (see :data:`omip.model.controllers.CONTROLLERS`).
    yaw_hold : bool, optional
        Whether the controller holds the heading and turns its force into the body frame
        (False: the paper's controller, blind to the heading).
    wheel_gain : tuple of float, optional
        Each wheel's force factor (default all 1; 1.05 is a 5 % torque error), one per wheel,
        each in the manifest's range of ``wheel_gain``.
    motors : bool, optional
        Drive the wheels through the plant's DC motors (their supply voltage and back-EMF
        limit the force; ``params`` gives their constants).
    psi_ref : float, optional
        The heading the heading law holds [rad] (with ``yaw_hold``), in the initial heading's
        range (``psi0``).

    Returns
    -------
    list of float
        ``P`` in the order of :func:`param_layout`.
    """
    return list(_param_vector(params, saturate, controller_params, outer,
                              None if lqr is None else tuple(lqr), controller, yaw_hold,
                              None if wheel_gain is None else tuple(wheel_gain), motors,
                              float(check_named("psi_ref", psi_ref, key="psi0"))))


@artifacts.cached(maxsize=64)
def _param_vector(params: Params, saturate: bool, controller_params: Params | None,
                  outer: OuterLoop | None, lqr: tuple[float, ...] | None, controller: str,
                  yaw_hold: bool, wheel_gain: tuple[float, ...] | None,
                  motors: bool, psi_ref: float = 0.0) -> tuple[float, ...]:
    """:func:`param_vector`, the recent ones kept (its inputs are frozen; equal as floats)."""
    c = controller_params or params
    names = wheel_names()
    gains = (1.0,) * len(names) if wheel_gain is None else tuple(wheel_gain)
    if len(gains) != len(names):
        raise ParameterError(f"wheel_gain has {len(gains)} entries; the robot has "
                             f"{len(names)} wheels")
    gains = tuple(check_named("wheel_gain", g) for g in gains)
    if lqr is None:
        if CONTROLLER_TABLE.get(controller) is CONTROLLER_TABLE["lqr"]:
            raise ParameterError("controller 'lqr' needs its gain: pass lqr = "
                                 "omip.model.designs.gains_for('lqr', controller_params)")
        lqr = (0.0,) * len(LQR_GAINS)
    if len(lqr) != len(LQR_GAINS):
        raise ParameterError(f"lqr has {len(lqr)} gains; it needs {len(LQR_GAINS)} "
                             f"({', '.join(LQR_GAINS)})")
    layout = param_layout()
    loop = outer or OuterLoop()  # once: not once per gain
    groups = {"plant": params.port_vector("omip_dynamics"),
              "model": c.port_vector("backstepping"),
              "l_known": [c.l], "l_min": [c.l_min], "l_max": [c.l_max], "L": [params.L],
              "force_max": [params.force_max], "saturate": [float(saturate)],
              "angle_limit": [params.angle_limit], "I_z": [params.I_z],
              "yaw_wn": [c.yaw_wn], "yaw_zeta": [c.yaw_zeta], "yaw_hold": [float(yaw_hold)],
              "psi_ref": [psi_ref],
              "outer": [getattr(loop, f.name) for f in fields(OuterLoop)],
              "lqr": [float(v) for v in lqr], "wheel_gain": list(gains),
              "motors": [float(motors)], "motor": params.port_vector("motor_command")}
    return tuple(v for name, _ in layout.groups for v in groups[name])
