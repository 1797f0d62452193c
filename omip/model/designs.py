"""Controller designs that are not in the paper: LQR and the outer platform loop.

Both are designed here from the generated linearization with python-control, with the
weights and gains documented, and enter the closed loop through the parameter vector.

LQR (``lqr``): per axis, state ``(s, angle, s', angle')`` of the planar linearization about
upright (``linearization_planar``), Bryson's rule for the weights: ``Q = diag(1/s_max^2,
1/angle_max^2, 1/v_max^2, 1/rate_max^2)``, ``R = 1/F_max^2``. The 3-D design on
``linearization_3d`` gives the same gain in both axes (the linearization decouples), which
:func:`lqr_gain_3d` exposes and the tests check.

Outer loop (``backstepping-outer``): the paper's controller regulates the angles only, and
the platform drifts. A slow loop commands the angle reference ``alpha_r = -(k_p s + k_v s')``
(clipped to ``+-limit``) through a critically damped second-order filter whose states give
``alpha_r, alpha_r', alpha_r''`` exactly. The inner loop's Lyapunov argument holds for any
reference with known derivatives (the design was redone for a general ``x_r(t)``), so it is
untouched. Holding the rod at ``alpha_r`` needs ``s'' = g tan(alpha_r)``, so to first order
``s'' = -g (k_p s + k_v s')``: with the defaults ``omega = sqrt(g k_p) = 0.54 rad/s`` and
damping ``g k_v / (2 omega) = 0.72``, slower than the inner loop (-5 +- i) and the filter.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from omip.core import artifacts
from omip.core.params import ParameterError, Params, check_named, check_range
from omip.model.controllers import CONTROLLER_TABLE

__all__ = ["LqrWeights", "OuterLoop", "designs", "gains_for", "lqr_gain", "lqr_gain_3d"]


def designs() -> dict:
    """The generated tree's designs (``derive/control/lqr.py``, the manifest's ``designs``).

    Returns
    -------
    dict
        ``lqr``: ``bryson`` (the dimensionless Bryson bounds: travel per ``l``, speed per
        ``sqrt(g l)``, rate per ``sqrt(g / l)``, force per ``(M + m) g``), ``bounds`` (the
        robot's), ``gain`` and ``poles`` (designed at generation for the robot: the firmware's
        defaults); ``outer``: the outer loop's gains.

    Raises
    ------
    ArtifactError
        When the tree predates the designs (regenerate it).
    """
    found = artifacts.manifest().get("designs")
    if found is None:
        raise artifacts.ArtifactError(f"the generated tree {artifacts.generated_dir()} has no "
                                      "designs (it predates them); regenerate it with "
                                      "`python -m derive generate`")
    return found


@dataclass(frozen=True)
class LqrWeights:
    """Bryson's-rule bounds of the LQR design: ``Q = diag(1/max^2)``, ``R = 1/force_max^2``.

    A bound left at ``None`` is the robot's (the generated tree's ``designs()["lqr"]["bounds"]``:
    a dimensionless bound times the robot's own scale of length, speed, rate or force).

    Attributes
    ----------
    s_max : float or None
        Acceptable platform travel [m].
    angle_max : float or None
        Acceptable angle [rad].
    v_max : float or None
        Acceptable platform speed [m/s].
    rate_max : float or None
        Acceptable angular rate [rad/s].
    force_max : float or None
        Acceptable force [N].
    """

    s_max: float | None = None
    angle_max: float | None = None
    v_max: float | None = None
    rate_max: float | None = None
    force_max: float | None = None

    def __post_init__(self) -> None:
        for name in ("s_max", "angle_max", "v_max", "rate_max", "force_max"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, float(designs()["lqr"]["bounds"][name]))
            object.__setattr__(self, name, check_range(name, getattr(self, name), 0.0))

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """The weights as matrices.

        Returns
        -------
        Q : numpy.ndarray
            4x4, for ``(s, angle, s', angle')``.
        R : numpy.ndarray
            1x1, for the force.
        """
        q = [self.s_max, self.angle_max, self.v_max, self.rate_max]
        return np.diag([1 / v**2 for v in q]), np.array([[1 / self.force_max**2]])


@dataclass(frozen=True)
class OuterLoop:
    """Gains of the platform loop (position and velocity feedback into the angle reference).

    A gain left at ``None`` is the generated tree's (:func:`designs`, the firmware's default).

    Attributes
    ----------
    k_p : float or None
        Position gain [rad/m], > 0.
    k_v : float or None
        Velocity gain [rad s/m], > 0.
    wn : float or None
        Natural frequency of the reference filter [rad/s], > 0.
    zeta : float or None
        Its damping ratio, > 0.
    limit : float or None
        Limit of the angle command [rad], in (0, 1).
    """

    k_p: float | None = None
    k_v: float | None = None
    wn: float | None = None
    zeta: float | None = None
    limit: float | None = None

    def __post_init__(self) -> None:
        for name in ("k_p", "k_v", "wn", "zeta", "limit"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, float(designs()["outer"][name]))
            check_named(name, getattr(self, name), key=f"outer_{name}")

    def vector(self) -> list[float]:
        """The gains in field order.

        Returns
        -------
        list of float
            ``(k_p, k_v, wn, zeta, limit)``.
        """
        return [self.k_p, self.k_v, self.wn, self.zeta, self.limit]


def _linearization(name: str, params: Params) -> tuple[np.ndarray, np.ndarray]:
    A, B = artifacts.function(name)(params.port_vector(name))
    return np.asarray(A), np.asarray(B)


@artifacts.cached
def _gain(params: Params, weights: LqrWeights) -> tuple[float, ...]:
    A, B = _linearization("linearization_planar", params)
    Q, R = weights.matrices()
    where = ", ".join(f"{n} = {params.value(n):g}"
                      for n in artifacts.elements("linearization_planar", "p"))
    try:
        K, _, _ = control.lqr(A, B, Q, R)
    except Exception as exc:  # slycot and scipy raise several kinds
        raise ParameterError(f"no LQR design for {where}: "
                             f"{str(exc).splitlines()[0][:120]}") from None
    gain = tuple(float(v) for v in np.asarray(K).ravel())
    if not all(np.isfinite(gain)):
        raise ParameterError(f"no finite LQR gain for {where}")
    return gain


def lqr_gain(params: Params, weights: LqrWeights | None = None) -> np.ndarray:
    """Per-axis LQR gain on the planar linearization (``F = -K (s, angle, s', angle')``).

    Parameters
    ----------
    params : Params
        The model the design uses (its ``M, m, l, g``).
    weights : LqrWeights, optional
        State and input weights (default :class:`LqrWeights`).

    Returns
    -------
    numpy.ndarray
        ``K``, shape (4,): the gains of position, angle, velocity and angular rate.

    Raises
    ------
    ParameterError
        When python-control finds no (finite) stabilizing design for these parameters.
    """
    # the cache key keeps only what the linearization reads
    names = artifacts.elements("linearization_planar", "p")
    key = Params.paper(**{Params.field(n): params.value(n) for n in names})
    return np.array(_gain(key, weights or LqrWeights()))


def lqr_gain_3d(params: Params, weights: LqrWeights | None = None) -> np.ndarray:
    """The 3-D LQR design on ``linearization_3d`` with the same per-axis weights.

    Parameters
    ----------
    params : Params
        The model (its ``M, m, l, g``).
    weights : LqrWeights, optional
        Per-axis weights (default :class:`LqrWeights`).

    Returns
    -------
    numpy.ndarray
        ``K``, 2x8, for the state order ``state_order('omip')``.
    """
    w = weights or LqrWeights()
    A, B = _linearization("linearization_3d", params)
    Q4, R1 = w.matrices()
    order = artifacts.state_order("omip")
    axis = {"x": 0, "y": 0, "alpha": 1, "beta": 1, "xdot": 2, "ydot": 2, "alphadot": 3,
            "betadot": 3}
    Q = np.diag([Q4[axis[n], axis[n]] for n in order])
    K, _, _ = control.lqr(np.asarray(A), np.asarray(B), Q, np.eye(2) * R1[0, 0])
    return np.asarray(K)


def gains_for(controller: str, params: Params,
              weights: LqrWeights | None = None) -> list[float] | None:
    """The designed gain a controller's parameter vector needs, or None if it needs none.

    The one place a run designs a gain before packing ``P``
    (:func:`omip.model.layout.param_vector` designs nothing).

    Parameters
    ----------
    controller : str
        One of :data:`omip.model.controllers.ALL_CONTROLLERS`.
    params : Params
        The controller's model.
    weights : LqrWeights, optional
        The LQR's weights (default: the manifest's).

    Returns
    -------
    list of float or None
        The per-axis LQR gain (:func:`lqr_gain`) for ``"lqr"``; None for the others.
    """
    entry = CONTROLLER_TABLE.get(controller)
    if entry is None or entry.law != "lqr":
        return None
    return [float(v) for v in lqr_gain(params, weights)]
