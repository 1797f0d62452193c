"""Grey-box identification: the robot's parameters from its logs, with how sure we are.

The model is the generated one the virtual robot runs on (:class:`omip.model.loop.LoopSpec`:
the coupled 3-D rod, the wheels' allocation and the platform's heading, the DC motors),
driven by the logged inputs held over each period (:mod:`omip.run.logs`: the wheels' force
commands through current-controlled drivers, or the motors' duty cycles through
``motor_force``). Its outputs are what the robot measures: the two angles plus their
sensors' biases and, when logged, the heading rate plus the gyro's offset.

The fit (:func:`fit`) is least squares on the outputs by multiple shooting: the state at
every period's start is a free variable and continuity (the model's RK4 step over the
period, the logged inputs held) joins each to the next. The rod is unstable, so a long log
is cut into windows of ``window`` periods: the rod's states start afresh in each (each
window is an experiment of its own), the heading runs through. CasADi's IPOPT solves it,
with exact first derivatives and the Gauss-Newton Hessian, the practice for least squares.
The robot's position is left out of the state (nothing measured depends on it). The
encoders see the platform's velocity in its own frame, so the heading is estimated with the
rest; a log without them is read in the frame of the robot's heading at its start. Each
output's noise is the residuals' own (the fit re-weighted until the weights settle to
:data:`WEIGHTS_SETTLE`); the intervals are those of the weights the estimate was computed
with. Without wheel speeds in the log the platform's velocity is seen only through the
friction and the biases trade against it: log the encoders.

Uncertainty is the Gauss-Newton one at the solution: the Fisher information of the
parameters with the states profiled out (the states' best response to a change of the
parameters under continuity), ``F = S^T S`` for the weighted, profiled sensitivity ``S``.
Its inverse is the covariance; its eigen-directions say what the data fix:

- **rank**: the number of eigenvalues above ``1e-12`` of the largest (parameters scaled by
  their size); a rank below the number of parameters means some combination has no effect
  on the outputs at all (structurally unidentifiable);
- a parameter is **identifiable** when its 95 % interval's half-width is at most half its
  size (:data:`IDENTIFIABLE_WITHIN`); otherwise the report names the weakest direction, the
  combination of parameters the data do not fix.

A parameter's *size* is its starting value, or a typical magnitude where that is zero
(:data:`ESTIMABLE`). A fit IPOPT does not solve raises :class:`IdentifyError` with IPOPT's
reason: never a silent estimate.
"""

from __future__ import annotations

import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spl
from matplotlib.figure import Figure

from omip.core import artifacts
from omip.core.params import ParameterError, Params
from omip.model.integrate import rk4
from omip.model.layout import param_layout, param_vector
from omip.model.loop import LoopSpec
from omip.run.experiment import Hardware
from omip.run.logs import Log, read_log
from omip.show.figures import plot_finite

__all__ = ["DEFAULT_ESTIMATE", "ESTIMABLE", "IDENTIFIABLE_WITHIN", "WINDOW", "Estimable", "Fit",
           "IdentifyError", "Information", "check_estimate", "check_robot_file", "estimable", "fit",
           "identified_robot", "identify", "information", "noise_floor", "replay_fit"]

IDENTIFIABLE_WITHIN = 0.5
"""A parameter is identifiable when its 95 % half-width is at most this fraction of its size."""

RANK_TOLERANCE = 1e-12
"""Eigenvalues of the scaled Fisher information below this fraction of the largest count as
zero (the rank)."""

STATE = ("alpha", "beta", "xdot", "ydot", "alphadot", "betadot", "psi", "psidot")
"""The state the fit estimates: the closed-loop state without the position (no output
depends on it) and without the controller's states (the inputs are logged)."""

THROUGH = ("psi", "psidot")
"""The states that stay continuous across the fit's windows: the heading (the log's frame is
its start) and its rate; the rod's states and the platform's velocity start afresh."""

WINDOW = 100
"""Periods per window by default (1 s at the paper's 100 Hz). The logged inputs answer the
noise (the robot is in closed loop), and each window's fresh states are fitted to the rows
after its start, whose inputs already answered the noise before them: the more windows a log
is cut into, the more its intervals understate the estimates' scatter (docs/identify.rst
gives the coverage at 50 and 100)."""

PRIOR_WIDTH = 10.0
"""A weak prior on each parameter: its start, with a standard deviation of ten times its
size. It keeps a parameter the data do not fix from wandering to absurd values while IPOPT
iterates. It is in the objective, so it pulls an estimate towards its start by the ratio of
the data's variance to the prior's (below 1e-3 for a parameter called identifiable); the
intervals and the verdict are the data's alone (the prior left out)."""

RATE_FLOOR = 0.01
"""The smallest noise [rad/s] the fit gives the gyro and the wheel speeds: a MEMS gyro's
noise, and the resolution of a 1,000-count encoder read at 100 Hz over a gear (an exact
log, as the virtual robot's, would otherwise weigh the rates' last bits)."""

ACCEPTABLE_CHANGE = 1e-9
"""IPOPT also stops once the objective (half the weighted residuals' sum of squares) changes
by less than this fraction over five iterations, the constraints met: the Gauss-Newton steps
can crawl along a valley, and a change this small moves no estimate by a noticeable fraction
of its standard deviation (a change of one in the objective is one)."""

WEIGHT_PASSES = 4
"""At most this many solves, each weighted by the previous one's residuals."""

WEIGHTS_SETTLE = 0.05
"""The weights have settled when no output's noise moved by more than this fraction."""

FINE_SUBSTEPS = 10
"""RK4 steps in a period the motors' dynamics reach into (:func:`_near_limit`: near a
motor's limit, or every period of a duty-cycle log): the virtual robot's own."""

LIMIT_MARGIN = 0.2
"""A command within this fraction of its motor's full-duty force counts as near the limit."""

DAMPING = 1e-6
"""Added to the Gauss-Newton Hessian's diagonal (Levenberg-Marquardt): a state or parameter
the outputs do not see (the heading of a robot that never turns) no longer makes the step
singular; the solution, where the gradient vanishes, is the same."""

OUTPUTS = ("alpha", "beta", "psidot")
"""The fitted outputs, in order (``psidot`` only when the log has the gyro)."""


class IdentifyError(ParameterError):
    """A fit that cannot be made or did not converge: the message says why."""


@dataclass(frozen=True)
class Estimable:
    """A parameter the fit can estimate.

    Attributes
    ----------
    name : str
        Its name (a :class:`omip.Params` field, or a sensor's bias).
    entry : tuple of str
        Where it sits: ``("plant", "l")``, ``("I_z",)``, ``("motor", "K_t")`` in ``P``, or
        ``("sensor", i)`` for the i-th output's bias.
    robot : str or None
        Its key in the robot file (``section.key``), or None (a sensor's bias).
    unit : str
        Its unit.
    typical : float
        Its size when its starting value is zero.
    meaning : str
        What it is.
    """

    name: str
    entry: tuple
    robot: str | None
    unit: str
    typical: float
    meaning: str


