"""Benchmark of the NMPC's solve time per sample against the control period. Prints only.

Run: ``.venv/bin/python bench/bench_nmpc.py``. In one run, side by side, the NMPC of
``omip.model.nmpc`` (real-time iteration, one QP per sample) on its own model (coupled 3-D plant,
the true state, Table 2 start, wheels bounded at 2 N, 100 Hz, 10 s) for each QP solver
shipped with CasADi that it can use and a few horizons: the median and the maximum solve
time after the first sample, the first (warm-up) sample, how many samples took longer than
the 10 ms period, and whether the run held its bounds.
"""

from __future__ import annotations

from omip.core.params import Initial, Params
from omip.model.nmpc import QP_SOLVERS, NmpcOptions
from omip.run import sampled
from omip.run.experiment import Hardware

HORIZONS = (20, 30, 50)
DURATION = 10.0


def main() -> None:
    params = Params.paper(force_max=2.0)
    print(f"{'solver':>8} {'N':>4} {'median ms':>10} {'max ms':>8} {'first ms':>9} "
          f"{'over 10 ms':>10} {'violations':>10} event")
    for solver in QP_SOLVERS:
        for horizon in HORIZONS:
            sim = sampled.run("nmpc", params, Initial.paper(), hardware=Hardware.ideal(2.0),
                              duration=DURATION, sensing="true", saturate=False,
                              nmpc=NmpcOptions(horizon=horizon, qp_solver=solver))
            s = sampled.nmpc_summary(sim)
            bad = s["wheel_force_violations"] + s["angle_violations"]
            print(f"{solver:>8} {horizon:>4} {1e3 * s['solve_time_median']:>10.2f} "
                  f"{1e3 * s['solve_time_max']:>8.2f} {1e3 * s['solve_time_first']:>9.1f} "
                  f"{s['samples_over_period']:>10} {bad:>10} "
                  f"{'-' if sim.event is None else sim.event.kind}", flush=True)


if __name__ == "__main__":
    main()
