"""The reference firmware in the loop: on the simulated ATmega328P (simavr) and on the host.

Every chip run builds ``firmware/avr`` with its Makefile and runs the image unmodified; the
tests read what a bench would: the robot's state, and the firmware's telemetry.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import numpy as np
import pytest

from omip import use_generated
from omip.run import pil

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module", autouse=True)
def tools():
    gone = pil.missing()
    if gone:
        pytest.skip(f"{', '.join(gone)} not installed: the processor-in-the-loop tests did not "
                    "run (python3 dev.py test installs them as root)")


@pytest.fixture(scope="module")
def paper_runs():
    """The paper's robot from Table 2's tilt, 6 s on the chip and on the host."""
    chip = pil.run_pil(duration=6.0)
    latency = float(np.median(chip.frames["work_cycles"][1:])) / pil.F_CPU
    return chip, pil.run_sil(duration=6.0, latency=latency)


def _settled(run: pil.PilRun, after: float = 3.0) -> float:
    late = run.t >= after
    return float(max(np.max(np.abs(run.q[nm][late])) for nm in ("alpha", "beta")))


def test_the_firmware_balances_the_paper_robot_on_the_chip(paper_runs):
    chip, _ = paper_runs
    assert _settled(chip) < 0.02  # from 0.2 rad: upright within about a degree
    assert not np.any(chip.frames["status"] & pil.STATUS_BITS["envelope"])
    assert np.max(np.abs(chip.q["x"])) < 1.0  # the LQR holds the platform near its start


def test_the_chip_and_the_host_agree_back_to_back(paper_runs):
    chip, host = paper_runs
    check = pil.agree(chip, host)
    assert check["frames"], check
    assert check["replay"], check
    assert check["angle_difference"] <= pil.ANGLE_TOLERANCE, check
    assert _settled(host) < 0.02


def test_the_chips_duty_cycles_are_the_exact_law_within_the_fixed_point_bound(paper_runs):
    chip, _ = paper_runs
    check = pil.exact_duty(chip)
    active = check["active"]
    assert active.sum() == len(active) - 1  # every period but frame 0: no fault
    distance = np.abs(check["chip"][active] - check["exact"][active])
    assert np.all(distance <= check["bound"]), (distance.max(axis=0), check["bound"])
    # the bound is not vacuous: the compare value's rounding nearly attains it
    assert np.all(distance.max(axis=0) > 0.5 * check["bound"])


def test_the_timing_is_the_chips_own(paper_runs):
    chip, _ = paper_runs
    timing = chip.timing()
    per = pil.F_CPU // 100
    assert not timing["overrun"]
    # the step's cycles are data dependent but bounded well inside the period
    assert 0 < timing["step_cycles"]["min"] <= timing["step_cycles"]["max"] < per
    assert timing["work_cycles"]["min"] > timing["step_cycles"]["min"]
    assert 0 < timing["load"] < 1
    # the timer's period is exact; a period's first conversion moves by the wake-up and by
    # the encoders' pin-change interrupts in between: a few hundred cycles, not a period's work
    assert 0 < timing["jitter_cycles"] < 0.01 * per


def test_the_float_firmware_balances_it_too_and_agrees_back_to_back():
    chip = pil.run_pil(duration=3.5, variant="float")
    host = pil.run_sil(duration=3.5, variant="float", latency=0.0045)
    check = pil.agree(chip, host)
    assert check["ok"], check
    assert _settled(chip) < 0.02
    # single precision in software costs more cycles than the fixed point's integers
    fixed = pil.run_pil(duration=1.0)
    assert chip.timing()["step_cycles"]["median"] > fixed.timing()["step_cycles"]["median"]


def _fault_run(fault: str, at: float = 0.5) -> pil.PilRun:
    return pil.run_pil(duration=at + 0.7, fault=fault, fault_time=at)


@pytest.mark.parametrize(("fault", "bit"), [("pot-open", "pot-rail"), ("gyro-rail", "gyro-rail"),
                                            ("stuck-adc", "adc-stuck")])
def test_a_fault_on_the_wire_stops_the_motors_and_latches(fault, bit):
    run = _fault_run(fault)
    status, pwm = run.frames["status"], run.frames["pwm"]
    tripped = np.flatnonzero(status & pil.STATUS_BITS[bit])
    assert tripped.size, f"{fault}: the status never showed {bit}"
    first = tripped[0]
    assert first >= 50  # not before the fault (frame k is period k)
    assert np.all(status[first:] & pil.STATUS_BITS[bit])  # latched
    assert np.all(pwm[first:] == 0)  # the motors stopped
    assert np.all(run.duty[first + 1:] == 0)  # and the chip's pins say so


def test_an_overrun_stops_the_motors_and_latches():
    run = _fault_run("overrun", at=0.0)
    status = run.frames["status"]
    assert np.all(status[1:] & pil.STATUS_BITS["overrun"])
    assert np.all(run.duty[2:] == 0)
    assert run.timing()["overrun"]


def _altered(tmp_path, old: str, new: str):
    src = tmp_path / "src"
    shutil.copytree(pil.FIRMWARE, src, ignore=shutil.ignore_patterns("build"))
    main = src / "main.c"
    text = main.read_text()
    assert old in text
    main.write_text(text.replace(old, new, 1))
    return pil.build_firmware(tmp_path / "build", source=src)


@pytest.mark.parametrize(("name", "old", "new"), [
    ("motor 1's direction on motor 2's pin", "const uint8_t pin[4] = {_BV(PD7),",
     "const uint8_t pin[4] = {_BV(PD4),"),
    ("the ADC on its internal 1.1 V reference", "ADMUX = (uint8_t)(_BV(REFS0) | ch);",
     "ADMUX = (uint8_t)(_BV(REFS0) | _BV(REFS1) | ch);"),
    ("every tenth tick missed", "    ++ticks;",
     "    static uint8_t n;\n    if (++n % 10) {\n        ++ticks;\n    }"),
])
def test_a_firmware_that_differs_fails_back_to_back(tmp_path, name, old, new):
    elf = _altered(tmp_path, old, new)
    chip = pil.run_pil(duration=2.0, elf=elf)
    host = pil.run_sil(duration=2.0, latency=0.0035)
    assert not pil.agree(chip, host)["ok"], name


def test_the_firmware_builds_strict_for_every_variant_and_law(tmp_path):
    for variant in pil.VARIANTS:
        for law in pil.LAWS:
            elf = pil.build_firmware(tmp_path / f"{variant}-{law}", variant=variant, law=law)
            size = subprocess.run(["avr-size", "-A", str(elf)], capture_output=True,
                                  text=True, check=True).stdout
            sections = {m[1]: int(m[2]) for m in re.finditer(r"^\.(\w+)\s+(\d+)", size, re.M)}
            flash = sections["text"] + sections.get("data", 0)
            ram = sections.get("data", 0) + sections.get("bss", 0)
            assert flash <= 32768 - 512, (variant, law, flash)  # beside a 512 B bootloader
            assert ram <= 1024, (variant, law, ram)  # half the RAM left to the stack


def test_a_run_refuses_what_the_board_fixes_and_mismatched_runs(paper_runs):
    from omip import Hardware  # noqa: PLC0415

    for bad in (Hardware(sample_time=0.005), Hardware(motors=False), Hardware(delay=1),
                Hardware(adc_bits=12)):
        with pytest.raises(pil.ParameterError, match="board fixes"):
            pil.run_sil(duration=0.1, hardware=bad)
    for kwargs, word in (({"variant": "double"}, "variant"), ({"law": "pid"}, "law"),
                         ({"fault": "fire"}, "fault"), ({"fault_time": -1.0}, "fault_time"),
                         ({"fault_time": float("nan")}, "fault_time"),
                         ({"duration": 0.0}, "duration"), ({"latency": 0.01}, "latency")):
        with pytest.raises(pil.ParameterError, match=word):
            pil.run_sil(**{"duration": 0.1, **kwargs})
    chip, host = paper_runs
    with pytest.raises(pil.ParameterError, match="host's own"):
        pil.replay(host)
    outer = pil.run_sil(duration=0.1, law="outer")
    with pytest.raises(pil.ParameterError, match="outer"):
        pil.agree(chip, outer)
    with pytest.raises(pil.ParameterError, match="fixed-point LQR"):
        pil.exact_duty(pil.PilRun(**{**chip.__dict__, "law": "outer"}))


def test_a_tree_the_board_cannot_serve_stops_the_build(five_wheels, tmp_path):
    with pytest.raises(pil.ParameterError, match="at most four motors"):
        pil.build_firmware(tmp_path, gen=five_wheels / "c")


def test_the_makefile_refuses_unknown_choices(tmp_path):
    with pytest.raises(pil.ParameterError, match="law"):
        pil.build_firmware(tmp_path, law="pid")
    with pytest.raises(pil.ParameterError, match="variant"):
        pil.build_firmware(tmp_path, variant="double")
    with pytest.raises(pil.ParameterError, match="slow_cycles"):
        pil.build_firmware(tmp_path, slow_cycles=-1)


def test_another_robot_balances_on_the_chip_as_on_the_host(four_wheels):
    use_generated(four_wheels)
    try:
        chip = pil.run_pil(duration=4.0)
        latency = float(np.median(chip.frames["work_cycles"][1:])) / pil.F_CPU
        host = pil.run_sil(duration=4.0, latency=latency)
        check = pil.agree(chip, host)
        assert check["ok"], check
        assert _settled(chip) < 0.02
        assert chip.duty.shape[1] == 4
    finally:
        use_generated(None)


def test_omip_pil_writes_its_report_and_refuses_bad_input(tmp_path, capsys):
    from omip.cli import main  # noqa: PLC0415 - the command line on top of the runs

    out = tmp_path / "pil"
    assert main(["pil", "--duration", "1", "--out", str(out), "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["periods"] == 100
    assert metrics["completed"]
    assert metrics["back_to_back"]["replay"]
    assert metrics["simulation"]["duration"] == pytest.approx(0.99)
    for name in ("report.md", "metrics.json", *metrics["figures"]):
        assert (out / name).stat().st_size > 0
    assert main(["pil", "--duration", "-1", "--out", str(out)]) == 2
    assert "duration" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["pil", "--law", "pid"])
    assert exc.value.code == 2