ESTIMABLE = {e.name: e for e in (
    Estimable("M", ("plant", "M"), "platform.M", "kg", 0.1, "platform mass"),
    Estimable("m", ("plant", "m"), "rod.m", "kg", 0.1, "rod mass"),
    Estimable("l", ("plant", "l"), "rod.l", "m", 0.1, "joint to the rod's centre of gravity"),
    Estimable("I", ("plant", "I"), "rod.I", "kg m^2", 1e-3, "rod inertia about its COG"),
    Estimable("c", ("plant", "c"), "rod.c", "N m s/rad", 1e-3, "joint viscous friction"),
    Estimable("k", ("plant", "k"), "platform.k", "N s/m", 0.1, "platform viscous friction"),
    Estimable("I_z", ("I_z",), "platform.I_z", "kg m^2", 1e-2,
              "platform inertia about the vertical"),
    Estimable("K_t", ("motor", "K_t"), "motors.torque_constant", "N m/A", 0.01,
              "motor torque constant"),
    Estimable("R_a", ("motor", "R_a"), "motors.resistance", "ohm", 1.0, "motor resistance"),
    Estimable("bias_alpha", ("sensor", 0), None, "rad", 0.01, "alpha sensor's bias"),
    Estimable("bias_beta", ("sensor", 1), None, "rad", 0.01, "beta sensor's bias"),
    Estimable("gyro_offset", ("sensor", 2), None, "rad/s", 0.01, "gyro's offset"),
)}
"""Every parameter the fit can estimate, by name."""

DEFAULT_ESTIMATE = ("l", "I", "c", "k", "bias_alpha", "bias_beta")
"""What :func:`fit` estimates by default (the masses, weighed on a scale, are known; the
platform's ``I_z`` needs a log in which the robot turns)."""

_BIAS_RANGE = {"bias_alpha": "alpha0", "bias_beta": "beta0"}


def estimable() -> dict[str, Estimable]:
    """The parameters the fit can estimate.

    Returns
    -------
    dict
        :data:`ESTIMABLE`.
    """
    return dict(ESTIMABLE)


def _start(params: Params, name: str) -> float:
    return 0.0 if ESTIMABLE[name].entry[0] == "sensor" else float(getattr(params, name))


def _sizes(params: Params, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """The parameters' starting values and sizes (the start, or a typical magnitude at 0)."""
    start = np.array([_start(params, n) for n in names])
    return start, np.array([abs(v) if v != 0 else ESTIMABLE[n].typical
                            for n, v in zip(names, start, strict=True)])


def _bounds(name: str) -> tuple[float, float]:
    """The parameter's allowed range (the manifest's table; a bias within the travel)."""
    if ESTIMABLE[name].entry[0] == "sensor":
        if name == "gyro_offset":
            return -10.0, 10.0
        half = math.radians(artifacts.robot()["values"]["sensor.travel_deg"]["value"]) / 2
        return -half, half
    r = artifacts.ranges()[name]
    return float(r["low"]), float(r["high"])


@artifacts.cached
def _step_function(kind: str, substeps: int) -> ca.Function:
    """One period: ``(s, u, V_s, dt, P) -> s_next``, the inputs held, RK4 substeps."""
    spec = LoopSpec("coupled", "lqr")
    layout = param_layout()
    n = artifacts.wheel_count()
    s, u = ca.SX.sym("s", len(STATE)), ca.SX.sym("u", n)
    supply, dt = ca.SX.sym("V_s"), ca.SX.sym("dt")
    P0 = ca.SX.sym("P", layout.size)
    vs = layout.index("motor", "V_s")
    P = ca.vertcat(P0[:vs], supply, P0[vs + 1:])

    def f(x: ca.SX) -> ca.SX:
        z = _closed_loop(x)
        if kind == "force":
            fw = spec.drive(u, z, P)
        else:
            fw = artifacts.function("motor_force")(
                u, ca.vertcat(x[STATE.index("xdot")], x[STATE.index("ydot")]),
                x[STATE.index("psi")], x[STATE.index("psidot")], P[layout["motor"]]
            ) * P[layout["wheel_gain"]]
        applied, _, psiddot = spec.platform(fw, z, P)
        acc = spec.acceleration(z, applied, P)  # xddot, yddot, alphaddot, betaddot
        return ca.vertcat(x[STATE.index("alphadot")], x[STATE.index("betadot")], acc[0], acc[1],
                          acc[2], acc[3], x[STATE.index("psidot")], psiddot)

    x = s
    for _ in range(substeps):
        x, _ = rk4(lambda xx, _P: (f(xx), ca.SX(0)), x, P, dt / substeps)
    return ca.Function("identify_step", [s, u, supply, dt, P0], [x])


def _place(names: tuple[str, ...], q: ca.SX, P0: ca.SX) -> tuple[ca.SX, ca.SX]:
    """``P0`` with the estimated entries set to ``q``, and the outputs' biases."""
    layout = param_layout()
    P = [P0[i] for i in range(layout.size)]
    bias = [ca.SX(0.0) for _ in OUTPUTS]
    for j, nm in enumerate(names):
        e = ESTIMABLE[nm].entry
        if e[0] == "sensor":
            bias[e[1]] = q[j]
        else:
            P[layout[e[0]] if len(e) == 1 else layout.index(*e)] = q[j]
    return ca.vertcat(*P), ca.vertcat(*bias)


@artifacts.cached
def _period_function(kind: str, substeps: int, names: tuple[str, ...]) -> ca.Function:
    """One period with the estimated values set: ``(s, u, V_s, dt, q, P0) -> s_next``."""
    step = _step_function(kind, substeps)
    n = artifacts.wheel_count()
    s, u = ca.SX.sym("s", len(STATE)), ca.SX.sym("u", n)
    supply, dt = ca.SX.sym("V_s"), ca.SX.sym("dt")
    q, P0 = ca.SX.sym("q", len(names)), ca.SX.sym("P0", param_layout().size)
    P, _ = _place(names, q, P0)
    return ca.Function("identify_period", [s, u, supply, dt, q, P0], [step(s, u, supply, dt, P)])


@artifacts.cached
def _output_function(names: tuple[str, ...]) -> ca.Function:
    """What the robot measures at a state: ``(s, q, P0) -> y`` (:data:`OUTPUTS`, the speeds)."""
    s = ca.SX.sym("s", len(STATE))
    q, P0 = ca.SX.sym("q", len(names)), ca.SX.sym("P0", param_layout().size)
    P, bias = _place(names, q, P0)
    y = ca.vertcat(*(s[STATE.index(o)] for o in OUTPUTS)) + bias
    speeds = LoopSpec.wheel_speeds(_closed_loop(s), P)
    return ca.Function("identify_outputs", [s, q, P0], [ca.vertcat(y, speeds)])


def _closed_loop(s: ca.SX) -> ca.SX:
    """The fit's state ``s`` as a closed-loop state (the position and the rest at zero)."""
    return ca.vertcat(*(s[STATE.index(nm)] if nm in STATE else 0
                        for nm in artifacts.state_order("closed_loop")))


@dataclass
class _Problem:
    """The multiple-shooting least squares of one or several logs, as CasADi expressions."""

    w: ca.MX
    theta: ca.MX
    nodes: list
    residuals: list  # per log: (outputs, samples) MX of the model's outputs
    measured: list  # per log: (outputs, samples) numpy
    continuity: ca.MX
    guess: np.ndarray
    lbw: np.ndarray
    ubw: np.ndarray
    fine: list  # per log: the periods integrated with FINE_SUBSTEPS
    solvers: dict = field(default_factory=dict)  # (max_iter, warm) -> IPOPT, by _solve


def _output_rows(log: Log) -> list[int]:
    """Which of the model's outputs (angles, gyro, wheel speeds) the log measured."""
    n = artifacts.wheel_count()
    rows = [0, 1]
    if log.gyro is not None:
        rows.append(2)
    if log.speeds is not None:
        rows.extend(range(len(OUTPUTS), len(OUTPUTS) + n))
    return rows


def _initial_nodes(log: Log, params: Params) -> np.ndarray:
    """A starting state at every row, ``(states, rows)``, from the log and the assumed robot.

    The angles as measured, their rates by central differences, the heading by integrating
    the gyro. The platform's velocity and heading rate from the encoders when logged; else
    the velocity from the momentum the logged forces give the robot, less the rod's share
    (``(M + m) v + m l cos(alpha) alphadot = integral of F``, friction left out), from rest.
    """
    t, a = log.t, log.angles
    rate = np.gradient(a, t, axis=0)
    gyro = log.gyro if log.gyro is not None else np.zeros(t.size)
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (gyro[1:] + gyro[:-1]) * np.diff(t))])
    if log.speeds is not None:
        v, gyro = _motion_from_speeds(log, psi, params)
    else:
        forces = _world_forces(log, psi, params)
        dt = np.diff(t, append=t[-1] + np.median(np.diff(t)))
        impulse = np.concatenate([np.zeros((1, 2)),
                                  np.cumsum(forces * dt[:, None], axis=0)[:-1]])
        v = (impulse - params.m * params.l * np.cos(a) * rate) / (params.M + params.m)
        v -= v[0]
    cols = {"alpha": a[:, 0], "beta": a[:, 1], "alphadot": rate[:, 0], "betadot": rate[:, 1],
            "xdot": v[:, 0], "ydot": v[:, 1], "psi": psi, "psidot": gyro}
    return np.array([cols[nm] for nm in STATE])


