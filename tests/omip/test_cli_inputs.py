"""Bad input never passes silently: one line, exit 2 (inputs) or 3 (artifacts), no traceback."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from omip.cli import _negative_numbers, main
from omip.core import artifacts
from omip.core.params import ParameterError, Params, range_text
from omip.model.layout import param_layout, param_vector
from omip.run.simulation import Event, simulate
from tests.tiers import only


def _run(args, capsys):
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.err


BAD = [
    (["reproduce", "--set", "M=1e308"], "M = 1e+308 is out of range; allowed [0.001, 1000]"),
    (["reproduce", "--set", "g=1e308"], "g = 1e+308 is out of range; allowed [0.1, 100]"),
    (["reproduce", "--set", "l=1e308"], "l = 1e+308 is out of range; allowed [0.001, 10]"),
    (["reproduce", "--set", "K1=1e308"], "K1 = 1e+308 is out of range; allowed (0, 10000]"),
    (["reproduce", "--lhat0", "1e308"], "lhat0 = 1e+308 is out of range; allowed (0, 10]"),
    (["reproduce", "--alpha0", "-inf"], "alpha0 = -inf is out of range; allowed [-1.5, 1.5]"),
    (["reproduce", "--alpha0", "-1e308"], "alpha0 = -1e+308 is out of range"),
    (["reproduce", "--set", "l_max=0.01"],
     "l_max = 0.01 is out of range; allowed [l_min = 0.05, 10]"),
    (["reproduce", "--set", "angle_limit=1.55"], "allowed (0, 1.5]"),
    (["reproduce", "--duration", "0.001"],
     "duration = 0.001 is out of range; allowed [0.01, 3600]"),
    (["reproduce", "--duration", "3601"], "allowed [0.01, 3600]"),
    (["compare", "--duration", "0"], "allowed [0.01, 3600]"),
    (["compare", "--seed", "-1"], "seed = -1 is out of range; allowed [0, 4294967295]"),
    (["compare", "--runs", "5"], "runs = 5 is out of range; allowed [10, 100000]"),
    (["reproduce", "--set", "nope=1"], "unknown parameter 'nope'"),
    # test hardware: honoured where a study can, refused (never ignored) where it cannot
    (["compare", "--hardware", "noise_v=0.01"], "omip compare cannot honour it"),
    (["sweep", "--random", "10", "--hardware", "delay=1"], "omip sweep cannot honour it"),
    (["reproduce", "--no-experiment", "--hardware", "delay=1"],
     "--no-experiment runs no virtual experiment"),
    (["reproduce", "--hardware", "wind=1"], "--hardware wind: not a hardware field"),
    (["reproduce", "--hardware", "delay=0.5"], "--hardware delay = 0.5 is not a whole number"),
    (["reproduce", "--hardware", "motors=2"], "--hardware motors = 2.0 is not 0 or 1"),
    (["reproduce", "--hardware", "delay=2"],
     "delay = 2 is out of range; allowed integers in [0, 1]"),
    (["reproduce", "--hardware", "noise_v=1.5"], "noise_v = 1.5 is out of range"),
    (["track", "--hardware", "sample_time=0.2"], "sample_time = 0.2 is out of range"),
]


@pytest.mark.parametrize(("args", "message"), BAD, ids=lambda v: " ".join(v)
                         if isinstance(v, list) else None)
def test_out_of_range_is_one_line_and_exit_2(args, message, capsys, tmp_path):
    code, err = _run([*args, "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    assert err.count("\n") == 1
    assert message in err
    assert not (tmp_path / "out").exists()  # checked before any work


def test_ranges_are_stated_once_the_help_shows_them(capsys):
    with pytest.raises(SystemExit):
        main(["reproduce", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name in ("alpha0", "lhat0", "duration"):
        assert range_text(name) in text
    assert range_text("duration") == "[0.01, 3600]"


@pytest.mark.parametrize("text", ["-1e-3", "-inf", "-1e308", "-0.0", "-2"])
def test_negative_numbers_are_values_not_options(text):
    assert _negative_numbers(["reproduce", "--alpha0", text]) == ["reproduce",
                                                                 f"--alpha0={text}"]
    assert _negative_numbers(["reproduce", "--alpha0", "--json"]) == ["reproduce", "--alpha0",
                                                                    "--json"]


def test_a_negative_angle_runs(tmp_path, capsys):
    code, err = _run(["reproduce", "--alpha0", "-1e-3", "--duration", "0.5",
                      "--no-experiment", "--out", str(tmp_path)], capsys)
    assert code == 0, err


@pytest.mark.parametrize("kind", ["empty", "file", "unwritable", "too-long"])
def test_bad_output_directory_fails_first(kind, tmp_path, capsys):
    if kind == "empty":
        out, expect = "", "--out is empty"
    elif kind == "file":
        (tmp_path / "f").write_text("x")
        out, expect = str(tmp_path / "f"), "cannot write there"
    elif kind == "unwritable":
        out, expect = "/proc/omip/out", "cannot write there"
    else:
        out, expect = str(tmp_path / ("x" * 300)), "cannot write there"
    code, err = _run(["reproduce", "--out", out], capsys)
    assert code == 2
    assert err.count("\n") == 1
    assert expect in err


@pytest.fixture
def tree(tmp_path, monkeypatch):
    """A copy of generated/ the runtime reads (OMIP_GENERATED), to damage."""
    copy = tmp_path / "generated"
    shutil.copytree(artifacts.generated_dir(), copy)
    monkeypatch.setenv("OMIP_GENERATED", str(copy))
    artifacts.manifest.cache_clear()
    artifacts.function.cache_clear()
    yield copy
    artifacts.manifest.cache_clear()
    artifacts.function.cache_clear()


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


@pytest.mark.parametrize("damage", only(["table1-value", "bad-json", "digest-missing",
                                    "casadi-file", "casadi-missing"], ["casadi-file"]))
def test_artifact_problems_are_one_line_and_exit_3(tree, damage, tmp_path):
    manifest = tree / "manifest.json"
    if damage == "table1-value":
        _edit(manifest, '"value": 0.5\n', '"value": 0.6\n')  # one byte of Table 1 (M)
    elif damage == "bad-json":
        manifest.write_text(manifest.read_text()[:-20])
    elif damage == "digest-missing":
        (tree / "manifest.sha256").unlink()
    elif damage == "casadi-file":
        for f in (tree / "casadi").glob("*.casadi"):
            f.write_bytes(f.read_bytes()[:-10])
    else:
        for f in (tree / "casadi").glob("*.casadi"):
            f.unlink()
    env = {**os.environ, "OMIP_GENERATED": str(tree)}
    proc = subprocess.run([sys.executable, "-m", "omip", "reproduce", "--duration", "0.5",
                           "--no-experiment", "--out", str(tmp_path / "o")], env=env,
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 3, proc.stderr
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith("omip reproduce: generated artifacts: ")
    assert "Traceback" not in proc.stderr


def test_the_manifest_digest_catches_a_one_byte_edit(tree):
    _edit(tree / "manifest.json", '"value": 0.5\n', '"value": 0.6\n')
    with pytest.raises(artifacts.ArtifactError, match=r"does not match manifest\.sha256"):
        artifacts.manifest()


def test_unknown_state_order_is_an_artifact_error():
    with pytest.raises(artifacts.ArtifactError, match="no state order 'nope'"):
        artifacts.state_order("nope")


def test_lqr_is_designed_only_for_the_lqr_controller(monkeypatch):
    """Packing P designs nothing; a run designs the LQR gain only for the LQR controller, so
    a design that fails for extreme parameters cannot stop another controller's run."""
    from omip.model import designs  # noqa: PLC0415

    def broken(_params, _weights=None):
        raise ParameterError("no LQR design")

    monkeypatch.setattr(designs, "lqr_gain", broken)
    p = Params.paper()
    lqr = param_layout()["lqr"]
    assert param_vector(p, controller="adaptive")[lqr] == [0.0] * 4
    assert designs.gains_for("adaptive", p) is None
    with pytest.raises(ParameterError, match="no LQR design"):
        designs.gains_for("lqr", p)
    with pytest.raises(ParameterError, match="controller 'lqr' needs its gain"):
        param_vector(p, controller="lqr")  # never silently zero gains
    assert param_vector(p, controller="lqr", lqr=[1.0, 2.0, 3.0, 4.0])[lqr] == [1, 2, 3, 4]
    sim = simulate(p, controller="adaptive", duration=0.5)
    assert sim.event is None


