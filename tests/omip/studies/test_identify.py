"""Grey-box identification (omip.studies.identify): estimates, intervals, the verdict, files."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from omip import Hardware, IdentifyError, Initial, Params, read_log, run_experiment, write_log
from omip.studies import identify as I

ROOT = Path(__file__).resolve().parents[3]
BIAS = 0.01


def _truth() -> dict[str, float]:
    plant = Hardware().plant(Params.paper())
    return {"M": plant.M, "m": plant.m, "l": plant.l, "I": plant.I, "c": plant.c,
            "k": plant.k, "bias_alpha": BIAS, "bias_beta": BIAS}


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """3 s of the virtual robot balancing from a tilt: noise, a 10-bit ADC, both sensors biased."""
    sim = run_experiment(initial=Initial.paper(alpha0=0.1, beta0=0.05), duration=3.0,
                         hardware=Hardware(seed=7, bias=BIAS), controller="lqr")
    return write_log(sim, tmp_path_factory.mktemp("logs") / "run.csv")


@pytest.fixture(scope="module")
def fitted(log):
    return I.fit(read_log(log), Params.paper())


@pytest.mark.slow  # several seconds; CI runs it
def test_each_estimate_is_within_its_uncertainty_of_the_virtual_robots_value(fitted):
    """Every parameter the verdict calls identifiable (the rod and the sensors at least) is
    within 3.29 of its standard deviations (its 99.9 % interval) of the truth. One seed: a
    95 % interval misses one time in twenty; the coverage over seeds is measured by
    bench/bench_identify.py (docs/identify.rst)."""
    truth = _truth()
    assert fitted.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert fitted.rank == len(fitted.names)
    for name in ("l", "I", "k", "bias_alpha", "bias_beta"):
        assert fitted.identifiable[fitted.names.index(name)], name
    for j, name in enumerate(fitted.names):
        if fitted.identifiable[j]:
            assert not fitted.at_bound[j], name
            lo, hi = fitted.interval95[j]
            sd = (hi - lo) / 2 / 1.96
            assert np.sqrt(fitted.covariance[j, j]) == pytest.approx(sd)
            assert abs(fitted.estimate[j] - truth[name]) <= 3.29 * sd, (name, lo, hi)
    # the residuals are the sensor's noise: about 5 mV over 5 V and 60 deg, plus the ADC step
    assert 0.7e-3 < fitted.angle_rms() < 1.5e-3


@pytest.mark.slow
def test_off_heading_zero_the_fit_replays_the_turn(tmp_path):
    """The robot starts at a heading of 0.7 rad and its heading law turns it back to 0,
    its motors at their limit for a few periods: the encoders see the velocity in the
    turning body's frame, so the fit estimates the heading (pinning it at 0 gave a bias of
    beta's sensor called identifiable, its interval 0.01 rad off), and the periods at the
    limit get the finer step (with two RK4 steps the kink left the gyro's residual at
    0.09 rad/s and the estimates 2 to 4 standard deviations off)."""
    sim = run_experiment(initial=Initial.paper(alpha0=0.1, beta0=0.05, psi0=0.7), duration=3.0,
                         hardware=Hardware(seed=7, bias=BIAS), controller="lqr")
    assert np.ptp(sim.x["psi"]) > 0.5
    assert np.any(sim.s["motor_saturated"] > 0)
    f = I.fit(read_log(write_log(sim, tmp_path / "turning.csv")), Params.paper())
    assert f.meta["fine_periods"][0] > 0
    # the gyro and the encoders are exact: the fit's model replays them to their floor
    np.testing.assert_array_equal(f.noise[0][2:], I.RATE_FLOOR)
    truth = _truth()
    assert f.identifiable[f.names.index("bias_beta")]
    for j, name in enumerate(f.names):
        if f.identifiable[j]:
            sd = np.sqrt(f.covariance[j, j])
            assert abs(f.estimate[j] - truth[name]) <= 3.29 * sd, (name, f.interval95[j])


@pytest.mark.slow
def test_the_identified_robot_replays_the_log_better_than_the_assumed(log, fitted):
    logs = [read_log(log)]
    assumed = I.replay_fit(logs, Params.paper())
    values = fitted.values()
    robot = Params.paper(**{n: values[n] for n in ("l", "I", "c", "k")})
    identified = I.replay_fit(logs, robot, biases={n: values[n] for n in
                                                   ("bias_alpha", "bias_beta")})
    assert identified < 0.2 * assumed
    assert identified == pytest.approx(fitted.angle_rms(), rel=0.05)


@pytest.mark.slow
def test_a_combination_the_data_cannot_fix_is_called_so_and_really_is_one(log):
    """M, m, l and I: the outputs fix M + m, m l and I + m l^2, three of the four.

    The verdict must say so (rank 3 of 4), and moving along that combination by 20 % in m
    must leave the replay's residuals where they were.
    """
    logs = [read_log(log)]
    truth = Params.paper(I=0.003, c=0.001, k=0.2)
    f = I.fit(logs, truth, ("M", "m", "l", "I", "bias_alpha", "bias_beta"))
    assert f.rank == len(f.names) - 1
    for name in ("M", "m", "l", "I"):
        assert not f.identifiable[f.names.index(name)], name
    for name in ("m", "l", "I"):  # M's share is small in units of its size
        assert abs(f.weakest[name]) > 0.1, f.weakest
    biases = dict.fromkeys(("bias_alpha", "bias_beta"), BIAS)
    m2 = 1.2 * truth.m
    l2 = truth.m * truth.l / m2
    moved = truth.with_(m=m2, l=l2, M=truth.M + truth.m - m2,
                        I=truth.I + truth.m * truth.l**2 - m2 * l2**2)
    same = I.replay_fit(logs, truth, biases=biases)
    assert I.replay_fit(logs, moved, biases=biases) == pytest.approx(same, rel=1e-3)
    # and a change the data do see is seen: l alone by 20 %
    assert I.replay_fit(logs, truth.with_(l=1.2 * truth.l), biases=biases) > 1.1 * same


@pytest.mark.slow
def test_a_parameter_called_unidentifiable_really_is(log, fitted):
    """The joint's friction over 3 s: called unidentifiable, and a robot whose c differs by
    half its size (the verdict's threshold) replays the log as well, to a small fraction of
    the noise, where the same change of the rod's length (identifiable) is seen."""
    j = fitted.names.index("c")
    assert not fitted.identifiable[j]
    values = fitted.values()
    biases = {b: values[b] for b in ("bias_alpha", "bias_beta")}
    robot = Params.paper().with_(**{n: values[n] for n in ("l", "I", "c", "k")})
    size = I.ESTIMABLE["c"].typical  # the paper's c is 0
    logs = [read_log(log)]
    here = I.replay_fit(logs, robot, biases=biases)
    there = I.replay_fit(logs, robot.with_(c=values["c"] + I.IDENTIFIABLE_WITHIN * size),
                         biases=biases)
    assert abs(there - here) < 0.01 * here
    longer = I.replay_fit(logs, robot.with_(l=values["l"] * (1 + I.IDENTIFIABLE_WITHIN)),
                          biases=biases)
    assert longer > 1.1 * here


@pytest.mark.slow  # several seconds; CI runs it
def test_the_gyros_offset_is_found(log):
    """The log's gyro read 0.02 rad/s high: the encoders see the true heading rate, so the
    offset is told apart from the robot's turning, and found within its interval."""
    from dataclasses import replace  # noqa: PLC0415

    read = read_log(log)
    shifted = replace(read, gyro=read.gyro + 0.02)
    plant = Hardware().plant(Params.paper())
    f = I.fit(shifted, plant, ("l", "bias_alpha", "bias_beta", "gyro_offset"))
    j = f.names.index("gyro_offset")
    assert f.identifiable[j]
    lo, hi = f.interval95[j]
    assert lo <= 0.02 <= hi, (lo, hi)
    np.testing.assert_array_equal(f.noise[0][2:], I.RATE_FLOOR)  # the gyro replayed


@pytest.mark.parametrize(("estimate", "message"), [
    (("l", "mass"), "cannot estimate 'mass'"),
    ((), "nothing to estimate"),
    (("l", "l"), "named twice"),
])
def test_a_bad_choice_of_parameters_is_refused(log, estimate, message):
    with pytest.raises(IdentifyError, match=message):
        I.fit(read_log(log), Params.paper(), estimate)


@pytest.mark.parametrize(("option", "value"), [("substeps", 0), ("substeps", 101),
                                               ("window", 0), ("substeps", 2.0),
                                               ("window", True)])
def test_the_options_ranges(log, option, value):
    with pytest.raises(IdentifyError, match=f"{option} = .* out of range"):
        I.fit(read_log(log), Params.paper(), **{option: value})


def test_a_fit_that_does_not_converge_says_so(log):
    with pytest.raises(IdentifyError, match="did not converge: IPOPT stopped with "
                       "Maximum_Iterations_Exceeded"):
        I.fit(read_log(log), Params.paper(), max_iter=2)


@pytest.mark.slow
def test_the_identified_robot_file_is_a_valid_robot_with_each_value_marked(log, tmp_path):
    robot = pytest.importorskip("derive.model.robot", reason="the derive extra (sympy)")
    out = tmp_path / "mine.toml"
    metrics = I.identify(out, [log], ROOT / "robots" / "viet2012.toml")
    loaded = robot.load(out)
    assert loaded.name == "viet2012-identified"
    values = dict(loaded.values)
    for p in metrics["parameters"]:
        e = I.ESTIMABLE[p["name"]]
        if e.robot is None or not p["identifiable"]:
            continue
        v = values[e.robot]
        assert v.note == "identified"
        assert "run.csv" in v.text
        assert "95 % interval" in v.text
        assert float(v.exact) == pytest.approx(p["estimate"], rel=1e-5)
        if e.robot in ("rod.I", "rod.c", "platform.k"):  # the virtual robot is the real one
            assert dict(loaded.values)["virtual." + e.robot.split(".")[1]].note == "identified"
    assert metrics["angle_rms"]["identified"] < metrics["angle_rms"]["assumed"]
    for name in ("mine-report.md", "mine-identify.json", "mine-residuals.png"):
        assert (tmp_path / name).stat().st_size > 0
    report = (tmp_path / "mine-report.md").read_text()
    assert "rank 6 of 6" in report
    assert "nan" not in report.lower()
    # the replay's two numbers are the metrics' (in mrad, as the line says)
    rms = {k: 1e3 * v for k, v in metrics["angle_rms"].items()}
    replay = re.search(r"the assumed robot ([\d.e+-]+) mrad, the identified one \(its "
                       r"sensors' biases applied\) ([\d.e+-]+) mrad", report)
    assert replay
    assert float(replay.group(1)) == pytest.approx(rms["assumed"], rel=1e-3)
    assert float(replay.group(2)) == pytest.approx(rms["identified"], rel=1e-3)


def test_a_robot_file_other_than_the_trees_is_refused(log, tmp_path):
    mine = tmp_path / "other.toml"
    mine.write_text((ROOT / "robots" / "viet2012.toml").read_text().replace(
        'l = { value = 0.3, source = "Table 1" }', 'l = { value = 0.35, source = "Table 1" }'))
    with pytest.raises(IdentifyError, match=r"\[rod\] l = 0.35, but the generated tree has "
                       "0.3; regenerate"):
        I.identify(tmp_path / "out.toml", [log], mine)
    with pytest.raises(IdentifyError, match="but the generated tree is for 'viet2012'"):
        I.identify(tmp_path / "out.toml", [log], ROOT / "robots" / "five_wheel.toml")


@pytest.mark.parametrize(("args", "message"), [
    (["--log", "none.csv"], "none.csv: no such file"),
    (["--log", "LOG", "--out", "x.json"], "must end in .toml"),
    (["--log", "LOG", "--estimate", "mass"], "cannot estimate 'mass'"),
    (["--log", "LOG", "--window", "0"], "window = 0 is out of range"),
])
def test_the_command_refuses_bad_input_in_one_line(log, tmp_path, args, message):
    argv = [a.replace("LOG", str(log)) for a in args]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "x.toml")]
    proc = subprocess.run([sys.executable, "-m", "omip", "identify", *argv, "--robot",
                           str(ROOT / "robots" / "viet2012.toml")], capture_output=True,
                          text=True, cwd=tmp_path, check=False)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    assert proc.stderr.count("\n") == 1
    assert "Traceback" not in proc.stderr


