"""Constrained nonlinear model-predictive control on the generated 3-D model.

The prediction model is the coupled rod on the universal joint (``omip_dynamics``), its
state ``state_order('omip')`` ``(x, y, alpha, beta, x', y', alpha', beta')`` and its input
the world-frame force ``(F_x, F_y)`` on the platform. Over ``horizon`` intervals of one
control period each (one RK4 step of the model per interval) the problem is::

    min   sum_k ts (|s_k - r_k|_Q^2 + |u_k - v_k|_R^2) + |s_N - r_N|_P^2
    s.t.  s_0 = measured state,   s_{k+1} = RK4(s_k, u_k)        (multiple shooting)
          |F_i(u_k)| <= force_max  for every wheel i              (hard)
          |alpha_k|, |beta_k| <= angle_bound,  k = 1 .. N          (hard)

``Q, R`` are the LQR design's Bryson weights (:class:`omip.model.designs.LqrWeights`) and ``P`` the
discrete LQR cost-to-go of the model linearized about upright (``linearization_3d``,
python-control's ``dlqr``), so the terminal cost is the LQR design's. ``F_i(u)`` is the
minimum-norm allocation of the force turned into the body frame at the measured heading,
with the heading law's yaw moment held over the horizon: linear in ``u``.

Real-time iteration: one SQP step per sample. The constraints are linearized at the guess
(the previous solution shifted by one interval); the Hessian is the cost's own, constant
(the Gauss-Newton Hessian, exact for this quadratic cost); one QP is solved by HPIPM
(shipped with CasADi; ``qpoases`` and ``osqp`` are the alternatives). The Jacobians come from
one compiled CasADi function of one interval, mapped over the horizon: one library serves
every horizon and control period. A QP the solver does not solve is an event of the run (kind
``"qp failure"``, with when and the solver's status: the bounds may have no solution from
that state, or the solver stopped short; neither is certified), never a held command.

HPIPM runs in its ``speed`` mode, and a free variable's step is bounded at ``1e3``
(infinite bounds make it fail at once; in ``robust`` mode, or with ``1e4``, it hit its
iteration limit on some of the Monte Carlo's QPs).

This class is the reference; :mod:`omip.run.rti` runs the same iteration compiled (HPIPM's C
interface, no such boxes), and the tests hold the two together.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import control
import numpy as np

from omip.core import artifacts
from omip.core.artifacts import ArtifactError
from omip.core.jit import compiled
from omip.core.params import ParameterError, Params, check_range
from omip.model.controllers import NMPC
from omip.model.designs import LqrWeights

__all__ = ["NMPC", "QP_SOLVERS", "Nmpc", "NmpcOptions", "NmpcStep", "stage_function"]

QP_SOLVERS = ("hpipm", "qpoases", "osqp", "qrqp", "daqp")
"""The QP solvers shipped with CasADi that the real-time iteration can use: HPIPM (interior
point on the OCP structure, the default and the one compiled), qpOASES (dense active set),
OSQP (ADMM), qrqp (CasADi's own active set, which CasADi can generate C for) and DAQP (dual
active set)."""

_NX, _NU = 8, 2  # omip_dynamics' (q, dq) in state_order('omip'), and F; checked
_FREE = 1e3  # a free variable's bound on its step: HPIPM fails on infinite ones
_HPIPM = {0: "solved", 1: "maximum iterations", 2: "minimum step length",
          3: "NaN in the solution", 4: "inconsistent equality constraints"}


@dataclass(frozen=True)
class NmpcOptions:
    """Options of the NMPC (module docstring).

    Attributes
    ----------
    horizon : int
        Shooting intervals (one control period each), in [5, 200].
    angle_bound : float
        Hard bound on ``|alpha|`` and ``|beta|`` over the horizon [rad], in (0, 1.2]; it must
        lie inside the robot's ``angle_limit``.
    qp_solver : str
        One of :data:`QP_SOLVERS`.
    weights : LqrWeights
        Bryson's-rule weights of the stage cost (the LQR design's).
    warm_up : int
        SQP iterations at the first sample (from a guess at rest), in [1, 50].
    """

    horizon: int = 30
    angle_bound: float = 0.6
    qp_solver: str = "hpipm"
    weights: LqrWeights = field(default_factory=LqrWeights)
    warm_up: int = 10

    def __post_init__(self) -> None:
        for name, low, high in (("horizon", 5, 200), ("warm_up", 1, 50)):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or not low <= v <= high:
                raise ParameterError(f"{name} = {v!r} is out of range; allowed integers in "
                                     f"[{low}, {high}]")
        check_range("angle_bound", self.angle_bound, 0.0, 1.2, high_open=False)
        if self.qp_solver not in QP_SOLVERS:
            raise ParameterError(f"qp_solver = {self.qp_solver!r} is not one of "
                                 + ", ".join(QP_SOLVERS))


@dataclass(frozen=True)
class NmpcStep:
    """One sample of the NMPC.

    Attributes
    ----------
    force : numpy.ndarray
        The world-frame force ``(F_x, F_y)`` to apply [N] (zeros when not ``ok``).
    ok : bool
        Whether the QP was solved.
    status : str
        The QP solver's return status.
    solve_time : float
        Wall time of the sample: linearization and QP [s].
    """

    force: np.ndarray
    ok: bool
    status: str
    solve_time: float


def _rk4(s: ca.MX, u: ca.MX, p: ca.MX, h: ca.MX | float) -> ca.MX:
    """One RK4 step of the model: the reference of :func:`_rk4_sensitivity` (the tests)."""
    dyn = artifacts.function("omip_dynamics")

    def f(x: ca.MX) -> ca.MX:
        return ca.vertcat(x[4:], dyn(x[:4], x[4:], u, p))

    k1 = f(s)
    k2 = f(s + h / 2 * k1)
    k3 = f(s + h / 2 * k2)
    k4 = f(s + h * k3)
    return s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@artifacts.cached
def _acceleration() -> ca.Function:
    """``(q, q', F, p) -> (q'', dq''/d(q, q'), dq''/dF)``: the model and its Jacobians (SX)."""
    dyn = artifacts.function("omip_dynamics")
    q, dq = ca.SX.sym("q", dyn.sparsity_in(0)), ca.SX.sym("dq", dyn.sparsity_in(1))
    u, p = ca.SX.sym("u", dyn.sparsity_in(2)), ca.SX.sym("p", dyn.sparsity_in(3))
    a = dyn(q, dq, u, p)
    return ca.Function("omip_nmpc_acceleration", [q, dq, u, p],
                       [a, ca.jacobian(a, ca.vertcat(q, dq)), ca.jacobian(a, u)])


def _rk4_sensitivity(s: ca.MX, u: ca.MX, p: ca.MX, h: ca.MX) -> tuple[ca.MX, ca.MX]:
    """One RK4 step and its Jacobian with respect to ``(s, u)``, by the chain rule.

    Each stage's slope ``k_i = f(x_i, u)`` is differentiated with the model's own Jacobians
    at ``x_i`` (:func:`_acceleration`): ``dk_i = f_x dx_i + f_u du``, ``dx_i`` from the
    previous slope's. The same numbers as CasADi's AD of :func:`_rk4` (a test holds them
    together) in about half the operations: the model's Jacobian is built once, with its
    common subexpressions shared, instead of propagated through each stage.
    """
    acc = _acceleration()
    half = _NX // 2
    seed = ca.DM(np.eye(_NX, _NX + _NU))  # d(s, u) of s

    def slope(x: ca.MX, dx: ca.MX) -> tuple[ca.MX, ca.MX]:
        a, ja, ju = acc(x[:half], x[half:], u, p)
        return (ca.vertcat(x[half:], a),
                ca.vertcat(dx[half:, :], ca.mtimes(ja, dx) + ca.horzcat(ca.MX(half, _NX), ju)))

    k1, d1 = slope(s, seed)
    k2, d2 = slope(s + h / 2 * k1, seed + h / 2 * d1)
    k3, d3 = slope(s + h / 2 * k2, seed + h / 2 * d2)
    k4, d4 = slope(s + h * k3, seed + h * d3)
    return (s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4),
            seed + h / 6 * (d1 + 2 * d2 + 2 * d3 + d4))


def _mask() -> np.ndarray:
    """Which entries of one interval's Jacobian block (rows: gap, wheels) can be nonzero.

    The gap depends on ``s_k, u_k`` and, as ``-I``, on ``s_{k+1}``; the wheel forces on
    ``u_k`` only: the stage structure HPIPM needs.
    """
    nw, width = artifacts.wheel_count(), _NX + _NU
    mask = np.zeros((_NX + nw, width + _NX), bool)
    mask[:_NX, :width] = True
    mask[np.arange(_NX), width + np.arange(_NX)] = True
    mask[_NX:, _NX:width] = True
    return mask


@artifacts.cached
def _pattern(horizon: int) -> tuple[ca.Sparsity, np.ndarray]:
    """The sparsity of the constraints' Jacobian, and where its nonzeros come from.

    The nonzeros, column-major as CasADi stores them, are picked from the column-major
    stack of the intervals' dense blocks.
    """
    mask = _mask()
    rows_per, width = mask.shape[0], _NX + _NU
    cols_per = width + _NX
    i, j = np.nonzero(mask)
    r = np.concatenate([k * rows_per + i for k in range(horizon)])
    c = np.concatenate([k * width + j for k in range(horizon)])
    source = np.concatenate([k * rows_per * cols_per + j * rows_per + i for k in range(horizon)])
    sp = ca.Sparsity.triplet(rows_per * horizon, width * horizon + _NX, r.tolist(), c.tolist())
    return sp, source[np.lexsort((r, c))]


@artifacts.cached
def stage_function() -> ca.Function:
    """``(z, p, psi, N_z, L, h) -> (rows, J)`` of one interval of ``h`` seconds.

    Also the compiled path's linearization (:mod:`omip.run.rti`).

    ``z = (s_k, u_k, s_{k+1})``; the rows are the shooting gap ``RK4(s_k, u_k) - s_{k+1}``
    and the wheel forces of ``u_k``, ``J`` their dense Jacobian: the step's by the chain
    rule (:func:`_rk4_sensitivity`), ``-I`` on ``s_{k+1}``, and the wheels' on ``u_k``. Built
    on the generated functions as calls (MX), so CasADi's C holds the model and its
    Jacobians once each, not the four RK4 stages' expressions expanded.
    """
    dyn = artifacts.function("omip_dynamics")
    if (dyn.nnz_in(0) + dyn.nnz_in(1), dyn.nnz_in(2)) != (_NX, _NU):
        raise ArtifactError(f"omip_dynamics has {dyn.nnz_in(0)} + {dyn.nnz_in(1)} states and "
                            f"{dyn.nnz_in(2)} forces; the NMPC is built for {_NX} and {_NU}")
    n_p = len(artifacts.elements("omip_dynamics", "p"))
    z = ca.MX.sym("z", 2 * _NX + _NU)
    s, u, s1 = z[:_NX], z[_NX:_NX + _NU], z[_NX + _NU:]
    p, psi, nz, L = ca.MX.sym("p", n_p), ca.MX.sym("psi"), ca.MX.sym("N_z"), ca.MX.sym("L")
    h = ca.MX.sym("h")
    body = artifacts.function("world_to_body")(u, psi)
    wheels = artifacts.function("wheel_forces")(ca.vertcat(body, nz), L)
    nxt, step = _rk4_sensitivity(s, u, p, h)
    J = ca.vertcat(ca.horzcat(step, -ca.DM.eye(_NX)), ca.jacobian(wheels, z))
    return ca.Function("omip_nmpc_stage", [z, p, psi, nz, L, h],
                       [ca.vertcat(nxt - s1, wheels), ca.densify(J)])
@artifacts.cached
def _stage() -> ca.Function:
    """:func:`stage_function`, compiled once per generated tree (every horizon and period)."""
    return compiled(stage_function())


@artifacts.cached
def _linearization(horizon: int, ts: float) -> ca.Function:
    """``(w, p, psi, N_z, L) -> (c, A)``: the constraints ``c(w)`` and their Jacobian.

    ``w`` is ``s_0, u_0, s_1, u_1, ..., s_N``; the rows of ``c`` are, per interval, the
    shooting gap and the wheel forces of :func:`_stage` (the order HPIPM's stage structure
    asks for). ``A`` has the sparsity of :func:`_pattern`, so it goes to the QP as it comes.
    The compiled interval is mapped over the horizon: one library serves every horizon.
    """
    stage = _stage()
    width = _NX + _NU
    W = ca.MX.sym("w", width * horizon + _NX)
    Pm = ca.MX.sym("p", stage.sparsity_in(1))
    psim, nzm, Lm = ca.MX.sym("psi"), ca.MX.sym("N_z"), ca.MX.sym("L")
    blocks = ca.horzcat(*(W[k * width:k * width + width + _NX] for k in range(horizon)))
    c, J = stage.map(horizon)(blocks, Pm, psim, nzm, Lm, ts)
    sp, source = _pattern(horizon)
    A = ca.sparsity_cast(ca.vec(J)[source.tolist()], sp)
    return ca.Function("omip_nmpc_linearization", [W, Pm, psim, nzm, Lm], [ca.vec(c), A])


def _terminal(params: Params, weights: LqrWeights, ts: float) -> tuple[np.ndarray, ...]:
    """The stage weights (diagonals) and the discrete LQR cost-to-go ``P`` of the model."""
    A, B = (np.asarray(m) for m in artifacts.function("linearization_3d")(
        params.port_vector("linearization_3d")))
    Q4, R1 = weights.matrices()
    axis = {"x": 0, "y": 0, "alpha": 1, "beta": 1, "xdot": 2, "ydot": 2, "alphadot": 3,
            "betadot": 3}
    q = np.array([Q4[axis[n], axis[n]] for n in artifacts.state_order("omip")])
    r = np.full(_NU, R1[0, 0])
    sysd = control.c2d(control.ss(A, B, np.eye(_NX), np.zeros((_NX, _NU))), ts)
    try:
        _, P, _ = control.dlqr(sysd.A, sysd.B, np.diag(q) * ts, np.diag(r) * ts)
    except Exception as exc:  # slycot and scipy raise several kinds
        raise ParameterError("no terminal cost (discrete LQR) for the NMPC's model: "
                             f"{str(exc).splitlines()[0][:120]}") from None
    return q, r, np.asarray(P)


class Nmpc:
    """The real-time-iteration NMPC of the module docstring, one call per sample.

    Parameters
    ----------
    params : Params
        The controller's model (``M, m, l, g, I, c, k``), the wheels' ``L`` and the force
        bound ``force_max``; its ``angle_limit`` must exceed ``options.angle_bound``.
    sample_time : float
        The control period [s] (one shooting interval), in [1e-3, 0.05].
    options : NmpcOptions, optional
        Horizon, bounds, QP solver and weights.
    """

    def __init__(self, params: Params, sample_time: float = 0.01,
                 options: NmpcOptions | None = None) -> None:
        self.options = options or NmpcOptions()
        self.params = params
        self.ts = check_range("sample_time", sample_time, 1e-3, 0.05, low_open=False,
                              high_open=False)
        if self.options.angle_bound >= params.angle_limit:
            raise ParameterError(f"angle_bound = {self.options.angle_bound:g} rad is not "
                                 f"inside angle_limit = {params.angle_limit:g} rad")
        n = self.options.horizon
        self.n_wheels = artifacts.wheel_count()
        q, r, P = _terminal(params, self.options.weights, self.ts)
        self.weights = (q * self.ts, r * self.ts, P)
        width = _NX + _NU
        size = width * n + _NX
        weight = np.zeros((size, size))
        for k in range(n):
            o = k * width
            weight[o:o + _NX, o:o + _NX] = np.diag(q * self.ts)
            weight[o + _NX:o + width, o + _NX:o + width] = np.diag(r * self.ts)
        weight[n * width:, n * width:] = P
        self._weight = weight
        self._hessian = ca.sparsify(ca.DM(2 * weight))
        self._lin = _linearization(n, self.ts)
        self._sparsity = _pattern(n)[0]
        qp_opts = {"error_on_fail": False}
        if self.options.qp_solver == "hpipm":
            qp_opts.update({"N": n, "nx": [_NX] * (n + 1), "nu": [_NU] * n + [0],
                            "ng": [self.n_wheels] * n + [0],
                            "hpipm": {"iter_max": 200, "mode": "speed"}})
        elif self.options.qp_solver == "qpoases":
            qp_opts.update({"printLevel": "none"})
        elif self.options.qp_solver == "qrqp":
            qp_opts.update({"print_iter": False, "print_header": False, "print_info": False})
        elif self.options.qp_solver == "osqp":
            qp_opts.update({"osqp": {"verbose": False, "eps_abs": 1e-8, "eps_rel": 1e-8,
                                     "max_iter": 20000}})  # daqp: its defaults
        self._qp = ca.conic("omip_nmpc_qp", self.options.qp_solver,
                            {"h": self._hessian.sparsity(), "a": self._sparsity}, qp_opts)
        self._p = np.asarray(params.port_vector("omip_dynamics"), float)
        bound = np.tile(np.r_[np.zeros(_NX), np.full(self.n_wheels, params.force_max)], n)
        self._lba, self._uba = -bound, bound
        self._guess: np.ndarray | None = None
        order = artifacts.state_order("omip")
        self._bounded = np.array([k * width + order.index(name) for k in range(1, n + 1)
                                  for name in ("alpha", "beta")])  # the angles, nodes 1..N

    weights: tuple[np.ndarray, np.ndarray, np.ndarray]
    """The stage cost's diagonals (state, force; times the period) and the terminal ``P``."""

    @property
    def horizon(self) -> int:
        """The shooting intervals."""
        return self.options.horizon

    def reset(self) -> None:
        """Forget the warm start (the next call starts from rest)."""
        self._guess = None

    def predicted(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The last solution: states ``(N+1, 8)`` and forces ``(N, 2)``; None before any.

        Returns
        -------
        tuple of numpy.ndarray or None
            The predicted trajectory and inputs.
        """
        if self._guess is None:
            return None
        n, width = self.horizon, _NX + _NU
        blocks = self._guess[:n * width].reshape(n, width)
        return np.vstack([blocks[:, :_NX], self._guess[None, n * width:]]), blocks[:, _NX:]

    def _reference(self, t: float, reference: Callable | None) -> np.ndarray:
        n, width = self.horizon, _NX + _NU
        ref = np.zeros(width * n + _NX)
        if reference is None:
            return ref
        s_ref, u_ref = reference(t + self.ts * np.arange(n + 1))
        s_ref, u_ref = np.asarray(s_ref, float), np.asarray(u_ref, float)
        blocks = np.hstack([s_ref[:n], u_ref[:n]])
        ref[:n * width] = blocks.ravel()
        ref[n * width:] = s_ref[n]
        return ref

    def _sqp_step(self, state: np.ndarray, psi: float, nz: float,
                  ref: np.ndarray) -> tuple[bool, str]:
        w = self._guess
        c, A = self._lin(w, self._p, psi, nz, self.params.L)
        c = c.full().ravel()
        lbx = np.full(w.size, -_FREE)
        ubx = np.full(w.size, _FREE)
        lbx[:_NX] = ubx[:_NX] = state - w[:_NX]
        bound, idx = self.options.angle_bound, self._bounded
        lbx[idx], ubx[idx] = -bound - w[idx], bound - w[idx]
        grad = 2 * self._weight @ (w - ref)
        sol = self._qp(h=self._hessian, g=grad, a=A, lba=self._lba - c, uba=self._uba - c,
                       lbx=lbx, ubx=ubx)
        stats = self._qp.stats()
        dw = np.asarray(sol["x"]).ravel()
        ok = bool(stats.get("success", False)) and bool(np.all(np.isfinite(dw)))
        if ok:
            self._guess = w + dw
        status = stats.get("return_status", "unknown")
        return ok, _HPIPM.get(status, str(status)) if isinstance(status, int) else str(status)

    def __call__(self, state: np.ndarray, psi: float = 0.0, nz: float = 0.0, t: float = 0.0,
                 reference: Callable | None = None) -> NmpcStep:
        """One sample: linearize at the shifted guess, solve one QP, return the first force.

        Parameters
        ----------
        state : numpy.ndarray
            The model's state now, ``state_order('omip')`` (measured or true).
        psi : float, optional
            The heading [rad] (the body frame of the wheels).
        nz : float, optional
            The heading law's yaw moment [N m], held over the horizon.
        t : float, optional
            The time now [s] (where the reference is read).
        reference : callable, optional
            ``reference(times) -> (states (len, 8), forces (len, 2))``: the state and the
            feed-forward force to track at each time; None: upright at rest at the origin.

        Returns
        -------
        NmpcStep
            The force, whether the QP was solved, its status and the time taken.
        """
        start = time.perf_counter()
        state = np.asarray(state, float).ravel()
        if state.size != _NX or not np.all(np.isfinite(state)):
            return NmpcStep(np.zeros(_NU), False, "the state is not 8 finite numbers",
                            time.perf_counter() - start)
        width = _NX + _NU
        ref = self._reference(t, reference)
        iterations = 1
        if self._guess is None:
            guess = ref.copy()
            guess[:_NX] = state
            self._guess = guess
            iterations = self.options.warm_up
        else:  # shift by one interval; repeat the last input and state
            self._guess = np.r_[self._guess[width:], self._guess[-_NX - _NU:]]
        ok, status = True, ""
        for _ in range(iterations):
            ok, status = self._sqp_step(state, psi, nz, ref)
            if not ok:
                break
        force = self._guess[_NX:width].copy() if ok else np.zeros(_NU)
        if not ok:
            self._guess = None
        return NmpcStep(force, ok, status, time.perf_counter() - start)
