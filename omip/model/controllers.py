"""Every controller the runtime knows, and the plants: the one registry.

The builders (:mod:`omip.model.loop`), the reports and the command line read what a
controller is from :data:`CONTROLLER_TABLE`; the NMPC (:data:`NMPC`) is not a law in the
closed loop's expressions and runs only sampled.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ALL_CONTROLLERS", "CONTROLLERS", "CONTROLLER_TABLE", "NMPC", "PLANTS", "Controller",
           "estimates_l"]

PLANTS = ("decoupled", "coupled")
"""``decoupled``: the paper's two planes (Eqs. 12-15 or, with I, c, k, Eqs. 10-11);
``coupled``: the 3-D rod on the universal joint."""


@dataclass(frozen=True)
class Controller:
    """What a controller is, in the terms the builders and reports ask about.

    Attributes
    ----------
    name : str
        The name used on the command line and in the API.
    law : str
        ``"backstepping"`` (the generated law of Eqs. 29, 43, 45) or ``"lqr"``.
    estimate : str
        How the backstepping law gets ``l``: ``"known"`` (the plant's value), ``"adaptive"``
        (the paper's update law, Eq. 45) or ``"projected"`` (the same, with l^ held in
        ``[l_min, l_max]``); ``"none"`` for LQR.
    outer : bool
        Whether the outer platform loop feeds the angle reference.
    joint : bool
        Whether the jointly simplified ``closed_loop_planar`` can stand for it (see
        :func:`joint_applies`).
    description : str
        One line for reports.
    """

    name: str
    law: str
    estimate: str
    outer: bool
    joint: bool
    description: str

    @property
    def adaptive(self) -> bool:
        """Whether l^ is a state (the paper's update law, with or without projection)."""
        return self.estimate in ("adaptive", "projected")


CONTROLLER_TABLE = {c.name: c for c in (
    Controller("backstepping", "backstepping", "known", outer=False, joint=True,
               description="known-l backstepping"),
    Controller("adaptive", "backstepping", "adaptive", outer=False, joint=True,
               description="the paper's adaptive backstepping"),
    Controller("adaptive-projection", "backstepping", "projected", outer=False, joint=True,
               description="adaptive backstepping with l^ projected onto [l_min, l_max]"),
    Controller("backstepping-outer", "backstepping", "known", outer=True, joint=False,
               description="known-l backstepping with the outer platform loop"),
    Controller("lqr", "lqr", "none", outer=False, joint=False,
               description="LQR on the planar linearization"),
)}
"""Every controller, by name: the one description the builders, reports and CLI read."""

CONTROLLERS = tuple(CONTROLLER_TABLE)
"""The controllers' names, in the order of :data:`CONTROLLER_TABLE`."""

NMPC = "nmpc"
"""The model-predictive controller (:mod:`omip.model.nmpc`): an optimization per sample, not a law
in the closed loop's expressions, so it runs only sampled (:mod:`omip.run.sampled`)."""

ALL_CONTROLLERS = (*CONTROLLERS, NMPC)
"""Every controller: the continuous laws of :data:`CONTROLLERS` and the NMPC."""


def estimates_l(controller: str) -> bool:
    """Whether a controller of :data:`ALL_CONTROLLERS` estimates ``l`` (has ``l^`` states).

    Parameters
    ----------
    controller : str
        The controller's name.

    Returns
    -------
    bool
        True for the adaptive laws; False for the others and the NMPC (it uses the model's).
    """
    return controller in CONTROLLER_TABLE and CONTROLLER_TABLE[controller].adaptive
