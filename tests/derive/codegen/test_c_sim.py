"""The generated C closed-loop simulator, built by its Makefile target, runs the paper's
Tables 1-2 scenario on both plants and writes a clean CSV."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("make") is None,
                                reason="needs gcc and make")


@pytest.fixture(scope="module")
def sim(root, tmp_path_factory):
    work = tmp_path_factory.mktemp("csim") / "c"
    shutil.copytree(root / "generated" / "c", work)
    res = subprocess.run(["make", "-s", "sim"], cwd=work, capture_output=True, text=True,
                         check=False)
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
    return work / "omip_sim"


@pytest.mark.parametrize("plant", ["decoupled", "coupled"])
def test_scenario_runs_clean(sim, tmp_path, plant):
    out = tmp_path / "run.csv"
    res = subprocess.run([str(sim), str(out), plant], capture_output=True, text=True,
                         check=False)
    assert res.returncode == 0, res.stderr
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert len(data) == 2001
    assert data["t"][-1] == pytest.approx(20.0)
    for name in data.dtype.names:
        assert np.all(np.isfinite(data[name])), name
    assert np.all(data["status"] == 0)
    assert abs(data["alpha"][-1]) < 1e-9
    assert abs(data["beta"][-1]) < 1e-9
    assert data["alpha"][0] == pytest.approx(0.2)
    assert data["beta"][0] == pytest.approx(0.1)
    assert np.all((data["lhat_x"] >= 0.05) & (data["lhat_x"] <= 2.0))
    # the paper's loop leaves the platform moving (see VERIFICATION.md)
    assert data["xdot"][-1] > 0.5


def test_unwritable_output_is_an_error(sim, tmp_path):
    res = subprocess.run([str(sim), str(tmp_path / "no" / "such" / "dir.csv")],
                         capture_output=True, text=True, check=False)
    assert res.returncode == 2
    assert "cannot write" in res.stderr