def _motion_from_speeds(log: Log, psi: np.ndarray,
                        params: Params) -> tuple[np.ndarray, np.ndarray]:
    """The platform's velocity and heading rate that best explain the wheel speeds."""
    order = artifacts.state_order("closed_loop")
    z, P = ca.SX.sym("z", len(order)), ca.SX.sym("P", param_layout().size)
    moving = ca.vertcat(*(z[order.index(n)] for n in ("xdot", "ydot", "psidot")))
    speeds = LoopSpec.wheel_speeds(z, P)
    jac = ca.Function("identify_speed_map", [z, P], [ca.vec(ca.jacobian(speeds, moving))])
    Z = np.zeros((len(order), log.rows))
    Z[order.index("psi")] = psi
    n = log.speeds.shape[1]
    maps = np.asarray(jac.map(log.rows)(Z, param_vector(params))).T.reshape(-1, 3, n)
    sol = np.einsum("rij,rj->ri", np.linalg.pinv(maps.transpose(0, 2, 1)), log.speeds)
    return sol[:, :2], sol[:, 2]


def _world_forces(log: Log, psi: np.ndarray, params: Params) -> np.ndarray:
    """The world-frame force of the logged inputs at each row (duty cycles at rest)."""
    rows = log.rows
    if log.kind == "force":
        fw = log.inputs.T
    else:
        motor = ca.DM(params.port_vector("motor_command"))
        fw = np.asarray(artifacts.function("motor_force").map(rows)(
            log.inputs.T, np.zeros((2, rows)), psi[None, :], np.zeros((1, rows)), motor))
    wrench = np.asarray(artifacts.function("platform_force").map(rows)(fw, params.L))
    applied, _ = artifacts.function("platform_motion").map(rows)(wrench, psi[None, :],
                                                                 params.I_z)
    return np.asarray(applied).T


@artifacts.cached
def _limit_function() -> ca.Function:
    """Each wheel's force at full reverse and full forward duty: ``(s, V_s, P) -> [lo; hi]``."""
    layout = param_layout()
    s, supply = ca.SX.sym("s", len(STATE)), ca.SX.sym("V_s")
    P0 = ca.SX.sym("P", layout.size)
    vs = layout.index("motor", "V_s")
    motor = ca.vertcat(P0[:vs], supply, P0[vs + 1:])[layout["motor"]]
    v = ca.vertcat(s[STATE.index("xdot")], s[STATE.index("ydot")])
    full = ca.DM.ones(artifacts.wheel_count())
    at = [artifacts.function("motor_force")(d, v, s[STATE.index("psi")],
                                            s[STATE.index("psidot")], motor)
          for d in (-full, full)]
    return ca.Function("identify_limits", [s, supply, P0], [ca.vertcat(*at)])


def _near_limit(log: Log, nodes: np.ndarray, params: Params, motors: bool) -> np.ndarray:
    """The periods the motors' dynamics may reach into, which get :data:`FINE_SUBSTEPS`.

    For force commands: a command within :data:`LIMIT_MARGIN` of the force its motor gives
    at full duty, at the period's start or end (the starting nodes' motion), and the periods
    either side. A limit met inside a period is a kink RK4 steps over with the order of
    Euler's (a turning run's heading rate erred by 8e-3 rad/s a period with two steps,
    2e-15 with ten, against the virtual robot's ten). For duty cycles: every period, since
    the back-EMF's damping acts in all of them and is fast against the period (with two
    steps a log made by the model with ten gave ``R_a`` 2.43 [2.42, 2.44] for 2.5).
    """
    count = log.rows - 1
    if log.kind != "force":
        return np.ones(count, bool)
    if not motors:  # ideal force sources: no limit, no kink
        return np.zeros(count, bool)
    P = param_vector(params, saturate=False, motors=True)
    n = log.inputs.shape[1]
    at = np.asarray(_limit_function().map(log.rows)(nodes, log.supply[None, :], P))
    lo, hi = at[:n].T, at[n:].T
    command = log.inputs[:-1]  # period j's, against the limits at its start and its end

    def close(k: slice) -> np.ndarray:
        return ((command >= hi[k] - LIMIT_MARGIN * np.abs(hi[k]))
                | (command <= lo[k] + LIMIT_MARGIN * np.abs(lo[k]))).any(axis=1)

    period = close(slice(None, -1)) | close(slice(1, None))
    return period | np.r_[False, period[:-1]] | np.r_[period[1:], False]


