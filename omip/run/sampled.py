"""Sampled-data runs of every controller, the NMPC included, with or without a path.

The loop is :func:`omip.run.experiment.sample_function`'s: measure, control, hold the wheel
forces over the period, integrate the plant by RK4 substeps. The continuous-law controllers
run as one CasADi ``mapaccum`` over the samples (a path enters as a per-sample reference,
:func:`omip.run.experiment.reference_names`). The NMPC runs the loop with the command as an
input: compiled, the whole run in one C call (:mod:`omip.run.rti`), or, its reference
(:func:`nmpc_loop`), deciding each sample's command in Python (:mod:`omip.model.nmpc`) between
two calls of the compiled loop. The heading law holds ``psi_ref``.

What the NMPC sees: with ``sensing="measured"`` the platform's position and velocity
(assumed exact, from the wheel encoders), the measured angles and the filtered rates, as
every other controller; with ``sensing="true"`` the plant's state itself (the NMPC on its
own model).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import asdict

import numpy as np

from omip.core import artifacts
from omip.core.jit import compiled
from omip.core.params import Initial, ParameterError, Params, check_named, check_range
from omip.model.controllers import ALL_CONTROLLERS, NMPC
from omip.model.designs import gains_for
from omip.model.layout import param_layout, param_vector, signals
from omip.model.nmpc import Nmpc, NmpcOptions
from omip.model.paths import ReferencePath
from omip.run import rti
from omip.run.experiment import EXTERNAL, TRACKING, Hardware, sample_function, sample_state
from omip.run.simulation import Simulation, assemble

__all__ = ["SENSING", "engine", "nmpc_loop", "nmpc_summary", "run"]

SENSING = ("measured", "true")
"""What the NMPC sees (module docstring)."""


@artifacts.cached
def _loop(controller: str, hw_key: tuple, plant: str, reference: bool):
    return sample_function(controller, hw_key, plant, reference=reference)


@artifacts.cached
def _mapped(controller: str, hw_key: tuple, plant: str, reference: bool, samples: int):
    return _loop(controller, hw_key, plant, reference).mapaccum("omip_sampled", samples)


SEGMENT = 2000
"""Samples per evaluation of the compiled loop: a long run goes segment by segment (the same
numbers as in one go), so its progress shows."""


def _segments(controller: str, key: tuple, plant: str, reference: bool, args: list,
              samples: int, progress: Callable[[float], None] | None
              ) -> tuple[np.ndarray, np.ndarray]:
    """The mapped loop over ``samples``, :data:`SEGMENT` at a time, the state carried on."""
    w, fixed, noise = args[0], args[1:3], args[3]
    ref = args[4] if reference else None
    parts_w, parts_y = [], []
    for a in range(0, samples, SEGMENT):
        b = min(a + SEGMENT, samples)
        inputs = [w, *fixed, noise[:, a:b], *([] if ref is None else [ref[:, a:b]])]
        W, Y = (np.asarray(v) for v in _mapped(controller, key, plant, reference, b - a)(*inputs))
        parts_w.append(W)
        parts_y.append(Y)
        w = W[:, -1]
        if progress is not None:
            progress(b / samples)
    return np.hstack(parts_w), np.hstack(parts_y)


@artifacts.cached
def _external(hw_key: tuple, plant: str):
    return compiled(sample_function(EXTERNAL, hw_key, plant))


def _index() -> dict[str, int]:
    return {n: i for i, n in enumerate(artifacts.state_order("closed_loop"))}


def run(controller: str, params: Params | None = None, initial: Initial | None = None, *,
        hardware: Hardware | None = None, controller_params: Params | None = None,
        duration: float = 20.0, plant: str = "coupled", path: ReferencePath | None = None,
        sensing: str = "measured", nmpc: NmpcOptions | None = None,
        off_path: float | None = None, saturate: bool = True,
        progress: Callable[[float], None] | None = None,
        nmpc_engine: str | None = None, psi_ref: float = 0.0) -> Simulation:
    """One sampled-data run.

    Parameters
    ----------
    controller : str
        One of :data:`ALL_CONTROLLERS` (with a path: ``backstepping-outer``, ``lqr`` or
        ``nmpc``).
    params : Params, optional
        The plant, as it is (default Table 1; :meth:`Hardware.plant` is not applied here).
    initial : Initial, optional
        The initial state (default Table 2).
    hardware : Hardware, optional
        Sensors, sample rate, delay, motors and the wheels' saturation (default
        :class:`omip.run.experiment.Hardware`; its frictions are the plant's business).
    controller_params : Params, optional
        The controller's model (default: the plant's); its ``force_max`` is the hardware's.
    duration : float, optional
        Simulated time [s].
    plant : str, optional
        ``"coupled"`` or ``"decoupled"``.
    path : ReferencePath, optional
        A reference path to follow; None: balance at the origin.
    sensing : str, optional
        One of :data:`SENSING`; ``"true"`` only for the NMPC.
    nmpc : NmpcOptions, optional
        The NMPC's options.
    off_path : float, optional
        With a path: end the run (event ``"off the path"``) when the platform is farther
        than this from the reference [m].
    saturate : bool, optional
        Clip the wheel forces at ``force_max`` (False: the wheel-force signals are what the
        controller commanded, so a bound it breaks shows).
    progress : callable, optional
        Called with the fraction of the samples done, after every :data:`SEGMENT` samples
        (the continuous laws; the NMPC reports nothing).
    nmpc_engine : str, optional
        How the NMPC runs, one of :data:`omip.run.rti.ENGINES`; None: compiled where it can
        be (:func:`engine`).
    psi_ref : float, optional
        The heading the heading law holds [rad].

    Returns
    -------
    Simulation
        The run on the control samples; ``s`` holds the measured angles ``alpha_m``,
        ``beta_m`` and, with a path, the reference ``x_ref``, ``y_ref``; ``meta`` the
        hardware, and for the NMPC its options and per-sample solve times.
    """
    params = params or Params.paper()
    initial = initial or Initial.paper()
    hw = (hardware or Hardware()).resolved(params)
    _check(controller, path, sensing, plant, duration, hw, off_path)
    model = (controller_params or params).with_(force_max=hw.force_max)
    samples = round(duration / hw.sample_time)
    t = hw.sample_time * np.arange(samples + 1)
    P = np.asarray(param_vector(params.with_(force_max=hw.force_max), saturate=saturate,
                                controller_params=model, controller=controller,
                                lqr=gains_for(controller, model), motors=hw.motors,
                                psi_ref=psi_ref), float)
    H = np.asarray(hw.vector(), float)
    noise = hw.noise_v * np.random.default_rng(hw.seed).standard_normal((2, samples + 1))
    w0 = sample_state(initial)
    meta = {"hardware": asdict(hw), "duration": duration, "sensing": sensing,
            "path": asdict(path) if path else None, "P": [float(v) for v in P]}
    key = (hw.sample_time, hw.substeps)
    if controller == NMPC:
        options = nmpc or NmpcOptions()
        if path is not None:
            path.check(model, duration, options.angle_bound)
        how = engine(options, nmpc_engine)
        states, Y, last, code, detail, times, _ = (rti.loop if how == "compiled" else nmpc_loop)(
            Nmpc(model, hw.sample_time, options), key, plant, w0, P, H, noise, t, path,
            true_state=sensing == "true", off_path=off_path)
        meta["nmpc"] = {"options": asdict(options), "solve_times": times, "engine": how}
    else:
        if path is not None:
            path.check(model, duration, model.angle_limit)
        args = [w0, P, H, noise]
        if path is not None:
            s_ref, f_ref = path.reference(t, model)
            args.append(np.hstack([s_ref, f_ref]).T)
        W, Y = _segments(controller, key, plant, path is not None, args, samples + 1,
                         progress)
        states = np.hstack([w0[:, None], W[:, :samples]])
        stop = np.flatnonzero(Y[-1] != 0)
        last = int(stop[0]) if stop.size else samples
        code, detail = int(Y[-1, last]), ""
        if path is not None and off_path is not None:
            last, code, detail = _off_path(states, t, path, off_path, last, code)
    names = (*signals(), "alpha_m", "beta_m")
    sig = Y[:-1]
    if path is not None:
        p, _, _ = path.motion(t)
        sig = np.vstack([sig, p.T])
        names = (*names, "x_ref", "y_ref")
    n = states.shape[0] - 6
    return assemble(t, states[:n], sig, names, last, code, detail, params=params,
                    initial=initial, plant=plant, controller=controller, meta=meta)


def engine(options: NmpcOptions, wanted: str | None = None) -> str:
    """How the NMPC will run: ``wanted``, or compiled where it can be.

    Parameters
    ----------
    options : NmpcOptions
        The NMPC's options (the compiled path solves with ``hpipm`` only).
    wanted : str, optional
        One of :data:`omip.run.rti.ENGINES`; None: ``compiled`` for ``hpipm`` when
        :func:`omip.run.rti.available`, else ``python`` (with a warning when only the machine
        is missing something).

    Returns
    -------
    str
        ``"compiled"`` or ``"python"``.

    Raises
    ------
    ParameterError
        For an engine not in :data:`omip.run.rti.ENGINES`, or ``compiled`` where it cannot run.
    """
    if wanted is not None and wanted not in rti.ENGINES:
        raise ParameterError(f"nmpc_engine = {wanted!r} is not one of {', '.join(rti.ENGINES)}")
    if wanted == "python" or (wanted is None and options.qp_solver != "hpipm"):
        return "python"
    problem = rti.available() if options.qp_solver == "hpipm" else (
        f"qp_solver = {options.qp_solver!r}: the compiled NMPC solves with hpipm only")
    if not problem:
        return "compiled"
    if wanted == "compiled":
        raise ParameterError(f"nmpc_engine = 'compiled' cannot run here: {problem}")
    warnings.warn(f"the NMPC runs in Python: {problem}", RuntimeWarning, stacklevel=3)
    return "python"


def _check(controller: str, path: ReferencePath | None, sensing: str, plant: str, duration: float,
           hw: Hardware, off_path: float | None) -> None:
    """:func:`run`'s inputs, each against its allowed values (one line on failure)."""
    if controller not in ALL_CONTROLLERS:
        raise ParameterError(f"controller = {controller!r} is not one of "
                             + ", ".join(ALL_CONTROLLERS))
    if path is not None and controller not in (*TRACKING, NMPC):
        raise ParameterError(f"controller {controller!r} cannot follow a path; those that can: "
                             + ", ".join((*TRACKING, NMPC)))
    if sensing not in SENSING:
        raise ParameterError(f"sensing = {sensing!r} is not one of {', '.join(SENSING)}")
    if sensing == "true" and controller != NMPC:
        raise ParameterError("sensing = 'true' is for the NMPC only")
    if plant not in ("coupled", "decoupled"):
        raise ParameterError(f"plant = {plant!r} is not one of coupled, decoupled")
    check_named("duration", duration)
    if duration < hw.sample_time:
        raise ParameterError(f"duration = {duration!r} is shorter than one control period "
                             f"(sample_time = {hw.sample_time:g} s)")
    if off_path is not None:
        check_range("off_path", off_path, 0.0)


