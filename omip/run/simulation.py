"""Closed-loop simulation of the paper's scenario in compiled CasADi code.

By default an adaptive Dormand-Prince 5(4) integrator (:mod:`omip.model.integrate`) compiled with
gcc (:mod:`omip.core.jit`) runs the whole run in one call of a C loop (:mod:`omip.run.driver`; 32
steps per call of a ``mapaccum`` without a compiler); the alternative is fixed-step RK4 as
one ``mapaccum`` call on a uniform grid. Python never loops
over time steps. The integrators freeze the state when it leaves the envelope (|alpha| or
|beta| at ``angle_limit``) or would become non-finite, and the result reports that event
instead of returning NaN.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from omip.core import artifacts
from omip.core.jit import compiled
from omip.core.params import Initial, ParameterError, Params, check_named, check_range
from omip.model.designs import OuterLoop, gains_for
from omip.model.integrate import H_MIN, all_finite, dopri_step, rk4
from omip.model.layout import param_layout, param_vector, signals
from omip.model.loop import LoopSpec, joint_applies
from omip.run.driver import Run, run_library

__all__ = ["Event", "Simulation", "assemble", "simulate"]

STATUS = {0: "running", 1: "envelope", 2: "non-finite", 3: "step budget", 4: "guard trip",
          5: "step collapse", 6: "qp failure", 7: "off the path"}


@dataclass(frozen=True)
class Event:
    """Why and where a run stopped early.

    Attributes
    ----------
    t : float
        When [s].
    kind : str
        A value of :data:`STATUS`: ``"envelope"`` (the rod passed ``angle_limit``: a fall),
        ``"non-finite"``, ``"step budget"``, ``"guard trip"``, ``"step collapse"``,
        ``"qp failure"`` (the NMPC's QP was not solved) or ``"off the path"`` (a tracked
        path was lost).
    state : dict
        The closed-loop state there, by name.
    detail : str
        What else is known (the QP solver's status, the tracking error), or empty.
    """

    t: float
    kind: str  # a value of STATUS: "envelope" (the rod passed angle_limit: a fall) ...
    state: dict[str, float]
    detail: str = ""

    def describe(self) -> str:
        """One line: when, why, in which state, and what to do where something can be done.

        Returns
        -------
        str
            The description.
        """
        what = {"envelope": "the rod left the envelope |alpha|, |beta| < angle_limit (fall)",
                "non-finite": "the state or its rate became NaN or infinite",
                "step budget": (f"the adaptive integrator used its {MAX_STEPS} steps; use a "
                                "looser rtol/atol or method='rk4'"),
                "guard trip": "the controller's command was not finite",
                "step collapse": (f"the adaptive step fell below {H_MIN:g} s: the error test "
                                  "keeps failing (stiff or singular closed loop); use a looser "
                                  "rtol/atol or method='rk4' with a fixed dt"),
                "qp failure": ("the NMPC's QP was not solved: its wheel-force and angle "
                               "bounds may have no solution from this state, or the solver "
                               "stopped short"),
                "off the path": "the platform lost the reference path"}[self.kind]
        if self.detail:
            what = f"{what} ({self.detail})"
        st = ", ".join(f"{k} = {v:.4g}" for k, v in self.state.items())
        return f"stopped at t = {self.t:.3f} s: {what}; state {st}"


@dataclass
class Simulation:
    """Result of :func:`simulate`: time, states and signals on the step grid.

    After an :class:`Event`, the arrays end at the event.

    Attributes
    ----------
    t : numpy.ndarray
        Times [s].
    x : dict
        Each closed-loop state (manifest ``state_order['closed_loop']``) on ``t``.
    s : dict
        Each signal of :func:`omip.model.layout.signals` on ``t`` (the virtual experiment adds the
        measured angles ``alpha_m``, ``beta_m``).
    params : Params
        The plant.
    initial : Initial
        The initial state.
    plant : str
        The plant (``"virtual"`` for the virtual experiment).
    controller : str
        The controller.
    event : Event or None
        Why the run stopped early; None when it completed.
    meta : dict
        Run options (method, tolerances, hardware ...; a sampled run's parameter vector
        ``P``).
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
        """The last state.

        Returns
        -------
        dict
            State name to its last value.
        """
        return {k: float(v[-1]) for k, v in self.x.items()}

    @property
    def wheels(self) -> tuple[str, ...]:
        """The names of the wheel-force signals, ``F1 ... Fn`` (the robot's wheels)."""
        return tuple(n for n in self.s if n[:1] == "F" and n[1:].isdigit())


@artifacts.cached
def _rhs_function(plant: str, controller: str, joint: bool = False) -> ca.Function:
    """The closed loop ``(z, P) -> (z', signals)``."""
    spec = LoopSpec(plant, controller, joint)
    z = ca.SX.sym("z", len(artifacts.state_order("closed_loop")))
    P = ca.SX.sym("P", param_layout().size)
    return ca.Function("omip_rhs", [z, P], list(spec.rhs(z, P)), ["z", "P"], ["dz", "y"])


@artifacts.cached
def step_function(plant: str, controller: str, dt: float, joint: bool = False) -> ca.Function:
    """One guarded RK4 step ``(z, P) -> (z_next, [signals; status])``.

    Parameters
    ----------
    plant : str
        One of :data:`omip.model.controllers.PLANTS` (or ``"paper"``).
    controller : str
        One of :data:`omip.model.controllers.CONTROLLERS`.
    dt : float
        The step [s].
    joint : bool, optional
        Use the jointly simplified closed loop.

    Returns
    -------
    casadi.Function
        The step.
    """
    spec = LoopSpec(plant, controller, joint)
    n = len(artifacts.state_order("closed_loop"))
    z, P = ca.SX.sym("z", n), ca.SX.sym("P", param_layout().size)
    new, sig = rk4(spec.rhs, z, P, dt)
    inside = spec.within_envelope(z, P)
    finite = all_finite(new)
    status = ca.if_else(inside, ca.if_else(finite, 0, 2), 1)
    nxt = ca.if_else(ca.logic_and(inside, finite), new, z)
    sig = ca.if_else(all_finite(sig), sig, ca.DM.zeros(sig.numel()))
    return ca.Function("omip_step", [z, P], [nxt, ca.vertcat(sig, status)],
                       ["z", "P"], ["z_next", "y"])


@artifacts.cached
def _trajectory_function(plant: str, controller: str, dt: float, steps: int,
                        joint: bool = False) -> ca.Function:
    """``steps`` guarded RK4 steps in one CasADi function (``mapaccum``)."""
    return step_function(plant, controller, dt, joint).mapaccum("omip_run", steps)


CHUNK = 32
"""Attempted adaptive steps per call of the compiled stepper."""


class _Buffered:
    """A CasADi function called through preallocated numpy buffers (no per-call conversion).

    Inputs after the first are broadcast over the ``mapaccum`` columns. Not thread-safe:
    one instance per function and thread.
    """

    def __init__(self, fun: ca.Function) -> None:
        self.fun = fun
        self.buf, self.trigger = fun.buffer()
        self.args = [np.zeros(fun.size_in(i), order="F") for i in range(fun.n_in())]
        self.res = [np.zeros(fun.size_out(i), order="F") for i in range(fun.n_out())]
        for i, a in enumerate(self.args):
            self.buf.set_arg(i, memoryview(a.reshape(-1, order="F")))
        for i, r in enumerate(self.res):
            self.buf.set_res(i, memoryview(r.reshape(-1, order="F")))

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        for dst, src in zip(self.args, args, strict=True):
            dst[...] = np.reshape(src, (dst.shape[0], -1))
        self.trigger()
        return self.res


@artifacts.cached
def _buffered_dopri(plant: str, controller: str, joint: bool) -> _Buffered:
    return _Buffered(_dopri_function(plant, controller, joint))


@artifacts.cached
def _dopri_step_function(plant: str, controller: str, joint: bool = False) -> ca.Function:
    """One guarded Dormand-Prince step of the closed loop (:func:`.integrate.dopri_step`)."""
    spec = LoopSpec(plant, controller, joint)
    n = len(artifacts.state_order("closed_loop"))
    tag = "joint" if joint else "composed"
    return dopri_step(spec.rhs, spec.within_envelope, n, len(signals()), param_layout().size,
                      f"omip_dopri_{plant}_{controller.replace('-', '_')}_{tag}")


@artifacts.cached
def _dopri_function(plant: str, controller: str, joint: bool = False) -> ca.Function:
    """:data:`CHUNK` guarded Dormand-Prince steps, compiled (see :mod:`omip.core.jit`)."""
    step = _dopri_step_function(plant, controller, joint)
    return compiled(step.mapaccum(step.name() + "_chunk", CHUNK))


@artifacts.cached
def _run_driver(plant: str, controller: str, joint: bool = False) -> Run | None:
    """The whole run in one compiled call (:mod:`omip.run.driver`); None without a compiler."""
    return run_library(_dopri_step_function(plant, controller, joint),
                       len(artifacts.state_order("closed_loop")),
                       _rhs_function(plant, controller, joint))


def _dopri(plant: str, controller: str, joint: bool, z0: np.ndarray, P: list[float],
           duration: float, tol: tuple[float, float, float],
           progress: Callable[[float], None] | None = None, *, chunked: bool = False
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Accepted (t, z, signals) of an adaptive run, and its final status.

    The whole run is one call of the compiled driver (:mod:`omip.run.driver`) where a compiler
    is available (a long run with ``progress`` is split into a few calls); otherwise, or
    with ``chunked=True``, :data:`CHUNK` attempted steps per call of the ``mapaccum``.
    ``progress(t)`` is called with the simulated time before each call.
    """
    rtol, atol, h_max = tol
    n = len(z0)
    Q = np.array([duration, rtol, atol, h_max])
    P = np.asarray(P, dtype=float)
    driver = None if chunked else _run_driver(plant, controller, joint)
    if driver is not None:  # the first point's rate and signals too (start=True)
        w = np.zeros(3 + 2 * n)
        w[1], w[3:3 + n] = min(1e-3, h_max), z0
        ts, zs, ys = [], [], []
        left = MAX_STEPS
        capacity = RUN_CAPACITY if progress is None else RUN_CAPACITY // 16
        while True:
            if progress is not None:
                progress(float(w[0]))
            t, z, y, used = driver(w, Q, P, capacity, left, start=not ts)
            ts.append(t)
            zs.append(z)
            ys.append(y)
            left -= used
            if w[2] != 0 or duration - w[0] <= 1e-12 * max(1.0, duration):  # as the stepper
                break
            if left <= 0:
                w[2] = 3  # step budget exhausted
                break
        if len(ts) == 1:  # the whole run in one call
            return ts[0], zs[0], ys[0], int(w[2])
        return np.concatenate(ts), np.hstack(zs), np.hstack(ys), int(w[2])
    dz0, y0 = (np.asarray(a).ravel() for a in _rhs_function(plant, controller, joint)(z0, P))
    if not (np.all(np.isfinite(dz0)) and np.all(np.isfinite(y0))):  # guard t = 0 as well
        return np.zeros(1), z0[:, None], np.zeros((len(y0), 1)), 2
    w = np.concatenate([[0.0, min(1e-3, h_max), 0.0], z0, dz0])
    ts, zs, ys = [np.zeros(1)], [z0[:, None]], [y0[:, None]]
    chunk = _buffered_dopri(plant, controller, joint)
    for _ in range(MAX_STEPS // CHUNK):
        if progress is not None:
            progress(float(w[0]))
        W, Y = chunk(w, Q, P)
        keep = Y[0] > 0.5
        ts.append(W[0, keep])
        zs.append(W[3:3 + n, keep])
        ys.append(Y[1:, keep])
        w = W[:, -1].copy()
        if w[2] != 0 or duration - w[0] <= 1e-12 * max(1.0, duration):  # as the stepper
            break
    else:
        w[2] = 3  # step budget exhausted
    return np.concatenate(ts), np.hstack(zs), np.hstack(ys), int(w[2])


MAX_STEPS = 200_000
"""Attempted adaptive steps of one run at most (then the run stops: "step budget")."""

RUN_CAPACITY = 8192
"""Accepted steps recorded per call of the compiled driver (a 20 s run takes about 300)."""


def simulate(params: Params | None = None, initial: Initial | None = None, *,
             plant: str = "decoupled", controller: str = "adaptive", duration: float = 20.0,
             method: str = "dopri5", rtol: float = 1e-9, atol: float = 1e-11,
             h_max: float = 0.5, dt: float = 1e-3, saturate: bool = False,
             controller_params: Params | None = None, joint: bool | None = None,
             outer: OuterLoop | None = None,
             progress: Callable[[float], None] | None = None, yaw_hold: bool = True,
             wheel_gain: tuple[float, ...] | None = None, motors: bool = False) -> Simulation:
    """Simulate the closed loop from ``initial`` for ``duration`` seconds.

    Parameters
    ----------
    params : Params, optional
        The plant (default: Table 1).
    initial : Initial, optional
        Initial state (default: Table 2 and the documented l^(0)).
    plant : {'decoupled', 'coupled'}
        The paper's two planes, or the 3-D rod on the universal joint.
    controller : str
        One of :data:`omip.model.controllers.CONTROLLERS`:
        Known-l backstepping (uses ``controller_params.l``), the paper's adaptive law, the
        adaptive law with l^ projected onto [l_min, l_max], known-l backstepping with the
        outer platform loop, or LQR (:mod:`omip.model.designs`).
    duration : float
        Simulated time [s], in the manifest's range of ``duration`` ([0.01, 3600]).
    method : {'dopri5', 'rk4'}
        Adaptive Dormand-Prince 5(4) in compiled code, or fixed-step RK4 on a uniform grid
        (CasADi's virtual machine).
    rtol, atol : float
        Relative and absolute tolerances of ``dopri5``, in [1e-13, 1e-3] and
        [1e-15, 1e-3].
    h_max : float
        The largest ``dopri5`` step [s], in (0, 1].
    dt : float
        The ``rk4`` step [s], in (0, 0.01].
    saturate : bool
        Clip each wheel force at ``force_max``.
    controller_params : Params, optional
        The controller's model (M, m, g, gains, known l); default ``params`` (no mismatch).
    joint : bool, optional
        Use the jointly simplified closed loop; default: whenever it is exact
        (:func:`omip.model.loop.joint_applies`). ``True`` where it is not raises.
    outer : OuterLoop, optional
        Gains of the platform loop of ``backstepping-outer`` (default
        :class:`omip.model.designs.OuterLoop`).
    progress : callable, optional
        Called with the simulated time [s] as an adaptive run advances (for long runs).
    yaw_hold : bool, optional
        The controller holds the heading and turns its force into the body frame (default);
        False: the paper's controller, which ignores the heading.
    wheel_gain : tuple of float, optional
        Each wheel's force factor (default all 1; ``(1.05, 1, 1)``: wheel 1 pushes 5 % more
        than commanded), one per wheel of the robot.
    motors : bool, optional
        Drive the wheels through the DC motors of ``params`` (supply voltage and back-EMF
        limit the force; the signal ``motor_saturated`` says when).

    Returns
    -------
    Simulation
    """
    params = params or Params.paper()
    initial = initial or Initial.paper()
    _check_options(method, duration, rtol, atol, h_max, dt)
    LoopSpec(plant, controller)  # validates the names
    idle = (initial.psi0 == initial.psidot0 == 0 and not motors
            and (wheel_gain is None or all(g == 1 for g in wheel_gain)))
    exact = joint_applies(params, controller_params, plant, saturate, controller,
                          yaw_idle=idle)
    if joint and not exact:
        raise ParameterError("joint = True needs a backstepping controller without the outer "
                             "loop, the decoupled paper plant (I = c = k = 0), no saturation, "
                             "the controller's M, m, g equal to the plant's and the heading "
                             "at rest (psi0 = psidot0 = 0, every wheel_gain 1), without motors")
    joint = exact if joint is None else joint
    P = param_vector(params, saturate=saturate, controller_params=controller_params,
                     outer=outer, controller=controller, yaw_hold=yaw_hold,
                     lqr=gains_for(controller, controller_params or params),
                     wheel_gain=wheel_gain, motors=motors)
    z0 = np.array(initial.vector())
    if method == "rk4":
        steps = round(duration / dt)
        Z, Y = (np.asarray(a) for a in _trajectory_function(plant, controller, float(dt),
                                                            steps + 1, joint)(z0, P))
        t = dt * np.arange(steps + 1)
        states, sig, status = np.hstack([z0[:, None], Z[:, :steps]]), Y[:-1], Y[-1]
        bad = np.flatnonzero(status != 0)
        code, end = (int(status[bad[0]]), int(bad[0]) + 1) if bad.size else (0, steps + 1)
    else:
        t, states, sig, code = _dopri(plant, controller, joint, z0, P, duration,
                                      (rtol, atol, h_max), progress)
        end = len(t)
    return assemble(t, states, sig, signals(), end - 1, code, params=params, initial=initial,
                    plant=plant, controller=controller,
                    meta={"method": method, "dt": dt if method == "rk4" else None,
                          "rtol": rtol, "atol": atol, "h_max": h_max, "duration": duration,
                          "saturate": saturate, "rhs": "joint" if joint else "composed",
                          "yaw_hold": yaw_hold, "wheel_gain": list(wheel_gain or ()),
                          "motors": motors})


def assemble(t: np.ndarray, states: np.ndarray, signals: np.ndarray,
             signal_names: tuple[str, ...], last: int, code: int, detail: str = "",
             **fields) -> Simulation:
    """A :class:`Simulation` ending at index ``last``, with the event ``code`` there.

    Parameters
    ----------
    t : numpy.ndarray
        Times [s].
    states : numpy.ndarray
        (n_states, len(t)), in the closed-loop order.
    signals : numpy.ndarray
        (n_signals, len(t)).
    signal_names : tuple of str
        The names of the rows of ``signals``.
    last : int
        The index of the last valid sample.
    code : int
        A key of :data:`STATUS` (0: the run completed).
    detail : str, optional
        The event's :attr:`Event.detail`.
    **fields
        The remaining :class:`Simulation` fields.

    Returns
    -------
    Simulation
        The run.
    """
    names = artifacts.state_order("closed_loop")
    event = None
    if code != 0:
        event = Event(float(t[last]), STATUS[code],
                      {n: float(states[i, last]) for i, n in enumerate(names)}, detail)
    end = last + 1
    rows, sig = states[:, :end], signals[:, :end]  # rows past the names are not states
    if len(rows) < len(names) or len(sig) < len(signal_names):
        raise ValueError(f"{len(rows)} state and {len(sig)} signal rows for {len(names)} "
                         f"states and {len(signal_names)} signals")
    return Simulation(t=t[:end], x=dict(zip(names, rows, strict=False)),
                      s=dict(zip(signal_names, sig, strict=False)), event=event, **fields)


def _check_options(method: str, duration: float, rtol: float, atol: float, h_max: float,
                   dt: float) -> None:
    if method not in ("dopri5", "rk4"):
        raise ParameterError(f"method = {method!r} is not one of dopri5, rk4")
    check_named("duration", duration)
    check_range("rtol", rtol, 1e-13, 1e-3, low_open=False, high_open=False)
    check_range("atol", atol, 1e-15, 1e-3, low_open=False, high_open=False)
    check_range("h_max", h_max, 0.0, 1.0, high_open=False)
    check_range("dt", dt, 0.0, 0.01, high_open=False)
