"""A robot of one's own: four omni-wheels at 45, 135, 225 and 315 deg, generated and run.

Acceptance of the robot issue: the tree generates; its wheel forces reproduce any commanded
``(F_x, F_y, N_z)``; ``omip reproduce --generated DIR`` balances it; the paper's verdict table
is the same as in ``generated/``.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from omip import cli, simulate, use_generated
from omip.core import artifacts

pytestmark = pytest.mark.slow


@pytest.fixture
def using(four_wheels):
    use_generated(four_wheels)
    yield four_wheels
    use_generated(None)


@pytest.mark.usefixtures("using")
def test_the_tree_is_for_four_wheels():
    assert artifacts.wheel_count() == 4
    assert artifacts.robot()["wheels"]["angles_deg"] == [45.0, 135.0, 225.0, 315.0]
    fun = artifacts.function("wheel_forces")
    assert fun.size1_out(0) == 4


@pytest.mark.usefixtures("using")
def test_its_wheel_forces_reproduce_any_command():
    alloc, balance = artifacts.function("wheel_forces"), artifacts.function("platform_force")
    rng = np.random.default_rng(4)
    for _ in range(200):
        wrench, L = rng.uniform(-50, 50, 3), rng.uniform(0.05, 1.0)
        back = np.asarray(balance(alloc(wrench, L), L)).ravel()
        assert np.allclose(back, wrench, rtol=1e-14, atol=1e-12)


@pytest.mark.usefixtures("using")
def test_it_balances():
    sim = simulate(plant="coupled")
    assert sim.event is None
    final = sim.final()
    assert abs(final["alpha"]) < 1e-6
    assert abs(final["beta"]) < 1e-6
    assert set(sim.wheels) == {"F1", "F2", "F3", "F4"}


def test_omip_reproduce_on_the_tree(four_wheels, tmp_path):
    out = tmp_path / "rep"
    assert cli.main(["reproduce", "--generated", str(four_wheels), "--out", str(out),
                     "--no-experiment"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["robot"]["name"] == "four-wheel"
    assert metrics["simulation"]["event"] is None
    assert "4 omni-wheels at 45, 135, 225, 315 deg" in (out / "report.md").read_text()
    assert artifacts.wheel_count() == 3  # the default tree again after the command


def test_the_papers_verdicts_are_unchanged(root, four_wheels):
    def verdicts(path):
        text = (path / "VERIFICATION.md").read_text()
        return text.split("## The robot generated for")[0]

    assert verdicts(four_wheels) == verdicts(root / "generated")
    assert "four-wheel" in (four_wheels / "VERIFICATION.md").read_text()


def test_its_c_library_builds_and_simulates(four_wheels, tmp_path):
    cdir = four_wheels / "c"
    exe = tmp_path / "sim"
    subprocess.run(["gcc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2",
                    "-I", str(cdir), str(cdir / "omip_sim.c"), str(cdir / "omip_model.c"),
                    str(cdir / "omip_controller.c"), "-lm", "-o", str(exe)], check=True)
    csv = tmp_path / "sim.csv"
    subprocess.run([str(exe), str(csv), "coupled"], check=True)
    header, *rows = csv.read_text().splitlines()
    assert header.endswith("F1,F2,F3,F4,status")
    last = dict(zip(header.split(","), map(float, rows[-1].split(",")), strict=True))
    assert abs(last["alpha"]) < 1e-6
    assert abs(last["psi"]) < 1e-9


def test_a_missing_tree_is_one_line_and_exit_2(tmp_path, capsys):
    assert cli.main(["reproduce", "--generated", str(tmp_path / "nope"), "--out",
                     str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "--generated" in err
    assert "manifest.json" in err


def test_a_tree_others_can_write_is_refused(four_wheels, tmp_path):
    import shutil  # noqa: PLC0415

    tree = tmp_path / "tree"
    shutil.copytree(four_wheels, tree)
    (tree / "manifest.json").chmod(0o666)
    with pytest.raises(artifacts.ArtifactError, match=r"manifest\.json is writable by group"):
        use_generated(tree)
    assert artifacts.wheel_count() == 3  # still the default tree


def test_a_switch_during_a_read_says_so_not_a_hash_alarm(four_wheels, monkeypatch):
    """``use_generated`` from another thread lands while a file is read: the file comes from
    the new tree, the manifest still from the old one's cache. The error names the switch (it
    used to report a hash mismatch of two intact trees)."""
    use_generated(None)
    artifacts.manifest()  # the paper's manifest, cached
    real = artifacts.generated_dir

    def switch_under_the_reader():
        artifacts._SWITCHES[0] += 1  # the other thread's use(): first the counter and the
        artifacts._CHOSEN[:] = [four_wheels]  # choice, then (not yet) the caches
        return real()

    monkeypatch.setattr(artifacts, "generated_dir", switch_under_the_reader)
    try:
        with pytest.raises(artifacts.ArtifactError, match="switched"):
            artifacts.text("c/omip.h")
    finally:
        monkeypatch.undo()
        artifacts._SWITCHES[0] += 1  # the other thread's use() ends
        use_generated(None)
    assert artifacts._SWITCHES[0] % 2 == 0
    assert "omip" in artifacts.text("c/omip.h")  # afterwards, reads are fine
