"""The NMPC compiled: one real-time-iteration sample, and a whole sampled run, in C.

The problem is :class:`omip.model.nmpc.Nmpc`'s (multiple shooting, the wheel-force and angle
bounds, the LQR terminal cost, one SQP step per sample from the shifted guess). The C
(``rti.c`` beside this module) is appended to CasADi's C of the robot's control period
(:func:`omip.run.experiment.sample_function`) and of the heading law, and to the interval's
linearization (:func:`omip.model.nmpc.stage_function`) written by :mod:`omip.run.simd` for
several intervals per instruction. It linearizes every interval and first solves the QP without
its inequalities (one Riccati recursion): when that minimizer meets every bound it is the QP's
solution (:attr:`CompiledNmpc.shortcut`). Otherwise it fills HPIPM's OCP QP stage by stage,
condenses it into stages of :data:`BLOCK` intervals (HPIPM's partial condensing), and solves it
with HPIPM's C interface: the solver CasADi ships and the Python path calls through
``casadi.conic``. No Python runs per sample:

- :class:`CompiledNmpc` is a drop-in for :class:`~omip.model.nmpc.Nmpc` (one call per
  sample), for tests and for callers with their own loop;
- :func:`loop` is :func:`omip.run.sampled.nmpc_loop` as one C call per run (measure, heading
  law, NMPC sample, plant), what :func:`omip.run.sampled.run` and the Monte Carlo use.

Only the ``hpipm`` QP solver is compiled; :func:`available` says whether this machine can
(a C compiler, and CasADi's HPIPM and BLASFEO libraries and headers that nobody but their owner
(you or root) can write). The Python path stays the reference; the tests hold the two to the
same commands within the solver's tolerance.
"""

from __future__ import annotations

import ctypes
import os
import stat
import time
from pathlib import Path

import casadi as ca
import numpy as np

from omip.core import artifacts, jit
from omip.core.artifacts import ArtifactError
from omip.core.jit import step_driver
from omip.core.params import ParameterError
from omip.model.layout import param_layout
from omip.model.nmpc import Nmpc, NmpcStep, stage_function
from omip.run import simd
from omip.run.experiment import EXTERNAL, sample_function

__all__ = ["BLOCK", "ENGINES", "CompiledNmpc", "available", "loop", "padded"]

ENGINES = ("compiled", "python")
"""How the NMPC runs: ``compiled`` (this module; HPIPM only) or ``python``
(:class:`omip.model.nmpc.Nmpc`, the reference, every QP solver)."""

_STATUS = {1: "the QP was not solved", 2: "the state is not 8 finite numbers",
           3: "a CasADi function failed", 4: "out of memory"}
_HPIPM = {0: "solved", 1: "maximum iterations", 2: "minimum step length",
          3: "NaN in the solution", 4: "inconsistent equality constraints",
          -1: "the state is not 8 finite numbers"}
_SOURCE = Path(__file__).with_name("rti.c")
BLOCK = 4
"""Shooting intervals per stage of the QP HPIPM solves: it condenses the horizon's QP into
stages of about this many intervals (HPIPM's partial condensing), then solves that one and
expands the solution. Here 3 to 5 intervals per stage took about 20 % less time per QP than
none at horizons 20 to 50 (``bench/bench_nmpc.py`` prints the sample times)."""
_NX, _NU = 8, 2
_MEASURED = ("alpha", "beta", "alphadot", "betadot")  # the loop's measurements, in order


def _solver_problem() -> str:
    """Why CasADi's HPIPM cannot be linked here ('' when it can): missing or writable files."""
    root = Path(ca.__file__).parent
    for path in (root / "libhpipm.so", root / "libblasfeo.so", root / "include",
                 root / "include" / "hpipm_d_ocp_qp_ipm.h"):
        try:
            st = path.stat()
        except OSError:
            return f"{path} is missing"
        if st.st_uid not in (0, os.getuid()):
            return f"{path} is owned by uid {st.st_uid}, neither you nor root"
        if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
            return f"{path} is writable by group or others"
    return ""