def _problem(logs: list[Log], params: Params, names: tuple[str, ...], scales: np.ndarray,
             substeps: int, motors: bool, window: int) -> _Problem:
    """The least squares: a node (a free state) at every period, continuity within windows."""
    theta = ca.MX.sym("theta", len(names))  # scaled: value = scale * theta
    q = theta * ca.DM(scales) if names else theta
    P0 = ca.DM(param_vector(params, saturate=False, motors=motors))
    through = [STATE.index(nm) for nm in THROUGH]
    variables, guess, nodes, residuals, measured, defects = [theta], [], [], [], [], []
    fine = []
    for log in logs:
        count = log.rows - 1
        S = ca.MX.sym(f"S_{len(nodes)}", len(STATE), log.rows)
        start_nodes = _initial_nodes(log, params)
        near = _near_limit(log, start_nodes, params, motors)
        fine.append(int(near.sum()))
        inputs = (log.inputs[:count].T, log.supply[None, :count], np.diff(log.t)[None, :])
        parts = []  # one mapped step per run of periods alike, in order (slices, no gather)
        edges = [0, *(np.flatnonzero(np.diff(near.astype(int))) + 1).tolist(), count]
        for a, b in itertools.pairwise(edges):
            k = max(substeps, FINE_SUBSTEPS) if near[a] else substeps
            F = _period_function(log.kind, k, names).map(b - a, "thread", 2)
            parts.append(F(S[:, a:b], *(ca.DM(x[:, a:b]) for x in inputs), q, P0))
        s_end = ca.horzcat(*parts)
        model = _output_function(names).map(log.rows)(S, q, P0)[_output_rows(log), :]
        meas = np.vstack([log.angles.T, *([log.gyro[None, :]] if log.gyro is not None else []),
                          *([log.speeds.T] if log.speeds is not None else [])])
        variables.append(ca.vec(S))
        guess.append(start_nodes.ravel(order="F"))
        nodes.append(S)
        residuals.append(model)
        measured.append(meas)
        # the rod's states start afresh each window (its instability would otherwise make
        # the replay of a long log ill-posed); the heading runs through
        joined = [j for j in range(count) if (j + 1) % window != 0]
        cut = [j for j in range(count) if (j + 1) % window == 0]
        defects.append(ca.vec(S[:, [j + 1 for j in joined]] - s_end[:, joined]))
        if cut:
            defects.append(ca.vec(S[through, [j + 1 for j in cut]] - s_end[through, cut]))
    w = ca.vertcat(*variables)
    lo = np.array([_bounds(nm)[0] for nm in names]) / scales
    hi = np.array([_bounds(nm)[1] for nm in names]) / scales
    start = np.array([_start(params, nm) for nm in names]) / scales
    n_s = int(w.numel()) - len(names)
    lbw = np.concatenate([lo, np.full(n_s, -np.inf)])
    ubw = np.concatenate([hi, np.full(n_s, np.inf)])
    offset = len(names)
    for S, log in zip(nodes, logs, strict=True):
        if log.speeds is None:  # the heading is then unseen: the log's frame is its start
            lbw[offset + STATE.index("psi")] = ubw[offset + STATE.index("psi")] = 0.0
        offset += int(S.numel())
    return _Problem(w, theta, nodes, residuals, measured, ca.vertcat(*defects),
                    np.concatenate([start, *guess]), lbw, ubw, fine)


def _weighted(problem: _Problem, inverse: ca.MX | ca.DM) -> ca.MX:
    """The residuals times each output's inverse noise (one entry per log's output), stacked."""
    parts, k = [], 0
    for model, meas in zip(problem.residuals, problem.measured, strict=True):
        rows = meas.shape[0]
        parts.append(ca.vec((model - meas) * ca.repmat(inverse[k:k + rows], 1, meas.shape[1])))
        k += rows
    return ca.vertcat(*parts)


def _inverse(sigmas: list[np.ndarray]) -> ca.DM:
    """Each log's outputs' noise as the inverse weights :func:`_weighted` takes."""
    return ca.DM(np.concatenate([1.0 / s for s in sigmas]))


def noise_floor(log: Log) -> np.ndarray:
    """The smallest noise each output of ``log`` is given.

    Parameters
    ----------
    log : Log
        A log (which sensors it has).

    Returns
    -------
    numpy.ndarray
        The angles' (the robot's ADC step over sqrt(12)), then the gyro's and each wheel
        speed's (:data:`RATE_FLOOR`) when logged [rad, rad/s].
    """
    floor = [Hardware().resolution() / math.sqrt(12)] * 2  # the robot file's ADC
    return np.array(floor + ([RATE_FLOOR] if log.gyro is not None else [])
                    + ([RATE_FLOOR] * log.speeds.shape[1] if log.speeds is not None else []))


@dataclass
class Fit:
    """The result of :func:`fit`.

    Attributes
    ----------
    names : tuple of str
        The estimated parameters.
    start, estimate : numpy.ndarray
        Their starting values (the robot's) and estimates.
    covariance : numpy.ndarray
        Their Gauss-Newton covariance (inf where a combination is not fixed).
    interval95 : numpy.ndarray
        ``(p, 2)``: each estimate's 95 % interval.
    correlation : numpy.ndarray
        The correlation matrix (NaN rows for an unidentifiable parameter).
    identifiable : tuple of bool
        Per parameter, whether the data fix it (see the module docstring).
    at_bound : tuple of bool
        Per parameter, whether the estimate sits on its range's end (its interval is then
        not a valid one).
    rank : int
        The Fisher information's numerical rank.
    eigenvalues : numpy.ndarray
        The scaled Fisher information's eigenvalues, smallest first.
    weakest : dict
        The smallest eigenvalue's direction: parameter to its component.
    noise : list of numpy.ndarray
        Per log, each output's noise (the residuals' RMS).
    residuals : list of numpy.ndarray
        Per log, ``(outputs, rows)``: measured minus fitted.
    t : list of numpy.ndarray
        Per log, the rows' times.
    logs : tuple of str
        The logs' names.
    iterations : int
        IPOPT's iterations (all passes).
    status : str
        IPOPT's return status.
    meta : dict
        The fit's options.
    """

    names: tuple[str, ...]
    start: np.ndarray
    estimate: np.ndarray
    covariance: np.ndarray
    interval95: np.ndarray
    correlation: np.ndarray
    identifiable: tuple[bool, ...]
    at_bound: tuple[bool, ...]
    rank: int
    eigenvalues: np.ndarray
    weakest: dict
    noise: list
    residuals: list
    t: list
    logs: tuple[str, ...]
    iterations: int
    status: str
    meta: dict = field(default_factory=dict)

    def values(self) -> dict[str, float]:
        """The estimates by name.

        Returns
        -------
        dict
            Parameter name to its estimate.
        """
        return {n: float(v) for n, v in zip(self.names, self.estimate, strict=True)}

    def angle_rms(self) -> float:
        """The RMS of the angle residuals over every log [rad].

        Returns
        -------
        float
            ``sqrt(mean(r^2))`` over both angles and every row.
        """
        r = np.concatenate([res[:2].ravel() for res in self.residuals])
        return float(np.sqrt(np.mean(r**2)))


