"""`omip compare` and the robustness study, on small Monte Carlo sizes."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from omip.model.controllers import ALL_CONTROLLERS, CONTROLLERS
from omip.run import batch
from omip.run import montecarlo as MC
from omip.studies import robustness as R
from tests.values import exit_status


def test_wilson_interval_and_rule_of_three():
    assert MC.failure_interval(0, 3000) == (0.0, 0.001)
    lo, hi = MC.failure_interval(30, 3000)
    assert lo < 0.01 < hi
    assert lo == pytest.approx(0.00701, abs=1e-4)
    assert hi == pytest.approx(0.01425, abs=1e-4)


def test_monte_carlo_is_reproducible_and_classifies_every_run():
    a = R.monte_carlo("adaptive", runs=300, seed=7)
    b = R.monte_carlo("adaptive", runs=300, seed=7)
    assert a == b
    assert sum(a["counts"].values()) == 300
    assert set(a["counts"]) == set(MC.CLASSES)
    assert a["failure_rate"] == pytest.approx(1 - a["counts"]["ok"] / 300)


def test_batched_runs_equal_single_runs():
    """The compiled batch gives the same final state as one run at a time."""
    ini = MC.Initial.paper(lhat0=0.3)
    w0 = np.repeat(MC.sample_state(ini)[:, None], 3, axis=1)
    p = MC.Params.paper()
    P = np.stack([MC.param_vector(p.with_(l=l), saturate=True, controller_params=p,
                                  controller="lqr", lqr=MC.gains_for("lqr", p))
                  for l in (0.2, 0.3, 0.4)], axis=1)
    H = np.repeat(np.array(MC.hardware_vector(0.0, 0))[:, None], 3, axis=1)
    noise = np.zeros((2, 3 * round(MC.DURATION / MC.sample_time())))
    batch, _ = MC.evaluate("lqr", w0, P, H, noise, None)
    for k in range(3):
        one, _ = MC.evaluate("lqr", w0[:, [k]], P[:, [k]], H[:, [k]],
                             noise[:, : round(MC.DURATION / MC.sample_time())], None)
        np.testing.assert_array_equal(batch[:, k], one[:, 0])


@pytest.mark.parametrize("controller", ["adaptive", "backstepping-outer"])
def test_compiled_batch_loop_equals_casadi_mapaccum(controller):
    """omip.run.batch's C loop gives what CasADi's own mapaccum of the step gives, on noisy runs
    with delay and bias, one of which falls (a large initial angle), whatever the chunking; and
    both report progress at the same runs."""
    samples = round(MC.DURATION / MC.sample_time())
    p = MC.Params.paper()
    w0 = np.stack([MC.sample_state(MC.Initial.paper(alpha0=a, lhat0=0.3))
                   for a in (0.05, -0.1, 1.0, 0.02)], axis=1)
    P = np.stack([MC.param_vector(p.with_(l=l), saturate=True, controller_params=p)
                  for l in (0.2, 0.3, 0.4, 0.45)], axis=1)
    H = np.stack([MC.hardware_vector(b, d)
                  for b, d in ((0.01, 0), (-0.01, 1), (0.0, 0), (0.0, 1))], axis=1)
    noise = 0.005 * np.random.default_rng(2).standard_normal((2, 4 * samples))
    done, ref_done = [], []  # the progress callback: the runs complete, chunk by chunk
    fin, info = batch.runner(controller, MC.sample_time(), samples)(w0, P, H, noise, chunk_size=3,
                                                                    done=done.append)
    ref_fin, ref_info = batch.reference(controller, MC.sample_time(), samples)(
        w0, P, H, noise, chunk_size=3, done=ref_done.append)
    assert done == ref_done == [3, 4]
    np.testing.assert_allclose(fin, ref_fin, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(info, ref_info, rtol=1e-12, atol=1e-12)
    assert info[0, 2] == 1  # the 1 rad start falls: status "envelope" at the end
    assert 0 < info[1, 2] < MC.DURATION


def test_projection_prevents_the_adaptive_failures():
    free = R.monte_carlo("adaptive", runs=500)
    projected = R.monte_carlo("adaptive-projection", runs=500)
    assert projected["failure_rate"] < free["failure_rate"]


def test_disk_margins_of_lqr_exceed_backstepping():
    lqr, bs = R.disk_margins("lqr"), R.disk_margins("backstepping")
    assert lqr["F_x"]["disk_margin"] > bs["F_x"]["disk_margin"] > 0
    assert lqr["F_x"] == lqr["F_y"]  # both axes identical (decoupled linearization)


@pytest.mark.slow
def test_the_default_compare_command_writes_its_report(tmp_path):
    """``omip compare`` as a user runs it, with its defaults (3000 runs per controller, the
    20 s nominal scenarios), the NMPC's Monte Carlo cut to its first 2 draws."""
    proc = subprocess.run([sys.executable, "-m", "omip", "compare", "--out", str(tmp_path),
                           "--no-progress", "--nmpc-runs", "2"], capture_output=True,
                          text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("over 3000 runs") == len(CONTROLLERS)
    assert proc.stdout.count("over 2 runs") == 1
    data = json.loads((tmp_path / "metrics.json").read_text())
    assert list(data["robustness"]["monte_carlo"]) == list(ALL_CONTROLLERS)
    assert data["robustness"]["monte_carlo"]["nmpc"]["runs"] == 2
    assert data["robustness"]["monte_carlo"]["lqr"]["runs"] == 3000
    assert "nmpc" not in data["robustness"]["region_of_attraction"]
    for name, rows in data["nominal"].items():
        assert [r["controller"] for r in rows] == list(ALL_CONTROLLERS)
        nmpc = data["nmpc"][name]
        assert nmpc["wheel_force_violations"] == nmpc["angle_violations"] == 0
    report = (tmp_path / "report.md").read_text()
    assert "## Robustness (Monte Carlo)" in report
    assert "The NMPC ran the first 2 of the same draws" in report
    assert report.count("NMPC (compiled, hpipm, horizon 30 x 10 ms") == len(data["nominal"])
    assert (tmp_path / "roa.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(("args", "needle"), [
    (["--runs", "5"], "runs = 5 is out of range; allowed [10, 100000]"),
    (["--runs", "x"], "'x' is not an integer"),
    (["--duration", "-1"], "duration = -1.0 is out of range"),
])
def test_compare_bad_input_exits_2(tmp_path, args, needle, capsys):
    """In-process (``omip.cli.main``); ``tests/omip/test_cli.py`` runs one case as a user
    would, in a subprocess."""
    code = exit_status(["compare", "--out", str(tmp_path / "out"), *args])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.splitlines()) == 1
    assert needle in err
    assert not (tmp_path / "out").exists()


