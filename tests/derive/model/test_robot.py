"""The robot description: the paper's file holds the paper's data, and bad files are refused
with one message naming the key and its range."""

from __future__ import annotations

import copy
import subprocess
import sys
import tomllib

import pytest
import sympy as sp

from derive.model import robot as R
from derive.model import scenario as SC
from derive.model import symbols as S
from derive.model import wheels


@pytest.fixture(scope="module")
def paper_data(root) -> dict:
    return tomllib.loads((root / "robots" / "viet2012.toml").read_text())


def test_the_paper_robot_has_table_1_exactly():
    robot = R.paper()
    values = robot.symbol_values()
    for sym, value in SC.TABLE1.items():
        assert values[sym] == value, sym
        assert robot.sources()[sym] == "Table 1"
    assert values[S.I] == values[S.c] == values[S.k] == 0  # assumption 3


def test_the_paper_robot_has_fig_3_and_eq_46():
    robot = R.paper()
    assert robot.angles == wheels.WHEEL_ANGLES
    assert robot.value("sensor.travel_deg") * sp.pi / 180 == sp.pi / 3


def test_every_value_the_paper_does_not_give_is_marked_assumed():
    values = dict(R.paper().values)
    for path in ("wheels.radius", "motors.gear_ratio", "motors.torque_constant",
                 "motors.resistance", "motors.supply_voltage", "motors.efficiency",
                 "rod.I", "platform.I_z", "control.yaw_wn", "control.yaw_zeta"):
        assert values[path].note == "assumed", path
        assert values[path].text.strip(), path


def _parse(data: dict) -> R.Robot:
    return R.parse(data, "test.toml")


@pytest.mark.parametrize(("change", "message"), [
    (lambda d: d["platform"].update(mass=1.0), "unknown key [platform] mass; allowed: M, L"),
    (lambda d: d.update(colour="red"), "unknown key 'colour'"),
    (lambda d: d["platform"].pop("L"), "missing [platform] L"),
    (lambda d: d["platform"].update(M=-1.0), ("[platform] M = -1.0 is out of range; "
     "allowed (0, 1000] kg")),
    (lambda d: d["wheels"].update(radius={"value": 5, "source": "x"}),
     "[wheels] radius = 5 is out of range; allowed (0, 1] m"),
    (lambda d: d["rod"].update(l={"value": 0.3, "soruce": "Table 1"}),
     "unknown field 'soruce'"),
    (lambda d: d["wheels"].update(angles_deg=[0, 180]), "has 2 wheels; allowed [3, 12]"),
    (lambda d: d["wheels"].update(angles_deg=[0, 90, 360]), ("wheels 1 and 3 sit at the same "
     "angle")),
    (lambda d: d["wheels"].update(angles_deg=[0, 1, 2]), "all sit close to one side"),
    (lambda d: d["wheels"].update(angles_deg=[0, 90, 400]),
     "angles_deg[2] = 400 is out of range; allowed [-360, 360] deg"),
    (lambda d: d["control"].update(K1="5"), "[control] K1 = '5' is not a finite number"),
    (lambda d: d.update(name="my robot"), "name = 'my robot' must be"),
])
def test_a_bad_description_is_refused_naming_the_key(paper_data, change, message):
    data = copy.deepcopy(paper_data)
    change(data)
    with pytest.raises(R.RobotError) as err:
        _parse(data)
    assert message in str(err.value)
    assert str(err.value).startswith("test.toml: ")
    assert "\n" not in str(err.value)


def test_the_command_line_refuses_a_bad_file_in_one_line(root, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((root / "robots" / "viet2012.toml").read_text()
                   .replace("angles_deg = [90, -30, 210]", "angles_deg = [0, 1]"))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "derive", "generate", "--robot", str(bad),
                           "--out", str(out)], capture_output=True, text=True, cwd=root,
                          check=False)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1
    assert "angles_deg has 2 wheels" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()  # nothing written


def test_generated_stays_the_paper_robot(root):
    proc = subprocess.run([sys.executable, "-m", "derive", "generate", "--robot",
                           str(root / "robots" / "four_wheel.toml")], capture_output=True,
                          text=True, cwd=root, check=False)
    assert proc.returncode == 2
    assert "--robot needs --out" in proc.stderr