@dataclass(frozen=True)
class Information:
    """What a Fisher information of the scaled parameters decides (the module docstring).

    Attributes
    ----------
    fisher : numpy.ndarray
        ``(p, p)``: the information, each parameter scaled by its size.
    eigenvalues : numpy.ndarray
        Its eigenvalues, smallest first (negative round-off set to zero).
    rank : int
        Its numerical rank (:data:`RANK_TOLERANCE`).
    covariance : numpy.ndarray
        Its inverse on the fixed directions (inf where a direction is not fixed).
    variance : numpy.ndarray
        Each scaled parameter's variance (inf when it has a share of an unfixed direction).
    half_width : numpy.ndarray
        Each scaled parameter's 95 % half-width (1.96 standard deviations), a fraction of
        its size.
    identifiable : tuple of bool
        Per parameter, ``half_width <= IDENTIFIABLE_WITHIN``.
    weakest : numpy.ndarray
        The smallest eigenvalue's unit direction, its largest component positive.
    """

    fisher: np.ndarray
    eigenvalues: np.ndarray
    rank: int
    covariance: np.ndarray
    variance: np.ndarray
    half_width: np.ndarray
    identifiable: tuple[bool, ...]
    weakest: np.ndarray

    @classmethod
    def of(cls, fisher: np.ndarray) -> Information:
        """The verdict of a scaled Fisher information.

        Parameters
        ----------
        fisher : numpy.ndarray
            ``(p, p)``, symmetric positive semi-definite.

        Returns
        -------
        Information
            Its eigen-analysis, covariance and per-parameter verdict.
        """
        p = fisher.shape[0]
        lam, vec = np.linalg.eigh(fisher)
        lam = np.maximum(lam, 0.0)
        rank = int(np.sum(lam > RANK_TOLERANCE * lam[-1])) if lam[-1] > 0 else 0
        with np.errstate(divide="ignore"):
            inv = np.where(lam > RANK_TOLERANCE * max(lam[-1], 1e-300), 1.0 / lam, np.inf)
        with np.errstate(invalid="ignore"):
            cov = (vec * inv) @ vec.T
            var = np.array([np.sum(vec[j] ** 2 * inv)
                            if np.all(np.isfinite(inv[vec[j] != 0])) else np.inf
                            for j in range(p)])
        half = 1.96 * np.sqrt(var)
        weak = vec[:, 0] * np.sign(vec[np.argmax(np.abs(vec[:, 0])), 0])
        return cls(fisher, lam, rank, cov, var, half,
                   tuple(bool(h <= IDENTIFIABLE_WITHIN) for h in half), weak)


def check_estimate(names: tuple[str, ...], gyro: bool = True) -> None:
    """Refuse a list of parameters the fit cannot estimate.

    Parameters
    ----------
    names : tuple of str
        The parameters, names of :data:`ESTIMABLE`, each once, at least one.
    gyro : bool, optional
        Whether every log has the gyro (``gyro_offset`` needs it).

    Raises
    ------
    IdentifyError
        Naming the parameter and the ones that can be estimated.
    """
    if not names:
        raise IdentifyError("nothing to estimate: name at least one parameter; the "
                            "parameters: " + ", ".join(ESTIMABLE))
    for nm in names:
        if nm not in ESTIMABLE:
            raise IdentifyError(f"cannot estimate {nm!r}; the parameters: "
                                + ", ".join(ESTIMABLE))
    if len(set(names)) != len(names):
        raise IdentifyError("a parameter is named twice: " + ", ".join(names))
    if "gyro_offset" in names and not gyro:
        raise IdentifyError("gyro_offset: a log has no gyro (column psidot)")


def _solve(problem: _Problem, sigmas: list[np.ndarray], x0: np.ndarray,
           max_iter: int, warm: tuple | None = None) -> tuple[np.ndarray, dict]:
    """IPOPT on the least squares, with the Gauss-Newton Hessian ``J^T J`` of the residuals.

    The outputs' noise is the solver's parameter, so every re-weighting pass of one problem
    reuses its solvers (built on first use and kept on ``problem``); ``warm``, the previous
    pass's multipliers ``(lam_x, lam_g)``, starts IPOPT there with a small barrier.
    """
    ng = int(problem.continuity.numel())
    key = (max_iter, warm is not None)
    if key not in problem.solvers:
        problem.solvers[key] = _solver(problem, max_iter, warm is not None)
    solver = problem.solvers[key]
    extra = {} if warm is None else {"lam_x0": warm[0], "lam_g0": warm[1]}
    sol = solver(x0=x0, p=_inverse(sigmas), lbx=problem.lbw, ubx=problem.ubw, lbg=np.zeros(ng),
                 ubg=np.zeros(ng), **extra)
    stats = dict(solver.stats())
    stats["multipliers"] = (np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
    return np.asarray(sol["x"]).ravel(), stats


def _solver(problem: _Problem, max_iter: int, warm: bool) -> ca.Function:
    """The IPOPT solver of ``problem``, each output's inverse noise its parameter ``p``."""
    inverse = ca.MX.sym("p", sum(m.shape[0] for m in problem.measured))
    w = problem.w
    ng = int(problem.continuity.numel())
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    p = int(problem.theta.numel())
    prior = (w[:p] - problem.guess[:p]) / PRIOR_WIDTH
    r = ca.vertcat(_weighted(problem, inverse), prior)
    jr = ca.jacobian(r, w)
    hess = ca.Function("identify_hess", [w, inverse, lam_f, lam_g],
                       [lam_f * ca.triu(ca.mtimes(jr.T, jr) + DAMPING * ca.MX.eye(w.numel()))],
                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    nlp = {"x": w, "p": inverse, "f": 0.5 * ca.sumsqr(r), "g": problem.continuity}
    options = {
        "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "hess_lag": hess,
        "ipopt.max_iter": max_iter, "ipopt.tol": 1e-8, "ipopt.acceptable_tol": 1e-2,
        "ipopt.acceptable_iter": 5, "ipopt.acceptable_obj_change_tol": ACCEPTABLE_CHANGE}
    if warm:
        options.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-6,
                        "ipopt.warm_start_bound_push": 1e-9,
                        "ipopt.warm_start_mult_bound_push": 1e-9})
    return ca.nlpsol("identify", "ipopt", nlp, options)