@pytest.mark.slow  # several seconds; CI runs it
def test_the_noise_is_the_residuals_own(fitted):
    """Each output's noise estimate is its residuals' RMS (never below the ADC's step)."""
    for noise, r in zip(fitted.noise, fitted.residuals, strict=True):
        np.testing.assert_allclose(noise[:2], np.sqrt(np.mean(r[:2] ** 2, axis=1)), rtol=0.2)


def _duty_log(K_t: float, R_a: float, window: int) -> tuple[I.Log, Params]:
    """2 s of duty cycles and what the model itself makes of them, with motors of their own.

    The duties are those the firmware would send for the virtual robot's LQR commands (its
    file's motor constants); each window is replayed from the virtual robot's state at its
    start (the heading carried through) with the motors ``K_t``, ``R_a``, ten RK4 steps a
    period, the angles read with 1 mrad of noise, the gyro and encoders exact.
    """
    from omip.core import artifacts  # noqa: PLC0415
    from omip.model.layout import param_layout, param_vector  # noqa: PLC0415
    from omip.run.logs import Log, log_table  # noqa: PLC0415

    hw = Hardware(seed=4)
    sim = run_experiment(initial=Initial.paper(alpha0=0.1, beta0=0.05), duration=2.0,
                         hardware=hw, controller="lqr")
    params = Params.paper()
    plant = hw.plant(params)
    n, rows = artifacts.wheel_count(), sim.t.size
    commands = log_table(sim)[1][:, 4:4 + n]
    motor = np.asarray(param_vector(params, motors=True))[param_layout()["motor"]]
    v = np.vstack([sim.x["xdot"], sim.x["ydot"]])
    duty = np.asarray(artifacts.function("motor_command").map(rows)(
        commands.T, v, sim.x["psi"][None, :], sim.x["psidot"][None, :], motor)[0])
    names, q = ("K_t", "R_a"), np.array([K_t, R_a])
    P0 = np.asarray(param_vector(plant, saturate=False, motors=True))
    step = I._period_function("duty", 10, names)
    true = np.array([sim.x[s] for s in I.STATE])
    X = np.zeros_like(true)
    s = true[:, 0]
    for j in range(rows):
        if j % window == 0 and j:
            s = np.r_[true[:6, j], s[6:]]  # the rod and the velocity afresh, the heading on
        X[:, j] = s
        if j < rows - 1:
            s = np.asarray(step(s, duty[:, j], plant.V_s, sim.t[1] - sim.t[0], q, P0)).ravel()
    y = np.asarray(I._output_function(names).map(rows)(X, q, P0))
    angles = y[:2].T + 1e-3 * np.random.default_rng(0).standard_normal((rows, 2))
    return Log("duty.csv", "", sim.t, angles, y[2], duty.T, "duty",
               np.full(rows, plant.V_s), y[3:].T), plant


@pytest.mark.slow
def test_a_duty_cycle_log_fixes_the_motors_constants():
    """Duty cycles go through the motors' model: motors 20 % stronger and 10 % less resistive
    than the file says, both found (with the rod's length) from the file's values; every
    period of a duty log gets the fine step (with two RK4 steps R_a came out 3 % low, its
    interval missing)."""
    window, nominal = 50, Params.paper()
    truth = {"K_t": nominal.K_t * 1.2, "R_a": nominal.R_a * 0.9}
    log, plant = _duty_log(truth["K_t"], truth["R_a"], window)
    truth["l"] = plant.l
    f = I.fit(log, plant, ("K_t", "R_a", "l"), window=window)
    assert f.meta["fine_periods"] == [log.rows - 1]
    for j, name in enumerate(f.names):
        assert f.identifiable[j], name
        sd = np.sqrt(f.covariance[j, j])
        assert abs(f.estimate[j] - truth[name]) <= 3.29 * sd, (name, f.interval95[j])
