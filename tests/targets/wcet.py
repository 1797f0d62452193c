"""A static bound on a function's cycles on the ATmega328P, from its compiled image.

Not generated: target tooling. ``avr-objdump -d`` of the image gives every instruction; each
costs its cycles from the AVR instruction set manual for the AVRe+ core of the ATmega328P
(a 16-bit program counter: ``call`` 4, ``rcall`` 3, ``ret`` 4; a branch 1 not taken and 2
taken; a skip 1, or 2 or 3 over a one- or two-word instruction; a load or store from data
space 2; a multiply 2). The control-flow graph of a function follows every branch, skip and
jump; a call adds the callee's own bound (the call graph, each function once); the shared
prologue and epilogue of ``-mcall-prologues`` are followed as the jumps they are (the
prologue returns through ``ijmp`` to the address its caller loaded into ``Z``, read from the
``ldi r30``/``ldi r31`` before the jump). The bound is the longest path through the graph.
A counted loop (``ldi rN, K`` before its head, ``dec rN; brne head`` at its end, nothing else
writing ``rN`` and no control flow inside: what avr-gcc emits for a shift by a constant) runs
K times. Any other loop (a cycle in the graph) or indirect jump is refused: its bound is not
derived here, and the error says where.

``python3 dev.py wcet [TREE]`` (``python -m tests.targets.wcet``) prints the bound of each
fixed-point period of ``generated/c`` (or of another robot's tree) and the path that attains
it, function by function, the maximum simavr measured over the fixed-point harness's rows,
and the error bounds the generator derived for its outputs.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path


def _words(text: str) -> frozenset[str]:
    return frozenset(text.split())


ONE = _words("""add adc sub subi sbc sbci and andi or ori eor com neg sbr cbr inc dec tst clr
ser mov movw ldi lsl lsr rol ror asr swap bset bclr bst bld sec clc sen cln sez clz sei cli ses
cls sev clv set clt seh clh nop sleep wdr in out cp cpc cpi""")
TWO = _words("""adiw sbiw mul muls mulsu fmul fmuls fmulsu sbi cbi ld ldd lds st std sts push
pop rjmp ijmp""")
CYCLES = {**dict.fromkeys(ONE, 1), **dict.fromkeys(TWO, 2), "lpm": 3, "elpm": 3, "jmp": 3,
          "rcall": 3, "icall": 3, "call": 4, "ret": 4, "reti": 4}
"""Cycles of each instruction on the AVRe+ core (branches and skips apart)."""

BRANCHES = _words("""brbs brbc breq brne brcs brcc brsh brlo brmi brpl brge brlt brhs brhc
brts brtc brvs brvc brie brid""")
SKIPS = _words("cpse sbrc sbrs sbic sbis")

_LINE = re.compile(r"^\s*([0-9a-f]+):\s+((?:[0-9a-f]{2} )+)\s*([a-z]+)\s*([^;]*)(?:;\s*(.*))?$")
_SYMBOL = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
_TARGET = re.compile(r"0x([0-9a-f]+)")


def _pair(ins: Instruction, reg: str) -> bool:
    """Whether a word instruction (``movw rD, rS``, ``adiw``, ``sbiw``) writes ``reg``: the
    pair it names is ``rD`` and ``rD + 1``."""
    first = ins.operands.split(",")[0].strip()
    return first.startswith("r") and reg.startswith("r") and \
        int(reg[1:]) in (int(first[1:]), int(first[1:]) + 1)


class WcetError(ValueError):
    """The image has a construct the bound cannot follow (a loop, an indirect jump)."""


@dataclass(frozen=True)
class Instruction:
    """One disassembled instruction."""

    address: int
    size: int  # in 16-bit words
    mnemonic: str
    operands: str
    comment: str

    def target(self) -> int | None:
        """The absolute address a jump, branch or call goes to (objdump's comment)."""
        m = _TARGET.search(self.comment or "")
        return int(m.group(1), 16) if m else None


@dataclass
class Image:
    """An ELF file's instructions and symbols."""

    elf: Path
    objdump: str = "avr-objdump"
    code: dict[int, Instruction] = field(default_factory=dict)
    symbols: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        text = subprocess.run([self.objdump, "-d", str(self.elf)], capture_output=True,
                              text=True, check=True).stdout
        for line in text.splitlines():
            sym = _SYMBOL.match(line)
            if sym:
                self.symbols[sym.group(2)] = int(sym.group(1), 16)
                continue
            m = _LINE.match(line)
            if m:
                addr = int(m.group(1), 16)
                self.code[addr] = Instruction(addr, len(m.group(2).split()) // 2, m.group(3),
                                              m.group(4).strip(), (m.group(5) or "").strip())

    @cached_property
    def names(self) -> dict[int, str]:
        """Symbol by address."""
        return {a: n for n, a in self.symbols.items()}


@dataclass(frozen=True)
class Bound:
    """A function's bound: its cycles from entry to return and the path's calls."""

    name: str
    cycles: int
    calls: tuple[tuple[str, int], ...]  # the callees on the worst path, with their bounds


class Analysis:
    """Bounds of the functions of one image (memoized over the call graph)."""

    def __init__(self, image: Image):
        self.image = image
        self.bounds: dict[int, Bound] = {}

    def _ldi_z(self, addr: int) -> int:
        """The word address loaded into r31:r30 by the ldi pair just before ``addr``."""
        lo = hi = None
        a = addr
        for _ in range(6):
            a = max(k for k in self.image.code if k < a)
            ins = self.image.code[a]
            if ins.mnemonic == "ldi" and ins.operands.startswith("r30,"):
                lo = int(ins.operands.split(",")[1], 0)
            if ins.mnemonic == "ldi" and ins.operands.startswith("r31,"):
                hi = int(ins.operands.split(",")[1], 0)
            if lo is not None and hi is not None:
                return 2 * ((hi << 8) | lo)
        raise WcetError(f"0x{addr:x}: a jump into the shared prologue without its return address")

    def _linear(self, start: int, end_mnemonic: str) -> int:
        """Cycles of straight-line code from ``start`` to its ``end_mnemonic`` included."""
        total, a = 0, start
        while True:
            ins = self.image.code[a]
            if ins.mnemonic in BRANCHES or ins.mnemonic in SKIPS or ins.mnemonic in {
                    "call", "rcall", "jmp", "rjmp"}:
                raise WcetError(f"0x{a:x}: control flow inside a shared prologue or epilogue")
            total += CYCLES[ins.mnemonic]
            if ins.mnemonic == end_mnemonic:
                return total
            a += 2 * ins.size

    def _shared(self, name: str, target: int, last: str) -> int | None:
        """Cycles from ``target`` inside the shared routine ``name`` to its ``last`` (None:
        ``target`` is not in it)."""
        base = self.image.symbols.get(name)
        stop = min((a for a in self.image.names if base is not None and a > base), default=0)
        if base is None or not base <= target < stop:
            return None
        return self._linear(target, last)

    def bound(self, name: str) -> Bound:
        """The bound of the function ``name``.

        Parameters
        ----------
        name : str
            A symbol of the image.

        Returns
        -------
        Bound
            Its cycles from entry to return (the ``call`` into it not included).
        """
        return self._function(self.image.symbols[name])

    def _previous(self, a: int) -> Instruction | None:
        for size in (1, 2):
            ins = self.image.code.get(a - 2 * size)
            if ins is not None and ins.size == size:
                return ins
        return None

    def _counted_loop(self, branch: Instruction) -> tuple[int, int] | None:
        """``(cycles, exit address)`` of a counted loop closed by ``branch``, else None.

        The pattern avr-gcc emits for a shift by a constant, among others: ``ldi rN, K`` just
        before the loop's head, then straight-line code that leaves ``rN`` alone, ``dec rN``
        and ``brne head``: K passes, the branch taken K - 1 times.
        """
        head, end = branch.target(), branch.address
        dec = self._previous(end)
        if (branch.mnemonic != "brne" or head is None or head > end or dec is None
                or dec.mnemonic != "dec"):
            return None
        reg = dec.operands.split(",")[0].strip()
        body, a = 0, head
        while a < end:
            ins = self.image.code[a]
            flow = (ins.mnemonic in BRANCHES or ins.mnemonic in SKIPS
                    or ins.mnemonic in {"call", "rcall", "jmp", "rjmp", "ijmp", "ret"})
            writes = ins is not dec and (ins.operands.split(",")[0].strip() == reg or (
                ins.mnemonic in {"movw", "adiw", "sbiw"} and _pair(ins, reg)))
            if flow or writes or ins.mnemonic not in CYCLES:
                return None
            body += CYCLES[ins.mnemonic]
            a += 2 * ins.size
        init = self._initial(head, reg)
        if init is None:
            return None
        k = int(init.operands.split(",")[1], 0) or 256  # dec from 0 wraps: 256 passes
        return k * body + 2 * (k - 1) + 1, end + 2 * branch.size

    def _initial(self, head: int, reg: str) -> Instruction | None:
        """The ``ldi reg, K`` that sets a loop's count: before ``head``, with only
        straight-line code between that leaves ``reg`` alone and that nothing jumps into (a
        struct copy loads its pointers there)."""
        a = head
        while True:
            ins = self._previous(a)
            if ins is None:
                return None
            a = ins.address
            if ins.mnemonic == "ldi" and ins.operands.startswith(reg + ","):
                break
            if (ins.mnemonic in BRANCHES or ins.mnemonic in SKIPS or ins.mnemonic in
                    {"call", "rcall", "jmp", "rjmp", "ijmp", "icall", "ret", "reti"}
                    or ins.operands.split(",")[0].strip() == reg
                    or (ins.mnemonic in {"movw", "adiw", "sbiw"} and _pair(ins, reg))):
                return None
        start = a
        for other in self.image.code.values():  # a jump into the stretch would skip the ldi
            t = other.target()
            if (t is not None and start < t < head
                    and (other.mnemonic in BRANCHES or other.mnemonic in
                         {"rjmp", "jmp", "call", "rcall"})):
                return None
        return self.image.code[start]

    def _function(self, entry: int) -> Bound:
        if entry in self.bounds:
            return self.bounds[entry]
        name = self.image.names.get(entry, f"0x{entry:x}")
        stop = min((a for a in self.image.names if a > entry), default=max(self.image.code) + 2)
        heads = {}
        for a in range(entry, stop, 2):
            ins = self.image.code.get(a)
            if ins is not None and ins.mnemonic in BRANCHES and (ins.target() or a + 1) <= a:
                loop = self._counted_loop(ins)
                if loop is not None:
                    heads[ins.target()] = loop
        memo: dict[int, tuple[int, tuple]] = {}
        active: set[int] = set()

        def jump(a: int, m: str, t: int) -> tuple[int, tuple]:
            """A jump: into the shared prologue (back to Z) or epilogue (a return), a tail
            call, or within the function."""
            pro = self._shared("__prologue_saves__", t, "ijmp")
            if pro is not None:
                rest = longest(self._ldi_z(a))
                return CYCLES[m] + pro + rest[0], rest[1]
            epi = self._shared("__epilogue_restores__", t, "ret")
            if epi is not None:
                return CYCLES[m] + epi, ()
            if t in self.image.names and t != entry:
                callee = self._function(t)
                return CYCLES[m] + callee.cycles, ((callee.name, callee.cycles),)
            rest = longest(t)
            return CYCLES[m] + rest[0], rest[1]

        def longest(a: int) -> tuple[int, tuple]:  # noqa: PLR0912 - one case a kind
            if a in memo:
                return memo[a]
            if a in active:
                raise WcetError(f"{name}: a loop through 0x{a:x} that is not a counted one "
                                "(ldi rN, K ... dec rN; brne): its count is unknown")
            active.add(a)
            ins = self.image.code.get(a)
            if ins is None:
                raise WcetError(f"{name}: no instruction at 0x{a:x}")
            if a in heads:  # a counted loop: all its passes, then what follows it
                cycles, exit_ = heads[a]
                rest = longest(exit_)
                active.discard(a)
                memo[a] = (cycles + rest[0], rest[1])
                return memo[a]
            nxt = a + 2 * ins.size
            m, t = ins.mnemonic, ins.target()
            if m in {"ret", "reti"}:
                best = (CYCLES[m], ())
            elif m in BRANCHES and t is not None and t <= a and self._counted_loop(ins):
                raise WcetError(f"{name}: 0x{a:x} reached inside its loop")  # see the head
            elif m in BRANCHES:  # forward, or backward to code shared by paths (a return)
                taken, fall = longest(t), longest(nxt)
                best = max((taken[0] + 2, taken[1]), (fall[0] + 1, fall[1]))
            elif m in SKIPS:
                skipped = self.image.code[nxt]
                over = longest(nxt + 2 * skipped.size)
                fall = longest(nxt)
                best = max((over[0] + 1 + skipped.size, over[1]), (fall[0] + 1, fall[1]))
            elif m == "rcall" and t == nxt:  # "rcall .+0": two bytes of frame, no callee
                rest = longest(nxt)
                best = (CYCLES[m] + rest[0], rest[1])
            elif m in {"call", "rcall"}:
                callee = self._function(t)
                rest = longest(nxt)
                best = (CYCLES[m] + callee.cycles + rest[0],
                        ((callee.name, callee.cycles), *rest[1]))
            elif m in {"jmp", "rjmp"}:
                best = jump(a, m, t)
            elif m in {"ijmp", "icall", "eijmp", "eicall"}:
                raise WcetError(f"{name}: an indirect jump at 0x{a:x}")
            else:
                if m not in CYCLES:
                    raise WcetError(f"{name}: no cycle count for {m!r} at 0x{a:x}")
                rest = longest(nxt)
                best = (CYCLES[m] + rest[0], rest[1])
            active.discard(a)
            memo[a] = best
            return best

        sys.setrecursionlimit(max(sys.getrecursionlimit(), 100_000))
        cycles, calls = longest(entry)
        self.bounds[entry] = Bound(name, cycles, calls)
        return self.bounds[entry]


def path_text(analysis: Analysis, name: str) -> str:
    """The bound of ``name`` and its worst path, function by function.

    Parameters
    ----------
    analysis : Analysis
        The image's analysis.
    name : str
        The function.

    Returns
    -------
    str
        Lines: the bound, then each call on the worst path with its callee's bound.
    """
    b = analysis.bound(name)
    lines = [f"{name}: at most {b.cycles} cycles (the call into it not counted)"]
    counts: dict[str, tuple[int, int]] = {}
    for callee, cycles in b.calls:
        n, _ = counts.get(callee, (0, cycles))
        counts[callee] = (n + 1, cycles)
    own = b.cycles - sum(n * (c + 4) for n, c in counts.values())
    lines.append(f"  {own} cycles in {name} itself")
    for callee, (n, cycles) in counts.items():
        lines.append(f"  {n} x {callee}: {cycles} cycles each (and its call)")
    return "\n".join(lines)


LAWS = ("omip_q_period", "omip_q_lqr_period", "omip_q_outer_period")
"""The fixed-point periods bounded."""

_CALLER = r"""#include "omip_fixed.h"
static volatile int32_t in[40];
int main(void)
{
    omip_q_state s = {in[0], in[1], in[2], in[3], in[4], in[5], in[6], in[7]};
    omip_q_reference r = {{in[8], in[9], in[10]}, {in[11], in[12], in[13]}, in[14]};
    omip_q_platform pl = {in[15], in[16], in[17], in[18]};
    omip_q_filter f = {in[19], in[20], in[21], in[22]}, next = {0, 0, 0, 0};
    int32_t v[2] = {in[23], in[24]}, duty[OMIP_Q_N_WHEELS];
    omip_q_command c;
    int st = 0;
    (void)s; (void)r; (void)pl; (void)f; (void)v;
    st |= CALL;
    in[27] = st + c.F_x + duty[0] + next.ref_x;
    for (;;) {
    }
}
"""
_CALLS = {"omip_q_period": "omip_q_period(&s, &r, v, in[25], &c, duty)",
          "omip_q_lqr_period": "omip_q_lqr_period(&s, &pl, &r, &c, duty)",
          "omip_q_outer_period": "omip_q_outer_period(&s, &pl, &f, &r, in[26], &c, duty, &next)"}
"""Each law's call in :data:`_CALLER`: a firmware links one law (``LAW=``), so each is bounded
in an image of its own."""


def controller_image(cdir: Path, out: Path, law: str, flags: Sequence[str] = ()) -> Path:
    """One period as a firmware links it: ``omip_fixed.c`` compiled apart (no inlining into
    the caller) with the ATmega328P firmware flags, and a ``main`` calling it.

    Parameters
    ----------
    cdir : pathlib.Path
        A generated C tree.
    out : pathlib.Path
        A directory for the build.
    law : str
        One of :data:`LAWS`.
    flags : sequence of str, optional
        More compiler flags (``-DOMIP_Q_SMALL``: the products called).

    Returns
    -------
    pathlib.Path
        The ELF file.
    """
    from tests.targets import avr  # noqa: PLC0415

    out.mkdir(parents=True, exist_ok=True)
    caller = out / f"{law}_caller.c"
    caller.write_text(_CALLER.replace("CALL", _CALLS[law]))
    elf = out / f"{law}.elf"
    subprocess.run(["avr-gcc", *avr.FLAGS, *flags, "-I", str(cdir), "-o", str(elf), str(caller),
                    str(cdir / "omip_fixed.c")], check=True, capture_output=True, text=True)
    return elf


def analyses(cdir: Path, out: Path) -> dict[str, Analysis]:
    """Each of :data:`LAWS` in its own image (:func:`controller_image`), analysed.

    Parameters
    ----------
    cdir : pathlib.Path
        A generated C tree.
    out : pathlib.Path
        A directory for the builds.

    Returns
    -------
    dict
        :class:`Analysis` by law.
    """
    return {law: Analysis(Image(controller_image(cdir, out, law))) for law in LAWS}


def _measured(cdir: Path, out: Path) -> dict[str, str]:
    """Each law's measured maximum over the fixed-point harness's rows, in simavr (the
    ``call`` into it counted too: up to 4 cycles more than the bound counts)."""
    from tests.targets import avr, fixed_harness  # noqa: PLC0415

    if avr.missing():
        return dict.fromkeys(LAWS, f"not run ({', '.join(avr.missing())} not installed)")
    lines = fixed_harness.on_target(avr, cdir, out, fixed_harness.rows(cdir),
                                    fixed_harness.pairs())
    rows = {"omip_q_period": lines.periods, "omip_q_lqr_period": lines.lqr,
            "omip_q_outer_period": lines.outer}
    return {name: f"at most {max(c for _, c, _, _ in r)} cycles over {len(r)} rows"
            for name, r in rows.items()}


def main(argv: list[str] | None = None) -> int:
    """Print each fixed-point period's bound and its worst path: of ``generated/c``, or of the
    generated tree given as the one argument (``derive generate --robot FILE --out DIR``)."""
    import tempfile  # noqa: PLC0415

    args = sys.argv[1:] if argv is None else argv
    tree = Path(args[0]) if args else Path(__file__).resolve().parents[2] / "generated"
    if len(args) > 1 or not (tree / "c" / "omip_fixed.c").is_file():
        print(f"wcet: {tree}: not a generated tree with a fixed-point controller "
              "(usage: python3 dev.py wcet [TREE])", file=sys.stderr)
        return 2
    meta = json.loads((tree / "c" / "omip_fixed.json").read_text())
    bounds = {"omip_q_period": meta["outputs"], "omip_q_lqr_period": meta["lqr"]["outputs"],
              "omip_q_outer_period": meta["outer"]["outputs"]}
    with tempfile.TemporaryDirectory() as tmp:
        measured = _measured(tree / "c", Path(tmp) / "harness")
        for name, analysis in analyses(tree / "c", Path(tmp)).items():
            print(path_text(analysis, name))
            print(f"  measured in simavr: {measured[name]}")
            cycles = analysis.bound(name).cycles
            print(f"  at 16 MHz: {cycles / 16:.0f} us, at most {16e6 / cycles:.0f} periods a "
                  "second for the controller alone")
            print("  its outputs within (omip_fixed.json): " + ", ".join(
                f"{field} {o['bound']:.3g}{'' if o['unit'] == '1' else ' ' + o['unit']}"
                for field, o in bounds[name].items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
