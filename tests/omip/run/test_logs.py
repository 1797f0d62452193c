"""The log format (omip.run.logs): round trips, the encoders' kinematics, every bad log."""

from __future__ import annotations

import csv
import math

import casadi as ca
import numpy as np
import pytest

from omip import Hardware, Initial, LogError, read_log, run_experiment, write_log
from omip.core import artifacts
from omip.core.params import Params
from omip.model.layout import param_layout, param_vector
from omip.model.loop import LoopSpec


@pytest.fixture(scope="module")
def run():
    return run_experiment(initial=Initial.paper(alpha0=0.1, beta0=0.05), duration=0.5,
                          hardware=Hardware(seed=2, bias=0.01), controller="lqr")


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_a_run_reads_back_as_written(run, tmp_path, suffix):
    if suffix == ".parquet":
        pytest.importorskip("pyarrow", reason="pyarrow (the sweep extra) is not installed")
    log = read_log(write_log(run, tmp_path / f"run{suffix}"))
    assert log.rows == run.t.size
    assert log.kind == "force"
    np.testing.assert_array_equal(log.t, run.t)
    np.testing.assert_array_equal(log.angles[:, 0], run.s["alpha_m"])
    np.testing.assert_array_equal(log.gyro, run.x["psidot"])
    np.testing.assert_array_equal(log.inputs, np.column_stack([run.s[w] for w in run.wheels]))
    assert log.speeds.shape == (run.t.size, artifacts.wheel_count())


def test_the_force_columns_are_the_commands_not_what_the_motors_gave(tmp_path):
    """A turn that drives the motors to their limit: a period's logged force is the command
    the controller allocated (recomputed from ``F_x, F_y`` and the state), what the wheel gave
    is less where its motor ran out of voltage, and the same where it did not."""
    run = run_experiment(initial=Initial.paper(alpha0=0.1, beta0=0.05, psi0=0.7),
                         duration=0.2, hardware=Hardware(seed=2), controller="lqr")
    log = read_log(write_log(run, tmp_path / "turn.csv"))
    gave = np.column_stack([run.s[w] for w in run.wheels])
    limited = np.asarray(run.s["motor_saturated"]) > 0
    assert limited.any()
    assert not limited.all()
    np.testing.assert_allclose(log.inputs[~limited], gave[~limited], rtol=0, atol=1e-12)
    less = np.abs(gave[limited]) < np.abs(log.inputs[limited]) - 1e-9
    assert less.any(axis=1).all()
    assert np.all(np.abs(gave) <= np.abs(log.inputs) + 1e-12)


def test_the_encoders_read_the_rim_speeds_of_each_wheel():
    """Independent kinematics: wheel i at angle th_i, its rim speed is
    -sin(th_i) v_bx + cos(th_i) v_by + L psidot (the body-frame velocity)."""
    rng = np.random.default_rng(5)
    order = artifacts.state_order("closed_loop")
    z, P = ca.SX.sym("z", len(order)), ca.SX.sym("P", param_layout().size)
    f = ca.Function("w", [z, P], [LoopSpec.wheel_speeds(z, P)])
    params = Params.paper()
    p = param_vector(params)
    angles = np.radians(artifacts.robot()["wheels"]["angles_deg"])
    for _ in range(20):
        zz = np.zeros(len(order))
        xd, yd, psi, psid = rng.uniform(-2, 2, 4)
        for name, v in (("xdot", xd), ("ydot", yd), ("psi", psi), ("psidot", psid)):
            zz[order.index(name)] = v
        vbx = math.cos(psi) * xd + math.sin(psi) * yd
        vby = -math.sin(psi) * xd + math.cos(psi) * yd
        want = (-np.sin(angles) * vbx + np.cos(angles) * vby + params.L * psid) / params.r_w
        np.testing.assert_allclose(np.asarray(f(zz, p)).ravel(), want, rtol=1e-12, atol=1e-12)


def _table(tmp_path, run, edit=None, header_edit=None):
    """The run's log as CSV, one cell or the header changed."""
    path = write_log(run, tmp_path / "log.csv")
    rows = list(csv.reader(path.open()))
    if header_edit:
        rows[0] = header_edit(rows[0])
    if edit:
        edit(rows)
    with path.open("w", newline="") as f:
        csv.writer(f).writerows(rows)
    return path


def _set(row, col, value):
    def edit(rows):
        j = next(i for i, h in enumerate(rows[0]) if h.split(" ")[0] == col)
        rows[row][j] = value
    return edit


HALF = math.radians(30.0)  # the paper's robot's travel, 60 deg