def _off_path(states: np.ndarray, t: np.ndarray, path: ReferencePath, limit: float, last: int,
              code: int) -> tuple[int, int, str]:
    """The first sample farther than ``limit`` from the path, if before ``last``."""
    i = _index()
    p, _, _ = path.motion(t)
    err = np.hypot(states[i["x"]] - p[:, 0], states[i["y"]] - p[:, 1])
    over = np.flatnonzero(err[:last + 1] > limit)
    if over.size:
        k = int(over[0])
        return k, 7, f"{err[k]:.4g} m from the reference, more than off_path = {limit:g} m"
    return last, code, ""


def nmpc_loop(mpc: Nmpc, key: tuple, plant: str, w0: np.ndarray, P: np.ndarray,
              H: np.ndarray, noise: np.ndarray, t: np.ndarray, path: ReferencePath | None = None, *,
              true_state: bool = False, off_path: float | None = None) -> tuple:
    """The NMPC's samples: measure, solve, apply; stop at the first event.

    Parameters
    ----------
    mpc : Nmpc
        The controller (its model gives the path's lean and feed-forward).
    key : tuple
        ``(sample_time, substeps)`` of the loop.
    plant : str
        The loop's plant (``"coupled"``, ``"decoupled"`` or ``"paper"``).
    w0 : numpy.ndarray
        The loop's state at ``t[0]`` (:func:`omip.run.experiment.sample_state`).
    P, H : numpy.ndarray
        The parameter and hardware vectors.
    noise : numpy.ndarray
        ``(2, len(t))`` sensor noise [V].
    t : numpy.ndarray
        The sample times [s].
    path : ReferencePath, optional
        The path to follow.
    true_state : bool, optional
        The NMPC sees the plant's state (else the measurements).
    off_path : float, optional
        End the run this far from the path [m].

    Returns
    -------
    tuple
        ``(states, signals, last, code, detail, solve_times, final)``: the loop's states and
        signal rows per sample (padded past an event), the last valid index, its status code
        and detail, each sample's solve time, and the loop's state after the last sample.
    """
    fun = _external(key, plant)
    model = mpc.params
    i, layout = _index(), param_layout()
    yaw = artifacts.function("yaw_control")
    yaw_p = [P[layout[n]] for n in ("I_z", "yaw_wn", "yaw_zeta")]
    hold, psi_ref = P[layout["yaw_hold"]] > 0, float(P[layout["psi_ref"]])
    omip = artifacts.state_order("omip")
    measured = [omip.index(n) for n in ("alpha", "beta", "alphadot", "betadot")]
    reference = (None if path is None else (lambda times: path.reference(times, model)))
    p_ref = None if path is None else path.motion(t)[0]
    w, zero = w0.copy(), np.zeros(2)
    states, rows, times = [w0], [], []
    last, code, detail = len(t) - 1, 0, ""
    for k in range(len(t)):
        z = w[:len(i)]
        seen = z[[i[n] for n in omip]].copy()
        if not true_state:  # the measured angles and filtered rates, in their order
            meas = np.asarray(fun(w, P, H, noise[:, k], zero)[2]).ravel()
            seen[measured] = meas
        psi, psidot = z[i["psi"]], z[i["psidot"]]
        nz = float(yaw([psi, psidot], psi_ref, yaw_p)) if hold else 0.0
        step = mpc(seen, psi, nz, t[k], reference)
        times.append(step.solve_time)
        nxt, y = (np.asarray(a).ravel() for a in fun(w, P, H, noise[:, k], step.force)[:2])
        rows.append(y)
        if not step.ok:
            last, code = k, 6
            detail = f"the QP solver ({mpc.options.qp_solver}) returned {step.status!r}"
            break
        if y[-1] != 0:
            last, code = k, int(y[-1])
            break
        if p_ref is not None and off_path is not None:
            err = float(np.hypot(z[i["x"]] - p_ref[k, 0], z[i["y"]] - p_ref[k, 1]))
            if err > off_path:
                last, code = k, 7
                detail = f"{err:.4g} m from the reference, more than off_path = {off_path:g} m"
                break
        if k < len(t) - 1:
            states.append(nxt)
        w = nxt
    return (*rti.padded(states, rows, len(t)), last, code, detail, times, w)


