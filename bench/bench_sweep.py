"""Sweep throughput: the local thread pool against a local Dask cluster, side by side.

Not a test: prints, asserts nothing. Runs the same random sweep (the Monte Carlo mix, one
controller) into fresh directories on this machine's thread pool (one thread per core) and on
a ``distributed.LocalCluster`` of 2 single-threaded worker processes, one after the other in
each of ``--rounds`` rounds, so the machine's slow and quiet spells fall on both alike; it
prints runs per second of each in every round, the best of each and their ratio (target of
the speed issue: Dask at least 85 % of the thread pool on 1e5 runs). The kernels are built
before any clock starts: here, and on every worker (each builds its own).

Usage: ``.venv/bin/python bench/bench_sweep.py [--runs 100000] [--chunk 2000] [--rounds 2]``
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from omip.studies import sweeps as S  # noqa: E402


def _timed(spec: S.SweepSpec, out: Path, **kw) -> float:
    start = time.perf_counter()
    S.sweep(spec, out, **kw)
    return spec.size / (time.perf_counter() - start)


def main() -> int:
    """Measure and print both throughputs and their ratio."""
    from distributed import Client, LocalCluster  # noqa: PLC0415

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100_000)
    ap.add_argument("--chunk", type=int, default=2000)
    ap.add_argument("--controller", default="adaptive")
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    spec = S.SweepSpec(controllers=(args.controller,), runs=args.runs, chunk=args.chunk)
    warm = S.SweepSpec(controllers=(args.controller,), runs=4, chunk=1).to_json()
    print(f"sweep of {args.runs} runs ({args.controller}, chunks of {args.chunk}):")
    local = dask = 0.0
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        S.run_chunk(warm, args.controller, 0, 1)
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            client.run(S.run_chunk, warm, args.controller, 0, 1)  # on every worker
            for k in range(args.rounds):
                here = _timed(spec, tmp / f"local{k}")
                there = _timed(spec, tmp / f"dask{k}", client=client)
                print(f"  round {k + 1}: thread pool {here:6.0f} runs/s, Dask {there:6.0f} "
                      f"runs/s ({there / here:.2f}x)")
                local, dask = max(local, here), max(dask, there)
        a, b = S.load(tmp / "local0")[1], S.load(tmp / "dask0")[1]
        same = all((a[c][k] == b[c][k]).all() for c in spec.controllers for k in S.COLUMNS)
    print(f"  local thread pool, best: {local:8.0f} runs/s")
    print(f"  Dask, 2 workers x 1 thread, best: {dask:8.0f} runs/s = {dask / local:.2f}x the "
          f"pool (target >= 0.85x); results identical: {same}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
