"""The static bound's loops (``tests/targets/wcet_loops.py``): the abstract instructions
against simavr's, the passes of a synthetic loop, and ``omip_init``'s bound against what
simavr measured (small compiled loops: ``test_static_cycles.py``)."""

from __future__ import annotations

import random
import re

import pytest

from tests.targets import avr, wcet, wcet_loops

pytestmark = pytest.mark.slow

FORMS = ("add r16, r17", "adc r16, r17", "sub r16, r17", "sbc r16, r17", "subi r16, K",
         "sbci r16, K", "cp r16, r17", "cpc r16, r17", "cpi r16, K", "and r16, r17",
         "andi r16, K", "or r16, r17", "ori r16, K", "eor r16, r17", "com r16", "neg r16",
         "inc r16", "dec r16", "lsl r16", "lsr r16", "ror r16", "rol r16", "asr r16",
         "swap r16", "mov r16, r17", "movw r24, r16", "ser r16", "clr r16", "tst r16",
         "bst r16, 3", "bld r16, 5", "adiw r24, W", "sbiw r24, W", "mul r16, r17",
         "add r16, r16", "adc r16, r16", "eor r16, r16", "sub r16, r16", "sbc r16, r16",
         "cpc r16, r16", "sec", "clc", "sez", "clz", "sen", "cln", "sev", "clv", "set", "clt")
"""Every instruction kind the abstract execution has a rule for, as ``avr-as`` reads it."""

EDGES = (0x00, 0x01, 0x7F, 0x80, 0xFF)
SAVED = (16, 17, 24, 25, 0, 1)
"""The registers each case stores after its instruction (then SREG)."""
BITS = {"C": 0, "Z": 1, "N": 2, "V": 3, "S": 4, "T": 6}


def _cases(seed: int = 7) -> list[tuple[str, int, int, int, int, int]]:
    """``(instruction, r16, r17, r24, r25, SREG)``: each form on the edge bytes and on
    random ones, SREG random (S too: ``sen`` and the like leave it, whatever N xor V) with
    interrupts off."""
    rng = random.Random(seed)
    out = []
    for form in FORMS:
        values = [(a, b) for a in EDGES for b in EDGES if a != b or a in (0, 0x80)][:9]
        values += [(rng.randrange(256), rng.randrange(256)) for _ in range(3)]
        for a, b in values:
            sreg = rng.randrange(128)
            text = form.replace("K", f"0x{b:02x}").replace("W", str(b & 0x3F))
            out.append((text, a, b, rng.randrange(256), rng.randrange(256), sreg))
    return out


_PROGRAM = r"""#include <avr/io.h>
#include <avr/interrupt.h>
#include <avr/sleep.h>
#include <stdint.h>
static void put(char c)
{
    loop_until_bit_is_set(UCSR0A, UDRE0);
    UDR0 = c;
}
static uint8_t out[7];
__attribute__((noinline)) static void dump(void)
{
    uint8_t i;
    for (i = 0; i < sizeof out; ++i) {
        put("0123456789abcdef"[out[i] >> 4]);
        put("0123456789abcdef"[out[i] & 15]);
    }
    put('\n');
}
int main(void)
{
    UCSR0B = _BV(TXEN0);
CASES
    cli();
    sleep_cpu();
    return 0;
}
"""
_CASE = """    {
        uint8_t *z = out;
        __asm__ volatile("ldi r18, %s\\n\\tout 0x3f, r18\\n\\tldi r16, %s\\n\\tldi r17, %s\\n\\t"
                         "ldi r24, %s\\n\\tldi r25, %s\\n\\t%s\\n\\tin r18, 0x3f\\n\\t"
                         "st Z+, r16\\n\\tst Z+, r17\\n\\tst Z+, r24\\n\\tst Z+, r25\\n\\t"
                         "st Z+, r0\\n\\tst Z+, r1\\n\\tst Z+, r18\\n\\tclr r1\\n\\t"
                         : "+z"(z) : : "r0", "r16", "r17", "r18", "r24", "r25", "memory");
        dump();
    }"""


@pytest.fixture(scope="module")
def on_chip(tmp_path_factory):
    """Each case and the seven bytes simavr left after its instruction."""
    if avr.missing():
        pytest.skip(f"{', '.join(avr.missing())} not installed: the abstract instructions "
                    "were not checked against simavr's")
    cases = _cases()
    elf = wcet.compile_image(tmp_path_factory.mktemp("semantics"), "cases", _PROGRAM.replace(
        "CASES", "\n".join(_CASE % (s, a, b, c, d, text) for text, a, b, c, d, s in cases)),
        ["-mmcu=atmega328p", "-Os"])
    lines = re.findall(r"^([0-9a-f]{14})\.?$", avr.text(elf), re.M)  # simavr ends a line with .
    assert len(lines) == len(cases), avr.text(elf)[-400:]
    return [(case, bytes.fromhex(ln)) for case, ln in zip(cases, lines, strict=True)]