def _sensitivity(problem: _Problem, sigmas: list[np.ndarray], w: np.ndarray,
                 p: int) -> np.ndarray:
    """The profiled, weighted sensitivity ``S`` of the residuals to the scaled parameters.

    The states' response ``ds`` to a parameter step ``dtheta`` is the least-squares one under
    the linearized continuity: ``min |J_s ds + J_t dtheta|^2`` subject to
    ``A_s ds + A_t dtheta = 0``; then ``S = J_t + J_s (ds/dtheta)``.
    """
    r = _weighted(problem, _inverse(sigmas))
    jac = ca.Function("identify_jac", [problem.w], [ca.jacobian(r, problem.w),
                                                    ca.jacobian(problem.continuity,
                                                                problem.w)])
    J, A = (_scipy(m) for m in jac(w))
    Jt, Js = J[:, :p].toarray(), J[:, p:]
    At, As = A[:, :p].toarray(), A[:, p:]
    gram = Js.T @ Js
    ridge = 1e-12 * max(float(gram.diagonal().max()), 1e-300)  # a state no output sees
    kkt = sps.bmat([[gram + ridge * sps.identity(gram.shape[0]), As.T], [As, None]],
                   format="csc")
    rhs = np.vstack([-(Js.T @ Jt), -At])
    try:
        with np.errstate(all="ignore"):
            sol = spl.splu(kkt).solve(rhs)
    except RuntimeError:
        raise IdentifyError("the logged outputs do not fix the robot's state (its velocity "
                            "or heading): the fit cannot tell how sure it is") from None
    if not np.all(np.isfinite(sol)):
        raise IdentifyError("the logged outputs do not fix the robot's state (its velocity "
                            "or heading): the fit cannot tell how sure it is")
    return Jt + Js @ sol[:Js.shape[1]]


def _scipy(m: ca.DM) -> sps.csc_matrix:
    rows, cols = m.sparsity().get_triplet()
    return sps.csc_matrix((np.asarray(m.nonzeros()), (rows, cols)), shape=m.shape)


def fit(logs: Log | list[Log], params: Params | None = None,
        estimate: tuple[str, ...] | None = None, *, substeps: int = 2, window: int = WINDOW,
        motors: bool = True, max_iter: int = 200) -> Fit:
    """Estimate ``estimate`` from ``logs``, starting from (and knowing the rest of) ``params``.

    Parameters
    ----------
    logs : Log or list of Log
        One or several logs (:func:`omip.run.logs.read_log`) of the robot the generated tree
        is for; they share the parameters, each has its own states.
    params : Params, optional
        The robot as assumed (default: the paper's, :meth:`omip.Params.paper`): the starting
        values, and the values of everything not estimated.
    estimate : tuple of str, optional
        The parameters to estimate, names of :data:`ESTIMABLE` (default
        :data:`DEFAULT_ESTIMATE`).
    substeps : int, optional
        RK4 steps per period, in [1, 100].
    window : int, optional
        Periods per window (the rod's states start afresh in each), in [1, 10000].
    motors : bool, optional
        Whether the force commands go through the motors' model: each wheel's force within
        what its motor gives at full duty at its present speed (the supply against the
        back-EMF), as the virtual robot's current-controlled drivers. Where that limit binds,
        ideal force sources replay a force the wheel did not give (a five-wheel robot let go
        from 0.1 rad: 0.06 m/s a period in the platform's velocity, and intervals that
        missed). False: ideal force sources. Duty cycles always go through the motors.
    max_iter : int, optional
        IPOPT's iteration limit per pass.

    Returns
    -------
    Fit
        The estimates, their covariance, intervals and identifiability.

    Raises
    ------
    IdentifyError
        An unknown parameter, a log too short, a fit that does not converge (IPOPT's reason),
        or outputs that do not fix the robot's state.
    """
    logs = [logs] if isinstance(logs, Log) else list(logs)
    if not logs:
        raise IdentifyError("no log given")
    params = params or Params.paper()
    names = tuple(DEFAULT_ESTIMATE if estimate is None else estimate)
    check_estimate(names, all(log.gyro is not None for log in logs))
    for key, value, high in (("substeps", substeps, 100), ("window", window, 10000)):
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= high:
            raise IdentifyError(f"{key} = {value!r} is out of range; allowed integers in "
                                f"[1, {high}]")
    start, scales = _sizes(params, names)
    problem = _problem(logs, params, names, scales, substeps, motors, window)
    sigmas = [noise_floor(log) * 3 for log in logs]
    p = len(names)
    x, iterations, status = problem.guess, 0, ""
    warm = None
    for solve in range(WEIGHT_PASSES):  # weights from the residuals until they settle
        x, stats = _solve(problem, sigmas, x, max_iter, warm)
        warm = stats["multipliers"]
        iterations += int(stats.get("iter_count", 0))
        status = stats["return_status"]
        if not stats["success"]:
            raise IdentifyError(f"the fit did not converge: IPOPT stopped with {status} after "
                                f"{iterations} iterations; try a longer or livelier log, fewer "
                                "parameters, or a start nearer the truth")
        residual = _residuals(problem, x)
        new = [np.maximum(np.sqrt(np.mean(r**2, axis=1)), noise_floor(log))
               for r, log in zip(residual, logs, strict=True)]
        moved = max(float(np.max(np.abs(np.log(n / s)))) for n, s in zip(new, sigmas,
                                                                           strict=True))
        if moved < math.log(1 + WEIGHTS_SETTLE) or solve == WEIGHT_PASSES - 1:
            break
        sigmas = new
    # the information of the weights the estimate was computed with: weights that differ
    # from the ones the estimate used claim information the estimate did not use
    S = _sensitivity(problem, sigmas, x, p)
    return _summary(names, start, scales, x[:p], S, sigmas, residual, logs, iterations, status,
                    {"substeps": substeps, "window": window, "motors": motors,
                     "fine_periods": problem.fine})


def information(logs: Log | list[Log], states: np.ndarray | list[np.ndarray],
                params: Params | None = None, estimate: tuple[str, ...] | None = None, *,
                noise: np.ndarray | list[np.ndarray] | None = None, substeps: int = 2,
                window: int = WINDOW, motors: bool = True) -> Information:
    """The Fisher information a log would carry, at known states and parameters.

    The same profiled sensitivity as :func:`fit`'s, evaluated at ``states`` and ``params``
    instead of at a solution: what a fit of such a log would know (experiment design,
    :mod:`omip.studies.design`). Only the logs' inputs, times and which sensors they have
    matter; their measured values do not.

    Parameters
    ----------
    logs : Log or list of Log
        The logs (their inputs and sensors).
    states : numpy.ndarray or list of numpy.ndarray
        Per log, ``(len(STATE), rows)``: the state at every row (:data:`STATE`).
    params : Params, optional
        The robot (default: the paper's); the estimated parameters at its values.
    estimate : tuple of str, optional
        As :func:`fit`.
    noise : numpy.ndarray or list of numpy.ndarray, optional
        Per log, each output's noise (angles, gyro when logged, wheel speeds when logged);
        default: the fit's floors (:func:`noise_floor`).
    substeps, window : int, optional
        As :func:`fit`.
    motors : bool, optional
        As :func:`fit`.

    Returns
    -------
    Information
        The scaled information and its verdict.
    """
    logs = [logs] if isinstance(logs, Log) else list(logs)
    states = [states] if isinstance(states, np.ndarray) else list(states)
    params = params or Params.paper()
    names = tuple(DEFAULT_ESTIMATE if estimate is None else estimate)
    check_estimate(names, all(log.gyro is not None for log in logs))
    if noise is None:
        noise = [noise_floor(log) for log in logs]
    noise = [noise] if isinstance(noise, np.ndarray) else list(noise)
    start, scales = _sizes(params, names)
    for log, x in zip(logs, states, strict=True):
        if x.shape != (len(STATE), log.rows):
            raise IdentifyError(f"states of {log.name}: shape {x.shape}, want "
                                f"{(len(STATE), log.rows)}")
    problem = _problem(logs, params, names, scales, substeps, motors, window)
    w = np.concatenate([start / scales, *(x.ravel(order="F") for x in states)])
    S = _sensitivity(problem, noise, w, len(names))
    return Information.of(S.T @ S)


