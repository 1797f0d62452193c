"""Closed-loop simulation of the paper's scenario, integrated in one CasADi call.

The whole run is a ``mapaccum`` of a fixed-step RK4 step over the generated plant and
controller, so one call to a compiled CasADi function integrates all steps; Python never
loops over time. The step freezes the state when it leaves the envelope (|alpha| or |beta| at
``angle_limit``) or would become non-finite, and the result reports that event instead of
returning NaN.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

import casadi as ca
import numpy as np

from omip import artifacts
from omip.loop import N_PARAM, SIGNALS, LoopSpec, all_finite, param_vector
from omip.params import Initial, ParameterError, Params

__all__ = ["Event", "Simulation", "simulate"]

STATUS = {0: "running", 1: "envelope", 2: "non-finite"}


@dataclass(frozen=True)
class Event:
    """Why and where a run stopped early."""

    t: float
    kind: str  # "envelope" (the rod passed angle_limit: a fall) or "non-finite"
    state: dict[str, float]

    def describe(self) -> str:
        """One line: when, why and in which state."""
        what = {"envelope": "the rod left the envelope |alpha|, |beta| < angle_limit (fall)",
                "non-finite": "the next step would not be finite"}[self.kind]
        st = ", ".join(f"{k} = {v:.4g}" for k, v in self.state.items())
        return f"stopped at t = {self.t:.3f} s: {what}; state {st}"


@dataclass
class Simulation:
    """Result of :func:`simulate`: time, states and signals on the step grid.

    ``x[name]`` holds each closed-loop state, ``s[name]`` each signal of
    :data:`omip.loop.SIGNALS`. After an :class:`Event`, the arrays end at the event.
    """

    t: np.ndarray
    x: dict[str, np.ndarray]
    s: dict[str, np.ndarray]
    params: Params
    initial: Initial
    plant: str
    controller: str
    event: Event | None = None
    meta: dict = field(default_factory=dict)

    def final(self) -> dict[str, float]:
        """The last state."""
        return {k: float(v[-1]) for k, v in self.x.items()}


def _rk4(spec: LoopSpec, z: ca.SX, P: ca.SX, h: float) -> tuple[ca.SX, ca.SX]:
    k1, sig = spec.rhs(z, P)
    k2, _ = spec.rhs(z + h / 2 * k1, P)
    k3, _ = spec.rhs(z + h / 2 * k2, P)
    k4, _ = spec.rhs(z + h * k3, P)
    return z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), sig


@cache
def step_function(plant: str, controller: str, dt: float) -> ca.Function:
    """One guarded RK4 step ``(z, P) -> (z_next, [signals; status])``."""
    spec = LoopSpec(plant, controller)
    n = len(artifacts.state_order("closed_loop"))
    z, P = ca.SX.sym("z", n), ca.SX.sym("P", N_PARAM)
    new, sig = _rk4(spec, z, P, dt)
    inside = spec.within_envelope(z, P)
    finite = all_finite(new)
    status = ca.if_else(inside, ca.if_else(finite, 0, 2), 1)
    nxt = ca.if_else(ca.logic_and(inside, finite), new, z)
    sig = ca.if_else(all_finite(sig), sig, ca.DM.zeros(sig.numel()))
    return ca.Function("omip_step", [z, P], [nxt, ca.vertcat(sig, status)],
                       ["z", "P"], ["z_next", "y"])


@cache
def trajectory_function(plant: str, controller: str, dt: float, steps: int) -> ca.Function:
    """``steps`` guarded RK4 steps in one CasADi function (``mapaccum``)."""
    return step_function(plant, controller, dt).mapaccum("omip_run", steps)


def simulate(params: Params | None = None, initial: Initial | None = None, *,
             plant: str = "decoupled", controller: str = "adaptive", duration: float = 20.0,
             dt: float = 1e-3, saturate: bool = False,
             controller_params: Params | None = None) -> Simulation:
    """Simulate the closed loop from ``initial`` for ``duration`` seconds.

    Parameters
    ----------
    params : Params, optional
        The plant (default: Table 1).
    initial : Initial, optional
        Initial state (default: Table 2 and the documented l^(0)).
    plant : {'decoupled', 'coupled'}
        The paper's two planes, or the 3-D rod on the universal joint.
    controller : {'backstepping', 'adaptive', 'adaptive-projection'}
        Known-l backstepping (uses ``controller_params.l``), the paper's adaptive law, or
        the adaptive law with l^ projected onto [l_min, l_max].
    duration, dt : float
        Simulated time and RK4 step [s]; ``0 < dt <= 0.01``, ``dt <= duration <= 3600``.
    saturate : bool
        Clip each wheel force at ``force_max``.
    controller_params : Params, optional
        The controller's model (M, m, g, gains, known l); default ``params`` (no mismatch).

    Returns
    -------
    Simulation
    """
    params = params or Params.paper()
    initial = initial or Initial.paper()
    if not 0 < dt <= 0.01:
        raise ParameterError(f"dt = {dt!r} is out of range; allowed (0, 0.01]")
    if not dt <= duration <= 3600:
        raise ParameterError(f"duration = {duration!r} is out of range; allowed [{dt:g}, 3600]")
    LoopSpec(plant, controller)  # validates the names
    steps = round(duration / dt)
    run = trajectory_function(plant, controller, float(dt), steps + 1)
    P = param_vector(params, saturate=saturate, controller_params=controller_params)
    z0 = np.array(initial.vector())
    Z, Y = (np.asarray(a) for a in run(z0, P))
    states = np.hstack([z0[:, None], Z[:, :steps]])
    status = Y[-1]
    names = artifacts.state_order("closed_loop")
    t = dt * np.arange(steps + 1)
    stop = np.flatnonzero(status[: steps + 1] != 0)
    event, end = None, steps + 1
    if stop.size:
        end = int(stop[0]) + 1
        event = Event(float(t[stop[0]]), STATUS[int(status[stop[0]])],
                      {n: float(states[i, stop[0]]) for i, n in enumerate(names)})
    return Simulation(
        t=t[:end], x={n: states[i, :end] for i, n in enumerate(names)},
        s={n: Y[i, :end] for i, n in enumerate(SIGNALS)}, params=params, initial=initial,
        plant=plant, controller=controller, event=event,
        meta={"dt": dt, "duration": duration, "saturate": saturate})
