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
A loop (a cycle in the graph, entered at one head, no loop inside it) runs at most as many
passes as :mod:`tests.targets.wcet_loops` derives by executing it on abstract bytes from the
values the straight-line code before it (or the call site's) gives its registers: a count
loaded before it (``ldi rN, K ... dec rN; brne``: K passes), a counter of any start (256),
a sentinel bit shifted out. Its bound is all its passes but the last around its longest
cycle, then its longest way out. A loop no register bounds takes a stated fact
(:data:`tests.targets.wcet_loops.FACTS`: three in avr-libc's float routines, each argued and
pinned to the routine's code), and the bound names the facts it rests on. Any other loop or
indirect jump is refused: its bound is not derived here, and the error says where.

``python3 dev.py wcet [TREE]`` (``python -m tests.targets.wcet``) prints the bound of each
fixed-point period of ``generated/c`` (or of another robot's tree) and the path that attains
it, function by function, the maximum simavr measured over the fixed-point harness's rows,
and the error bounds the generator derived for its outputs; then the bound of the float
controller's ``omip_init`` (once at start-up) beside the cycles simavr measured for it on the
robot's defaults.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property, partial
from pathlib import Path

from tests.targets import wcet_loops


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


_NO_WRITE = _words("cp cpc cpi tst st std out push sts sbrc sbrs cpse bst")
"""Instructions whose first operand is a register they read only."""


def _first_register(ins: Instruction) -> int | None:
    """The number of the register an instruction names first (most write it), if any."""
    first = ins.operands.split(",")[0].strip()
    return int(first[1:]) if first.startswith("r") and first[1:].isdigit() else None


def _effect(ins: Instruction, reg: int, after: int) -> tuple[str, int | None]:
    """What ``ins`` (falling through to ``after``) does to ``r{reg}``: ``("keep", None)``,
    ``("set", byte)`` (None: a byte not known here), or ``("copy", register)``."""
    m = ins.mnemonic
    ops = [o.strip() for o in ins.operands.split(",")]
    dest = f"r{_first_register(ins)}" if _first_register(ins) is not None else ""
    pointers = [b for o in ops if m in {"ld", "st", "lpm", "elpm"} and o != o.strip("+-")
                for b in (wcet_loops.POINTERS.get(o.strip("+-")),) if b is not None]
    effect: tuple[str, int | None] = ("keep", None)
    if m in {"ret", "reti", "rjmp", "jmp", "ijmp", "eijmp", "icall", "eicall"} or (
            m in {"call", "rcall"} and ins.target() != after):
        effect = ("set", None)  # no way through, or a callee that may write it
    elif m in {"movw", "adiw", "sbiw"} and _pair(ins, f"r{reg}"):
        effect = ("copy", int(ops[1][1:]) + reg - int(dest[1:])) if m == "movw" else ("set",
                                                                                    None)
    elif m in {"mul", "muls", "mulsu", "fmul", "fmuls", "fmulsu"}:
        effect = ("set", None) if reg in (0, 1) else effect
    elif dest == f"r{reg}" and m not in _NO_WRITE:
        constants = {"ldi": lambda: int(ops[1], 0) & 0xFF, "ser": lambda: 0xFF,
                     "clr": lambda: 0}
        if m == "mov":
            effect = ("copy", int(ops[1][1:]))
        elif m in {"eor", "sub"} and ops[1] == ops[0]:
            effect = ("set", 0)
        else:
            effect = ("set", constants[m]() if m in constants else None)
    elif any(reg in (b, b + 1) for b in pointers):  # X+, -Y and so on
        effect = ("set", None)
    return effect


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
    encoding: str = ""  # its bytes as objdump prints them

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
                                              m.group(4).strip(), (m.group(5) or "").strip(),
                                              m.group(2).strip())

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
    facts: frozenset = frozenset()  # the wcet_loops.Fact entries the bound rests on


Edge = tuple[int, int | None, tuple[tuple[str, int], ...], frozenset]
"""One way out of an instruction: its cycles (a callee's included), the next address (None:
the function returns), the calls made and the stated loop facts they rest on."""


class Analysis:
    """Bounds of the functions of one image (memoized over the call graph)."""

    def __init__(self, image: Image):
        self.image = image
        self.bounds: dict[tuple[int, tuple], Bound] = {}
        self.loops: dict[int, tuple[int, frozenset[int]]] = {}
        """Every loop bounded so far, by its head: the most arrivals at the head on one entry
        into the loop (the largest over the contexts it was bounded in), its instructions."""

    @cached_property
    def joins(self) -> tuple[frozenset[int], frozenset[int]]:
        """``(jumped, called)``: every address a jump, branch or skip can go to other than
        by falling through, and every address a call goes to: where the straight-line code
        before it is not the only way in."""
        jumped, called = set(), set()
        for ins in self.image.code.values():
            t = ins.target()
            if t is not None and (ins.mnemonic in BRANCHES or ins.mnemonic in {"rjmp", "jmp"}):
                jumped.add(t)
            if t is not None and ins.mnemonic in {"call", "rcall"}:
                called.add(t)
            if ins.mnemonic in SKIPS:
                nxt = self.image.code.get(ins.address + 2 * ins.size)
                if nxt is not None:
                    jumped.add(nxt.address + 2 * nxt.size)
        return frozenset(jumped), frozenset(called)

    def value_before(self, end: int, reg: int, entry: int, context: dict[int, int],
                     fallthrough: bool = False) -> int | None:
        """The byte in ``r{reg}`` just before the instruction at ``end``, when straight-line
        code before it decides it (``ldi``, a register cleared, a ``mov`` of such a byte),
        else None.

        Parameters
        ----------
        end : int
            The instruction's address.
        reg : int
            The register's number.
        entry : int
            The entry of the function being bounded: the scan stops there and takes
            ``context``, what the call site's own straight-line code decided (unless a jump
            comes back to the entry).
        context : dict
            Register values at ``entry``.
        fallthrough : bool, optional
            Only the way in from the instruction before ``end`` (a loop's entry beside its
            back edge), not every way into ``end``.

        Returns
        -------
        int or None
            The byte, or None where another path joins or something else wrote it.
        """
        jumped, called = self.joins
        a, first = end, True
        for _ in range(200):
            joined = not (first and fallthrough) and (a in jumped or (a in called and a != entry))
            if a == entry and not joined:  # (a jump back to the entry: not only the caller's)
                return context.get(reg)
            prev = None if joined else self._previous(a)
            if prev is None:
                return None
            first = False
            kind, value = _effect(prev, reg, a)
            if kind == "set":
                return value
            if kind == "copy":
                return self.value_before(prev.address, value, entry, context)
            a = prev.address
        return None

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

    def _callee(self, target: int, site: int, entry: int, context: dict[int, int]) -> Bound:
        """A called function's bound: for any entry state, or else (a loop whose count the
        caller sets) for the registers the caller's straight-line code decides."""
        try:
            return self._function(target)
        except WcetError:
            known = {r: v for r in range(32)
                     if (v := self.value_before(site, r, entry, context)) is not None}
            if not known:
                raise
            return self._function(target, tuple(sorted(known.items())))

    def _edges(self, a: int, entry: int, context: dict[int, int]) -> list[Edge]:  # noqa: PLR0911
        """Every way out of the instruction at ``a`` in the function entered at ``entry``."""
        ins = self.image.code.get(a)
        name = self.image.names.get(entry, f"0x{entry:x}")
        if ins is None:
            raise WcetError(f"{name}: no instruction at 0x{a:x}")
        nxt, m, t = a + 2 * ins.size, ins.mnemonic, ins.target()
        none: frozenset = frozenset()
        if m in {"ret", "reti"}:
            return [(CYCLES[m], None, (), none)]
        if m in BRANCHES:
            return [(2, t, (), none), (1, nxt, (), none)]
        if m in SKIPS:
            skipped = self.image.code[nxt]
            return [(1 + skipped.size, nxt + 2 * skipped.size, (), none), (1, nxt, (), none)]
        if m == "rcall" and t == nxt:  # "rcall .+0": two bytes of frame, no callee
            return [(CYCLES[m], nxt, (), none)]
        if m in {"call", "rcall"}:
            callee = self._callee(t, a, entry, context)
            return [(CYCLES[m] + callee.cycles, nxt, ((callee.name, callee.cycles),),
                     callee.facts)]
        if m in {"jmp", "rjmp"}:
            pro = self._shared("__prologue_saves__", t, "ijmp")
            if pro is not None:  # the shared prologue returns through Z
                return [(CYCLES[m] + pro, self._ldi_z(a), (), none)]
            epi = self._shared("__epilogue_restores__", t, "ret")
            if epi is not None:
                return [(CYCLES[m] + epi, None, (), none)]
            if t in self.image.names and t != entry:  # a tail call
                callee = self._callee(t, a, entry, context)
                return [(CYCLES[m] + callee.cycles, None, ((callee.name, callee.cycles),),
                         callee.facts)]
            return [(CYCLES[m], t, (), none)]
        if m in {"ijmp", "icall", "eijmp", "eicall"}:
            raise WcetError(f"{name}: an indirect jump at 0x{a:x}")
        if m not in CYCLES:
            raise WcetError(f"{name}: no cycle count for {m!r} at 0x{a:x}")
        return [(CYCLES[m], nxt, (), none)]

    def _graph(self, entry: int, context: dict[int, int]) -> dict[int, list[Edge]]:
        """The function's control-flow graph: its reachable instructions' edges."""
        graph: dict[int, list[Edge]] = {}
        todo = [entry]
        while todo:
            a = todo.pop()
            if a in graph:
                continue
            graph[a] = self._edges(a, entry, context)
            todo.extend(t for _, t, _, _ in graph[a] if t is not None and t not in graph)
        return graph

    def _loops(self, entry: int, context: dict[int, int],
               graph: dict[int, list[Edge]]) -> dict[int, tuple[int, frozenset[int], frozenset]]:
        """Each loop by its head: its most arrivals at the head, its instructions and the
        facts its count rests on (one entry a loop, no loop inside another)."""
        name = self.image.names.get(entry, f"0x{entry:x}")
        preds: dict[int, set[int]] = {a: set() for a in graph}
        for a, edges in graph.items():
            for _, t, _, _ in edges:
                if t is not None:
                    preds[t].add(a)
        loops = {}
        for scc in _components(graph):
            if len(scc) == 1 and not any(a in preds[a] for a in scc):
                continue
            heads = {a for a in scc if a == entry or preds[a] - scc}
            if len(heads) != 1:
                raise WcetError(f"{name}: a loop through 0x{min(scc):x} entered at "
                                f"{len(heads)} places")
            head = heads.pop()
            inner = {a: [t for _, t, _, _ in graph[a] if t in scc and t != head] for a in scc}
            if _components(inner, cyclic_only=True):
                raise WcetError(f"{name}: a loop inside the loop at 0x{head:x}")
            outside = sorted(preds[head] - scc)
            loops[head] = self._arrivals(name, graph, head, frozenset(scc), outside, entry,
                                         context)
            before = self.loops.get(head, (0, frozenset()))[0]
            self.loops[head] = (max(before, loops[head][0]), loops[head][1])
        return loops

    def _arrivals(self, name: str, graph: dict[int, list[Edge]], head: int,
                  body: frozenset[int], outside: list[int], entry: int,
                  context: dict[int, int]) -> tuple[int, frozenset[int], frozenset]:
        """A loop's most arrivals at its head: derived (:func:`wcet_loops.passes`), else a
        stated fact for its routine's exact code."""

        def entering(reg: int) -> int | None:
            """The register's value on every way into the loop, if one and known."""
            ways = [context.get(reg)] if head == entry else []
            for p in outside:
                ins = self.image.code[p]
                if ins.mnemonic in {"rjmp", "jmp"} and ins.target() != head:
                    ways.append(None)  # through the shared prologue: Y and more rewritten
                elif p + 2 * ins.size == head:  # falls through (or is a call's return)
                    ways.append(self.value_before(head, reg, entry, context, fallthrough=True))
                else:  # a branch, jump or skip over one: it writes no register
                    ways.append(self.value_before(p, reg, entry, context))
            return ways[0] if ways and all(w == ways[0] for w in ways) else None

        start = wcet_loops.UNKNOWN.set({r: entering(r) for r in range(32)})
        written = sorted({r for a in body if (r := _first_register(self.image.code[a]))
                          is not None and start.regs[r] is None})
        found, why = None, "no register's values bound it"
        for reg in (None, *written):
            states = [start] if reg is None else [start.set({reg: v}) for v in range(256)]
            try:
                n = wcet_loops.passes(head, body, partial(self._abstract, graph), states)
            except (wcet_loops.UnboundedError, wcet_loops.UnmodelledError) as e:
                why = str(e) if reg is None else why
                continue
            found = n if found is None else min(found, n)
        if found is not None:
            return found, body, frozenset()
        fact = self._fact(head)
        if fact is None:
            raise WcetError(f"{name}: a loop at 0x{head:x} whose count is not derived ({why}) "
                            "and has no stated bound: its count is unknown")
        return fact.arrivals, body, frozenset({fact})

    def _abstract(self, graph: dict[int, list[Edge]], a: int,
                  s: wcet_loops.State) -> list[tuple[int | None, wcet_loops.State]]:
        """Where the instruction at ``a`` goes from the abstract state ``s``: the graph's
        edges (None: the function returns), those its known flags rule out dropped."""
        ins = self.image.code[a]
        m, nxt = ins.mnemonic, a + 2 * ins.size
        edges = [t for _, t, _, _ in graph[a]]
        if m in BRANCHES:  # edges: taken, then not
            k = wcet_loops.taken(s, m)
            return [(t, s) for t, take in zip(edges, (1, 0), strict=True)
                    if k is None or k == take]
        if m in SKIPS:  # edges: skipped over, then not
            k = wcet_loops.skips(s, m, ins.operands)
            return [(t, s) for t, skip in zip(edges, (1, 0), strict=True)
                    if k is None or k == skip]
        if m in {"call", "rcall", "rjmp", "jmp"}:
            # a jump keeps the state, "rcall .+0" too (it pushes only); a callee or a shared
            # prologue may write anything (a return leaves the loop: no edge)
            keeps = (ins.target() == nxt) if m in {"call", "rcall"} else None
            return [(t, s if (keeps if keeps is not None else t == ins.target())
                     else wcet_loops.UNKNOWN) for t in edges]
        return [(t, wcet_loops.step(u, m, ins.operands)) for t in edges if t is not None
                for u in wcet_loops.split(s, m, ins.operands)]

    def _fact(self, head: int) -> wcet_loops.Fact | None:
        """The stated bound of the loop at ``head``, if its routine is the code the fact was
        argued on: its instructions' bytes, a jump's or call's by where it goes (its
        routine and the offset in it, whatever the routines' places in the image)."""
        base = max((a for a in self.image.names if a <= head), default=None)
        if base is None:
            return None
        routine = self.image.names[base]
        stop = min((a for a in self.image.names if a > base), default=max(self.image.code) + 2)

        def where(t: int) -> str:  # a target by its routine: the same wherever it is linked
            if base <= t < stop:
                return f"+0x{t - base:x}"
            sym = max((a for a in self.image.names if a <= t), default=0)
            return f"{self.image.names.get(sym, '?')}+0x{t - sym:x}"

        dig = wcet_loops.digest(
            ins.encoding if ins.target() is None else f"{ins.mnemonic} {where(ins.target())}"
            for a in sorted(self.image.code) if base <= a < stop
            for ins in (self.image.code[a],))
        for fact in wcet_loops.FACTS:
            if (fact.routine, fact.offset, fact.sha256) == (routine, head - base, dig):
                return fact
        return None

    def _function(self, entry: int, context: tuple = ()) -> Bound:
        if (entry, context) in self.bounds:
            return self.bounds[(entry, context)]
        name = self.image.names.get(entry, f"0x{entry:x}")
        ctx = dict(context)
        graph = self._graph(entry, ctx)
        loops = self._loops(entry, ctx, graph)
        memo: dict[int | None, tuple[int, tuple]] = {None: (0, ())}

        def best(paths):
            return max(paths, key=lambda p: p[0])

        def longest(a: int | None) -> tuple[int, tuple]:
            """Cycles from ``a`` to the return, and the calls on that path."""
            if a not in memo:
                memo[a] = through(a) if a in loops else best(
                    [(c + r[0], calls + r[1]) for c, t, calls, _ in graph[a]
                     for r in (longest(t),)])
            return memo[a]

        def through(head: int) -> tuple[int, tuple]:
            """A loop: all its passes but the last around it, then the longest way out."""
            arrivals, body, _ = loops[head]
            around: dict[int, tuple | None] = {}
            out: dict[int, tuple | None] = {}

            def cycle(a: int) -> tuple | None:  # the longest way from a back to the head
                if a not in around:
                    ways = [(c + r[0], calls + r[1]) for c, t, calls, _ in graph[a] if t in body
                            for r in ((0, ()) if t == head else cycle(t),) if r is not None]
                    around[a] = best(ways) if ways else None
                return around[a]

            def leave(a: int) -> tuple | None:  # the longest way from a out of the loop, on
                if a not in out:
                    ways = [(c + r[0], calls + r[1]) for c, t, calls, _ in graph[a] if t != head
                            for r in ((leave(t) if t in body else longest(t)),)
                            if r is not None]
                    out[a] = best(ways) if ways else None
                return out[a]

            once, last = cycle(head), leave(head)
            if once is None or last is None:  # no way around or no way out: not a loop
                raise WcetError(f"{name}: the loop at 0x{head:x} has no way out")
            return (arrivals - 1) * once[0] + last[0], once[1] * (arrivals - 1) + last[1]

        sys.setrecursionlimit(max(sys.getrecursionlimit(), 100_000))
        cycles, calls = longest(entry)
        # every fact a loop or callee of the function rests on (on its worst path or not)
        facts = frozenset().union(*(stated for _, _, stated in loops.values()),
                                  *(f for edges in graph.values() for _, _, _, f in edges))
        self.bounds[(entry, context)] = Bound(name, cycles, calls, facts)
        return self.bounds[(entry, context)]


def _components(graph: Mapping[int, Sequence[Edge] | Sequence[int]],
                cyclic_only: bool = False) -> list[set[int]]:
    """The strongly connected components of a graph (Tarjan's algorithm, iterative); with
    ``cyclic_only``, only those with a cycle."""
    def targets(a: int) -> list[int]:
        return [t for e in graph[a] if (t := e if isinstance(e, int) else e[1]) in graph]

    index: dict[int, int] = {}
    low: dict[int, int] = {}
    stack: list[int] = []
    on: set[int] = set()
    out: list[set[int]] = []

    def visit(v: int) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)

    def close(v: int) -> None:  # v's component is complete when v is its root
        if low[v] != index[v]:
            return
        comp = set(stack[stack.index(v):])
        del stack[stack.index(v):]
        on.difference_update(comp)
        if not cyclic_only or len(comp) > 1 or v in targets(v):
            out.append(comp)

    for root in graph:
        if root in index:
            continue
        visit(root)
        work = [(root, iter(targets(root)))]
        while work:
            v, it = work[-1]
            w = next((w for w in it if w not in index or w in on), None)
            if w is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                close(v)
            elif w in index:  # on the stack: a way back
                low[v] = min(low[v], index[w])
            else:
                visit(w)
                work.append((w, iter(targets(w))))
    return out


def emulate(analysis: Analysis, name: str, regs: Mapping[int, int],
            limit: int = 1_000_000) -> tuple[int, dict[int, int]]:
    """Run the function ``name`` instruction by instruction from known registers, with the
    bound's own cycle table and :mod:`tests.targets.wcet_loops`' rules on bytes all known: a
    second account of a path's cycles, to hold against the chip's (simavr's), and of each
    loop's passes, to hold against its bound.

    Parameters
    ----------
    analysis : Analysis
        The image's analysis (its loops, found by bounding ``name``).
    name : str
        A symbol of the image: a routine that returns, with no memory but its registers.
    regs : mapping
        Register values at entry (the others 0, every flag clear).
    limit : int, optional
        The most instructions run.

    Returns
    -------
    cycles : int
        From entry to the return, the ``ret`` included.
    passes : dict
        By loop head reached: the most arrivals at it on one entry into its loop.
    """
    code = analysis.image.code
    s = wcet_loops.UNKNOWN.set({i: regs.get(i, 0) for i in range(32)},
                               **dict.fromkeys(wcet_loops.FLAGS, 0))
    pc, prev, stack, cycles = analysis.image.symbols[name], None, [], 0
    run: dict[int, int] = {}
    passes: dict[int, int] = {}
    for _ in range(limit):
        ins = code[pc]
        m, nxt, t = ins.mnemonic, pc + 2 * ins.size, ins.target()
        if pc in analysis.loops:  # a new entry when the last instruction was outside it
            body = analysis.loops[pc][1]
            run[pc] = run.get(pc, 0) + 1 if prev in body else 1
            passes[pc] = max(passes.get(pc, 0), run[pc])
        prev = pc
        if m in BRANCHES or m in SKIPS:
            k = (wcet_loops.taken(s, m) if m in BRANCHES
                 else wcet_loops.skips(s, m, ins.operands))
            if k is None:
                raise WcetError(f"{name}: 0x{pc:x} decided by an unknown flag or byte")
            over = 0 if m in BRANCHES else code[nxt].size
            cycles += 1 + (k if m in BRANCHES else k * over)
            pc = (t if m in BRANCHES else nxt + 2 * over) if k else nxt
        elif m in {"call", "rcall", "ret"}:
            cycles += CYCLES[m]
            if m == "ret" and not stack:
                return cycles, passes
            pc = stack.pop() if m == "ret" else t
            if m != "ret":
                stack.append(nxt)
        elif m in {"jmp", "rjmp"}:
            cycles, pc = cycles + CYCLES[m], t
        else:
            cycles, pc = cycles + CYCLES[m], nxt
            s = wcet_loops.step(s, m, ins.operands)
    raise WcetError(f"{name}: more than {limit} instructions")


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
    counts: dict[tuple[str, int], int] = {}
    for call in b.calls:
        counts[call] = counts.get(call, 0) + 1
    own = b.cycles - sum(n * (c + 4) for (_, c), n in counts.items())
    lines.append(f"  {own} cycles in {name} itself")
    for (callee, cycles), n in counts.items():
        lines.append(f"  {n} x {callee}: {cycles} cycles each (and its call)")
    for fact in sorted(b.facts, key=lambda f: (f.routine, f.offset)):
        lines.append(f"  rests on the stated bound of {fact.routine}+0x{fact.offset:x}: at most "
                     f"{fact.arrivals} passes (tests/targets/wcet_loops.py FACTS)")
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

    return compile_image(out, law, _CALLER.replace("CALL", _CALLS[law]),
                         [*avr.FLAGS, *flags, "-I", str(cdir), str(cdir / "omip_fixed.c")])


def compile_image(out: Path, name: str, main: str, args: Sequence[str]) -> Path:
    """``name.elf`` in ``out``: the C text ``main`` compiled by avr-gcc with ``args`` (flags
    and more sources).

    Parameters
    ----------
    out : pathlib.Path
        A directory for the build (made if missing).
    name : str
        The image's name.
    main : str
        C source with ``main``.
    args : sequence of str
        avr-gcc's other arguments (``-mmcu=`` among them).

    Returns
    -------
    pathlib.Path
        The ELF file.
    """
    out.mkdir(parents=True, exist_ok=True)
    caller = out / f"{name}_caller.c"
    caller.write_text(main)
    elf = out / f"{name}.elf"
    subprocess.run(["avr-gcc", "-o", str(elf), str(caller), *args], check=True,
                   capture_output=True, text=True)
    return elf


_INIT_CALLER = r"""#include <stdint.h>
#include "omip.h"
static omip_controller ctl;
int main(void)
{
    omip_params p = OMIP_ROBOT_DEFAULTS;
    volatile int st = omip_init(&p, &ctl);
    (void)st;
    for (;;) {
    }
}
"""


def init_image(cdir: Path, out: Path) -> Path:
    """The float controller's ``omip_init`` as a firmware links it: ``omip_controller.c``
    compiled apart with the ATmega328P firmware flags (single precision), and a ``main``
    calling it on the robot's defaults.

    Parameters
    ----------
    cdir : pathlib.Path
        A generated C tree.
    out : pathlib.Path
        A directory for the build.

    Returns
    -------
    pathlib.Path
        The ELF file.
    """
    from tests.targets import avr  # noqa: PLC0415

    return compile_image(out, "init", _INIT_CALLER,
                         [*avr.FLAGS, "-I", str(cdir), str(cdir / "omip_controller.c")])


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
        return dict.fromkeys((*LAWS, "omip_init"),
                             f"not run ({', '.join(avr.missing())} not installed)")
    lines = fixed_harness.on_target(avr, cdir, out, fixed_harness.rows(cdir),
                                    fixed_harness.pairs())
    rows = {"omip_q_period": lines.periods, "omip_q_lqr_period": lines.lqr,
            "omip_q_outer_period": lines.outer}
    out_ = {name: f"at most {max(c for _, c, _, _ in r)} cycles over {len(r)} rows"
            for name, r in rows.items()}
    init = avr.run(avr.build(cdir, out / "float")).init
    out_["omip_init"] = f"{init[1]} cycles on the robot's defaults"
    return out_


def main(argv: list[str] | None = None) -> int:
    """Print each fixed-point period's bound and its worst path, then ``omip_init``'s: of
    ``generated/c``, or of the generated tree given as the one argument (``derive generate
    --robot FILE --out DIR``)."""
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
        init = Analysis(Image(init_image(tree / "c", Path(tmp) / "init")))
        print(path_text(init, "omip_init"))
        print(f"  measured in simavr: {measured['omip_init']}")
        cycles = init.bound("omip_init").cycles
        print(f"  at 16 MHz: {cycles / 16e3:.1f} ms, once at start-up")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
