"""SymPy = CasADi = C for every generated function, on 1e5 random states.

Three legs: the SymPy expressions of the derivation (lambdified in float64 for every state,
and in 30-digit mpmath for a subset, the reference), the CasADi functions in
``generated/casadi`` (vectorized with ``map``), and the compiled C library (through the batch
shim ``tests/derive/codegen/c/batch.c``).

Error model: evaluating an expression in floating point errs by at most about
``k eps M(e)``, where ``M`` is the expression with every sum replaced by the sum of the
magnitudes of its terms (a forward error bound; ``k`` grows with the number of operations on
a path, taken as 64 here; the observed errors stay below 2 % of the bound). Relative error
fails on correct code near zeros of a force, where the terms cancel; this does not. For the
3-D model the output solves ``A ddq = b``, whose error is bounded by
``|A^-1| (M(b) + M(A) |ddq|)`` times the growth of the elimination (``k`` = 1000 there).
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import zlib
from functools import cache
from pathlib import Path

import casadi as ca
import mpmath
import numpy as np
import pytest
import sympy as sp

from derive.codegen import spec as SP
from derive.control import closed_loop, yaw
from derive.model import robot as R
from derive.model import symbols as S

HERE = Path(__file__).resolve().parent

N = 100_000
N_MP = 300
K_EPS = 64 * np.finfo(float).eps
K_SOLVE = 1000 * np.finfo(float).eps

pytestmark = [pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc"),
              pytest.mark.slow]


def magnitude(expr: sp.Expr) -> sp.Expr:
    """``expr`` with every sum replaced by the sum of its terms' magnitudes."""
    if expr.is_Atom:
        return sp.Abs(expr)
    if expr.is_Add:
        return sp.Add(*(magnitude(a) for a in expr.args))
    if expr.is_Mul:
        return sp.Mul(*(magnitude(a) for a in expr.args))
    if expr.is_Pow:
        base, e = expr.args
        if e.is_Integer and e > 0:
            return magnitude(base) ** e
        return sp.Abs(expr) * (1 + sp.Abs(e) * magnitude(base) / sp.Abs(base))
    (arg,) = expr.args  # sin, cos, tan, ...: |f| plus the argument's error times |f'|
    d = sp.Dummy()
    slope = expr.func(d).diff(d).subs(d, arg)
    return sp.Abs(expr) + sp.Abs(slope) * magnitude(arg)


def _u(rng, lo, hi, n):
    return rng.uniform(lo, hi, n)