def nmpc_summary(sim: Simulation) -> dict:
    """The NMPC's solve times against the control period and its bounds as run.

    Parameters
    ----------
    sim : Simulation
        A run of the NMPC (:func:`run`).

    Returns
    -------
    dict
        ``period`` [s]; the solve time's ``median``, ``max`` (after the first sample) and
        ``first`` (the warm-up's SQP iterations) [s] and the samples over the period; the
        peak wheel force and angle beside their bounds, and the samples past each; the QP
        solver, the horizon and the ``engine`` (compiled or Python).
    """
    info = sim.meta["nmpc"]
    times = np.asarray(info["solve_times"], float)
    period = sim.meta["hardware"]["sample_time"]
    later = times[1:] if times.size > 1 else times
    bound_f = sim.meta["hardware"]["force_max"]
    bound_a = info["options"]["angle_bound"]
    wheels = np.abs(np.vstack([sim.s[n] for n in sim.wheels]))
    angles = np.abs(np.vstack([sim.x["alpha"], sim.x["beta"]]))
    return {"period": period, "solve_time_median": float(np.median(later)),
            "solve_time_max": float(later.max()), "solve_time_first": float(times[0]),
            "samples_over_period": int(np.sum(later > period)), "samples": int(times.size),
            "peak_wheel_force": float(wheels.max()), "force_bound": bound_f,
            "wheel_force_violations": int(np.sum(wheels.max(axis=0) > bound_f * (1 + 1e-9))),
            "peak_angle": float(angles.max()), "angle_bound": bound_a,
            "angle_violations": int(np.sum(angles.max(axis=0) > bound_a)),
            "qp_solver": info["options"]["qp_solver"], "horizon": info["options"]["horizon"],
            "engine": info.get("engine", "python")}
