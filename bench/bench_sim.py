"""Benchmark of the 20 s scenario through omip's Python API. Prints only.

Run: ``.venv/bin/python bench/bench_sim.py``. In one run, side by side, the same closed loop
(both planes, adaptive backstepping, three wheels, Tables 1-2, l^(0) = 0.5 m):

* ``omip.run.simulation.simulate``: adaptive Dormand-Prince 5(4), rtol 1e-9, compiled with gcc
  (the whole run in one call of a C loop; the time of that call and the Python around it
  are printed, beside the older chunked path), and its fixed-step RK4 (1 ms, one mapaccum
  call);
* scipy ``solve_ivp`` (RK45) on a right-hand side lambdified from the SymPy derivation;
* one CasADi ``cvodes`` integrator call on the same CasADi right-hand side (rtol 1e-9, the
  same output count as omip's adaptive run).

The methods are timed side by side in rounds (each once or more per round, the least time
of each over all rounds), so the machine's noise falls on all of them alike. Each method's
final state is compared with a tight reference (DOP853, rtol 1e-12); the targets are >= 300x
solve_ivp and >= 10x cvodes with every final state within 1e-6.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from derive.codegen import spec as SP
from derive.model import symbols as S
from omip.core import artifacts
from omip.core.params import Initial, Params
from omip.model.layout import param_layout, param_vector
from omip.model.loop import LoopSpec
from omip.run.simulation import simulate

DURATION = 20.0
NAMES = artifacts.state_order("closed_loop")


def best_of(fn, repeat=5, budget=0.5):
    """The least time of ``fn`` over at least ``repeat`` calls and ``budget`` seconds."""
    times = []
    while len(times) < repeat or sum(times) < budget:
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def side_by_side(fns: dict, rounds=9, budget=0.05):
    """Each of ``fns`` timed in every one of ``rounds`` rounds: the least time of each.

    In a round every method runs for at least ``budget`` seconds (at least once), one after
    the other, so the machine's slow and quiet spells fall on all of them alike.
    """
    best, outs = dict.fromkeys(fns, float("inf")), {}
    for _ in range(rounds):
        for name, fn in fns.items():
            t, outs[name] = best_of(fn, repeat=1, budget=budget)
            best[name] = min(best[name], t)
    return best, outs


def lambdified_rhs(params: Params):
    """The closed loop from the SymPy expressions, lambdified to numpy (no CasADi)."""
    (xdd, add), syms = SP.planar_expressions(False)
    (force, lhat_dot, _, _), state, ref = SP.backstepping_expressions()
    num = {S.M: params.M, S.m: params.m, S.g: params.g, S.K1: params.K1, S.K2: params.K2,
           S.lam: params.lam, **dict.fromkeys(ref, 0)}
    plant = sp.lambdify([*syms[:4], S.F_x, S.l], [xdd.subs(num), add.subs(num)], "math")
    ctrl = sp.lambdify(list(state), [force.subs(num), lhat_dot.subs(num)], "math")
    inv3 = 1 / np.sqrt(3.0)

    def rhs(_t, z):
        x, y, a, b, xd, yd, ad, bd, lx, ly = z[:10]  # then the outer-loop filter and the
        # heading: both at rest at zero in this scenario (no outer loop, psi_r = 0: N_z = 0)
        fx, lxd = ctrl(a, ad, lx)
        fy, lyd = ctrl(b, bd, ly)
        f123 = (-fx * 2 / 3, fx / 3 + fy * inv3, fx / 3 - fy * inv3)  # Eqs. 17-20, 1/sqrt3
        fx = -f123[0] + (f123[1] + f123[2]) / 2  # back through the platform
        fy = (f123[1] - f123[2]) * np.sqrt(3.0) / 2
        xdd_, add_ = plant(x, a, xd, ad, fx, params.l)
        ydd_, bdd_ = plant(y, b, yd, bd, fy, params.l)
        return [xd, yd, ad, bd, xdd_, ydd_, add_, bdd_, lxd, lyd, *([0.0] * (len(z) - 10))]

    return rhs


def main() -> None:
    params, ini = Params.paper(), Initial.paper()
    z0, p = ini.vector(), param_vector(params)
    spec = LoopSpec("decoupled", "adaptive")
    z, P = ca.SX.sym("z", len(NAMES)), ca.SX.sym("P", param_layout().size)
    dz = spec.rhs(z, P)[0]
    f = ca.Function("f", [z, P], [dz])
    ref = solve_ivp(lambda _t, x: np.asarray(f(x, p)).ravel(), (0, DURATION), z0,
                    method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]

    simulate(params, ini)  # build, compile and cache once
    t_rk4, sim4 = best_of(lambda: simulate(params, ini, method="rk4"), repeat=3)
    e_rk4 = np.max(np.abs(np.array([sim4.x[n][-1] for n in NAMES]) - ref))

    # where the time of one adaptive run goes: the compiled call itself, the rest is Python
    from omip.run import simulation  # noqa: PLC0415

    driver = simulation._run_driver("decoupled", "adaptive", True)
    z_0 = np.array(ini.vector())
    Q = np.array([DURATION, 1e-9, 1e-11, 0.5])
    p_np = np.asarray(p, dtype=float)

    def call():
        w = np.zeros(3 + 2 * len(z_0))
        w[1], w[3:3 + len(z_0)] = 1e-3, z_0
        return driver(w, Q, p_np, simulation.RUN_CAPACITY, simulation.MAX_STEPS, start=True)

    rhs = lambdified_rhs(params)
    sim = simulate(params, ini)
    grid = np.linspace(0, DURATION, len(sim.t))
    cv = ca.integrator("cv", "cvodes", {"x": z, "p": P, "ode": dz}, 0.0, grid[1:],
                       {"abstol": 1e-11, "reltol": 1e-9})
    best, outs = side_by_side({
        "omip": lambda: simulate(params, ini),
        "call": call,
        "chunk": lambda: simulation._dopri("decoupled", "adaptive", True, z_0, p, DURATION,
                                           (1e-9, 1e-11, 0.5), chunked=True),
        "ivp": lambda: solve_ivp(rhs, (0, DURATION), z0, rtol=1e-9, atol=1e-11,
                                 t_eval=np.linspace(0, DURATION, 2001)),
        "cvodes": lambda: cv(x0=z0, p=p)})
    t_omip, t_call, t_chunk, t_ivp, t_cv = (best[k] for k in ("omip", "call", "chunk", "ivp",
                                                             "cvodes"))
    sim, sol, res = outs["omip"], outs["ivp"], outs["cvodes"]
    e_omip = np.max(np.abs(np.array([sim.x[n][-1] for n in NAMES]) - ref))
    e_ivp = np.max(np.abs(sol.y[:, -1] - ref))
    e_cv = np.max(np.abs(np.asarray(res["xf"])[:, -1] - ref))

    print(f"omip.simulate dopri5 ({len(sim.t)} points):        {t_omip * 1e3:8.2f} ms, "
          f"final-state error {e_omip:.1e}")
    print(f"omip.simulate rk4 (1 ms, one mapaccum call): {t_rk4 * 1e3:8.2f} ms, "
          f"final-state error {e_rk4:.1e}")
    print(f"solve_ivp RK45 on lambdified SymPy RHS:      {t_ivp * 1e3:8.2f} ms, "
          f"final-state error {e_ivp:.1e}")
    print(f"CasADi cvodes, one call ({len(sim.t)} outputs):     {t_cv * 1e3:8.2f} ms, "
          f"final-state error {e_cv:.1e}")
    print(f"  of which the one compiled call {t_call * 1e3:.3f} ms; Python around it "
          f"{(t_omip - t_call) * 1e3:.3f} ms ({(t_omip - t_call) / t_omip:.0%}); the chunked "
          f"path (32 attempts per call) {t_chunk * 1e3:.3f} ms for the same steps")
    print(f"ratio solve_ivp / omip = {t_ivp / t_omip:5.1f}x (target >= 300x)")
    print(f"ratio cvodes / omip    = {t_cv / t_omip:5.1f}x (target >= 10x)")
    ok = max(e_omip, e_rk4, e_ivp, e_cv) < 1e-6
    print(f"all final states within 1e-6 of the DOP853 reference: {ok}")

    # each adaptive method at its loosest tolerance that still meets 1e-6
    def loosest(run):
        for rtol in (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
            t_run, err = run(rtol)
            if err < 1e-6:
                return rtol, t_run, err
        return None, float("nan"), float("nan")

    def omip_at(rtol):
        simulate(params, ini, rtol=rtol, atol=rtol * 1e-2)
        t_run, out = best_of(lambda: simulate(params, ini, rtol=rtol, atol=rtol * 1e-2))
        return t_run, np.max(np.abs(np.array([out.x[n][-1] for n in NAMES]) - ref))

    def cvodes_at(rtol):
        integ = ca.integrator("cv", "cvodes", {"x": z, "p": P, "ode": dz}, 0.0, grid[1:],
                              {"abstol": rtol * 1e-2, "reltol": rtol})
        t_run, out = best_of(lambda: integ(x0=z0, p=p))
        return t_run, np.max(np.abs(np.asarray(out["xf"])[:, -1] - ref))

    r_o, t_o, e_o = loosest(omip_at)
    r_c, t_c, e_c = loosest(cvodes_at)
    print(f"loosest rtol meeting 1e-6: omip {r_o:g} ({t_o * 1e3:.2f} ms, error {e_o:.1e}), "
          f"cvodes {r_c:g} ({t_c * 1e3:.2f} ms, error {e_c:.1e}): ratio {t_c / t_o:.1f}x")


if __name__ == "__main__":
    main()
