"""Grey-box identification: coverage of the 95 % intervals over seeds, and the fit's time.

Synthetic logs from the virtual experiment (LQR, the robot's noise and 10-bit ADC, both
potentiometers biased by 0.01 rad, exact gyro and encoders), each fitted for
:data:`omip.studies.identify.DEFAULT_ESTIMATE` starting from the robot file's values, in two
scenarios: the rod let go from a tilt of 0.1 and 0.05 rad at heading 0 (``tilt``), and the
same from a heading of 0.7 rad that the heading law turns back to 0, the motors at their
limit for a few periods (``turn``). Prints, per scenario and parameter, in how many seeds
the verdict called it identifiable and in how many of those its interval held the truth,
and the time of a fit of a 5 s and a 20 s log.

    .venv/bin/python bench/bench_identify.py [SEEDS [FIRST]]

The seeds are FIRST, FIRST + 1, ... (1 by default): a choice made on seeds 1-20 (the fit's
window) is checked on others with FIRST = 21.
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

SCENARIOS = {"tilt": Initial.paper(alpha0=0.1, beta0=0.05),
             "turn": Initial.paper(alpha0=0.1, beta0=0.05, psi0=0.7)}
"""The runs the logs are of."""


def truth() -> dict[str, float]:
    """The virtual robot's values of the estimated parameters."""
    plant = Hardware().plant(Params.paper())
    return {"l": plant.l, "I": plant.I, "c": plant.c, "k": plant.k, "bias_alpha": BIAS,
            "bias_beta": BIAS}


def synthetic_log(folder: Path, seed: int, duration: float, scenario: str = "tilt") -> Path:
    """A log of the virtual robot balancing in ``scenario``, noise and bias on."""
    sim = run_experiment(initial=SCENARIOS[scenario], duration=duration,
                         hardware=Hardware(seed=seed, bias=BIAS), controller="lqr")
    return write_log(sim, folder / f"{scenario}-seed{seed}.csv")


def coverage(folder: Path, scenario: str, seeds: range) -> tuple[dict, dict, list]:
    """Per parameter, the seeds it was called identifiable in and those its interval held."""
    want = truth()
    held = dict.fromkeys(DEFAULT_ESTIMATE, 0)
    called = dict.fromkeys(DEFAULT_ESTIMATE, 0)
    times = []
    for seed in seeds:
        log = read_log(synthetic_log(folder, seed, 5.0, scenario))
        start = time.perf_counter()
        f = fit(log, Params.paper())
        times.append(time.perf_counter() - start)
        for j, name in enumerate(f.names):
            if f.identifiable[j]:
                called[name] += 1
                lo, hi = f.interval95[j]
                held[name] += int(lo <= want[name] <= hi)
    return called, held, times


def main(seeds: int = 20, first: int = 1) -> None:
    """Fit ``seeds`` logs of 5 s per scenario and one of 20 s; print coverage and times."""
    with tempfile.TemporaryDirectory() as tmp:
        results = {s: coverage(Path(tmp), s, range(first, first + seeds)) for s in SCENARIOS}
        long = read_log(synthetic_log(Path(tmp), 99, 20.0))
        start = time.perf_counter()
        fit(long, Params.paper())
        long_time = time.perf_counter() - start
    print(f"{seeds} seeds from {first}: identifiable / interval held the truth")
    print(f"{'parameter':>12}" + "".join(f"  {s:>14}" for s in SCENARIOS))
    for name in DEFAULT_ESTIMATE:
        cells = "".join(f"  {results[s][0][name]:>6} / {results[s][1][name]:>5}"
                        for s in SCENARIOS)
        print(f"{name:>12}{cells}")
    times = results["tilt"][2]
    print(f"fit of a 5 s log (tilt): median {np.median(times):.1f} s, max {max(times):.1f} s")
    print(f"fit of a 20 s log: {long_time:.1f} s")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