def _state(a, b, c, d, sreg) -> wcet_loops.State:
    flags = {f: (sreg >> bit) & 1 for f, bit in BITS.items()}
    return wcet_loops.UNKNOWN.set({16: a, 17: b, 24: c, 25: d, 1: 0}, **flags)


def test_every_known_byte_and_flag_is_what_simavr_computes(on_chip):
    """Each rule of the abstract execution against the cycle-accurate simulator's own
    instructions (an independent implementation of the manual): a register or flag the rule
    calls known has simavr's value, from the fully known state and from states with one
    operand, the carry or Z unknown (what the loops meet). Unknown is never wrong, so the
    test also asks that the fully known state leaves nothing unknown."""
    wrong = []
    for (text, a, b, c, d, sreg), got in on_chip:
        mnemonic, _, operands = text.partition(" ")
        full = _state(a, b, c, d, sreg)
        for start in (full, full.set({17: None}), full.set(C=None), full.set(Z=None)):
            after = wcet_loops.step(start, mnemonic, operands)
            for reg, byte in zip(SAVED, got, strict=False):
                if after.regs[reg] is not None and after.regs[reg] != byte:
                    wrong.append(f"{text} from {a:#x},{b:#x}: r{reg} {after.regs[reg]:#x}, "
                                 f"simavr {byte:#x}")
            for flag, bit in BITS.items():
                mine = after.flag(flag)
                if mine is not None and mine != (got[6] >> bit) & 1:
                    wrong.append(f"{text} from {a:#x},{b:#x} SREG {sreg:#x}: {flag} {mine}")
            if start is full:
                unknown = [f"r{r}" for r in SAVED[:4] if after.regs[r] is None]
                unknown += [f for f in ("C", "Z", "N", "T") if after.flag(f) is None]
                if unknown and not text.startswith(("adiw", "sbiw", "mul")):
                    wrong.append(f"{text}: {unknown} unknown from a known state")
    assert not wrong, "\n".join(wrong[:20])


def test_passes_counts_arrivals_and_refuses_a_state_seen_again():
    """A synthetic loop over one abstract byte: ``r16`` counted down from 3 by two ways
    (both arrive back), and one that leaves it unchanged: seen again, refused."""
    def down(a, s):
        if a == 0:
            r = s.regs[16] - 1
            return [(1, s.set({16: r})), (2, s.set({16: r}))] if r else [(None, s)]
        return [(0, s)]

    start = wcet_loops.UNKNOWN.set({16: 3})
    assert wcet_loops.passes(0, frozenset({0, 1, 2}), down, [start]) == 3
    with pytest.raises(wcet_loops.UnboundedError, match="same state"):
        wcet_loops.passes(0, frozenset({0, 1}), lambda a, s: [(1 - a, s)], [start])


@pytest.fixture(scope="module")
def init_bounds(request, tmp_path_factory):
    """``omip_init``'s analysis and the cycles simavr measured, by robot."""
    if avr.missing():
        pytest.skip(f"{', '.join(avr.missing())} not installed")
    out = {}
    for robot in ("paper", "four_wheels", "five_wheels"):
        tree = (request.getfixturevalue("root") / "generated" if robot == "paper"
                else request.getfixturevalue(robot))
        tmp = tmp_path_factory.mktemp(robot)
        analysis = wcet.Analysis(wcet.Image(wcet.init_image(tree / "c", tmp)))
        measured = avr.run(avr.build(tree / "c", tmp / "harness")).init
        out[robot] = (analysis, measured)
    return out


@pytest.mark.parametrize("robot", ["paper", "four_wheels", "five_wheels"])
def test_omip_init_has_a_bound_above_what_simavr_measured(robot, init_bounds):
    """The float controller's ``omip_init``, every loop bounded (its own check counted
    down, the struct copy, avr-libc's float routines): at least the cycles simavr counted
    for it on the robot's defaults, and resting on every stated fact (none stale); on the
    five-wheel robot too (irregular wheels, its own motors and potentiometer: another
    ``omip_params``, other constants)."""
    analysis, (status, cycles, _) = init_bounds[robot]
    bound = analysis.bound("omip_init")
    assert status == 0
    assert cycles <= bound.cycles, (cycles, bound.cycles)
    assert bound.facts == frozenset(wcet_loops.FACTS)
    names = {name for name, _ in bound.calls}
    assert {"__divsf3", "__mulsf3", "in_range"} <= names, names


def test_a_fact_for_other_code_is_not_taken(init_bounds, monkeypatch):
    """A stated bound holds for the code it was argued on: with the digest of another
    build, the division's loop has no bound and the error names where it is."""
    analysis, _ = init_bounds["paper"]
    stale = [f if f.routine != "__divsf3_pse" else wcet_loops.Fact(
        f.routine, f.offset, "0" * 16, f.arrivals, f.why) for f in wcet_loops.FACTS]
    monkeypatch.setattr(wcet_loops, "FACTS", tuple(stale))
    with pytest.raises(wcet.WcetError, match="whose count is not derived"):
        wcet.Analysis(analysis.image).bound("omip_init")