@cache
def cases() -> dict:
    """name -> (outputs, packed input symbols, sampler)."""
    (pd, z4) = SP.planar_expressions(False)
    (pdf, _) = SP.planar_expressions(True)
    bs, bs_state, bs_ref = SP.backstepping_expressions()
    cl, cl_state, cl_ref = closed_loop.planar_closed_loop()
    robot = R.paper()
    alloc, net = (list(e) for e in SP.wheel_expressions(robot))
    n = robot.layout().count
    psi = sp.Symbol("psi", real=True)
    law = yaw.derive()

    def planar_sampler(full):
        def sample(rng, n):
            cols = [_u(rng, -2, 2, n), _u(rng, -1.4, 1.4, n), _u(rng, -3, 3, n),
                    _u(rng, -3, 3, n), _u(rng, -20, 20, n), _u(rng, 0.2, 2, n),
                    _u(rng, 0.05, 0.5, n), _u(rng, 0.1, 1, n), _u(rng, 5, 15, n)]
            if full:
                cols += [_u(rng, 0, 0.01, n), _u(rng, 0, 0.05, n), _u(rng, 0, 1, n)]
            return np.column_stack(cols)
        return sample

    def bs_sample(rng, n):
        return np.column_stack([
            _u(rng, -1.4, 1.4, n), _u(rng, -3, 3, n), _u(rng, 0.05, 2, n),
            _u(rng, -0.3, 0.3, n), _u(rng, -1, 1, n), _u(rng, -3, 3, n),
            _u(rng, 0.2, 2, n), _u(rng, 0.05, 0.5, n), _u(rng, 5, 15, n),
            _u(rng, 1, 10, n), _u(rng, 1, 10, n), _u(rng, 0.1, 5, n)])

    def cl_sample(rng, n):
        return np.column_stack([
            _u(rng, -2, 2, n), _u(rng, -1.4, 1.4, n), _u(rng, -3, 3, n), _u(rng, -3, 3, n),
            _u(rng, 0.05, 2, n), _u(rng, -0.3, 0.3, n), _u(rng, -1, 1, n), _u(rng, -3, 3, n),
            _u(rng, 0.2, 2, n), _u(rng, 0.05, 0.5, n), _u(rng, 0.1, 1, n), _u(rng, 5, 15, n),
            _u(rng, 1, 10, n), _u(rng, 1, 10, n), _u(rng, 0.1, 5, n)])

    def sensor_sample(rng, n):
        lo, hi = _u(rng, 0, 1, n), _u(rng, 4, 5, n)
        return np.column_stack([lo + (hi - lo) * rng.uniform(0, 1, n), lo, hi])

    planar_p = (S.M, S.m, S.l, S.g)
    return {
        "planar_dynamics": (list(pd), [*z4, S.F_x, *planar_p], planar_sampler(False)),
        "planar_dynamics_full": (list(pdf), [*z4, S.F_x, *planar_p, S.I, S.c, S.k],
                                 planar_sampler(True)),
        "wheel_forces": (alloc, [S.F_bx, S.F_by, S.N_z, S.L],
                         lambda rng, k: np.column_stack([rng.uniform(-20, 20, (k, 3)),
                                                         _u(rng, 0.1, 0.5, k)])),
        "platform_force": (net, [*SP.wheel_symbols(n), S.L],
                           lambda rng, k: np.column_stack([rng.uniform(-20, 20, (k, n)),
                                                           _u(rng, 0.1, 0.5, k)])),
        "platform_motion": (list(SP.motion_expressions()), [S.F_bx, S.F_by, S.N_z, psi, S.I_z],
                            lambda rng, k: np.column_stack([rng.uniform(-20, 20, (k, 3)),
                                                            _u(rng, -4, 4, k),
                                                            _u(rng, 0.001, 1, k)])),
        "world_to_body": (list(law.body_force), [S.F_x, S.F_y, law.state[0]],
                          lambda rng, k: np.column_stack([rng.uniform(-20, 20, (k, 2)),
                                                          _u(rng, -4, 4, k)])),
        "yaw_control": ([law.moment], [*law.state, S.psi_r, *SP.YAW_P],
                        lambda rng, k: np.column_stack([
                            _u(rng, -4, 4, k), _u(rng, -20, 20, k), _u(rng, -4, 4, k),
                            _u(rng, 0.001, 1, k), _u(rng, 0.1, 50, k), _u(rng, 0.1, 3, k)])),
        "backstepping": (list(bs), [*bs_state, *bs_ref, S.M, S.m, S.g, S.K1, S.K2, S.lam],
                         bs_sample),
        "closed_loop_planar": (list(cl), [*cl_state, *cl_ref, S.M, S.m, S.l, S.g, S.K1,
                                          S.K2, S.lam], cl_sample),
        "sensor_angle": ([SP.sensor_expression(robot)], [S.V_pot, S.V_min, S.V_max],
                         sensor_sample),
    }


@pytest.fixture(scope="module")
def batch(root, tmp_path_factory):
    cdir = root / "generated" / "c"
    so = tmp_path_factory.mktemp("batch") / "libbatch.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-shared", "-fPIC", "-I", str(cdir),
                    str(HERE / "c" / "batch.c"), str(cdir / "omip_model.c"),
                    "-lm", "-o", str(so)], check=True)
    return ctypes.CDLL(str(so))


def _c(lib, name, x, n_out):
    f = getattr(lib, f"b_{name}")
    f.restype = None
    f.argtypes = [ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p]
    x = np.ascontiguousarray(x)
    out = np.empty((x.shape[0], n_out))
    f(x.shape[0], x.ctypes.data, out.ctypes.data)
    return out


