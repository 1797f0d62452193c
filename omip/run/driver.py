"""A whole adaptive run in one compiled call: CasADi's C of the step and a C loop around it.

One attempted Dormand-Prince step (:func:`omip.model.integrate.dopri_step`) and the closed loop's
rate (for the first point) are generated as C by CasADi; :data:`DRIVER` is appended: it
evaluates the first point (its rate ``k1`` and signals, guarded: a value that is not finite
ends the run there), then attempts steps until the run ends (the end time, an event, the
attempt budget or a full output buffer) and records each accepted step's time, state and
signals as one record ``(t, z, signals)`` in a buffer. The same steps in the same order as
the chunked ``mapaccum`` path, so the results are bit-identical to it (tested); Python calls
once per run instead of once per 32 attempts and evaluates nothing itself. The library is
loaded through ``ctypes`` after the checks of :mod:`omip.core.jit`; without a compiler (or with
``OMIP_NO_JIT``) :func:`run_library` returns None and the caller keeps the chunked path.
"""

from __future__ import annotations

import ctypes
import threading

import casadi as ca
import numpy as np

from omip.core.jit import step_driver

__all__ = ["DRIVER", "Run", "run_library"]

DRIVER = r"""
/* omip single-run driver (omip/run/driver.py): attempted steps of the step above until done */
#include <math.h>
#include <string.h>
CASADI_SYMBOL_EXPORT long long omip_run(double* w, const double* Q, const double* P,
                                        long long capacity, long long* attempts,
                                        double* R, int start)
{
    casadi_real other[OMIP_NW], y[OMIP_NY], work[OMIP_SZ_W + 1];
    casadi_real *cur = w, *nxt = other;  /* the step writes nxt; then the two swap roles */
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
        R[0] = w[0];
        memcpy(R + 1, w + 3, OMIP_NZ * sizeof(double));
        if (finite) {
            memcpy(R + 1 + OMIP_NZ, y, OMIP_NSIG * sizeof(double));
        } else {
            memset(R + 1 + OMIP_NZ, 0, OMIP_NSIG * sizeof(double));
            w[2] = 2.0;
            *attempts = 0;
            return 1;
        }
        kept = 1;
    }
    while (used < *attempts && kept < capacity) {
        casadi_real* was = cur;
        arg[0] = cur;
        arg[1] = Q;
        arg[2] = P;
        res[0] = nxt;
        res[1] = y;
        if (OMIP_STEP(arg, res, iw, work, 0)) {
            if (cur != w) memcpy(w, cur, sizeof other);
            return -1;
        }
        ++used;
        cur = nxt;
        nxt = was;
        if (y[0] > 0.5) {  /* one record (t, z, signals) per accepted step */
            double* r = R + kept * (1 + OMIP_NZ + OMIP_NSIG);
            r[0] = cur[0];
            memcpy(r + 1, cur + 3, OMIP_NZ * sizeof(double));
            memcpy(r + 1 + OMIP_NZ, y + 1, OMIP_NSIG * sizeof(double));
            ++kept;
        }
        if (cur[2] != 0.0 || end - cur[0] <= slack) break;
    }
    if (cur != w) memcpy(w, cur, sizeof other);  /* the caller's w: the last state */
    *attempts = used;
    return kept;
}
"""


class Run:
    """The compiled single-run driver of one step function.

    The driver writes its records into a buffer of this thread's (kept between calls, so
    no call allocates or faults in a large array); each call returns a copy of the records
    it kept. Thread-safe: each thread has its own buffer.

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
        self._local = threading.local()

    def _buffer(self, capacity: int) -> tuple[np.ndarray, int]:
        """The record buffer of this thread (at least ``capacity`` records), its address."""
        have = getattr(self._local, "buffer", None)
        if have is None or len(have[0]) < capacity:
            buf = np.empty((capacity, 1 + self.n_state + self.n_signal))
            have = self._local.buffer = (buf, buf.ctypes.data)
        return have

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
            The most points to record in this call (at least 0).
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
        if not w.flags.writeable:
            raise TypeError("w must be writable: the driver updates it")
        if w.size != 3 + 2 * self.n_state or Q.size != 4 or capacity < 0:
            raise ValueError(f"w needs {3 + 2 * self.n_state} values, Q 4 and capacity >= 0 "
                             f"(given {w.size}, {Q.size}, {capacity})")
        buf, at = self._buffer(capacity)
        used = ctypes.c_longlong(attempts)
        kept = self.lib.omip_run(_address(w), _address(Q), _address(P), capacity,
                                 ctypes.byref(used), at, int(start))
        if kept < 0:
            raise RuntimeError(f"{self.lib._name}: the generated step reported an error")
        rec = buf[:kept].copy()  # (t, z, signals) per point, only as many as were kept
        n = self.n_state
        return rec[:, 0], rec[:, 1:1 + n].T, rec[:, 1 + n:].T, int(used.value)


def _address(a: np.ndarray) -> int:
    """The address of a contiguous array's first element.

    Through the buffer protocol where the array is writable and not empty: a third of the
    time of ``a.ctypes.data``, which builds a helper object on every call.
    """
    try:
        return ctypes.addressof(ctypes.c_char.from_buffer(a))
    except (TypeError, ValueError):  # read-only, or empty
        return a.ctypes.data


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
    lib.omip_run.argtypes = [ptr, ptr, ptr, size, ctypes.POINTER(size), ptr, ctypes.c_int]
    lib.omip_run.restype = size
    return Run(lib, n_state, n_sig)