_FLOATS = r"""#include <stdint.h>
#include <string.h>
PRELUDE
static const uint32_t pairs[][2] FLASH = {
PAIRS
};
static volatile float a, b, r;
static void hex32(uint32_t v)
{
    int8_t i;
    for (i = 28; i >= 0; i -= 4) {
        put("0123456789abcdef"[(v >> i) & 15u]);
    }
}
#define TIME(expr) do { CYCLES_START(); expr; t = CYCLES_STOP(); hex32(t); put(' '); } while (0)
int main(void)
{
    uint16_t i;
    uint32_t t, row[2];
    TARGET_INIT();
    for (i = 0; i < sizeof pairs / sizeof pairs[0]; ++i) {
        READ_ROW(row, pairs[i], sizeof row);
        memcpy((void *)&a, &row[0], 4);
        memcpy((void *)&b, &row[1], 4);
        TIME(r = a);
        TIME(r = a * b);
        TIME(r = a / b);
        TIME(r = a + b);
        TIME(r = a - b);
        put('\n');
    }
    TARGET_DONE();
    return 0;
}
"""


def _hard_pairs(seed: int = 3) -> list[tuple[int, int]]:
    """Float pairs (their bits) at the routines' long paths: subnormals (the divisor's
    doubling, the quotient's first one bit), products and quotients that underflow (the
    shifts right), sums that cancel (the normalisation) or whose exponents are far apart
    (the alignment), the largest and smallest values, and random bits."""
    import struct  # noqa: PLC0415

    def bits(x: float) -> int:
        return struct.unpack("<I", struct.pack("<f", x))[0]

    special = [1.0, 1.5, 3.0, 2.0**-149, 3 * 2.0**-149, 2.0**-126, 2.0**-127, 1.1754942e-38,
               3.4028235e38, 1e-30, 1e-20, 1e20, 1.0000001, 0.99999994, 7.0, -2.5, 123456.79]
    pairs = [(bits(x), bits(y)) for x in special for y in special]
    pairs += [(bits(x), (bits(x) - 1) ^ 0x80000000) for x in special]  # x - (x - 1 ulp)
    rng = random.Random(seed)
    pairs += [(rng.getrandbits(32) & 0xFF7FFFFF, rng.getrandbits(32) & 0xFF7FFFFF)
              for _ in range(120)]  # random, no infinity or NaN exponent
    return pairs


def test_the_float_routines_run_as_simavr_runs_them_within_their_loops_bounds(tmp_path):
    """Each routine ``omip_init`` calls (multiplication, division, addition, subtraction)
    on operands that take its long paths, three ways: timed in simavr; emulated instruction
    by instruction with the bound's cycle table and the abstract execution's rules on known
    bytes (``wcet.emulate``), which must give simavr's cycles on every pair, one constant
    apart (the window's own loads and call); and bounded. Every loop the emulation enters
    stays within its bound's passes, the stated facts' among them: where an argument of
    ``FACTS`` were wrong, this is where it would show."""
    if avr.missing():
        pytest.skip(f"{', '.join(avr.missing())} not installed")
    pairs = _hard_pairs()
    body = _FLOATS.replace("PRELUDE", avr.PRELUDE).replace("PAIRS", ",\n".join(
        f"    {{0x{x:08x}UL, 0x{y:08x}UL}}" for x, y in pairs))
    elf = wcet.compile_image(tmp_path, "floats", body, [*avr.FLAGS])
    rows = [[int(w, 16) for w in ln.split()]
            for ln in re.findall(r"^((?:[0-9a-f]{8} ){5})", avr.text(elf), re.M)]
    assert len(rows) == len(pairs)
    analysis = wcet.Analysis(wcet.Image(elf))
    routines = ("__mulsf3", "__divsf3", "__addsf3", "__subsf3")
    bounds = {name: analysis.bound(name).cycles for name in routines}
    apart, over, most = set(), [], {}
    for (x, y), row in zip(pairs, rows, strict=True):
        regs = {18 + i: (y >> 8 * i) & 0xFF for i in range(4)}
        regs.update({22 + i: (x >> 8 * i) & 0xFF for i in range(4)})
        for name, measured in zip(routines, row[1:], strict=True):
            cycles, passes = wcet.emulate(analysis, name, regs)
            apart.add(measured - row[0] - cycles)
            if cycles > bounds[name]:
                over.append(f"{name}(0x{x:08x}, 0x{y:08x}): {cycles} > {bounds[name]}")
            for head, n in passes.items():
                most[head] = max(most.get(head, 0), n)
                if n > analysis.loops[head][0]:
                    over.append(f"{name}(0x{x:08x}, 0x{y:08x}): loop 0x{head:x} {n} passes")
    assert len(apart) == 1, apart
    assert 0 <= min(apart) <= 20, apart
    assert not over, "\n".join(over[:10])
    symbols = analysis.image.symbols
    stated = {symbols[f.routine] + f.offset: f.arrivals for f in wcet_loops.FACTS}
    seen = {head: most.get(head, 0) for head in stated}
    assert all(n > 1 for n in seen.values()), seen  # the hard operands reach every fact
