"""The static cycle bound (``tests/targets/wcet.py``) on small images: what it must refuse,
and a path it must count exactly."""

from __future__ import annotations

import re
import shutil
import subprocess

import pytest

from tests.targets import avr, wcet, wcet_loops

pytestmark = pytest.mark.slow

SOURCE = r"""
#include <stdint.h>
void spin(volatile uint8_t *p, uint8_t n) { do { *p = n; } while (--n); }
void nest(volatile uint8_t *p)
{
    for (uint8_t i = 0; i < 5; ++i) { for (uint8_t j = 0; j < 7; ++j) { *p = j; } }
}
void scan(volatile uint8_t *p) { while (*p) { ++p; } }
void clear(volatile uint8_t *p, uint8_t n) { for (uint8_t i = 0; i < n; ++i) p[i] = 0; }
typedef void (*fn)(void);
void jump(fn f) { f(); }
__attribute__((noinline)) int8_t pick(int8_t a) { return a > 0 ? (int8_t)(a + 1) : 0; }
int8_t twice(int8_t a) { return (int8_t)(pick(a) + pick((int8_t)-a)); }
typedef struct { uint8_t b[100]; } blob;
void copy(blob *dst, const blob *src) { *dst = *src; }
__attribute__((noinline)) void fill(volatile int32_t *p) { *p = 3; }
int32_t frame(void) { int32_t t; fill(&t); return t; }
int main(void) { return 0; }
"""


@pytest.fixture(scope="module")
def image(tmp_path_factory):
    if avr.missing() or shutil.which("avr-objdump") is None:
        pytest.skip("avr-gcc, avr-objdump not installed: the static cycle bound's own tests "
                    "did not run (python3 dev.py test installs them as root)")
    elf = wcet.compile_image(tmp_path_factory.mktemp("static"), "small", SOURCE,
                             ["-mmcu=atmega328p", "-Os"])
    return wcet.Analysis(wcet.Image(elf))


def test_a_loop_is_refused_with_its_place(image):
    """``p[i] = 0`` for ``i < n``: a pointer compared with an end pointer, whose count no
    byte of the loop decides."""
    with pytest.raises(wcet.WcetError, match=r"clear: a loop at 0x[0-9a-f]+ whose count"):
        image.bound("clear")


def test_a_counter_of_any_start_runs_at_most_256_passes(image):
    """``do { *p = n; } while (--n)`` with ``n`` the caller's: from every start the counter
    reaches zero within 256 passes (n = 0 wraps first), the branch taken 255 times."""
    code = [i for a, i in sorted(image.image.code.items())
            if image.image.symbols["spin"] <= a < image.image.symbols["nest"]]
    assert [i.mnemonic for i in code] == ["movw", "st", "subi", "brne", "ret"], code
    body = sum(wcet.CYCLES[i.mnemonic] for i in code[:3])
    assert image.bound("spin").cycles == 255 * (body + 2) + body + 1 + 4
    assert image.bound("spin").facts == frozenset()


def test_a_loop_inside_a_loop_and_a_data_dependent_one_are_refused(image):
    with pytest.raises(wcet.WcetError, match="a loop inside the loop"):
        image.bound("nest")
    with pytest.raises(wcet.WcetError, match=r"scan: a loop at 0x[0-9a-f]+ whose count is not "
                                             "derived"):
        image.bound("scan")


def test_an_indirect_call_is_refused(image):
    with pytest.raises(wcet.WcetError, match="indirect"):
        image.bound("jump")


def test_a_branch_counts_its_longer_side_and_calls_add_their_callees(image):
    pick = image.bound("pick")
    code = {a: i for a, i in image.image.code.items()
            if image.image.symbols["pick"] <= a < image.image.symbols["twice"]}
    # every instruction once, a taken branch one more: no path is longer than that
    straight = sum(wcet.CYCLES.get(i.mnemonic, 1) for i in code.values())
    assert 0 < pick.cycles <= straight + sum(i.mnemonic in wcet.BRANCHES for i in code.values())
    twice = image.bound("twice")
    assert [name for name, _ in twice.calls] == ["pick", "pick"]
    assert twice.cycles > 2 * (pick.cycles + wcet.CYCLES["call"])


@pytest.mark.parametrize("robot", ["paper", "four_wheels", "five_wheels"])
def test_every_robots_periods_have_a_bound(robot, request, root, tmp_path):
    """Every robot's periods have a bound that rests on no stated loop fact (a generator
    change that brings an underived loop into a period fails here), and the adaptive period
    is the costliest but the outer loop's."""
    if avr.missing():
        pytest.skip(f"{', '.join(avr.missing())} not installed")
    tree = root / "generated" if robot == "paper" else request.getfixturevalue(robot)
    found = {name: a.bound(name) for name, a in wcet.analyses(tree / "c", tmp_path).items()}
    assert all(b.facts == frozenset() for b in found.values()), found
    bounds = {name: b.cycles for name, b in found.items()}
    assert bounds["omip_q_lqr_period"] < bounds["omip_q_period"] < bounds["omip_q_outer_period"]
    assert all(2_000 < b < 100_000 for b in bounds.values()), bounds
    if robot in PROVEN_UNDER:  # the adaptive period's target, proven (docs/firmware.rst)
        assert bounds["omip_q_period"] <= PROVEN_UNDER[robot], bounds