def _link() -> tuple[tuple[str, ...], tuple[str, ...]]:
    root = str(Path(ca.__file__).parent)
    return (f"-I{root}/include",), (f"-L{root}", f"-Wl,-rpath,{root}", "-lhpipm", "-lblasfeo")


@artifacts.cached
def _library(key: tuple, plant: str) -> ctypes.CDLL | None:
    """The C of :func:`loop` for a loop ``key = (sample_time, substeps)`` and ``plant``.

    The intervals' linearization is :func:`omip.model.nmpc.stage_function`'s instructions for
    the widest lanes this CPU runs (:mod:`omip.run.simd`: several intervals per instruction,
    its own sine within a few ulp of libm's).
    """
    if _solver_problem():
        return None
    stage = stage_function().expand()
    step = sample_function(EXTERNAL, key, plant)
    if step.size1_out(2) != len(_MEASURED):
        raise ArtifactError(f"the loop measures {step.size1_out(2)} values; the compiled NMPC "
                            f"reads {len(_MEASURED)} ({', '.join(_MEASURED)})")
    lanes = simd.best_lanes()
    driver = (simd.preamble(lanes) + simd.function_source(stage, "omip_stage_lanes")
              + _SOURCE.read_text())
    include, libraries = _link()
    lib = step_driver(step, "_rti", driver, {"YAW": artifacts.function("yaw_control")},
                      link=((*include, *simd.flags(lanes)), libraries), NX=_NX, NU=_NU,
                      NG=artifacts.wheel_count(), NP=stage.size1_in(1), NW=step.size1_in(0),
                      NY=step.size1_out(1), NM=step.size1_out(2))
    if lib is None:
        return None
    ptr, iptr = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
    dbl, i32, i64 = ctypes.c_double, ctypes.c_int, ctypes.c_longlong
    lib.omip_rti_new.restype = ctypes.c_void_p
    lib.omip_rti_new.argtypes = [i32, dbl, ptr, dbl, dbl, dbl, ptr, ptr, ptr, i32, i32, i32, i32,
                                 i32]
    lib.omip_rti_free.argtypes = [ctypes.c_void_p]
    lib.omip_rti_reset.argtypes = [ctypes.c_void_p]
    lib.omip_rti_guess.argtypes = [ctypes.c_void_p, ptr]
    lib.omip_rti_qp_status.argtypes = [ctypes.c_void_p]
    lib.omip_rti_stats.argtypes = [ctypes.c_void_p, ptr]
    lib.omip_rti_set_shortcut.argtypes = [ctypes.c_void_p, i32]
    lib.omip_rti_sample.argtypes = [ctypes.c_void_p, ptr, dbl, dbl, ptr, ptr]
    lib.omip_rti_loop.argtypes = [ctypes.c_void_p, i64, ptr, ptr, ptr, ptr, ptr, i64, ptr, dbl,
                                  i32, i32, ptr, dbl, iptr, iptr, i32, i32, ptr, ptr, ptr, ptr,
                                  ctypes.POINTER(ctypes.c_longlong)]
    return lib


def available() -> str:
    """Why the compiled NMPC cannot run here, or ``""`` when it can.

    Checked without building anything: a build that then fails is an error of
    :class:`CompiledNmpc`.

    Returns
    -------
    str
        The reason (``OMIP_NO_JIT``, no C compiler, CasADi's HPIPM missing or not
        trustworthy); empty when :class:`CompiledNmpc` and :func:`loop` can be built.
    """
    if os.environ.get("OMIP_NO_JIT"):
        return "OMIP_NO_JIT is set"
    if not jit.compiler():
        return f"no C compiler ({os.environ.get('CC', 'gcc')}) on the PATH"
    return _solver_problem()


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