def _residuals(problem: _Problem, x: np.ndarray) -> list[np.ndarray]:
    """Measured minus fitted, per log."""
    f = ca.Function("identify_outputs", [problem.w], problem.residuals)
    out = f(x)
    out = [out] if isinstance(out, ca.DM) else out
    return [meas - np.asarray(m) for m, meas in zip(out, problem.measured, strict=True)]


def _summary(names: tuple[str, ...], start: np.ndarray, scales: np.ndarray, theta: np.ndarray,
             S: np.ndarray, sigmas: list, residual: list, logs: list[Log], iterations: int,
             status: str, meta: dict) -> Fit:
    info = Information.of(S.T @ S)
    lam, rank, cov_u, var_u, half_u = (info.eigenvalues, info.rank, info.covariance,
                                       info.variance, info.half_width)
    estimate = theta * scales
    cov = cov_u * np.outer(scales, scales)
    finite = np.isfinite(var_u)
    cov[~finite, :] = np.inf
    cov[:, ~finite] = np.inf
    half = half_u * scales
    interval = np.column_stack([estimate - half, estimate + half])
    sd = np.sqrt(np.where(finite, var_u, np.nan))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_u / np.outer(sd, sd)
    identifiable = info.identifiable
    lo = np.array([_bounds(n)[0] for n in names])
    hi = np.array([_bounds(n)[1] for n in names])
    at_bound = tuple(bool(min(e - a, b - e) <= 1e-6 * s)
                     for e, a, b, s in zip(estimate, lo, hi, scales, strict=True))
    return Fit(names, start, estimate, cov, interval, corr, identifiable, at_bound, rank, lam,
               {n: float(c) for n, c in zip(names, info.weakest, strict=True)}, sigmas, residual,
               [log.t[:len(r[0])] for log, r in zip(logs, residual, strict=True)],
               tuple(log.name for log in logs), iterations, status, meta)


def replay_fit(logs: Log | list[Log], params: Params, *, substeps: int = 2,
               window: int = WINDOW, motors: bool = True,
               biases: dict[str, float] | None = None) -> float:
    """How well a robot's parameters explain its logs: the angles' RMS residual [rad].

    The parameters are held at ``params`` (the sensors' biases at zero) and only the states
    are fitted: the model's best replay of the logged inputs, window by window (an open-loop
    replay of a balancing robot diverges within a second whatever its parameters).

    Parameters
    ----------
    logs : Log or list of Log
        The logs.
    params : Params
        The robot.
    substeps, window : int, optional
        As :func:`fit`.
    motors : bool, optional
        As :func:`fit`.
    biases : dict, optional
        The sensors' biases and offset (names of :data:`ESTIMABLE`), zero by default.

    Returns
    -------
    float
        The RMS of the angle residuals over every log.
    """
    logs = [logs] if isinstance(logs, Log) else list(logs)
    biases = biases or {}
    names = tuple(biases)
    problem = _problem(logs, params, names, np.ones(len(names)), substeps, motors, window)
    held = np.array([biases[n] for n in names])
    problem.lbw[:len(names)] = problem.ubw[:len(names)] = problem.guess[:len(names)] = held
    sigmas = [noise_floor(log) * 3 for log in logs]
    x, stats = _solve(problem, sigmas, problem.guess, 200)
    if not stats["success"]:
        raise IdentifyError(f"the replay did not converge: IPOPT stopped with "
                            f"{stats['return_status']}")
    r = np.concatenate([res[:2].ravel() for res in _residuals(problem, x)])
    return float(np.sqrt(np.mean(r**2)))