PROVEN_UNDER = {"paper": 12_000, "four_wheels": 12_000}
"""The cycles ``omip_q_period`` is proven within, by robot: the target (1,333 periods a second
at 16 MHz with the controller alone). The five-wheel robot's irregular layout has none."""


def test_a_copy_loop_counts_its_passes_from_the_ldi_before_its_pointers(image):
    """``*dst = *src`` of 100 bytes: ``ldi rN, 100`` with a pointer's ``movw`` between it and
    the loop's head, then ``ld``, ``st``, ``dec``, ``brne``: exactly 100 passes, the branch
    taken 99 times (avr-gcc -Os: ``movw``, ``ldi``, ``movw``, the loop, ``ret``)."""
    code = [i.mnemonic for a, i in sorted(image.image.code.items())
            if image.image.symbols["copy"] <= a < image.image.symbols["fill"]]
    assert code == ["movw", "ldi", "movw", "ld", "st", "dec", "brne", "ret"], code
    assert image.bound("copy").cycles == 3 + 100 * (2 + 2 + 1) + 99 * 2 + 1 + 4


def test_a_frame_made_by_rcall_to_the_next_word_is_no_call(image):
    """``rcall .+0`` (avr-gcc's two bytes of frame for ``frame``'s local) pushes a return
    address nothing returns to: three cycles, not a call of the rest of the function (which
    counted that rest twice, once for each)."""
    code = [i for a, i in sorted(image.image.code.items())
            if image.image.symbols["frame"] <= a < image.image.symbols["main"]]
    assert [i.mnemonic for i in code].count("rcall") == 2, [i.mnemonic for i in code]
    bound = image.bound("frame")
    assert [name for name, _ in bound.calls] == ["fill"]
    fill = image.bound("fill").cycles
    own = sum(wcet.CYCLES[i.mnemonic] for i in code if i.mnemonic != "call")
    assert bound.cycles == own + wcet.CYCLES["call"] + fill


def test_the_small_build_trades_cycles_for_flash(root, tmp_path):
    """``-DOMIP_Q_SMALL`` (``make -C firmware/avr SMALL=1``) calls the products and the plane
    law instead of writing them out: less flash and more cycles, both counted here."""
    if avr.missing():
        pytest.skip(f"{', '.join(avr.missing())} not installed")
    cdir = root / "generated" / "c"
    fast = wcet.controller_image(cdir, tmp_path / "fast", "omip_q_period")
    small = wcet.controller_image(cdir, tmp_path / "small", "omip_q_period", ["-DOMIP_Q_SMALL"])
    cycles = [wcet.Analysis(wcet.Image(e)).bound("omip_q_period").cycles for e in (fast, small)]
    sizes = [subprocess.run(["avr-size", str(e)], capture_output=True, text=True,
                            check=True).stdout for e in (fast, small)]
    flash = [int(text.split("\n")[1].split()[0]) for text in sizes]
    assert cycles[0] < cycles[1], cycles
    assert flash[1] < flash[0], flash
    calls = {name for name, _ in wcet.Analysis(wcet.Image(small)).bound("omip_q_period").calls}
    assert {"omip_q_mul", "plane_law"} <= calls, calls


def test_the_command_prints_each_bound_beside_what_simavr_measured(root, capsys):
    """``python3 dev.py wcet``: each period's bound, then the measured maximum over the
    harness's rows, which the bound holds (the measured window counts the ``call``, 4
    cycles); then ``omip_init``'s, with the facts it rests on; a tree that is not one: one
    line, exit 2."""
    if avr.missing():
        pytest.skip(f"{', '.join(avr.missing())} not installed")
    assert wcet.main([]) == 0
    out = capsys.readouterr().out
    bounds = [int(b) for b in re.findall(r"^omip_\w+: at most (\d+) cycles", out, re.M)]
    measured = [int(m) for m in re.findall(r"measured in simavr: (?:at most )?(\d+) cycles",
                                           out)]
    assert len(bounds) == len(measured) == len(wcet.LAWS) + 1, out
    assert all(m <= b + 4 for b, m in zip(bounds, measured, strict=True)), out
    assert out.count("rests on the stated bound of") == len(wcet_loops.FACTS), out
    assert wcet.main([str(root / "docs")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "not a generated tree" in err
