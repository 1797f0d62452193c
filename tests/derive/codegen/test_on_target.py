"""The generated controller on simulated microcontrollers: the golden vectors of ``omip_step``
and of the motor command (``omip_duty``) on the ATmega328P (8-bit, no FPU; simavr,
cycle-accurate) and on a Cortex-M4F (single-precision FPU; QEMU).

The toolchains (Debian's gcc-avr, avr-libc, simavr, gcc-arm-none-eabi, libnewlib-arm-none-eabi,
qemu-system-arm) are installed by ``python3 dev.py test`` when they are missing and it can
(root and apt-get); otherwise a target's tests are skipped with one line saying what is
missing.
"""

from __future__ import annotations

import numpy as np
import pytest

from derive.codegen import spec as SP
from derive.model import robot as R
from derive.model import symbols as S
from tests.targets import avr, cortex_m4, harness

pytestmark = pytest.mark.slow

TARGETS = {"atmega328p": avr, "cortex-m4f": cortex_m4}


@pytest.fixture(scope="module", params=list(TARGETS))
def target_run(request, root, tmp_path_factory):
    """``(target module, generated/c, the harness's calls)`` per target."""
    target = TARGETS[request.param]
    gone = target.missing()
    if gone:
        pytest.skip(f"{', '.join(gone)} not installed: the {target.NAME} tests did not run "
                    "(python3 dev.py test installs them as root)")
    cdir = root / "generated" / "c"
    return target, cdir, target.run(target.build(cdir, tmp_path_factory.mktemp(request.param)))


def _want(row: list[str], first: int) -> np.ndarray:
    return np.array([float(v) for v in row[first:]])


def test_the_harness_ran_to_its_end(target_run):
    _, _, calls = target_run
    assert calls.ended
    assert calls.init[0] == 0  # omip_init accepts the robot's defaults


def test_the_golden_vectors_of_the_step_pass_on_target(target_run):
    _, cdir, calls = target_run
    _, golden = harness.table(cdir, harness.CONTROL_TABLE)
    n_in = harness.control_inputs(cdir)
    assert len(calls.steps) == len(golden) > 0
    for (status, _, _, outs), row in zip(calls.steps, golden, strict=True):
        want = _want(row, n_in)
        assert status == int(want[0])
        scale = max(1.0, float(np.max(np.abs(want[1:]))))
        # single precision through the longest expressions: the error model of make check
        np.testing.assert_allclose(outs, want[1:], rtol=0, atol=2e-3 * scale)


def test_the_golden_vectors_of_the_motor_command_pass_on_target(target_run):
    _, cdir, calls = target_run
    columns, golden = harness.table(cdir, harness.MOTOR_TABLE)
    n_in = harness.motor_inputs(cdir)
    # the harness runs omip_duty on the robot's defaults: the table must have been made with them
    defaults = SP.defaults(R.paper())
    p_cols = [c for c in columns[:n_in] if c.startswith("p[")]
    fields = [S.describe(sym).name for sym in SP.MOTOR_P]
    assert len(p_cols) == len(fields)
    assert len(calls.duties) == len(golden) > 0
    for (status, _, _, duty), row in zip(calls.duties, golden, strict=True):
        p = [float(row[columns.index(c)]) for c in p_cols]
        assert p == pytest.approx([defaults[f] for f in fields], rel=1e-12)
        want = _want(row, n_in)
        n = len(duty)
        np.testing.assert_allclose(duty, want[:n], rtol=0, atol=1e-4)
        assert status == (4 if want[n] > 0 else 0)  # OMIP_FAULT_SATURATED when clipped


def test_the_stack_is_measured(target_run):
    _, _, calls = target_run
    stacks = [s for _, _, s, _ in calls.steps + calls.duties]
    assert all(16 < s < 1024 for s in stacks)


@pytest.mark.parametrize("target_run", ["atmega328p"], indirect=True)  # QEMU counts none
def test_cycles_are_counted_on_the_atmega328p(target_run):
    _, _, calls = target_run
    assert calls.init[1] > 1000
    cycles = [c for _, c, _, _ in calls.steps + calls.duties]
    assert all(1000 < c < 1_000_000 for c in cycles)


def test_a_whole_period_on_target_is_the_step_and_the_duty(target_run):
    """omip_period (the heading's sine and cosine shared) gives on the target, bit for bit,
    the step of the same row and omip_duty called apart on its forces."""
    _, _, calls = target_run
    assert len(calls.periods) == len(calls.steps) == len(calls.apart) > 0
    for (status, _, _, outs), step, apart in zip(calls.periods, calls.steps, calls.apart,
                                                 strict=True):
        n = len(step[3])
        assert outs[:n] == step[3]
        assert outs[n:] == apart[3]
        assert status == step[0] | apart[0]


@pytest.mark.parametrize("tag", list(harness.LAW_TABLES))
def test_the_lqr_and_the_outer_loop_pass_their_golden_vectors_on_target(target_run, tag):
    """The other controllers omip_init picks (OMIP_LAW_LQR, OMIP_LAW_OUTER): their golden rows
    through omip_step on the target, saturated rows included."""
    _, cdir, calls = target_run
    name = harness.LAW_TABLES[tag][0]
    _, golden = harness.table(cdir, name)
    n_in = harness.control_inputs(cdir, name)
    got = calls.laws.get(tag, [])
    assert len(got) == len(golden) > 0
    for (status, _, _, outs), row in zip(got, golden, strict=True):
        want = _want(row, n_in)
        assert status == int(want[0])
        scale = max(1.0, float(np.max(np.abs(want[1:]))))
        np.testing.assert_allclose(outs, want[1:], rtol=0, atol=2e-3 * scale)