def test_batch_without_a_compiler_warns_and_gives_the_same_runs(monkeypatch):
    """No gcc: a RuntimeWarning, then CasADi's virtual machine with the same results."""
    from omip.core import jit  # noqa: PLC0415

    samples = 50
    p = MC.Params.paper()
    w0 = np.repeat(MC.sample_state(MC.Initial.paper(lhat0=0.3))[:, None], 2, axis=1)
    P = np.repeat(np.array(MC.param_vector(p, saturate=True, controller="lqr",
                                           lqr=MC.gains_for("lqr", p)))[:, None], 2, axis=1)
    H = np.stack([MC.hardware_vector(0.01, 0), MC.hardware_vector(0.0, 1)], axis=1)
    noise = 0.003 * np.random.default_rng(5).standard_normal((2, 2 * samples))
    compiled = batch.runner("lqr", MC.sample_time(), samples)(w0, P, H, noise)
    monkeypatch.setattr(jit, "compiler", lambda: None)
    batch._library.cache_clear()
    try:
        with pytest.warns(RuntimeWarning, match="no C compiler"):
            vm = batch.runner("lqr", MC.sample_time(), samples)
        got = vm(w0, P, H, noise)
    finally:
        batch._library.cache_clear()
    for a, b in zip(got, compiled, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


def test_the_monte_carlo_parameter_vectors_are_each_runs_own():
    """The vectorized build of the runs' parameter and hardware vectors equals one Params
    and one Hardware per run."""
    _, P, H, _ = MC.inputs("lqr", 300, 7, 10, 20)
    nominal = MC.Params.paper()
    draws = MC.draw_scenarios(300, 7)
    for j, k in enumerate(range(10, 20)):
        f = draws.factors[k]
        plant = nominal.with_(l=nominal.l * f[0], M=nominal.M * f[1], m=nominal.m * f[2])
        want = MC.param_vector(plant, saturate=True, controller_params=nominal,
                               controller="lqr", lqr=MC.gains_for("lqr", nominal), motors=True)
        assert np.array_equal(P[:, j], want)
        hardware = MC.Hardware(bias=float(draws.bias[k]), delay=int(draws.delay[k])).vector()
        assert np.array_equal(H[:, j], hardware)
    assert set(H[MC.HARDWARE_SIGNALS.index("delay")]) == {0.0, 1.0}  # both kinds of run