def check_robot_file(path: Path) -> tuple[str, dict]:
    """The robot file's text, checked to be the one the generated tree was made from.

    Parameters
    ----------
    path : Path
        A robot file (TOML, ``docs/robots.rst``).

    Returns
    -------
    text : str
        Its text.
    data : dict
        Its parsed contents.

    Raises
    ------
    IdentifyError
        A file that is missing, not TOML, of another robot, or whose values differ from the
        generated tree's (regenerate the tree from it first).
    """
    try:
        text = path.read_text()
        data = tomllib.loads(text)
    except OSError as exc:
        raise IdentifyError(f"--robot {path}: cannot read it ({exc.strerror or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise IdentifyError(f"--robot {path}: not TOML ({exc})") from None
    robot = artifacts.robot()
    if data.get("name") != robot["name"]:
        raise IdentifyError(f"--robot {path}: robot {data.get('name')!r}, but the generated "
                            f"tree is for {robot['name']!r}; regenerate it from this file "
                            "(python -m derive generate --robot FILE --out DIR) and pass "
                            "--generated DIR")
    for key, entry in robot["values"].items():
        section, name = key.split(".", 1)
        raw = data.get(section, {}).get(name)
        value = raw.get("value") if isinstance(raw, dict) else raw
        if value is not None and not isinstance(value, list) and not math.isclose(
                float(value), entry["value"], rel_tol=1e-12, abs_tol=0.0):
            raise IdentifyError(f"--robot {path}: [{section}] {name} = {value!r}, but the "
                                f"generated tree has {entry['value']!r}; regenerate it from "
                                "this file and pass --generated DIR")
    return text, data


def _note(fit_: Fit, j: int) -> str:
    e = ESTIMABLE[fit_.names[j]]
    lo, hi = fit_.interval95[j]
    return (f"omip identify from {', '.join(fit_.logs)}: 95 % interval [{lo:.4g}, {hi:.4g}] "
            f"{e.unit}".rstrip().replace('"', "'"))


def identified_robot(text: str, fit_: Fit) -> str:
    """The robot file with each identified value replaced, marked ``identified``.

    Only a parameter the verdict calls identifiable and whose estimate is off its range's
    ends is written; the rest keep their values. Where the file's ``[virtual]`` section gives
    the real rod or platform a value of its own (``I``, ``c``, ``k``), that one is replaced
    too: the identified robot is the real one.

    Parameters
    ----------
    text : str
        The robot file's text.
    fit_ : Fit
        The fit.

    Returns
    -------
    str
        The new file's text (the name gets ``-identified``).
    """
    lines = text.splitlines()
    name = re.compile(r'^(\s*name\s*=\s*)"([^"]*)"')
    for i, line in enumerate(lines):
        m = name.match(line)
        if m:
            lines[i] = f'{m.group(1)}"{(m.group(2) + "-identified")[:64]}"'
            break
    for j, nm in enumerate(fit_.names):
        e = ESTIMABLE[nm]
        if e.robot is None or not fit_.identifiable[j] or fit_.at_bound[j]:
            continue
        entry = f'{{ value = {fit_.estimate[j]:.6g}, identified = "{_note(fit_, j)}" }}'
        paths = [e.robot] + ([f"virtual.{e.robot.split('.')[1]}"]
                             if e.robot in ("rod.I", "rod.c", "platform.k") else [])
        for k, path in enumerate(paths):
            section, key = path.split(".")
            lines = _set_key(lines, section, key, entry, add=k == 0)
    return "\n".join(lines) + "\n"


def _set_key(lines: list[str], section: str, key: str, entry: str, *, add: bool) -> list[str]:
    """``key = entry`` in ``[section]``: replaced, else added (when ``add``)."""
    header = re.compile(r"^\s*\[([^\]]+)\]")
    current, start = None, None
    for i, line in enumerate(lines):
        h = header.match(line)
        if h:
            current = h.group(1).strip()
            if current == section:
                start = i
            continue
        if current == section and re.match(rf"^\s*{re.escape(key)}\s*=", line):
            return [*lines[:i], f"{key} = {entry}", *lines[i + 1:]]
    if not add:
        return lines
    if start is None:
        return [*lines, "", f"[{section}]", f"{key} = {entry}"]
    return [*lines[:start + 1], f"{key} = {entry}", *lines[start + 1:]]


def _residual_figure(fit_: Fit, path: Path) -> Path:
    """The angles' residuals over time, each log."""
    fig = Figure(figsize=(8, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    for t, r, name in zip(fit_.t, fit_.residuals, fit_.logs, strict=True):
        for k, axis in enumerate(("alpha", "beta")):
            plot_finite(ax, t, 1e3 * r[k], lw=0.6, label=f"{axis} ({name})")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("measured - fitted [mrad]")
    ax.set_title("Residuals of the fitted angles")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def identify(out: Path, logs: list[Path], robot: Path, *, estimate: tuple[str, ...] | None = None,
             substeps: int = 2, window: int = WINDOW) -> dict:
    """``omip identify``: fit, then write the identified robot file, a report and a figure.

    Writes ``out`` (the robot file), and beside it ``<stem>-report.md``,
    ``<stem>-identify.json`` and ``<stem>-residuals.png``.

    Parameters
    ----------
    out : Path
        The identified robot file to write (``.toml``).
    logs : list of Path
        The logs (:mod:`omip.run.logs`).
    robot : Path
        The robot file the generated tree was made from (the values assumed).
    estimate : tuple of str, optional
        The parameters to estimate (default :data:`DEFAULT_ESTIMATE`).
    substeps, window : int, optional
        As :func:`fit`.

    Returns
    -------
    dict
        The metrics (``-identify.json``).
    """
    if out.suffix != ".toml":
        raise IdentifyError(f"--out {out}: the identified robot file must end in .toml")
    text, _ = check_robot_file(robot)
    read = [read_log(p) for p in logs]
    params = Params.paper()
    fit_ = fit(read, params, estimate, substeps=substeps, window=window)
    identified = params.with_(**{n: v for n, v in fit_.values().items()
                                 if ESTIMABLE[n].entry[0] != "sensor"
                                 and fit_.identifiable[fit_.names.index(n)]})
    biases = {n: v for n, v in fit_.values().items() if ESTIMABLE[n].entry[0] == "sensor"}
    before = replay_fit(read, params, substeps=substeps, window=window)
    after = replay_fit(read, identified, substeps=substeps, window=window, biases=biases)
    out.write_text(identified_robot(text, fit_))
    stem = out.with_suffix("")
    figure = _residual_figure(fit_, Path(f"{stem}-residuals.png"))
    metrics = _metrics(fit_, before, after, out, figure)
    Path(f"{stem}-identify.json").write_text(json.dumps(metrics, indent=2, allow_nan=False))
    Path(f"{stem}-report.md").write_text(_report(metrics))
    return metrics


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _metrics(fit_: Fit, before: float, after: float, out: Path, figure: Path) -> dict:
    params = []
    for j, nm in enumerate(fit_.names):
        e = ESTIMABLE[nm]
        params.append({"name": nm, "meaning": e.meaning, "unit": e.unit,
                       "start": float(fit_.start[j]), "estimate": float(fit_.estimate[j]),
                       "interval95": [_finite_or_none(v) for v in fit_.interval95[j]],
                       "identifiable": fit_.identifiable[j], "at_bound": fit_.at_bound[j]})
    corr = [[_finite_or_none(v) for v in row] for row in fit_.correlation]
    return {"logs": list(fit_.logs), "robot_file": out.name, "residuals_figure": figure.name,
            "parameters": params, "correlation": corr, "rank": fit_.rank,
            "parameters_count": len(fit_.names),
            "weakest_direction": fit_.weakest,
            "noise": [[float(v) for v in n] for n in fit_.noise],
            "angle_rms": {"assumed": before, "identified": after},
            "iterations": fit_.iterations, "status": fit_.status, "options": fit_.meta}


def _report(m: dict) -> str:
    lines = ["# Identification", "",
             f"Logs: {', '.join(m['logs'])}. Identified robot file: `{m['robot_file']}`.", "",
             "| parameter | start | estimate | 95 % interval | verdict |",
             "|---|---|---|---|---|"]
    for p in m["parameters"]:
        lo, hi = p["interval95"]
        span = f"[{lo:.4g}, {hi:.4g}] {p['unit']}" if lo is not None else "unbounded"
        verdict = ("at its bound: no valid interval" if p["at_bound"] else
                   "identifiable" if p["identifiable"] else "not identifiable from these logs")
        lines.append(f"| {p['name']} ({p['meaning']}) | {p['start']:.4g} | "
                     f"{p['estimate']:.4g} | {span} | {verdict} |")
    weak = ", ".join(f"{k} {v:+.2f}" for k, v in m["weakest_direction"].items()
                     if abs(v) >= 0.2)
    rms = m["angle_rms"]
    fisher = (f"Fisher information: rank {m['rank']} of {m['parameters_count']}. The "
              f"direction the data fix least (scaled by each parameter's size): {weak}.")
    replay = ("Replay of the logs (the states fitted, the parameters held; RMS of the angle "
              f"residuals): the assumed robot {1e3 * rms['assumed']:.4g} mrad, the identified "
              f"one (its sensors' biases applied) {1e3 * rms['identified']:.4g} mrad.")
    lines += ["", fisher, "", replay, "",
              "Correlation of the estimates:", "",
              "| | " + " | ".join(p["name"] for p in m["parameters"]) + " |",
              "|---" * (len(m["parameters"]) + 1) + "|"]
    for p, row in zip(m["parameters"], m["correlation"], strict=True):
        cells = " | ".join("-" if v is None else f"{v:+.2f}" for v in row)
        lines.append(f"| {p['name']} | {cells} |")
    lines += ["", f"![residuals]({m['residuals_figure']})", "",
              f"IPOPT: {m['status']} after {m['iterations']} iterations.", ""]
    return "\n".join(lines)
