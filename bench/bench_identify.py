"""Grey-box identification: coverage of the 95 % intervals over seeds, and the fit's time.

Synthetic logs from the virtual experiment (LQR from a tilt of 0.1 and 0.05 rad, the
robot's noise and 10-bit ADC, both potentiometers biased by 0.01 rad, exact gyro and
encoders), each fitted for :data:`omip.studies.identify.DEFAULT_ESTIMATE` starting from the
robot file's values. Prints, per parameter, in how many seeds the interval held the truth,
and the time of a fit of a 5 s and a 20 s log.

    .venv/bin/python bench/bench_identify.py [SEEDS]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from omip import Hardware, Initial, Params, read_log, run_experiment, write_log
from omip.studies.identify import DEFAULT_ESTIMATE, fit

BIAS = 0.01


def truth() -> dict[str, float]:
    """The virtual robot's values of the estimated parameters."""
    plant = Hardware().plant(Params.paper())
    return {"l": plant.l, "I": plant.I, "c": plant.c, "k": plant.k, "bias_alpha": BIAS,
            "bias_beta": BIAS}


def synthetic_log(folder: Path, seed: int, duration: float) -> Path:
    """A log of the virtual robot balancing from a tilt, noise and bias on."""
    sim = run_experiment(initial=Initial.paper(alpha0=0.1, beta0=0.05), duration=duration,
                         hardware=Hardware(seed=seed, bias=BIAS), controller="lqr")
    return write_log(sim, folder / f"seed{seed}.csv")


def main(seeds: int = 20) -> None:
    """Fit ``seeds`` logs of 5 s and one of 20 s; print the coverage and the times."""
    want = truth()
    held = dict.fromkeys(DEFAULT_ESTIMATE, 0)
    called = dict.fromkeys(DEFAULT_ESTIMATE, 0)
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(1, seeds + 1):
            log = read_log(synthetic_log(Path(tmp), seed, 5.0))
            start = time.perf_counter()
            f = fit(log, Params.paper())
            times.append(time.perf_counter() - start)
            for j, name in enumerate(f.names):
                if f.identifiable[j]:
                    called[name] += 1
                    lo, hi = f.interval95[j]
                    held[name] += int(lo <= want[name] <= hi)
        long = read_log(synthetic_log(Path(tmp), 99, 20.0))
        start = time.perf_counter()
        fit(long, Params.paper())
        long_time = time.perf_counter() - start
    print(f"{'parameter':>12}  identifiable  interval held the truth  (of {seeds} seeds)")
    for name in DEFAULT_ESTIMATE:
        print(f"{name:>12}  {called[name]:>12}  {held[name]:>23}")
    print(f"fit of a 5 s log: median {np.median(times):.1f} s, max {max(times):.1f} s")
    print(f"fit of a 20 s log: {long_time:.1f} s")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
