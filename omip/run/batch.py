"""Batches of sampled-robot runs for the Monte Carlo: a compiled step and a C loop around it.

One control period of :func:`omip.run.experiment.sample_function` is generated as C by CasADi;
:data:`DRIVER` (below) is appended to it: a plain loop over runs and samples that keeps the
state in place and records only what the statistics need, the final state and, per run,
``(status, time alive, peak |wheel force|)``. A run ends at its first event (a sample whose
status is not 0: a fall, a guard trip, a state that is not finite), as the NMPC's loop ends:
its status is that sample's (0 for a run that lasted), its time alive the samples before it,
its peak force the peak up to and including it, its final state the one it was frozen at.
Compared with CasADi's own ``mapaccum``/``map`` of the same step, which materializes every
intermediate state, this runs the same arithmetic at about a third of the cost per sample.
The library is called through ``ctypes``, which releases the GIL, so batches run in threads
on every core.

Without a C compiler (or with ``OMIP_NO_JIT``) :func:`runner` returns the equivalent
CasADi-graph evaluation (slow, same results).
"""

from __future__ import annotations

import ctypes
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from itertools import pairwise

import casadi as ca
import numpy as np

from omip.core import artifacts
from omip.core.jit import step_driver
from omip.run import simd
from omip.run.experiment import sample_function

__all__ = ["KERNELS", "Runner", "fastest_kernel", "kernel_or_fastest", "reference", "runner"]

Runner = Callable[..., tuple[np.ndarray, np.ndarray]]
"""``(w0, P, H, noise, chunk_size=250, done=None) -> (finals, info)``. Runs are columns.
``noise`` is the sensor noise [V], 2 x runs*samples, run-major, or a function ``noise(a, b)``
giving that block for runs ``a..b-1`` (called in the worker threads, so that drawing it
overlaps the simulation). ``info`` rows are (status, time alive [s], peak |F_i| [N]), each
run's up to its first event (module docstring);
``done(k)`` is called as the first ``k`` runs complete (for a progress bar)."""

DRIVER = r"""
/* omip batch driver (omip/run/batch.py): runs x samples of the step above, state kept in place */
#include <string.h>
CASADI_SYMBOL_EXPORT int omip_batch(long long n_runs, long long samples, double ts,
                                    const double* w0, const double* P, const double* H,
                                    const double* noise, double* final, double* info)
{
    casadi_real w[OMIP_NW], wn[OMIP_NW], y[OMIP_NY], work[OMIP_SZ_W + 1];
    casadi_int iw[OMIP_SZ_IW + 1];
    const casadi_real* arg[OMIP_SZ_ARG];
    casadi_real* res[OMIP_SZ_RES];
    long long k, s;
    int j;
    for (k = 0; k < n_runs; ++k) {
        double status = 0.0, peak = 0.0;
        long long alive = 0;
        memcpy(w, w0 + k * OMIP_NW, sizeof w);
        for (s = 0; s < samples; ++s) {
            arg[0] = w;
            arg[1] = P + k * OMIP_NP;
            arg[2] = H + k * OMIP_NH;
            arg[3] = noise + 2 * (k * samples + s);
            res[0] = wn;
            res[1] = y;
            if (OMIP_STEP(arg, res, iw, work, 0)) return 1;
            memcpy(w, wn, sizeof w);
            status = y[OMIP_NY - 1];
            for (j = 0; j < OMIP_NY - 1; ++j) {
                double a = fabs(y[j]);
                if (a > peak) peak = a;
            }
            if (status != 0.0) break;  /* the run ends at its first event */
            ++alive;
        }
        memcpy(final + k * OMIP_NW, w, sizeof w);
        info[3 * k] = status;
        info[3 * k + 1] = (double)alive * ts;
        info[3 * k + 2] = peak;
    }
    return 0;
}
"""


def _step(controller: str, ts: float) -> ca.Function:
    step = sample_function(controller, (ts, 1), "paper", signals=False)  # I = c = k = 0
    return ca.Function(f"omip_mc_step_{controller.replace('-', '_')}", step.sx_in(),
                       step.call(step.sx_in()))


KERNELS = ("casadi", "simd")
"""``casadi``: CasADi's C of the step in :data:`DRIVER`'s loop, one run at a time (libm's
sine); ``simd``: :mod:`omip.run.simd`'s kernel, the widest lanes this CPU runs (its own sine)."""


def fastest_kernel() -> str:
    """The fastest of :data:`KERNELS` on this CPU: ``simd`` where it has 4 or 8 lanes.

    The studies' default (``omip compare``, ``omip sweep``); ``casadi`` stays the reference.
    The two are not bit-identical (the sine), so their agreement is tested statistically.

    Returns
    -------
    str
        ``"simd"`` with AVX2 or AVX-512, else ``"casadi"``.
    """
    return "simd" if simd.best_lanes() > 1 else "casadi"


def kernel_or_fastest(kernel: str | None) -> str:
    """``kernel`` checked against :data:`KERNELS`, or :func:`fastest_kernel` for None.

    Parameters
    ----------
    kernel : str or None
        A kernel's name, or None.

    Returns
    -------
    str
        The kernel.

    Raises
    ------
    ValueError
        For a name not in :data:`KERNELS`.
    """
    if kernel is None:
        return fastest_kernel()
    if kernel not in KERNELS:
        raise ValueError(f"kernel = {kernel!r} is not one of {', '.join(KERNELS)}")
    return kernel


