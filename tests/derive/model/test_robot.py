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
     "allowed [0.001, 1000] kg")),
    # in range once, and then no LQR and no fixed point for them: refused up front now
    (lambda d: d["platform"].update(M=5e-324), ("[platform] M = 5e-324 is out of range; "
     "allowed [0.001, 1000] kg")),
    (lambda d: d["environment"].update(g=1e-300), ("[environment] g = 1e-300 is out of "
     "range; allowed [0.1, 100] m/s^2")),
    (lambda d: d["wheels"].update(radius={"value": 5, "source": "x"}),
     "[wheels] radius = 5 is out of range; allowed (0, 1] m"),
    (lambda d: d["rod"].update(l={"value": 0.3, "soruce": "Table 1"}),
     "unknown field 'soruce'"),
    (lambda d: d["rod"].update(l={"value": 0.3, "source": "Table 1", "assumed": "x"}),
     ('must be a number or { value = ..., NOTE = "..." }, with one NOTE of source, '
      'assumed, identified')),
    (lambda d: d["wheels"].update(angles_deg=[0, 180]), "has 2 wheels; allowed [3, 12]"),
    (lambda d: d["wheels"].update(angles_deg=[0, 90, 360]), ("wheels 1 and 3 sit at the same "
     "angle")),
    (lambda d: d["wheels"].update(angles_deg=[0, 1, 2]), "all sit close to one side"),
    (lambda d: d["wheels"].update(angles_deg=[0, 90, 400]),
     "angles_deg[2] = 400 is out of range; allowed [-360, 360] deg"),
    (lambda d: d["control"].update(K1="5"), "[control] K1 = '5' is not a finite number"),
    (lambda d: d.update(name="my robot"), "name = 'my robot' must be"),
    (lambda d: d["sensor"].update(adc_bits=10.5), ("[sensor] adc_bits = 10.5 is not a whole "
     "number; allowed integers in [6, 16]")),
    (lambda d: d["sensor"].update(adc_bits={"value": 17, "source": "x"}),
     "[sensor] adc_bits = 17 is out of range; allowed [6, 16]"),
    (lambda d: d["sensor"].update(v_min=5), "[sensor] v_max = 5 must exceed v_min = 5 V"),
    (lambda d: d["virtual"].update(delay=2), "[virtual] delay = 2 is out of range"),
    (lambda d: d["virtual"].update(bias=0.1),
     "[virtual] bias = 0.1 is out of range; allowed (-0.1, 0.1) rad"),
    (lambda d: d.update(hardware={}), "unknown key 'hardware'"),
    (lambda d: (d["motors"].update(resistance=1e-6), d["motors"].pop("force_max")),
     "[motors] force_max (default: the motors' stall force at the rim"),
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


def test_left_out_keys_take_their_documented_defaults(paper_data):
    data = copy.deepcopy(paper_data)
    del data["virtual"]
    for key in ("adc_bits", "v_min", "v_max"):
        del data["sensor"][key]
    del data["motors"]["force_max"]
    robot = _parse(data)
    values = dict(robot.values)
    get = robot.value
    stall = (get("motors.efficiency") * get("motors.gear_ratio") * get("motors.torque_constant")
             * get("motors.supply_voltage") / (get("motors.resistance") * get("wheels.radius")))
    assert get("motors.force_max") == stall  # exact: 48.64 N for the paper's motors
    assert stall == sp.Rational(4864, 100)
    assert (get("sensor.adc_bits"), get("sensor.v_min"), get("sensor.v_max")) == (10, 0, 5)
    for virtual, model in (("I", "rod.I"), ("c", "rod.c"), ("k", "platform.k")):
        assert get(f"virtual.{virtual}") == get(model)
        assert values[f"virtual.{virtual}"].note == "default"
    entry = robot.manifest_entry()["values"]["motors.force_max"]
    assert entry["default"].startswith("the motors' stall force at the rim")


def test_the_paper_robot_file_states_its_virtual_robot():
    values = dict(R.paper().values)
    assert R.paper().value("virtual.I") == sp.Rational(3, 1000)  # m (2 l)^2 / 12
    assert R.paper().value("motors.force_max") == 50
    for path in ("virtual.I", "virtual.c", "virtual.k", "motors.force_max"):
        assert values[path].note == "assumed", path
