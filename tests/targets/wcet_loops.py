"""How many times a loop of an ATmega328P image can run, derived from its instructions.

Not generated: target tooling for :mod:`tests.targets.wcet`. A loop's passes are bounded by
running it abstractly: each register holds a known byte or *unknown*, each status flag a
known bit or *unknown*, and every instruction of the loop is executed on that state by the
AVR instruction set's rules (:func:`step`). A branch or skip whose condition is unknown goes
both ways, a load gives an unknown byte, a call inside the loop makes every register and flag
unknown. The registers' values at the loop's entry come from the straight-line code before
it (:func:`tests.targets.wcet.Analysis.value_before`), and one register the loop writes may
instead range over all 256 values: each is tried in turn, and any one whose every path leaves
the loop gives a bound (the smallest is kept). The states reachable from the head are finite
(bytes); a state seen again on its own path means the loop may never end, and that register
gives no bound. The bound is the most arrivals at the loop's head on any path (the first
included): sound for every input, since every unknown was followed both ways. Two facts of
compiled code are assumed, as avr-gcc and avr-libc keep them: no store through a pointer
reaches the register file or the status register (data addresses 0x00-0x1F, 0x5F), and an
interrupt returns every register and flag as it found them.

A loop that no register bounds this way (its exit depends on a number spread over several
bytes, or on an invariant of the data) needs a :data:`FACTS` entry: a bound with its argument,
for the exact code of the routine it is in (:func:`digest`), so that another build of that
routine has none.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from functools import cache

Value = int | None
"""A byte, or None: unknown."""

FLAGS = ("C", "Z", "N", "V", "S", "T")


@dataclass(frozen=True)
class State:
    """The registers r0..r31 and the status flags (None: unknown)."""

    regs: tuple[Value, ...]
    flags: tuple[Value, ...]  # C, Z, N, V, S, T (H is not followed)

    def reg(self, name: str) -> Value:
        return self.regs[int(name[1:])]

    def flag(self, name: str) -> Value:
        return self.flags[FLAGS.index(name)]

    def set(self, regs: Mapping[int, Value] = (), **flags: Value) -> State:
        """This state with some registers and flags replaced; an instruction that sets N or
        V sets S = N xor V too, unless S is given (``sen``, ``clv`` and the like leave it)."""
        r = list(self.regs)
        for i, v in dict(regs).items():
            r[i] = None if v is None else v & 0xFF
        f = list(self.flags)
        for k, v in flags.items():
            f[FLAGS.index(k)] = v
        if ("N" in flags or "V" in flags) and "S" not in flags:
            n, v = f[FLAGS.index("N")], f[FLAGS.index("V")]
            f[FLAGS.index("S")] = None if n is None or v is None else n ^ v
        return State(tuple(r), tuple(f))


UNKNOWN = State((None,) * 32, (None,) * len(FLAGS))


class UnmodelledError(ValueError):
    """An instruction this abstract execution has no rule for."""


def _regno(op: str) -> int:
    op = op.strip()
    if not (op.startswith("r") and op[1:].isdigit()):
        raise UnmodelledError(op)
    return int(op[1:])


def _bit(x: int, b: int) -> int:
    return (x >> b) & 1


def _nz(res: int) -> dict[str, int]:
    return {"Z": int(res & 0xFF == 0), "N": _bit(res, 7)}


def _add(d: Value, r: Value, c: Value) -> tuple[Value, dict[str, Value]]:
    if d is None or r is None or c is None:
        return None, dict.fromkeys(("C", "Z", "N", "V"))
    res = d + r + c
    v = _bit((d ^ res) & (r ^ res), 7)
    return res & 0xFF, {"C": int(res > 0xFF), **_nz(res), "V": v}


def _sub(d: Value, r: Value, c: Value, z_old: Value, carry: bool) -> tuple[Value,
                                                                          dict[str, Value]]:
    """``d - r - c``; ``carry``: the ``sbc``/``sbci``/``cpc`` kind, whose Z keeps the old Z
    when the result is zero."""
    if d is None or r is None or c is None:
        return None, dict.fromkeys(("C", "Z", "N", "V"))
    res = (d - r - c) & 0xFF
    z: Value = int(res == 0)
    if carry and z:
        z = z_old
    v = _bit((d ^ r) & (d ^ res), 7)
    return res, {"C": int(d < r + c), "Z": z, "N": _bit(res, 7), "V": v}


@cache
def _operands(operands: str) -> tuple[str, ...]:
    return tuple(o.strip() for o in operands.split(",") if o.strip())


POINTERS = {"X": 26, "Y": 28, "Z": 30}


def _pointer_update(s: State, op: str) -> State:
    """``ld``/``st`` with ``X+``, ``-Y`` and so on: the pointer pair becomes unknown."""
    name = op.strip().strip("+-")
    if name in POINTERS and ("+" in op or "-" in op):
        i = POINTERS[name]
        return s.set({i: None, i + 1: None})
    return s


def _logic(s: State, d: int, res: Value) -> State:
    if res is None:
        return s.set({d: None}, Z=None, N=None, V=0)
    return s.set({d: res}, **_nz(res), V=0)


def step(s: State, mnemonic: str, operands: str) -> State:  # noqa: PLR0911, PLR0912
    """The state after one non-branching instruction (calls and jumps are the caller's).

    Parameters
    ----------
    s : State
        Before the instruction.
    mnemonic, operands : str
        As ``avr-objdump`` prints them.

    Returns
    -------
    State
        After it.
    """
    ops = _operands(operands)
    m = mnemonic
    if m == "out" and int(ops[0], 0) == 0x3F:  # SREG: every flag from a register
        return s.set(**dict.fromkeys(FLAGS))
    if m in {"nop", "wdr", "sleep", "cli", "sei", "out", "sbi", "cbi", "push", "sts"}:
        return s
    if m in {"st", "std"}:
        return _pointer_update(s, ops[0])
    if m in {"lpm", "elpm"} and not ops:
        return s.set({0: None})
    if m in {"ld", "ldd", "lpm", "elpm"}:
        return _pointer_update(s.set({_regno(ops[0]): None}), ops[1] if len(ops) > 1 else "")
    if m in {"lds", "pop", "in"}:
        return s.set({_regno(ops[0]): None})
    old_s = s.flag("S")
    flagops = {"sec": {"C": 1}, "clc": {"C": 0}, "sez": {"Z": 1}, "clz": {"Z": 0},
               "sen": {"N": 1, "S": old_s}, "cln": {"N": 0, "S": old_s},
               "sev": {"V": 1, "S": old_s}, "clv": {"V": 0, "S": old_s},
               "set": {"T": 1}, "clt": {"T": 0}, "seh": {}, "clh": {}, "ses": {"S": 1},
               "cls": {"S": 0}}
    if m in flagops:
        return s.set(**flagops[m])
    if not ops:
        raise UnmodelledError(m)
    d = _regno(ops[0])
    a = s.regs[d]
    if m == "ldi":
        return s.set({d: int(ops[1], 0)})
    if m == "ser":
        return s.set({d: 0xFF})
    if m == "mov":
        return s.set({d: s.reg(ops[1])})
    if m == "movw":
        r = _regno(ops[1])
        return s.set({d: s.regs[r], d + 1: s.regs[r + 1]})
    if m in {"add", "adc", "lsl", "rol"}:
        r = a if m in {"lsl", "rol"} else s.reg(ops[1])
        c = s.flag("C") if m in {"adc", "rol"} else 0
        res, f = _add(a, r, c)
        return s.set({d: res}, **f)
    if m in {"sub", "sbc", "subi", "sbci", "cp", "cpc", "cpi"}:
        r = int(ops[1], 0) if m in {"subi", "sbci", "cpi"} else s.reg(ops[1])
        carry = m in {"sbc", "sbci", "cpc"}
        if m in {"sub", "sbc"} and ops[1] == ops[0] and not carry:
            res, f = 0, {"C": 0, "Z": 1, "N": 0, "V": 0}
        else:
            res, f = _sub(a, r, s.flag("C") if carry else 0, s.flag("Z"), carry)
        return s.set(({} if m in {"cp", "cpc", "cpi"} else {d: res}), **f)
    if m in {"and", "andi", "or", "ori", "eor", "tst", "clr"}:
        if m in {"eor", "clr"} and (m == "clr" or ops[1] == ops[0]):
            return _logic(s, d, 0)
        if m == "tst":
            return _logic(s, d, a)
        r = int(ops[1], 0) if m in {"andi", "ori"} else s.reg(ops[1])
        fn = {"and": int.__and__, "andi": int.__and__, "or": int.__or__,
              "ori": int.__or__, "eor": int.__xor__}[m]
        # a known zero (and) or all-ones (or) decides the result with the other unknown
        if a is None or r is None:
            known = r if a is None else a
            if m in {"and", "andi"} and known == 0:
                return _logic(s, d, 0)
            if m in {"or", "ori"} and known == 0xFF:
                return _logic(s, d, 0xFF)
            return _logic(s, d, None)
        return _logic(s, d, fn(a, r))
    if m == "com":
        if a is None:
            return s.set({d: None}, C=1, Z=None, N=None, V=0)
        return s.set({d: 0xFF - a}, C=1, **_nz(0xFF - a), V=0)
    if m == "neg":
        if a is None:
            return s.set({d: None}, C=None, Z=None, N=None, V=None)
        res = (-a) & 0xFF
        return s.set({d: res}, C=int(res != 0), **_nz(res), V=int(res == 0x80))
    if m in {"inc", "dec"}:
        if a is None:
            return s.set({d: None}, Z=None, N=None, V=None)
        res = (a + (1 if m == "inc" else -1)) & 0xFF
        return s.set({d: res}, **_nz(res), V=int(res == (0x80 if m == "inc" else 0x7F)))
    if m in {"lsr", "ror", "asr"}:
        c_in = 0 if m == "lsr" else s.flag("C")
        if a is None or (m == "ror" and c_in is None):
            c = None if a is None else a & 1
            return s.set({d: None}, C=c, Z=None, N=None, V=None)
        top = {"lsr": 0, "ror": c_in << 7 if c_in is not None else 0, "asr": a & 0x80}[m]
        res = top | (a >> 1)
        n, c = _bit(res, 7), a & 1
        return s.set({d: res}, C=c, Z=int(res == 0), N=n, V=n ^ c)
    if m == "swap":
        return s.set({d: None if a is None else ((a << 4) | (a >> 4)) & 0xFF})
    if m == "bst":
        return s.set(T=None if a is None else _bit(a, int(ops[1], 0)))
    if m == "bld":
        b, t = int(ops[1], 0), s.flag("T")
        if a is None or t is None:
            return s.set({d: None})
        return s.set({d: (a & ~(1 << b)) | (t << b)})
    if m in {"adiw", "sbiw"}:
        lo, hi, k = a, s.regs[d + 1], int(ops[1], 0)
        if lo is None or hi is None:
            return s.set({d: None, d + 1: None}, C=None, Z=None, N=None, V=None)
        word = (hi << 8) | lo
        res = (word + k if m == "adiw" else word - k)
        c = int(res > 0xFFFF) if m == "adiw" else int(word < k)
        res &= 0xFFFF
        return s.set({d: res & 0xFF, d + 1: res >> 8}, C=c, Z=int(res == 0),
                     N=_bit(res, 15), V=None)
    if m in {"mul", "muls", "mulsu", "fmul", "fmuls", "fmulsu"}:
        r = s.reg(ops[1])
        if m == "mul" and a is not None and r is not None:
            p = a * r
            return s.set({0: p & 0xFF, 1: p >> 8}, C=_bit(p, 15), Z=int(p == 0))
        return s.set({0: None, 1: None}, C=None, Z=None)
    raise UnmodelledError(m)


CONDITIONS: dict[str, tuple[str, int]] = {
    "breq": ("Z", 1), "brne": ("Z", 0), "brcs": ("C", 1), "brlo": ("C", 1),
    "brcc": ("C", 0), "brsh": ("C", 0), "brmi": ("N", 1), "brpl": ("N", 0),
    "brlt": ("S", 1), "brge": ("S", 0), "brvs": ("V", 1), "brvc": ("V", 0),
    "brts": ("T", 1), "brtc": ("T", 0)}
"""Each branch's flag and the value that takes it (``brhs``, ``brie`` and the like: unknown)."""


def taken(s: State, mnemonic: str) -> Value:
    """1 if the branch is taken in ``s``, 0 if not, None if unknown."""
    if mnemonic not in CONDITIONS:
        return None
    flag, when = CONDITIONS[mnemonic]
    f = s.flag(flag)
    return None if f is None else int(f == when)


def skips(s: State, mnemonic: str, operands: str) -> Value:
    """1 if the skip instruction skips in ``s``, 0 if not, None if unknown."""
    ops = _operands(operands)
    if mnemonic == "cpse":
        a, b = s.reg(ops[0]), s.reg(ops[1])
        return None if a is None or b is None else int(a == b)
    if mnemonic in {"sbrc", "sbrs"}:
        a = s.reg(ops[0])
        if a is None:
            return None
        return int(_bit(a, int(ops[1], 0)) == (1 if mnemonic == "sbrs" else 0))
    return None  # sbic, sbis: an I/O bit


READS = {"adc": ("C",), "rol": ("C",), "ror": ("C",), "sbc": ("C", "Z"), "sbci": ("C", "Z"),
         "cpc": ("C", "Z"), "bld": ("T",)}
"""The flags an instruction's result depends on."""


def split(s: State, mnemonic: str, operands: str) -> list[State]:
    """``s`` as the states with each flag the instruction reads known, where its register
    operands are known: one unknown carry into known bytes gives two known results instead
    of an unknown one (sound: the flag is one of its two values)."""
    reads = READS.get(mnemonic, ())
    ops = _operands(operands)
    regs = [o for o in ops if o.startswith("r") and o[1:].isdigit()]
    if not reads or any(s.reg(r) is None for r in regs):
        return [s]
    out = [s]
    for flag in reads:
        out = [t.set(**{flag: v}) for t in out
               for v in ((0, 1) if t.flag(flag) is None else (t.flag(flag),))]
    return out


Successors = Callable[[int, State], Iterable[tuple[int, State]]]
"""The next addresses and states of the instruction at an address (a loop's own)."""


class UnboundedError(ValueError):
    """A loop with a path that may never leave it."""


def passes(head: int, body: frozenset[int], successors: Successors, entry: Iterable[State],
           limit: int = 20_000) -> int:
    """The most arrivals at ``head`` on any path from any of the ``entry`` states.

    Parameters
    ----------
    head : int
        The loop's one entry.
    body : frozenset of int
        The loop's instructions (``head`` among them).
    successors : callable
        ``(address, state) -> [(address, state), ...]``: where each instruction goes.
    entry : iterable of State
        The states it may be entered with.
    limit : int, optional
        The most states followed before giving up.

    Returns
    -------
    int
        The bound (the first arrival counted).

    Raises
    ------
    UnboundedError
        A state recurs on its own path, or more than ``limit`` states.
    """
    memo: dict[tuple[int, State], int] = {}
    # iterative depth-first search: (node, its successors left, best so far)
    best = 0
    for start in entry:
        key0 = (head, start)
        if key0 in memo:
            best = max(best, memo[key0])
            continue
        stack: list[tuple[tuple[int, State], list[tuple[int, State]], int]] = []
        on_path: set[tuple[int, State]] = {key0}
        stack.append((key0, list(successors(head, start)), 0))
        while stack:
            key, todo, acc = stack[-1]
            if not todo:
                stack.pop()
                on_path.discard(key)
                memo[key] = acc + (1 if key[0] == head else 0)
                if stack:
                    pk, ptodo, pacc = stack[-1]
                    stack[-1] = (pk, ptodo, max(pacc, memo[key]))
                continue
            nxt = todo.pop()
            if nxt[0] not in body:
                continue  # the loop is left: no more arrivals on this path
            if nxt in on_path:
                raise UnboundedError(f"0x{nxt[0]:x} reached again in the same state")
            if nxt in memo:
                stack[-1] = (key, todo, max(acc, memo[nxt]))
                continue
            if len(memo) + len(stack) > limit:
                raise UnboundedError(f"more than {limit} states")
            on_path.add(nxt)
            stack.append((nxt, list(successors(*nxt)), 0))
        best = max(best, memo[key0])
    return best


@dataclass(frozen=True)
class Fact:
    """A stated bound for a loop no register bounds: its arrivals at the head, and why."""

    routine: str
    offset: int  # of the loop's head from the routine's symbol
    sha256: str  # of the routine's code (digest(): each instruction's bytes or target)
    arrivals: int
    why: str


def digest(encodings: Iterable[str]) -> str:
    """The SHA-256 (its first 16 hex digits) of a routine's instructions, one text each."""
    return hashlib.sha256(" ".join(encodings).encode()).hexdigest()[:16]


FACTS = (
    Fact("__divsf3_pse", 0x10, "8eafdb6b78be8e9a", 24,
         "B's mantissa (r20:r19:r18) is nonzero: a zero exponent (r21) after __fp_split3 "
         "means the value is zero, and +0x4 sends that to the infinite result. Each pass "
         "doubles B into r26:r20:r19:r18 with r26 = 0 at entry; the pass whose doubling "
         "carries a one into r26 leaves the loop (breq), so a 24-bit nonzero B leaves it "
         "within 24 passes, if A < B has not left it before."),
    Fact("__divsf3_pse", 0x2c, "8eafdb6b78be8e9a", 24,
         "A restoring division: each pass adds one quotient bit to r0 and leaves the loop once "
         "r0's top bit is one. A's mantissa is at least 1 (+0x0 sends a zero A away, as for "
         "B) and B is below 2**25 after the loop at +0x10, so the k-th quotient bit of A/B is "
         "one for some k <= 25; the call before the loop gave the first 8 bits, the top one "
         "the first, so at most 24 passes bring a one to r0's top."),
    Fact("__mulsf3_pse", 0x64, "31f89e49a467f6d8", 48,
         "Normalisation of the 48-bit product r24:r23:r22:r27:r31:r30: each pass shifts it "
         "left by one and the loop is left once its top bit is one (brmi) or the exponent "
         "count reaches zero. Both mantissas are at least 1 (+0x0: a zero exponent is the "
         "zero result, and __fp_split3 gives a nonzero exponent only with a nonzero "
         "mantissa), so the product is at least 1 and its top bit is one after at most 47 "
         "shifts: 48 arrivals."),
)
"""Stated loop bounds of avr-libc's single-precision routines (Debian's avr-libc, linked by
``omip_init``), each with its argument from the routine's code (offsets from the routine's
symbol) and the digest of the routine's bytes the argument was made on."""
