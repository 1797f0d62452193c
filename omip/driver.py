"""A whole adaptive run in one compiled call: CasADi's C of the step and a C loop around it.

One attempted Dormand-Prince step (:func:`omip.integrate.dopri_step`) and the closed loop's
rate (for the first point) are generated as C by CasADi; :data:`DRIVER` is appended: it
evaluates the first point (its rate ``k1`` and signals, guarded: a value that is not finite
ends the run there), then attempts steps until the run ends (the end time, an event, the
attempt budget or a full output buffer) and records each accepted step's time, state and
signals in the caller's arrays. The same steps in the same order as the chunked
``mapaccum`` path, so the results are bit-identical to it (tested); Python calls once per
run instead of once per 32 attempts and evaluates nothing itself. The library is loaded
through ``ctypes`` after the checks of :mod:`omip.jit`; without a compiler (or with
``OMIP_NO_JIT``) :func:`run_library` returns None and the caller keeps the chunked path.
"""

from __future__ import annotations

import ctypes

import casadi as ca
import numpy as np

from omip.jit import step_driver

__all__ = ["DRIVER", "Run", "run_library"]

DRIVER = r"""
/* omip single-run driver (omip/driver.py): attempted steps of the step above until done */
#include <math.h>
#include <string.h>
CASADI_SYMBOL_EXPORT long long omip_run(double* w, const double* Q, const double* P,
                                        long long capacity, long long* attempts,
                                        double* T, double* Z, double* Y, int start)
{
    casadi_real wn[OMIP_NW], y[OMIP_NY], work[OMIP_SZ_W + 1];
    casadi_int iw[OMIP_SZ_IW + 1];
    const casadi_real* arg[OMIP_SZ_ARG];
    casadi_real* res[OMIP_SZ_RES];
    const double end = Q[0], slack = 1e-12 * (end > 1.0 ? end : 1.0);
    long long kept = 0, used = 0;
    if (start && capacity > 0) {
        /* the first point: k1 = z'(z0) into w, the signals there; a value that is not
           finite there ends the run at once (status 2, the signals recorded as zeros) */
        int finite = 1;
        arg[0] = w + 3;
        arg[1] = P;
        res[0] = w + 3 + OMIP_NZ;
        res[1] = y;
        if (OMIP_START(arg, res, iw, work, 0)) return -1;
        for (int i = 0; i < OMIP_NZ; ++i) finite = finite && isfinite(w[3 + OMIP_NZ + i]);
        for (int i = 0; i < OMIP_NSIG; ++i) finite = finite && isfinite(y[i]);
        T[0] = w[0];
        memcpy(Z, w + 3, OMIP_NZ * sizeof(double));
        if (finite) {
            memcpy(Y, y, OMIP_NSIG * sizeof(double));
        } else {
            memset(Y, 0, OMIP_NSIG * sizeof(double));
            w[2] = 2.0;
            *attempts = 0;
            return 1;
        }
        kept = 1;
    }
    while (used < *attempts && kept < capacity) {
        arg[0] = w;
        arg[1] = Q;
        arg[2] = P;
        res[0] = wn;
        res[1] = y;
        if (OMIP_STEP(arg, res, iw, work, 0)) return -1;
        ++used;
        memcpy(w, wn, sizeof wn);
        if (y[0] > 0.5) {
            T[kept] = w[0];
            memcpy(Z + kept * OMIP_NZ, w + 3, OMIP_NZ * sizeof(double));
            memcpy(Y + kept * OMIP_NSIG, y + 1, OMIP_NSIG * sizeof(double));
            ++kept;
        }
        if (w[2] != 0.0 || end - w[0] <= slack) break;
    }
    *attempts = used;
    return kept;
}
"""


class Run:
    """The compiled single-run driver of one step function.

    Parameters
    ----------
    lib : ctypes.CDLL
        The loaded library with ``omip_run``.
    n_state : int
        The number of states ``n`` (the step's state is ``(t, h, status, z, k1)``).
    n_signal : int
        The number of signals.
    """

    def __init__(self, lib: ctypes.CDLL, n_state: int, n_signal: int) -> None:
        self.lib, self.n_state, self.n_signal = lib, n_state, n_signal

    def __call__(self, w: np.ndarray, Q: np.ndarray, P: np.ndarray, capacity: int,
                 attempts: int, start: bool = False
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Attempt steps from ``w`` (updated in place) until the run ends or a limit.

        Parameters
        ----------
        w : numpy.ndarray
            The stepper state ``(t, h, status, z, k1)``, float64, contiguous; updated.
        Q : numpy.ndarray
            ``(t_end, rtol, atol, h_max)``, float64, contiguous.
        P : numpy.ndarray
            The parameter vector, float64, contiguous.
        capacity : int
            The most points to record in this call.
        attempts : int
            The most steps to attempt in this call.
        start : bool, optional
            First write ``k1 = z'(z)`` into ``w`` and record the point at ``w``'s time (with
            status 2 and nothing attempted when a value there is not finite).

        Returns
        -------
        t : numpy.ndarray
            Times of the recorded points: the start, then each accepted step.
        z : numpy.ndarray
            Their states, (n_state, kept).
        y : numpy.ndarray
            Their signals, (n_signal, kept).
        used : int
            The steps attempted.
        """
        for a in (w, Q, P):
            if a.dtype != np.float64 or not a.flags.c_contiguous:
                raise TypeError("w, Q and P must be contiguous float64 arrays")
        T = np.empty(capacity)
        Z = np.empty((capacity, self.n_state))
        Y = np.empty((capacity, self.n_signal))
        used = ctypes.c_longlong(attempts)
        kept = self.lib.omip_run(w.ctypes.data, Q.ctypes.data, P.ctypes.data, capacity,
                                 ctypes.byref(used), T.ctypes.data, Z.ctypes.data,
                                 Y.ctypes.data, int(start))
        if kept < 0:
            raise RuntimeError(f"{self.lib._name}: the generated step reported an error")
        return T[:kept], Z[:kept].T, Y[:kept].T, int(used.value)


def run_library(step: ca.Function, n_state: int, start: ca.Function) -> Run | None:
    """Compile ``step`` and ``start`` with :data:`DRIVER` into the verified cache and load it.

    Parameters
    ----------
    step : casadi.Function
        One attempted step ``(w, Q, P) -> (w_next, [accepted; signals])``.
    n_state : int
        The number of states in ``w = (t, h, status, z, k1)``.
    start : casadi.Function
        The closed loop ``(z, P) -> (z', signals)`` at the first point.

    Returns
    -------
    Run or None
        The driver; None without a compiler or with ``OMIP_NO_JIT`` set.
    """
    n_sig = step.size1_out(1) - 1
    lib = step_driver(step, "_run", DRIVER, {"START": start}, NW=step.size1_in(0),
                      NY=step.size1_out(1), NZ=n_state, NSIG=n_sig)
    if lib is None:
        return None
    ptr, size = ctypes.c_void_p, ctypes.c_longlong
    lib.omip_run.argtypes = [ptr, ptr, ptr, size, ctypes.POINTER(size), ptr, ptr, ptr,
                             ctypes.c_int]
    lib.omip_run.restype = size
    return Run(lib, n_state, n_sig)