class CompiledNmpc:
    """:class:`~omip.model.nmpc.Nmpc` in C: the same samples, the same answers.

    Parameters
    ----------
    mpc : Nmpc
        The controller to compile (its model, period and options; ``qp_solver`` must be
        ``"hpipm"``).
    key : tuple, optional
        The loop ``(sample_time, substeps)`` its library also holds (:func:`loop`).
    plant : str, optional
        The loop's plant.

    Raises
    ------
    omip.core.params.ParameterError
        For another QP solver.
    RuntimeError
        When :func:`available` gives a reason.
    """

    def __init__(self, mpc: Nmpc, key: tuple | None = None, plant: str = "paper") -> None:
        if mpc.options.qp_solver != "hpipm":
            raise ParameterError(f"qp_solver = {mpc.options.qp_solver!r}: the compiled NMPC "
                                 "solves with hpipm only (the Python path has every solver)")
        problem = available()
        if problem:
            raise RuntimeError(f"the compiled NMPC is not available: {problem}")
        self.mpc = mpc
        self.loop_key = (key or (mpc.ts, 1), plant)
        self._lib = _library(*self.loop_key)
        if self._lib is None:
            raise RuntimeError("the compiled NMPC could not be built")
        q, r, P = (np.ascontiguousarray(a, float) for a in mpc.weights)
        order = artifacts.state_order("omip")
        self._p = np.ascontiguousarray(mpc._p, float)
        handle = self._lib.omip_rti_new(
            mpc.horizon, mpc.ts, _ptr(self._p), float(mpc.params.L),
            float(mpc.params.force_max), mpc.options.angle_bound, _ptr(q), _ptr(r),
            _ptr(np.asfortranarray(P)), mpc.options.warm_up, 200, order.index("alpha"),
            order.index("beta"), -(-mpc.horizon // BLOCK))
        if not handle:
            raise MemoryError("the compiled NMPC's context could not be allocated")
        self._ctx = ctypes.c_void_p(handle)
        self._shortcut = True
        self._size = (_NX + _NU) * mpc.horizon + _NX

    def __del__(self) -> None:
        lib, ctx = getattr(self, "_lib", None), getattr(self, "_ctx", None)
        if lib is not None and ctx is not None:
            lib.omip_rti_free(ctx)
            self._ctx = None

    @property
    def horizon(self) -> int:
        """The shooting intervals."""
        return self.mpc.horizon

    def reset(self) -> None:
        """Forget the warm start (the next call starts from rest)."""
        self._lib.omip_rti_reset(self._ctx)

    def guess(self) -> np.ndarray | None:
        """The current guess ``(s_0, u_0, ..., s_N)``; None before the first sample.

        Returns
        -------
        numpy.ndarray or None
            The guess.
        """
        out = np.empty(self._size)
        return out if self._lib.omip_rti_guess(self._ctx, _ptr(out)) else None

    def stats(self) -> dict:
        """The last sample's QP: how it was solved and its time linearizing and solving.

        Returns
        -------
        dict
            ``qp_iterations`` (HPIPM's, of its last SQP step; 0 when the unconstrained
            minimizer answered), ``linearize`` and ``qp`` [s], and ``unconstrained`` (True
            when the last QP's answer was its unconstrained minimizer, see
            :attr:`shortcut`).
        """
        out = np.empty(4)
        self._lib.omip_rti_stats(self._ctx, _ptr(out))
        return {"qp_iterations": int(out[0]), "linearize": float(out[1]), "qp": float(out[2]),
                "unconstrained": bool(out[3])}

    @property
    def shortcut(self) -> bool:
        """Whether each QP first tries its unconstrained minimizer (default True).

        The QP is convex (positive definite input weights), so the minimizer of its cost under
        the dynamics alone, one Riccati recursion, is unique; when it also meets every wheel
        row and angle box it is the whole QP's solution (the KKT conditions hold with zero
        multipliers), and HPIPM is not called. When it breaks any bound, HPIPM solves the QP.
        False: HPIPM solves every QP (the reference the tests hold the shortcut to).
        """
        return self._shortcut

    @shortcut.setter
    def shortcut(self, on: bool) -> None:
        self._shortcut = bool(on)
        self._lib.omip_rti_set_shortcut(self._ctx, int(self._shortcut))

    def __call__(self, state: np.ndarray, psi: float = 0.0, nz: float = 0.0, t: float = 0.0,
                 reference=None) -> NmpcStep:
        """One sample, as :meth:`omip.model.nmpc.Nmpc.__call__`.

        Parameters
        ----------
        state : numpy.ndarray
            The model's state now, ``state_order('omip')``.
        psi : float, optional
            The heading [rad].
        nz : float, optional
            The heading law's yaw moment [N m], held over the horizon.
        t : float, optional
            The time now [s].
        reference : callable, optional
            ``reference(times) -> (states, forces)``; None: upright at rest at the origin.

        Returns
        -------
        NmpcStep
            The force, whether the QP was solved, its status and the time taken.
        """
        start = time.perf_counter()
        state = np.ascontiguousarray(np.asarray(state, float).ravel())
        if state.size != _NX:
            return NmpcStep(np.zeros(_NU), False, "the state is not 8 finite numbers",
                            time.perf_counter() - start)
        ref = np.ascontiguousarray(self.mpc._reference(t, reference))
        force = np.zeros(_NU)
        code = self._lib.omip_rti_sample(self._ctx, _ptr(state), float(psi), float(nz),
                                         _ptr(ref), _ptr(force))
        if code == 0:
            status = "solved"
        elif code == 1:
            status = _HPIPM.get(self._lib.omip_rti_qp_status(self._ctx), "unknown")
        else:
            status = _STATUS.get(code, f"status {code}")
        return NmpcStep(force, code == 0, status, time.perf_counter() - start)


def loop(mpc: Nmpc, key: tuple, plant: str, w0: np.ndarray, P: np.ndarray, H: np.ndarray,
         noise: np.ndarray, t: np.ndarray, path=None, *, true_state: bool = False,
         off_path: float | None = None, compiled_mpc: CompiledNmpc | None = None) -> tuple:
    """:func:`omip.run.sampled.nmpc_loop` as one compiled call: the same inputs and outputs.

    Parameters
    ----------
    mpc : Nmpc
        The controller (``qp_solver`` ``"hpipm"``).
    key : tuple
        ``(sample_time, substeps)`` of the loop.
    plant : str
        The loop's plant.
    w0 : numpy.ndarray
        The loop's state at ``t[0]``.
    P, H : numpy.ndarray
        The parameter and hardware vectors.
    noise : numpy.ndarray
        ``(2, len(t))`` sensor noise [V].
    t : numpy.ndarray
        The sample times [s], ``t[k] = k * sample_time``.
    path : ReferencePath, optional
        The path to follow.
    true_state : bool, optional
        The NMPC sees the plant's state (else the measurements).
    off_path : float, optional
        End the run this far from the path [m].
    compiled_mpc : CompiledNmpc, optional
        A compiled controller of ``mpc`` to reuse (its warm start is reset); else one is made.

    Returns
    -------
    tuple
        ``(states, signals, last, code, detail, solve_times, final)`` as ``nmpc_loop``'s.
    """
    c = compiled_mpc or CompiledNmpc(mpc, key, plant)
    if c.loop_key != (tuple(key), plant):  # its context is sized for its own library
        raise ValueError(f"compiled_mpc holds the loop {c.loop_key}, not {(tuple(key), plant)}")
    c.reset()
    lib = c._lib
    samples, n, ts = len(t), mpc.horizon, mpc.ts
    i = {name: k for k, name in enumerate(artifacts.state_order("closed_loop"))}
    layout = param_layout()
    omip = artifacts.state_order("omip")
    sel = (ctypes.c_int * _NX)(*(i[name] for name in omip))
    meas = (ctypes.c_int * len(_MEASURED))(*(omip.index(m) for m in _MEASURED))
    yaw_p = np.array([P[layout[name]] for name in ("I_z", "yaw_wn", "yaw_zeta")], float)
    hold = int(P[layout["yaw_hold"]] > 0)
    width = _NX + _NU
    if path is None:
        ref, stride = np.zeros(width * n + _NX), 0
        p_ref = None
    else:  # rows (s_j, u_j) at j = 0 .. samples - 1 + N: sample k's window starts at row k
        s_ref, u_ref = path.reference(ts * np.arange(samples + n), mpc.params)
        ref, stride = np.ascontiguousarray(np.hstack([s_ref, u_ref]), float).ravel(), width
        p_ref = np.ascontiguousarray(path.motion(t)[0][:, :2], float).ravel()
    nw = w0.size
    states = np.empty((samples, nw))
    rows = np.empty((samples, _rows(key, plant)))
    times, final = np.empty(samples), np.empty(nw)
    out = (ctypes.c_longlong * 4)()
    w0c, Pc, Hc = (np.ascontiguousarray(a, float) for a in (w0, P, H))
    noisec = np.ascontiguousarray(np.asarray(noise, float).T)
    code = lib.omip_rti_loop(c._ctx, samples, _ptr(w0c), _ptr(Pc), _ptr(Hc), _ptr(noisec),
                             _ptr(ref), stride, None if p_ref is None else _ptr(p_ref),
                             float(off_path if off_path is not None else np.inf),
                             int(true_state), hold, _ptr(yaw_p), float(P[layout["psi_ref"]]),
                             sel, meas, i["psi"],
                             i["psidot"], _ptr(states), _ptr(rows), _ptr(times), _ptr(final),
                             out)
    if code:
        raise RuntimeError(f"the compiled NMPC loop failed: {_STATUS.get(code, code)}")
    last, status, qp, stored = (int(v) for v in out)
    detail = ""
    if status == 6:
        detail = f"the QP solver (hpipm) returned {_HPIPM.get(qp, str(qp))!r}"
    elif status == 7:
        k = last
        err = float(np.hypot(states[k, i["x"]] - p_ref[2 * k],
                             states[k, i["y"]] - p_ref[2 * k + 1]))
        detail = f"{err:.4g} m from the reference, more than off_path = {off_path:g} m"
    S, Y = padded(list(states[:stored]), list(rows[:stored]), samples)
    return S, Y, last, status, detail, list(times[:stored]), final


def padded(states: list, rows: list, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A run's states and signal rows as arrays of ``n`` samples, the last repeated past an event.

    Parameters
    ----------
    states, rows : list of numpy.ndarray
        The loop's states and signal rows, one per sample run.
    n : int
        The samples the run would have had.

    Returns
    -------
    tuple of numpy.ndarray
        ``(states, rows)``, one column per sample (``assemble`` cuts at the event).

    Raises
    ------
    ValueError
        For more than ``n`` states or rows.
    """
    S, Y = np.array(states).T, np.array(rows).T
    if max(S.shape[1], Y.shape[1]) > n:  # a loop that ran past its grid: a bug, not a run
        raise ValueError(f"{S.shape[1]} states and {Y.shape[1]} rows for a run of {n} samples")
    if S.shape[1] < n:
        S = np.hstack([S, np.repeat(S[:, -1:], n - S.shape[1], axis=1)])
    if Y.shape[1] < n:
        Y = np.hstack([Y, np.repeat(Y[:, -1:], n - Y.shape[1], axis=1)])
    return S, Y


@artifacts.cached
def _rows(key: tuple, plant: str) -> int:
    return sample_function(EXTERNAL, key, plant).size1_out(1)
