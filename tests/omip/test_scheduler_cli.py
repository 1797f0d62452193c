"""``omip sweep --scheduler`` and ``omip compare --scheduler`` against a real Dask scheduler
and workers started on 127.0.0.1, the command run as a user runs it (a subprocess, no default
client anywhere): the cluster's numbers are the local ones."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from omip.studies import sweeps as S
from tests.omip.studies.test_sweeps import _same

pytestmark = pytest.mark.slow


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def scheduler(root, tmp_path_factory):
    """The address of a ``dask scheduler`` with two single-threaded ``dask worker`` processes."""
    pytest.importorskip("distributed")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    log = tmp_path_factory.mktemp("dask")
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                               "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              cwd=root, stdout=(log / "s.out").open("w"), stderr=subprocess.STDOUT,
                              start_new_session=True)]
    procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                   "--nworkers", "2", "--nthreads", "1", "--no-dashboard"],
                                  cwd=root, stdout=(log / "w.out").open("w"),
                                  stderr=subprocess.STDOUT, start_new_session=True))
    try:
        from distributed import Client  # noqa: PLC0415

        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(address, timeout=5, set_as_default=False) as c:
                    if len(c.scheduler_info()["workers"]) == 2:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                pytest.fail("the local Dask scheduler and workers did not come up: "
                            + (log / "w.out").read_text()[-2000:])
            time.sleep(0.5)
        yield address
    finally:  # a graceful Dask shutdown takes seconds; the tests are done with it
        for p in procs[::-1]:
            os.killpg(p.pid, signal.SIGKILL)  # the nanny's worker processes with it
        for p in procs:
            p.wait(timeout=30)


def _omip(root, *argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "omip", *argv], cwd=root, capture_output=True,
                          text=True, check=False, timeout=900)


def test_sweep_on_the_scheduler_gives_the_local_numbers(root, scheduler, tmp_path):
    args = ["sweep", "--random", "40", "--seed", "3", "--controller", "lqr", "--controller",
            "adaptive", "--chunk", "10", "--no-progress"]
    there = _omip(root, *args, "--out", str(tmp_path / "dask"), "--scheduler", scheduler)
    assert there.returncode == 0, there.stderr
    here = _omip(root, *args, "--out", str(tmp_path / "local"))
    assert here.returncode == 0, here.stderr
    assert _same(S.load(tmp_path / "dask")[1], S.load(tmp_path / "local")[1])


def test_compare_on_the_scheduler_gives_the_local_monte_carlo(root, scheduler, tmp_path):
    args = ["compare", "--runs", "20", "--duration", "2", "--nmpc-runs", "1", "--no-progress"]
    there = _omip(root, *args, "--out", str(tmp_path / "dask"), "--scheduler", scheduler)
    assert there.returncode == 0, there.stderr
    here = _omip(root, *args, "--out", str(tmp_path / "local"))
    assert here.returncode == 0, here.stderr
    mc = [json.loads((tmp_path / d / "metrics.json").read_text())["robustness"]["monte_carlo"]
          for d in ("dask", "local")]
    assert mc[0] == mc[1]
