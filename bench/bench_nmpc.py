"""Benchmark of the NMPC's time per sample, compiled and in Python, side by side. Prints only.

Run: ``.venv/bin/python bench/bench_nmpc.py``. In one run, for horizons 20, 30 and 50: the NMPC
of ``omip.model.nmpc`` (real-time iteration, one QP per sample) on its own model (coupled 3-D
plant, the true state, Table 2's start, wheels bounded at 2 N, 100 Hz, 10 s), compiled
(``omip.run.rti``: the whole run one C call, HPIPM's C interface) and in Python (the reference:
``casadi.conic`` with each QP solver shipped with CasADi that it can use; only HPIPM is
compiled). Per row: the median, 99th percentile and maximum time per sample after the first,
the first (warm-up) sample, how many samples took longer than the 10 ms period, whether the run
held its bounds, and the Python path's median over the compiled one's at the same horizon.
Then, per horizon, the compiled QP alone with and without its unconstrained shortcut (HPIPM on
every QP), from the controller's own statistics along the same start, and how many samples the
shortcut answered. Last, the virtual experiment (the robot's sensors, motors and delay)
compiled, warm-up included, and one NMPC Monte Carlo run's wall time per core.

Targets of the compiled-NMPC issue, at horizon 30: median at most 0.2 ms, maximum at most 2 ms,
at least 7x faster than the Python path; no sample over the period in the virtual experiment.
"""

from __future__ import annotations

import time

import numpy as np

from omip.core import artifacts
from omip.core.params import Initial, Params
from omip.model.nmpc import QP_SOLVERS, Nmpc, NmpcOptions
from omip.run import montecarlo, rti, sampled
from omip.run.experiment import Hardware

HORIZONS = (20, 30, 50)
DURATION = 10.0


def _row(label: str, sim) -> tuple[str, float]:
    s = sampled.nmpc_summary(sim)
    times = np.asarray(sim.meta["nmpc"]["solve_times"][1:])
    bad = s["wheel_force_violations"] + s["angle_violations"]
    line = (f"{label:>17} {s['horizon']:>4} {1e3 * s['solve_time_median']:>9.3f} "
            f"{1e3 * np.percentile(times, 99):>8.3f} {1e3 * s['solve_time_max']:>8.3f} "
            f"{1e3 * s['solve_time_first']:>9.2f} {s['samples_over_period']:>10} {bad:>10} "
            f"{'-' if sim.event is None else sim.event.kind:>6}")
    return line, s["solve_time_median"]


def _qp_alone(params: Params, horizon: int) -> str:
    """The compiled QP's time per sample with the shortcut and with HPIPM on every QP."""
    mpc = Nmpc(params, 0.01, NmpcOptions(horizon=horizon))
    times, answered = {}, 0
    start, closed = Initial.paper().vector(), artifacts.state_order("closed_loop")
    for shortcut in (True, False):
        c = rti.CompiledNmpc(mpc)
        c.shortcut = shortcut
        state = np.array([start[closed.index(n)] for n in artifacts.state_order("omip")])
        qp = []
        for k in range(round(DURATION / 0.01)):
            c(state, 0.0, 0.0, 0.01 * k)
            stats = c.stats()
            qp.append(stats["qp"])
            answered += shortcut and stats["unconstrained"]
            state = c.guess()[10:18]  # the model's next state
        times[shortcut] = 1e6 * np.asarray(qp[1:])
    on, off = times[True], times[False]
    return (f"{'':>17} {horizon:>4} {np.median(on):>12.1f} / {on.max():>7.1f} "
            f"{np.median(off):>18.1f} / {off.max():>7.1f} {answered:>16} of {len(on) + 1}")


def main() -> None:
    params = Params.paper(force_max=2.0)
    print(f"{'engine / solver':>17} {'N':>4} {'median ms':>9} {'p99 ms':>8} {'max ms':>8} "
          f"{'first ms':>9} {'over 10 ms':>10} {'violations':>10} {'event':>6} python/compiled")
    for horizon in HORIZONS:
        medians = {}
        for engine, solver in [("compiled", "hpipm"), *(("python", q) for q in QP_SOLVERS)]:
            sim = sampled.run("nmpc", params, Initial.paper(), hardware=Hardware.ideal(2.0),
                              duration=DURATION, sensing="true", saturate=False,
                              nmpc=NmpcOptions(horizon=horizon, qp_solver=solver),
                              nmpc_engine=engine)
            line, medians[engine, solver] = _row(f"{engine} {solver}", sim)
            ratio = medians[engine, solver] / medians["compiled", "hpipm"]
            print(line, f"{ratio:>8.1f}x" if engine == "python" else "", flush=True)
    print(f"{'QP alone, us':>17} {'N':>4} {'shortcut median / max':>22} "
          f"{'HPIPM every QP median / max':>28} {'answered by the shortcut':>25}")
    for horizon in HORIZONS:
        print(_qp_alone(params, horizon), flush=True)
    sim = sampled.run("nmpc", Params.paper(), Initial.paper(), duration=DURATION)
    line, _ = _row("virtual compiled", sim)
    print(line, "(the robot's sensors, motors, delay)")
    montecarlo.nmpc_chunk(3000, 1, 0, 2)  # builds and loads the library
    start = time.perf_counter()
    montecarlo.nmpc_chunk(3000, 1, 0, 40)
    per_run = (time.perf_counter() - start) / 40
    print(f"NMPC Monte Carlo: {per_run:.3f} s per run of {montecarlo.DURATION:g} s on all cores; "
          f"3,000 runs take about {3000 * per_run / 60:.1f} min")


if __name__ == "__main__":
    main()
