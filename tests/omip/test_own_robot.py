"""A robot unlike the paper's in every respect, all the way through the studies.

``robots/five_wheel.toml``: five omni-wheels at irregular angles, a 2 kg platform, a 1 m rod
with inertia and friction, other motors (a stall force of about 250 N at the rim), a
300-degree potentiometer read by a 12-bit ADC over 0.15-3.15 V, other gains. Most of its
virtual hardware is left to the defaults. Every value a study uses must be this robot's:
the sensor chain, the force limit, the rod and the frictions, the scenarios.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from omip import Initial, Params, cli, simulate, use_generated
from omip.core import artifacts
from omip.model.designs import LqrWeights, lqr_gain
from omip.model.paths import ReferencePath
from omip.run.experiment import Hardware, run_experiment, travel
from omip.run.montecarlo import draw_scenarios, sample_time
from omip.studies.comparison import scenarios
from omip.studies.robustness import roa_extent
from omip.studies.tracking import track

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.slow


@pytest.fixture
def five(five_wheels):
    use_generated(five_wheels)
    yield five_wheels
    use_generated(None)


def _value(path: str) -> float:
    return artifacts.robot()["values"][path]["value"]


@pytest.mark.usefixtures("five")
def test_the_tree_is_the_robot_files():
    assert artifacts.robot()["wheels"]["angles_deg"] == [0.0, 70.0, 150.0, 220.0, 290.0]
    assert travel() == pytest.approx(math.radians(300), rel=1e-15)
    hw = Hardware()
    assert (hw.adc_bits, hw.v_min, hw.v_max) == (12, 0.15, 3.15)
    # left out of the file: the virtual robot is the model
    assert (hw.rod_inertia, hw.joint_friction, hw.platform_friction) == (0.025, 0.002, 0.5)
    assert artifacts.robot()["values"]["virtual.I"]["default"].startswith("the model's value")


@pytest.mark.usefixtures("five")
def test_the_force_limit_is_the_motors_stall_force():
    stall = 0.7 * 30 * 0.05 * 24 / (2.0 * 0.05)  # eta N_g K_t V_s / (R_a r_w)
    assert _value("motors.force_max") == pytest.approx(stall, rel=1e-15)
    assert Params.paper().force_max == pytest.approx(stall, rel=1e-15)
    plant = Hardware().plant(Params.paper())
    assert plant.force_max == Params.paper().force_max
    assert (plant.I, plant.c, plant.k) == (0.025, 0.002, 0.5)


@pytest.mark.parametrize("controller", ["lqr", "adaptive"])
@pytest.mark.usefixtures("five")
def test_the_virtual_robot_reads_the_true_tilt_within_one_adc_step(controller):
    hw = Hardware(noise_v=0.0, bias=0.0)
    run = run_experiment(Params.paper(), Initial.paper(alpha0=0.1, beta0=-0.05),
                         hardware=hw, controller=controller, duration=3.0)
    assert run.event is None
    step = hw.resolution()
    assert step == pytest.approx(math.radians(300) / 4095)
    for true, measured in (("alpha", "alpha_m"), ("beta", "beta_m")):
        err = np.abs(np.asarray(run.s[measured]) - np.asarray(run.x[true]))
        assert err.max() <= step
        assert err.max() > step / 20  # quantized, not read through some other chain


@pytest.mark.usefixtures("five")
def test_lqr_is_designed_on_the_full_model():
    p = Params.paper()
    k_full = lqr_gain(p)
    k_bare = lqr_gain(p.with_(I=0.0, c=0.0, k=0.0))
    assert not np.allclose(k_full, k_bare, rtol=1e-3)
    w = LqrWeights()
    assert w.force_max == pytest.approx(2.0 / 0.6 * (p.M + p.m))  # the paper's 2 N, scaled
    assert w.s_max == pytest.approx(0.5 / 0.3 * p.l)


@pytest.mark.usefixtures("five")
def test_lqr_balances_it_from_a_tilt():
    sim = simulate(plant="coupled", controller="lqr", initial=Initial.paper(alpha0=0.2,
                                                                            beta0=0.1))
    assert sim.event is None
    final = sim.final()
    assert max(abs(final["alpha"]), abs(final["beta"])) < 1e-4
    assert set(sim.wheels) == {"F1", "F2", "F3", "F4", "F5"}


@pytest.mark.usefixtures("five")
def test_lqr_tracks_the_figure_eight_on_the_virtual_robot_as_on_ideal_hardware():
    path = ReferencePath("figure8", size=0.5, speed=0.2)
    real = track(None, path, controllers=("lqr",), duration=20.0)["controllers"]["lqr"]
    ideal = track(None, path, controllers=("lqr",), duration=20.0,
                  hardware=Hardware.ideal())["controllers"]["lqr"]
    assert real["completed"]
    assert ideal["completed"]
    assert real["rms_error"] <= 1.5 * ideal["rms_error"]


@pytest.mark.usefixtures("five")
def test_the_studies_scale_with_the_robot():
    p = Params.paper()
    wrong = scenarios(p)["wrong_l"]
    assert wrong[2] == {"l": pytest.approx(0.75)}
    assert "true 0.5 m" in wrong[0]
    angle, rate = roa_extent(p)
    assert angle == pytest.approx(1.1)
    assert rate == pytest.approx(1.1 * math.sqrt(9.81 / 0.5))
    lsb = 3.0 / 4095
    noise = draw_scenarios(2000, 3).noise_v
    assert noise.max() <= 2 * lsb
    assert noise.max() > 1.9 * lsb
    assert sample_time() == 0.01


def _no_paper_values(text: str) -> None:
    assert "Table 1" not in text
    assert " 2 N" not in text
    assert "0.45 m" not in text


def test_reproduce_compare_track_and_sweep_name_no_paper_value(five_wheels, tmp_path):
    tree = ["--generated", str(five_wheels)]
    assert cli.main(["reproduce", *tree, "--out", str(tmp_path / "rep"), "--duration",
                     "10"]) == 0
    assert cli.main(["compare", *tree, "--out", str(tmp_path / "cmp"), "--runs", "20",
                     "--nmpc-runs", "0", "--duration", "5", "--no-progress"]) == 0
    assert cli.main(["track", *tree, "--out", str(tmp_path / "trk"), "--path", "figure8",
                     "--controller", "lqr", "--duration", "10"]) == 0
    assert cli.main(["sweep", *tree, "--out", str(tmp_path / "swp"), "--random", "20",
                     "--controller", "lqr", "--chunk", "10", "--no-progress"]) == 0
    for name in ("rep", "cmp", "trk"):
        _no_paper_values((tmp_path / name / "report.md").read_text())
    cmp = json.loads((tmp_path / "cmp" / "metrics.json").read_text())
    assert cmp["robustness"]["setup"]["force_max"] == pytest.approx(252.0)
    assert "12-bit ADC over 300 deg" in cmp["robustness"]["setup"]["noise"]
    rep = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    assert rep["robot"]["name"] == "five-wheel"


@pytest.mark.parametrize("psi0", [1.0, -2.5])
@pytest.mark.usefixtures("five")
def test_off_heading_zero_it_reads_and_balances_the_same(psi0):
    """The potentiometers sit on the rod's joint: the reading does not depend on the heading,
    and LQR (with the heading loop) balances from a tilt whatever the platform's heading."""
    hw = Hardware(noise_v=0.0, bias=0.0)
    start = {"alpha0": 0.1, "beta0": -0.05}
    turned = run_experiment(Params.paper(), Initial.paper(**start, psi0=psi0), hardware=hw,
                            controller="lqr", duration=3.0)
    assert turned.event is None
    err = np.abs(np.asarray(turned.s["alpha_m"]) - np.asarray(turned.x["alpha"]))
    assert err.max() <= hw.resolution()
    final = turned.final()
    assert max(abs(final["alpha"]), abs(final["beta"])) < 0.02
    assert abs(final["psi"]) < abs(psi0) / 10  # the heading loop brings it back to psi_r = 0