@artifacts.cached
def _library(controller: str, ts: float, kernel: str = "casadi",
             lanes: int | None = None) -> ctypes.CDLL | None:
    return _kernel(_step(controller, ts), kernel, lanes)


def _kernel(step: ca.Function, kernel: str, lanes: int | None = None) -> ctypes.CDLL | None:
    """``step`` (``(w, P, H, noise) -> (w_next, [forces; status])``) in ``kernel``'s driver."""
    if kernel == "simd":
        lib = simd.library(step, simd.best_lanes() if lanes is None else lanes)
    else:
        lib = step_driver(step, "_batch", DRIVER, NW=step.size1_in(0), NP=step.size1_in(1),
                          NH=step.size1_in(2), NY=step.size1_out(1))
    if lib is None:
        return None
    ptr = ctypes.POINTER(ctypes.c_double)
    lib.omip_batch.argtypes = [ctypes.c_longlong, ctypes.c_longlong, ctypes.c_double,
                               ptr, ptr, ptr, ptr, ptr, ptr]
    lib.omip_batch.restype = ctypes.c_int
    return lib


def _call(lib: ctypes.CDLL, samples: int, ts: float, w0: np.ndarray, P: np.ndarray,
          H: np.ndarray, noise: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """One ``omip_batch`` call on columns of runs: ``(finals, info)``, None if it failed."""
    n = w0.shape[1]
    final = np.empty((w0.shape[0], n), order="F")
    info = np.empty((3, n), order="F")
    ptr = ctypes.POINTER(ctypes.c_double)
    arrays = [np.asfortranarray(a, dtype=float) for a in (w0, P, H, noise)]
    if lib.omip_batch(n, samples, ts, *(a.ctypes.data_as(ptr) for a in arrays),
                      final.ctypes.data_as(ptr), info.ctypes.data_as(ptr)):
        return None
    return final, info


def reference(controller: str, ts: float, samples: int) -> Runner:
    """The same statistics from CasADi's ``mapaccum`` of the step (virtual machine).

    Parameters
    ----------
    controller : str
        One of :data:`omip.model.controllers.CONTROLLERS`.
    ts : float
        The control period [s].
    samples : int
        The number of control periods.

    Returns
    -------
    callable
        A runner with the signature of :func:`runner`'s.
    """
    step = _step(controller, ts)
    run = step.mapaccum("omip_mc_run", samples)
    w0, P = ca.MX.sym("w0", step.size1_in(0)), ca.MX.sym("P", step.size1_in(1))
    H, noise = ca.MX.sym("H", step.size1_in(2)), ca.MX.sym("noise", 2, samples)
    one = ca.Function("omip_mc_one", [w0, P, H, noise], run(w0, P, H, noise))

    def evaluate(w0v, Pv, Hv, noisev, chunk_size=250, done=None):
        n = w0v.shape[1]
        finals, info = np.empty((w0v.shape[0], n)), np.empty((3, n))
        for k in range(n):
            nz = noisev(k, k + 1) if callable(noisev) else noisev[:, k * samples:(k + 1) * samples]
            W, Y = (np.asarray(v) for v in one(w0v[:, k], Pv[:, k], Hv[:, k], nz))
            events = np.flatnonzero(Y[-1] != 0)  # the run ends at its first event
            end = int(events[0]) if events.size else samples - 1
            finals[:, k] = W[:, end]
            info[:, k] = (Y[-1, end], (end if events.size else samples) * ts,
                          np.abs(Y[:-1, :end + 1]).max())
            if done is not None and ((k + 1) % chunk_size == 0 or k + 1 == n):
                done(k + 1)
        return finals, info
    return evaluate


def runner(controller: str, ts: float, samples: int, kernel: str = "casadi",
           lanes: int | None = None) -> Runner:
    """Batch evaluation of ``controller``'s sampled robot: compiled when possible.

    Parameters
    ----------
    controller : str
        One of :data:`omip.model.controllers.CONTROLLERS`.
    ts : float
        The control period [s].
    samples : int
        The number of control periods.
    kernel : str, optional
        One of :data:`KERNELS`.
    lanes : int, optional
        The ``simd`` kernel's width (:data:`omip.run.simd.LANES`; default the widest this CPU
        runs).

    Returns
    -------
    callable
        ``run(w0, P, H, noise, batch, progress)`` with one column per run; it returns the
        per-run statistics (module docstring).
    """
    if kernel not in KERNELS:
        raise ValueError(f"kernel = {kernel!r} is not one of {', '.join(KERNELS)}")
    lib = _library(controller, ts, kernel, lanes)
    if lib is None:
        return reference(controller, ts, samples)

    def chunk(w0, P, H, noise, span):
        out = _call(lib, samples, ts, w0, P, H, noise(*span) if callable(noise) else noise)
        if out is None:
            raise RuntimeError(f"the compiled {controller} step failed")
        return out

    def evaluate(w0, P, H, noise, chunk_size=250, done=None):
        n = w0.shape[1]
        spans = list(pairwise([*range(0, n, chunk_size), n]))
        jobs = [(w0[:, a:b], P[:, a:b], H[:, a:b],
                 noise if callable(noise) else noise[:, a * samples:b * samples], (a, b))
                for a, b in spans]
        results = []
        with ThreadPoolExecutor(len(os.sched_getaffinity(0))) as pool:
            for (_, b), res in zip(spans, pool.map(lambda job: chunk(*job), jobs), strict=True):
                results.append(res)
                if done is not None:
                    done(b)
        return (np.hstack([r[0] for r in results]), np.hstack([r[1] for r in results]))
    return evaluate
