"""Integrators as CasADi functions: a guarded adaptive Dormand-Prince 5(4) step and RK4.

:func:`dopri_step` is one attempted adaptive step (error per unit step in the RMS norm,
``rtol``/``atol``, step bounded by ``h_max``, FSAL), frozen once ``t`` reaches the end or
the state leaves the envelope; :mod:`omip.run.simulation` runs a whole run of them in one
compiled call (:mod:`omip.run.driver`), never one Python call per step.

Stepper state ``w = (t, h, status, z, k1)``; status 0 running, 1 envelope, 2 non-finite
(the step size collapsed below 1e-12 s).
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca

__all__ = ["all_finite", "dopri_step", "rk4"]

_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
    (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
)
_B4 = (5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40)
_E = tuple(b - bs for b, bs in zip((*_A[6], 0.0), _B4, strict=True))

Rhs = Callable[[ca.SX, ca.SX], tuple[ca.SX, ca.SX]]
"""(z, P) -> (z', signals)."""


def rk4(rhs: Rhs, z: ca.SX, P: ca.SX, h: float | ca.SX) -> tuple[ca.SX, ca.SX]:
    """One classical RK4 step; the signals at ``z``.

    Parameters
    ----------
    rhs : callable
        ``rhs(z, P) -> (dz, signals)``.
    z : casadi.SX
        The state.
    P : casadi.SX
        The parameters.
    h : float or casadi.SX
        The step.

    Returns
    -------
    z_next : casadi.SX
        The state after one step.
    signals : casadi.SX
        The signals at ``z``.
    """
    k1, sig = rhs(z, P)
    k2, _ = rhs(z + h / 2 * k1, P)
    k3, _ = rhs(z + h / 2 * k2, P)
    k4, _ = rhs(z + h * k3, P)
    return z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), sig


def all_finite(v: ca.SX) -> ca.SX:
    """1 when every element of ``v`` is finite.

    Parameters
    ----------
    v : casadi.SX
        Any expression.

    Returns
    -------
    casadi.SX
        A scalar, 1 when no element is NaN or infinite, else 0.
    """
    ok = ca.SX(1)
    for i in range(v.numel()):
        ok = ca.logic_and(ok, ca.fabs(v[i]) < ca.inf)
    return ok


H_MIN = 1e-12
"""Smallest step [s] before the adaptive integrator gives up (status 2 or 5)."""


def dopri_step(rhs: Rhs, inside: Callable[[ca.SX, ca.SX], ca.SX], n: int, n_sig: int,
               n_param: int, name: str = "dopri_step") -> ca.Function:
    """One attempted adaptive Dormand-Prince 5(4) step as a CasADi function.

    The function maps ``(w, Q, P) -> (w_next, [accepted; signals at the new state])`` with
    ``Q = (t_end, rtol, atol, h_max)`` and ``P`` the model parameters.

    Parameters
    ----------
    rhs : callable
        ``rhs(z, P) -> (dz, signals)``.
    inside : callable
        ``inside(z, P)``: 1 while the state is within its envelope (an event otherwise).
    n : int
        The number of states.
    n_sig : int
        The number of signals.
    n_param : int
        The length of ``P``.
    name : str, optional
        The function's name.

    Returns
    -------
    casadi.Function
        The step.
    """
    w, Q, P = ca.SX.sym("w", 3 + 2 * n), ca.SX.sym("Q", 4), ca.SX.sym("P", n_param)
    t, h, status, z, k1 = w[0], w[1], w[2], w[3:3 + n], w[3 + n:]
    t_end, rtol, atol, h_max = Q[0], Q[1], Q[2], Q[3]
    # a state whose rate is zero whatever z and P (the heading and the outer loop's filter
    # in the joint closed loop) has k = 0 at every stage, k1 included: the step drops its
    # terms instead of carrying them (the same numbers, with a k1 that is the rate at z)
    rate = rhs(z, P)[0]
    k1 = ca.vertcat(*(ca.SX(0) if rate[j].is_zero() else k1[j] for j in range(n)))
    rem = t_end - t
    done_tol = 1e-12 * ca.fmax(1.0, t_end)
    hh = ca.fmin(ca.fmin(h, h_max), rem)
    hh = ca.if_else(rem - hh < 1e3 * done_tol, rem, hh)  # never leave a sliver for later
    ks = [k1]
    for row in _A[1:6]:  # k2 .. k6
        ks.append(rhs(z + hh * sum(a * k for a, k in zip(row, ks, strict=False) if a), P)[0])
    z5 = z + hh * sum(a * k for a, k in zip(_A[6], ks, strict=False) if a)
    k7, sig7 = rhs(z5, P)
    err = hh * sum(e * k for e, k in zip(_E, [*ks[:6], k7], strict=True) if e)
    scale = atol + rtol * ca.fmax(ca.fabs(z), ca.fabs(z5))
    errn = ca.sqrt(ca.sumsqr(err / scale) / n)
    finite = ca.logic_and(all_finite(z5), all_finite(k7))
    running = ca.logic_and(status == 0, rem > done_tol)
    ok_here = inside(z, P)
    accept = ca.logic_and(ca.logic_and(running, ok_here), ca.logic_and(finite, errn <= 1))
    grow = ca.fmin(5.0, ca.fmax(0.2, 0.9 * ca.power(ca.fmax(errn, 1e-10), -0.2)))
    h_new = ca.if_else(finite, hh * grow, hh / 10)
    collapsed = ca.logic_and(running, h_new < H_MIN)
    # a collapse with finite values is the error test failing (stiff or singular), 5; with
    # non-finite ones, the solution itself blew up, 2
    new_status = ca.if_else(ca.logic_and(running, ca.logic_not(ok_here)), 1,
                            ca.if_else(collapsed, ca.if_else(finite, 5, 2), status))
    w_next = ca.vertcat(
        ca.if_else(accept, t + hh, t),
        ca.if_else(running, h_new, h),
        new_status,
        ca.if_else(accept, z5, z),
        ca.if_else(accept, k7, k1),
    )
    sig = ca.if_else(all_finite(sig7), sig7, ca.DM.zeros(n_sig))
    return ca.Function(name, [w, Q, P], [w_next, ca.vertcat(accept, sig)])
