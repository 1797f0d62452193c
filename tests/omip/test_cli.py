"""`omip reproduce`: the main job's outputs, its claim verdicts, and bad input (exit 2)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from omip.cli import main
from omip.studies.claims import CLAIMS, lhat0_for
from tests.tiers import only
from tests.values import exit_status


def _strict_json(text):
    def refuse(name):
        raise ValueError(f"non-finite {name} in metrics.json")
    return json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="module")
def main_job(tmp_path_factory):
    """The README's main job, run once as a subprocess (a user's view)."""
    out = tmp_path_factory.mktemp("reproduce")
    proc = subprocess.run([sys.executable, "-m", "omip", "reproduce", "--out", str(out)],
                          capture_output=True, text=True, cwd=out, check=False)
    return proc, out


def test_main_job_writes_figures_metrics_and_report(main_job):
    proc, out = main_job
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    for fig in ("fig11_e_b", "fig12_alpha", "fig13_beta", "fig14_wheel_forces_simulation",
                "fig15_wheel_forces_virtual_experiment", "fig16_lhat", "sweep_lhat0"):
        data = (out / f"{fig}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert len(data) > 10_000
    metrics = _strict_json((out / "metrics.json").read_text())
    assert [c["key"] for c in metrics["claims"]] == [c.key for c in CLAIMS]
    report = (out / "report.md").read_text()
    assert "l^(0) = 0.5 m" in report
    assert "the paper does not give l^(0)" in report
    for claim in CLAIMS:
        assert claim.text in report
    # one line per claim, the verdicts right-aligned so that the figures form a column
    lines = [ln for ln in proc.stdout.splitlines() if "Fig" in ln]
    assert len(lines) == len(CLAIMS)
    assert len({ln.index(" Fig") for ln in lines}) == 1


def test_section5_claims_verdicts(main_job):
    """Viet et al. 2012 (DOI 10.1007/s12206-012-0710-2), Section 5, on the generated code."""
    _, out = main_job
    verdicts = {c["key"]: c for c in _strict_json((out / "metrics.json").read_text())["claims"]}
    # one-sided "about 4 s": reproduced, and the verdict says how much faster it settles
    for key, ratios in (("e_b_to_zero", (0.52, 0.44)), ("angles_to_zero", (0.46, 0.39))):
        ratio = verdicts[key]["values"]["ratio_to_printed"]
        assert (ratio["xz"], ratio["yz"]) == pytest.approx(ratios, abs=0.01)
        assert verdicts[key]["verdict"] == (
            f"reproduced (one-sided: {ratio['xz']:.2f}x and {ratio['yz']:.2f}x the printed 4 s)")
    assert verdicts["forces_to_zero"]["verdict"] == "reproduced"
    # the virtual experiment's motors run out of voltage as the platform speeds up; it falls
    caveat = verdicts["experiment_angles"]["values"]["caveat"]
    assert caveat.startswith("it stopped at t = 3.11 s (envelope)")
    assert "wheels at their" not in caveat
    assert verdicts["experiment_angles"]["verdict"] == "not consistent"
    assert verdicts["experiment_angles"]["measured"].startswith(
        "the run ended at t = 3.11 s, before 5 s")
    assert verdicts["experiment_forces"]["verdict"] == "not measurable"
    assert verdicts["experiment_lhat"]["verdict"] == "not consistent"
    lhat = verdicts["lhat_simulation"]
    assert lhat["verdict"] == "not reproduced"
    assert lhat["values"]["final_lhat"]["xz"] == pytest.approx(0.748, abs=2e-3)
    assert lhat["values"]["final_lhat"]["yz"] == pytest.approx(0.573, abs=2e-3)
    assert lhat["values"]["lhat0_needed"]["yz"] is None  # no l^(0) in the sweep gives 0.18


def test_json_flag_prints_the_metrics(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path), "--duration", "2", "--no-experiment",
                 "--json"]) == 0
    data = _strict_json(capsys.readouterr().out)
    assert data["config"]["duration"] == 2.0
    assert data["experiment"] is None


def test_a_guard_trip_is_reported_not_plotted_as_nan(tmp_path, capsys):
    """alpha0 = 1.3 is a valid start (< pi/2) but beyond the 1.2 rad envelope."""
    code = main(["reproduce", "--out", str(tmp_path), "--alpha0", "1.3", "--duration", "2"])
    assert code == 0
    out = capsys.readouterr().out
    assert out.startswith("omip reproduce: stopped at t = 0.000 s: the rod left the envelope")
    metrics = _strict_json((tmp_path / "metrics.json").read_text())
    assert metrics["simulation"]["event"]["kind"] == "envelope"
    assert "The run stopped early" in (tmp_path / "report.md").read_text()
    assert {c["verdict"] for c in metrics["claims"][:4]} <= {"not reproduced", "not measurable"}


@pytest.mark.parametrize("controller", only(["backstepping", "backstepping-outer", "lqr"],
                                            ["lqr"]))
def test_controllers_without_an_estimate_have_no_estimate_claim(tmp_path, controller):
    code = main(["reproduce", "--out", str(tmp_path), "--controller", controller,
                 "--duration", "5"])
    assert code == 0
    data = _strict_json((tmp_path / "metrics.json").read_text())
    assert data["claims"][3]["verdict"] == "not measurable"


@pytest.mark.parametrize(("args", "needle"), [
    (["--alpha0", "1.6"], "alpha0 = 1.6 is out of range; allowed [-1.5, 1.5]"),
    (["--alpha0", "-1.5707963267948966"], "alpha0 = "),
    (["--beta0", "nan"], "beta0 = nan is out of range"),
    (["--lhat0", "-1"], "lhat0 = -1.0 is out of range; allowed (0, 10]"),
    (["--set", "M=0"], "M = 0.0 is out of range; allowed [0.001, 1000]"),
    (["--set", "l=-0.3"], "l = -0.3 is out of range"),
    (["--set", "mass=1"], "unknown parameter 'mass'"),
    (["--set", "M"], "'M' is not NAME=VALUE"),
    (["--alpha0", "abc"], "'abc' is not a number"),
    (["--duration", "1e9"], "duration = 1000000000.0 is out of range"),
    (["--plant", "rigid"], "invalid choice: 'rigid'"),
    (["--frobnicate"], "unrecognized arguments: --frobnicate"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, args, needle, capsys):
    """In-process (``omip.cli.main``, as the console script calls it); the subprocess test
    below runs one case as a user would."""
    code = exit_status(["reproduce", "--out", str(tmp_path / "out"), *args])
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert needle in lines[0]
    assert "Traceback" not in err


def test_bad_input_from_the_shell_is_one_line_and_exit_2(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "omip", "reproduce", "--out", str(tmp_path),
                           "--set", "l=-0.3"], capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.splitlines() == [proc.stderr.strip()]
    assert "l = -0.3 is out of range" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_lhat0_for_interpolates_and_refuses_out_of_range():
    sweep = [{"lhat0": 0.1, "final_lhat_xz": 0.5}, {"lhat0": 0.3, "final_lhat_xz": 0.7}]
    assert lhat0_for(sweep, "xz", 0.6) == pytest.approx(0.2)
    assert lhat0_for(sweep, "xz", 0.4) is None