@pytest.mark.parametrize(("edit", "header_edit", "message"), [
    (lambda rows: [r.pop(2) for r in rows], None, "no column 'beta'"),
    (lambda rows: [r.pop(0) for r in rows], None, "no column 't'"),
    (None, lambda h: [x.replace("alpha [rad]", "alpha [grad]") for x in h],
     "column 'alpha': unknown unit 'grad'; allowed: rad, deg"),
    (None, lambda h: [x.replace("alpha [rad]", "alpha") for x in h], "is not 'name [unit]'"),
    (None, lambda h: [x.replace("alpha [rad]", "alfa [rad]") for x in h],
     "column 2 'alfa' is not a log column"),
    (_set(5, "t", "0.03"), None, "row 5, column 't [s]': time repeats"),
    (_set(5, "t", "0.01"), None, "row 5, column 't [s]': time goes back"),
    (_set(7, "beta", "nan"), None, "row 7, column 'beta [rad]': not a finite number"),
    (_set(7, "F2", "inf"), None, "row 7, column 'F2 [N]': not a finite number"),
    (_set(3, "F1", "x"), None, "row 3 (line 4), column 'F1 [N]': 'x' is not a number"),
    (_set(3, "F1", ""), None, "row 3 (line 4), column 'F1 [N]': '' is not a number"),
    (_set(9, "alpha", repr(HALF)), None,
     "row 9, column 'alpha [rad]': the potentiometer is saturated"),
    (_set(9, "beta", repr(-HALF)), None,
     "row 9, column 'beta [rad]': the potentiometer is saturated"),
    (_set(4, "V_s", "0.0"), None, "row 4, column 'V_s [V]': supply voltage 0 V"),
    (lambda rows: rows.__delitem__(slice(20, None)), None,
     "19 data rows; a log needs at least 20"),
    (None, lambda h: [*h[:-1], "t [s]"], "appears twice"),
])
def test_a_bad_log_is_refused_naming_its_row_and_column(run, tmp_path, edit, header_edit,
                                                        message):
    with pytest.raises(LogError) as err:
        read_log(_table(tmp_path, run, edit, header_edit))
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_the_edges_of_each_check_admit_the_last_good_value(run, tmp_path):
    """One ulp inside the end stop, exactly 20 rows: admitted."""
    inside = math.nextafter(HALF, 0.0)
    read_log(_table(tmp_path, run, _set(9, "alpha", repr(inside))))
    read_log(_table(tmp_path, run, lambda rows: rows.__delitem__(slice(21, None))))


def test_voltages_and_duty_cycles(run, tmp_path):
    """Potentiometer voltages turn into angles by Eq. 46; a duty cycle past 1 is refused."""
    path = write_log(run, tmp_path / "log.csv")
    rows = list(csv.reader(path.open()))
    j = rows[0].index("alpha [rad]"), rows[0].index("beta [rad]")
    rows[0][j[0]], rows[0][j[1]] = "v_alpha [V]", "v_beta [mV]"
    for r in rows[1:]:
        a, b = float(r[j[0]]), float(r[j[1]])
        r[j[0]] = repr(2.5 + a / (2 * HALF) * 5.0)
        r[j[1]] = repr(1e3 * (2.5 + b / (2 * HALF) * 5.0))
    with path.open("w", newline="") as f:
        csv.writer(f).writerows(rows)
    log = read_log(path)
    np.testing.assert_allclose(log.angles[:, 0], run.s["alpha_m"], atol=1e-12)
    np.testing.assert_allclose(log.angles[:, 1], run.s["beta_m"], atol=1e-12)
    rows[5][j[0]] = "5.0"
    with path.open("w", newline="") as f:
        csv.writer(f).writerows(rows)
    with pytest.raises(LogError, match=r"row 5, column 'v_alpha \[V\]': the potentiometer is "
                       "saturated"):
        read_log(path)
    duty = tmp_path / "duty.csv"
    head = ["t [s]", "alpha [rad]", "beta [rad]",
            *(f"d{i + 1} [1]" for i in range(artifacts.wheel_count()))]
    body = [[0.01 * k, 0.0, 0.0, *([1.0] * artifacts.wheel_count())] for k in range(20)]
    with duty.open("w", newline="") as f:
        csv.writer(f).writerows([head, *body])
    assert read_log(duty).kind == "duty"  # 1 is admitted
    body[3][3] = math.nextafter(1.0, 2.0)
    with duty.open("w", newline="") as f:
        csv.writer(f).writerows([head, *body])
    with pytest.raises(LogError, match=r"row 4, column 'd1 \[1\]': duty cycle .* outside"):
        read_log(duty)


def test_both_input_kinds_or_a_wrong_type_are_refused(run, tmp_path):
    path = write_log(run, tmp_path / "log.csv")
    rows = list(csv.reader(path.open()))
    rows[0].append("d1 [1]")
    for r in rows[1:]:
        r.append("0")
    with path.open("w", newline="") as f:
        csv.writer(f).writerows(rows)
    with pytest.raises(LogError, match="both given"):
        read_log(path)
    with pytest.raises(LogError, match=r"unknown log type '.txt'"):
        read_log(tmp_path / "log.txt")
    with pytest.raises(LogError, match="no such file"):
        read_log(tmp_path / "none.csv")


def test_the_duration_is_the_periods_logged(run, tmp_path):
    """``rows`` periods of ``sample_time`` each, from the first period's start, also for a log
    that does not start at zero."""
    log = read_log(write_log(run, tmp_path / "run.csv"))
    ts = float(np.median(np.diff(run.t)))
    assert log.duration == pytest.approx(log.rows * ts, rel=1e-9)
    import dataclasses  # noqa: PLC0415

    later = dataclasses.replace(log, t=log.t + 12.5)  # the same periods, logged later
    assert later.duration == pytest.approx(log.duration, rel=1e-9)