@pytest.mark.parametrize("precision", [[], ["-DOMIP_SINGLE"]], ids=["double", "single"])
def test_its_firmware_passes_its_golden_vectors_for_every_law(five_wheels, tmp_path, precision):
    """The five-wheel robot's own C (irregular wheels, its potentiometers and motors): the
    golden vectors of every law omip_init picks (the adaptive law, LQR, the outer loop) and
    of its model, in double and single precision, by the tree's own ``make check``."""
    import shutil  # noqa: PLC0415
    import subprocess  # noqa: PLC0415

    cdir = tmp_path / "c"
    shutil.copytree(five_wheels / "c", cdir)
    flags = " ".join(["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2",
                      *precision])
    run = subprocess.run(["make", "-s", "-C", str(cdir), "check", f"CFLAGS={flags}"],
                         capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    for table in ("control_step", "control_step_lqr", "control_step_outer"):
        assert f"{table}: 16 rows, ok" in run.stdout
    assert "OMIP_N_WHEELS 5" in (cdir / "omip.h").read_text()


@pytest.mark.usefixtures("five")
@pytest.mark.parametrize("tilt", [0.03, 0.1])
def test_its_logs_read_and_its_rod_is_identified(tmp_path, tilt):
    """Five wheels at irregular angles, a 300-degree potentiometer, other motors: the log
    has five force and five encoder columns, and omip identify fits its rod from its own
    robot file. From 0.1 rad its motors' limit binds within periods: a fit with ideal force
    sources called k and both biases identifiable with intervals that missed (bias_alpha
    -0.011 for +0.01, k 0.94 for 0.5)."""
    from omip.run.logs import read_log, write_log  # noqa: PLC0415
    from omip.studies import identify as I  # noqa: PLC0415

    hw = Hardware(seed=3, bias=0.01)
    params = Params.paper()
    sim = run_experiment(params, Initial.paper(alpha0=tilt, beta0=tilt / 2), hardware=hw,
                         controller="lqr", duration=3.0)
    path = write_log(sim, tmp_path / "five.csv")
    log = read_log(path)
    assert log.inputs.shape[1] == log.speeds.shape[1] == 5
    plant = hw.plant(params)
    out = tmp_path / "five-id.toml"
    metrics = I.identify(out, [path], ROOT / "robots" / "five_wheel.toml")
    truth = {"l": plant.l, "I": plant.I, "c": plant.c, "k": plant.k, "bias_alpha": 0.01,
             "bias_beta": 0.01}
    called = [p for p in metrics["parameters"] if p["identifiable"]]
    assert {p["name"] for p in called} >= {"l", "bias_alpha", "bias_beta"}
    for p in called:
        lo, hi = p["interval95"]
        assert lo <= truth[p["name"]] <= hi, p
    assert metrics["angle_rms"]["identified"] < metrics["angle_rms"]["assumed"]


@pytest.mark.usefixtures("five")
def test_the_experiment_design_weighs_its_own_sensors():
    """omip identify --design on the five-wheel robot: its five encoders and its 12-bit ADC
    over 300 degrees. The angles' noise the design weighs by is the one its virtual robot's
    sensor chain gives (measured minus true angle over a run), and a turn away from heading
    zero is a candidate like any other."""
    from omip.studies import design as D  # noqa: PLC0415

    ex = (D.Excitation("release", tilt=0.03), D.Excitation("turn", tilt=0.03, heading=0.5))
    d = D.design(Params.paper(), excitations=ex, duration=2.0)
    assert d.noise.size == 2 + 1 + 5
    sim = run_experiment(Params.paper(), Initial.paper(alpha0=0.03, beta0=0.015),
                         hardware=Hardware(seed=5, bias=0.0), controller="lqr", duration=5.0)
    error = np.concatenate([sim.s["alpha_m"] - sim.x["alpha"], sim.s["beta_m"] - sim.x["beta"]])
    assert d.noise[0] == pytest.approx(np.std(error), rel=0.1)
    turn = d.candidates[1]
    assert turn.feasible, turn.reason
    assert turn.information.rank == len(d.names)
