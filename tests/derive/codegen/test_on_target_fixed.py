"""The fixed-point period (``omip_fixed.c``) on the simulated microcontrollers: the same
integers as on the host, for every row and every product, on the ATmega328P (simavr,
cycle-accurate, with the AVR assembly products) and the Cortex-M4F (QEMU, the portable C).

The host's values are checked against the double-precision law within the derived bounds in
``test_fixed_point.py``; equal bits carry that over to each target.
"""

from __future__ import annotations

import pytest

from tests.targets import avr, cortex_m4, fixed_harness, wcet

pytestmark = pytest.mark.slow

TARGETS = {"atmega328p": avr, "cortex-m4f": cortex_m4}
SATURATED = 4


@pytest.fixture(scope="module")
def cdir(root):
    return root / "generated" / "c"


@pytest.fixture(scope="module")
def inputs(cdir):
    return fixed_harness.rows(cdir), fixed_harness.pairs()


@pytest.fixture(scope="module")
def host(cdir, inputs, tmp_path_factory):
    return fixed_harness.parse(fixed_harness.host(cdir, tmp_path_factory.mktemp("host"),
                                                  *inputs))


@pytest.fixture(scope="module", params=list(TARGETS))
def target_run(request, cdir, inputs, tmp_path_factory):
    """``(target module, what its harness printed)``."""
    target = TARGETS[request.param]
    gone = target.missing()
    if gone:
        pytest.skip(f"{', '.join(gone)} not installed: the {target.NAME} fixed-point tests "
                    "did not run (python3 dev.py test installs them as root)")
    return target, fixed_harness.on_target(target, cdir, tmp_path_factory.mktemp(request.param),
                                           *inputs)


def test_the_host_harness_covers_both_branches(host, inputs):
    assert host.ended
    assert len(host.periods) == len(inputs[0]) > 30
    statuses = [s for s, _, _, _ in host.periods]
    assert any(s & SATURATED for s in statuses)
    assert any(s == 0 for s in statuses)


def test_every_period_gives_the_hosts_integers(target_run, host):
    _, calls = target_run
    assert calls.ended
    assert len(calls.periods) == len(host.periods)
    for (s, _, _, out), (hs, _, _, hout) in zip(calls.periods, host.periods, strict=True):
        assert s == hs
        assert out == hout


@pytest.mark.parametrize("law", ["lqr", "outer"])
def test_the_fixed_point_lqr_and_outer_loop_give_the_hosts_integers(target_run, host, law):
    """omip_q_lqr_period and omip_q_outer_period (its filter too) on the target, row for row
    the host's bits (saturated rows too)."""
    _, calls = target_run
    mine, theirs = getattr(calls, law), getattr(host, law)
    assert len(mine) == len(theirs) > 20
    assert any(s & SATURATED for s, _, _, _ in theirs)
    assert any(s == 0 for s, _, _, _ in theirs)
    assert [(s, out) for s, _, _, out in mine] == [(s, out) for s, _, _, out in theirs]


def test_every_product_gives_the_hosts_integers(target_run, host):
    """On the ATmega328P the products are the assembly routines: the same formula."""
    _, calls = target_run
    assert len(calls.products) == len(host.products) > 40
    assert calls.products == host.products


def test_the_stack_is_measured(target_run):
    _, calls = target_run
    assert all(16 < s < 1024 for _, _, s, _ in calls.periods)


@pytest.mark.parametrize("target_run", ["atmega328p"], indirect=True)  # QEMU counts none
def test_cycles_are_counted_on_the_atmega328p(target_run):
    _, calls = target_run
    assert all(2000 < c < 200_000 for _, c, _, _ in calls.periods + calls.lqr + calls.outer)


@pytest.fixture(scope="module")
def static_bounds(cdir, tmp_path_factory):
    """Each period's static cycle bound (``tests/targets/wcet.py``) in a firmware's image."""
    if avr.missing():
        pytest.skip(f"{', '.join(avr.missing())} not installed: the static cycle bound did not "
                    "run (python3 dev.py test installs them as root)")
    return {name: a.bound(name).cycles
            for name, a in wcet.analyses(cdir, tmp_path_factory.mktemp("wcet")).items()}


@pytest.mark.parametrize("target_run", ["atmega328p"], indirect=True)
def test_the_static_cycle_bound_holds_every_measured_period(target_run, static_bounds):
    """The bound covers every row the harness ran, each law: the measured window holds the
    function and its ``call`` (4 cycles) at least, so a measurement above ``bound + 4`` would
    disprove the bound."""
    _, calls = target_run
    for name, rows in (("omip_q_period", calls.periods), ("omip_q_lqr_period", calls.lqr),
                       ("omip_q_outer_period", calls.outer)):
        measured = max(c for _, c, _, _ in rows)
        assert measured <= static_bounds[name] + 4, (name, measured, static_bounds[name])
        # and a bound of this code, not a number from elsewhere: within half again
        assert static_bounds[name] < 1.5 * measured, (name, measured, static_bounds[name])


@pytest.fixture(scope="module")
def m4_instructions(cdir, inputs, tmp_path_factory):
    """``{word product: [instructions of each omip_q_period]}`` on the Cortex-M4F, the word
    product (SMULL, the default there) and the byte sums (``OMIP_Q_WIDE_MUL=0``), over the
    first rows (saturated ones among them)."""
    if cortex_m4.missing():
        pytest.skip(f"{', '.join(cortex_m4.missing())} not installed: the Cortex-M4F's "
                    "instruction count did not run (python3 dev.py test installs them as root)")
    rows, pairs = inputs
    counts = {}
    for wide in (1, 0):
        elf = fixed_harness.build("arm-none-eabi-gcc",
                                  (*cortex_m4.FLAGS, f"-DOMIP_Q_WIDE_MUL={wide}"),
                                  cortex_m4.PRELUDE, cdir, tmp_path_factory.mktemp(f"m4{wide}"),
                                  rows[:8], pairs[:1], "period",
                                  link=["-T", str(cortex_m4.linker(tmp_path_factory.mktemp("ld")))])
        counts[bool(wide)] = cortex_m4.instructions(elf)
    return counts


def test_the_word_product_makes_the_cortex_m4f_period_cheaper(m4_instructions):
    """One SMULL and a correction a product instead of the byte sums: every period counted
    (the marks around each call are reached), and the worst at most a quarter of the byte
    sums' worst (the same integers: test_every_product_gives_the_hosts_integers)."""
    wide, byte = m4_instructions[True], m4_instructions[False]
    assert len(wide) == len(byte) == 8
    assert all(n > 500 for n in wide)
    assert 4 * max(wide) < max(byte)