def _casadi(root, name, x):
    fun = ca.Function.load(str(root / "generated" / "casadi" / f"{name}.casadi"))
    cols, k = [], 0
    for i in range(fun.n_in()):
        w = fun.size1_in(i)
        cols.append(x[:, k:k + w].T)
        k += w
    outs = fun.map(x.shape[0])(*cols)
    outs = outs if isinstance(outs, tuple) else (outs,)
    return np.vstack([np.asarray(o) for o in outs]).T


def _mp(outputs, symbols, x):
    f = sp.lambdify(symbols, outputs, "mpmath")
    with mpmath.workdps(30):
        return np.array([[float(v) for v in f(*(mpmath.mpf(float(c)) for c in row))]
                         for row in x])


@pytest.mark.parametrize("name", ["planar_dynamics", "planar_dynamics_full", "wheel_forces",
                                  "platform_force", "platform_motion", "world_to_body",
                                  "yaw_control", "backstepping", "closed_loop_planar",
                                  "sensor_angle"])
def test_sympy_casadi_c_agree(root, batch, name):
    outputs, symbols, sample = cases()[name]
    x = sample(np.random.default_rng(zlib.crc32(name.encode())), N)
    got_c = _c(batch, name, x, len(outputs))
    got_ca = _casadi(root, name, x)
    ref = np.column_stack(np.broadcast_arrays(*sp.lambdify(symbols, outputs, "numpy")(*x.T)))
    scale = np.column_stack(np.broadcast_arrays(
        *sp.lambdify(symbols, [magnitude(o) for o in outputs], "numpy")(*x.T)))
    tol = K_EPS * scale
    assert np.all(np.isfinite(ref))
    assert np.all(np.abs(got_c - ref) <= tol), name
    assert np.all(np.abs(got_ca - ref) <= tol), name
    assert np.all(np.abs(got_c - got_ca) <= tol), name
    exact = _mp(outputs, symbols, x[:N_MP])  # the 30-digit reference on a subset
    for leg in (got_c[:N_MP], got_ca[:N_MP], ref[:N_MP]):
        assert np.all(np.abs(leg - exact) <= tol[:N_MP])


def test_omip_dynamics_sympy_casadi_c_agree(root, batch):
    entries, z8 = SP.omip_expressions()
    symbols = [*z8, S.F_x, S.F_y, S.M, S.m, S.l, S.g, S.I, S.c, S.k]
    rng = np.random.default_rng(8)
    n = N
    x = np.column_stack([
        rng.uniform(-2, 2, (n, 2)), rng.uniform(-1.2, 1.2, (n, 2)), rng.uniform(-3, 3, (n, 4)),
        rng.uniform(-20, 20, (n, 2)), rng.uniform(0.2, 2, n), rng.uniform(0.05, 0.5, n),
        rng.uniform(0.1, 1, n), rng.uniform(5, 15, n), rng.uniform(0, 0.01, n),
        rng.uniform(0, 0.05, n), rng.uniform(0, 1, n)])
    val = np.column_stack(np.broadcast_arrays(*sp.lambdify(symbols, list(entries))(*x.T)))
    mag = np.column_stack(np.broadcast_arrays(
        *sp.lambdify(symbols, [magnitude(e) for e in entries])(*x.T)))
    A, b = val[:, :16].reshape(n, 4, 4), val[:, 16:]
    ref = np.linalg.solve(A, b[:, :, None])[:, :, 0]
    Ainv = np.abs(np.linalg.inv(A))
    bound = K_SOLVE * np.einsum("nij,nj->ni", Ainv, mag[:, 16:] + np.einsum(
        "nij,nj->ni", mag[:, :16].reshape(n, 4, 4), np.abs(ref)))
    got_c = _c(batch, "omip_dynamics", x, 4)
    got_ca = _casadi(root, "omip_dynamics", x)
    worst = max(np.max(np.abs(got_c - ref) / bound), np.max(np.abs(got_ca - ref) / bound))
    assert worst <= 1.0, worst