def test_a_non_finite_start_is_an_event_not_nan():
    """The t = 0 signals are guarded like every later step."""
    from omip.core.params import Initial  # noqa: PLC0415

    sim = simulate(Params.paper(), Initial.paper(alphadot0=1e308), duration=1.0)
    assert sim.event is not None
    assert sim.event.kind == "non-finite"
    assert sim.event.t == 0.0
    assert all(np.all(np.isfinite(v)) for v in sim.s.values())


def test_a_collapsed_step_names_the_cause_and_the_remedy():
    text = Event(1.0, "step collapse", {"alpha": 0.1}).describe()
    assert "error test keeps failing" in text
    assert "method='rk4'" in text
    assert "not be finite" not in Event(1.0, "non-finite", {}).describe()


def test_long_runs_show_progress(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "omip", "reproduce", "--duration", "120",
                           "--no-experiment", "--controller", "backstepping", "--out",
                           str(tmp_path)], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "omip: simulation:   0 %" in proc.stderr


def test_a_hardware_override_reaches_every_run_that_uses_it(capsys, tmp_path):
    """--hardware is honoured, not ignored: the virtual experiment and its ablation (one effect
    removed from the overridden hardware) run with it."""
    import json  # noqa: PLC0415
    from dataclasses import replace  # noqa: PLC0415

    from omip.run.experiment import Hardware, run_experiment  # noqa: PLC0415

    code, err = _run(["reproduce", "--duration", "1", "--hardware", "delay=1", "--hardware",
                      "bias=0.02", "--out", str(tmp_path / "out")], capsys)
    assert code == 0, err
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    hw = m["experiment"]["hardware"]
    assert (hw["delay"], hw["bias"]) == (1, 0.02)
    quiet = run_experiment(duration=1.0, hardware=Hardware(delay=1, bias=0.02, noise_v=0.0))
    row = next(r for r in m["experiment"]["ablation"] if r["case"] == "no sensor noise")
    assert row["final_lhat_xz"] == pytest.approx(quiet.final()["lhat_x"], rel=1e-12)
    default = run_experiment(duration=1.0, hardware=replace(Hardware(), noise_v=0.0))
    assert row["final_lhat_xz"] != pytest.approx(default.final()["lhat_x"], rel=1e-9)
