"""Benchmark of the Monte Carlo batch simulation. Prints only.

Run: ``.venv/bin/python bench/bench_mc.py``. In one run, on the same scenarios (plant l, M, m
within +-50 %, saturated wheels, Table 2 start, 10 s):

* omip's batch: ``omip.studies.robustness.monte_carlo`` (sampling, the compiled step in
  ``omip.run.batch``'s C loop on every core, classification);
* the same batch with the vectorized kernel of ``omip.run.simd`` (``kernel="simd"``: several
  runs per instruction, its own sine and cosine), beside the CasADi kernel above;
* one CasADi ``cvodes`` integrator call per scenario on the continuous closed loop of the
  same controller (rtol 1e-8), the per-scenario baseline;
* for reference, ``omip.run.simulation`` on that continuous loop, one scenario per call.

Targets: >= 3x the scenarios per second of the cvodes baseline; the default sweep
(3000 runs x 5 controllers) under 2 minutes; the simd kernel >= 12,000 scenarios/s and >= 3x
the CasADi kernel measured in the same run. Both sides are the best of ``REPEAT`` timings.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from omip.core import artifacts
from omip.core.params import Initial, Params
from omip.model.controllers import CONTROLLERS
from omip.model.designs import gains_for
from omip.model.layout import param_layout, param_vector
from omip.model.loop import LoopSpec
from omip.run import montecarlo as MC
from omip.run import simd
from omip.run.simulation import simulate
from omip.studies import robustness as R

N = 3000  # the default sweep size
REPEAT = 3  # both sides: best of REPEAT (the machine is shared and noisy)


def cvodes_rate(controller: str, n: int) -> float:
    spec = LoopSpec("decoupled", controller)
    z = ca.SX.sym("z", len(artifacts.state_order("closed_loop")))
    P = ca.SX.sym("P", param_layout().size)
    integ = ca.integrator("cv", "cvodes", {"x": z, "p": P, "ode": spec.rhs(z, P)[0]}, 0.0,
                          MC.DURATION, {"abstol": 1e-10, "reltol": 1e-8})
    rng = np.random.default_rng(1)
    nominal = Params.paper()
    z0 = Initial.paper(lhat0=nominal.l).vector()
    ps = []
    for f in rng.uniform(0.5, 1.5, size=(n, 3)):
        plant = nominal.with_(l=nominal.l * f[0], M=nominal.M * f[1], m=nominal.m * f[2])
        ps.append(param_vector(plant, saturate=True, controller_params=nominal,
                               controller=controller, lqr=gains_for(controller, nominal)))
    best = float("inf")
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        for p in ps:
            integ(x0=z0, p=p)
        best = min(best, time.perf_counter() - t0)
    return n / best


def simulate_rate(controller: str, n: int) -> float:
    """omip.simulate (continuous loop, compiled adaptive steps) one scenario at a time."""
    rng = np.random.default_rng(1)
    nominal = Params.paper()
    ini = Initial.paper(lhat0=nominal.l)
    plants = [nominal.with_(l=nominal.l * f[0], M=nominal.M * f[1], m=nominal.m * f[2])
              for f in rng.uniform(0.5, 1.5, size=(n, 3))]
    simulate(plants[0], ini, controller=controller, duration=MC.DURATION, saturate=True,
             controller_params=nominal, rtol=1e-8, atol=1e-10)
    t0 = time.perf_counter()
    for plant in plants:
        simulate(plant, ini, controller=controller, duration=MC.DURATION, saturate=True,
                 controller_params=nominal, rtol=1e-8, atol=1e-10)
    return n / (time.perf_counter() - t0)


def batch_rate(controller: str, kernel: str) -> float:
    """omip.studies.robustness.monte_carlo of N runs with ``kernel``: the best of REPEAT."""
    R.monte_carlo(controller, runs=MC.BATCH, kernel=kernel)  # compile once
    el = float("inf")
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        R.monte_carlo(controller, runs=N, kernel=kernel)
        el = min(el, time.perf_counter() - t0)
    return N / el


def main() -> None:
    total = 0.0
    print(f"omip.run.simd lanes on this CPU: {simd.best_lanes()}")
    for controller in CONTROLLERS:
        ours = batch_rate(controller, "casadi")
        wide = batch_rate(controller, "simd")
        total += N / ours
        base = cvodes_rate(controller, 200)
        cont = simulate_rate(controller, 200)
        print(f"{controller:>20}: omip batch {ours:8.0f} scenarios/s, cvodes per scenario "
              f"{base:7.0f} scenarios/s: ratio {ours / base:5.1f}x (target >= 3x); "
              f"continuous omip.simulate per scenario {cont:6.0f}/s ({cont / base:.1f}x)")
        print(f"{'':>20}  simd kernel {wide:8.0f} scenarios/s (target >= 12000), "
              f"{wide / ours:4.2f}x the CasADi kernel (target >= 3x)")
    print(f"default sweep estimate (3000 runs x {len(CONTROLLERS)} controllers): "
          f"{total * 3000 / N:.0f} s of Monte Carlo (target: whole compare < 120 s)")
    t0 = time.perf_counter()
    R.study(runs=3000, progress=False)
    print("measured: robustness study with 3000 runs per controller "
          f"{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
