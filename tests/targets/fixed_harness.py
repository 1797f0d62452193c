"""The fixed-point period's on-target harness, common to every target and the host.

Not generated: test tooling. :func:`source` writes one C program: the input rows (18
``int32_t`` each, in ``omip_fixed.json``'s input order) as a table in flash, ``omip_q_period``
on each, and the product routines on a list of pairs. It includes ``omip_fixed.c`` itself (so
that it can call the file's static products). One line per call::

    P <status> <cycles> <stack> F_x F_y N_z F_w... lhat_x lhat_y duty...   omip_q_period
    L <status> <cycles> <stack> F_x F_y N_z F_w... lhat_x lhat_y duty...   omip_q_lqr_period
    O <status> <cycles> <stack> F_x ... duty... ref_x refdot_x ref_y refdot_y  omip_q_outer_period
    M <a> <b> omip_q_mul(a, b) omip_q_mul_round(a, b) [omip_q_mul_fast(a, b)]   the products
    E

all in hex (the outputs as 32-bit two's complement). The integers are the same on every
target: the tests compare a target's lines with the host's (gcc) bit for bit. The target
preludes are :mod:`tests.targets.avr`'s and :mod:`tests.targets.cortex_m4`'s; the host's is
:data:`HOST_PRELUDE`. Built with ``-DOMIP_Q_PERIOD_ONLY`` it has no ``M`` lines (what a
firmware links), with ``-DOMIP_Q_STUB`` no controller at all: the difference of the two sizes
is the controller's flash and static RAM.
"""

from __future__ import annotations

import json
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tests.targets import harness

HOST_PRELUDE = r"""#include <stdio.h>
#define FLASH
#define READ_ROW(dst, src, size) memcpy((dst), (src), (size))
#define RAM_FLOOR ((uintptr_t)0)
#define PAINT_WINDOW 0u
#define STACK_NOW() ((uintptr_t)0)
static void put(char c)
{
    putchar(c);
}
#define TARGET_INIT() ((void)0)
#define CYCLES_START() ((void)0)
#define CYCLES_STOP() 0u
#define TARGET_DONE() ((void)0)
"""

_STATE = ("alpha", "alphadot", "beta", "betadot", "lhat_x", "lhat_y", "psi", "psidot")
_PLATFORM = ("x", "y", "xdot", "ydot")
_FILTER = ("ref_x", "refdot_x", "ref_y", "refdot_y")


def inputs(cdir: Path) -> list[str]:
    """The input fields, in the rows' order (``omip_fixed.json``)."""
    return list(json.loads((cdir / "omip_fixed.json").read_text())["inputs"])


def _assign(name: str, i: int, buf: str = "x") -> str:
    """The C statement that puts input ``name`` (read into ``buf[i]``) in place."""
    struct = ("s" if name in _STATE else "pl" if name in _PLATFORM else
              "f" if name in _FILTER else
              "ref" if name.startswith(("alpha_r", "beta_r", "psi_r")) else None)
    if struct is not None:
        return f"{struct}.{name} = {buf}[{i}];"
    if name.startswith("velocity") or name == "dt":
        return f"{name} = {buf}[{i}];"
    raise ValueError(f"omip_fixed.json: no C field for input {name!r}")


def rows(cdir: Path, n_random: int = 24, seed: int = 17) -> list[list[int]]:
    """The golden control rows (with the motor rows' velocities, cyclically) in fixed point,
    then ``n_random`` rows drawn over the envelope (a third saturating the wheels)."""
    meta = json.loads((cdir / "omip_fixed.json").read_text())["inputs"]
    names = list(meta)
    ccols, crows = harness.table(cdir, harness.CONTROL_TABLE)
    mcols, mrows = harness.table(cdir, harness.MOTOR_TABLE)
    out = []
    for k, row in enumerate(crows):
        vals = {c: float(v) for c, v in zip(ccols, row, strict=False)}
        motor = mrows[k % len(mrows)]
        vals["velocity[0]"] = float(motor[mcols.index("v[0]")])
        vals["velocity[1]"] = float(motor[mcols.index("v[1]")])
        out.append([_clip(meta[n], vals[n]) for n in names])
    rng = np.random.default_rng(seed)
    for k in range(n_random):
        scale = (1.0, 0.2, 0.03)[k % 3]
        vals = {}
        for n in names:
            lo, hi = meta[n]["low"], meta[n]["high"]
            vals[n] = (rng.uniform(0.05, 2.0) if n.startswith("lhat") else
                       rng.uniform(lo, hi) if n == "dt" else rng.uniform(lo, hi) * scale)
        out.append([_clip(meta[n], vals[n]) for n in names])
    return out


def law_rows(cdir: Path, law: str, n: int = 24, seed: int = 19) -> list[list[int]]:
    """Rows for ``omip_q_lqr_period`` or ``omip_q_outer_period`` (``omip_fixed.json``'s
    ``law`` inputs, in order) drawn over the envelope, a third at full scale (saturating the
    wheels)."""
    meta = json.loads((cdir / "omip_fixed.json").read_text())[law]["inputs"]
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        scale = (1.0, 0.1, 0.01)[k % 3]
        out.append([_clip(spec, rng.uniform(spec["low"], spec["high"]) * scale)
                    for spec in meta.values()])
    return out


def _clip(spec: dict, v: float) -> int:
    f = spec["frac"]
    return int(np.clip(round(v * 2.0**f), -(2**31) + 1, 2**31 - 1))


def pairs(n: int = 48, seed: int = 5) -> list[tuple[int, int]]:
    """Operands for the products: edges (each with each: bytes of 0xFF take every carry of
    the byte sums) and random ones."""
    edges = [2**31 - 1, -(2**31) + 1, 0, -1, 1, 2**24 + 3, -2, -256, 2**24 - 1]
    rng = np.random.default_rng(seed)
    rand = [(int(a), int(b)) for a, b in rng.integers(-(2**31) + 1, 2**31, size=(n, 2))]
    return [(a, b) for a in edges for b in edges] + rand


def _table(rows_: Sequence[Sequence[int]]) -> str:
    return ",\n".join("    {" + ", ".join(f"INT32_C({v})" for v in r) + "}" for r in rows_)


def source(cdir: Path, prelude: str, rows_: Sequence[Sequence[int]],
           pairs_: Sequence[tuple[int, int]]) -> str:
    """The harness's C source."""
    names = inputs(cdir)
    sets = "\n".join(f"        {_assign(n, i)}" for i, n in enumerate(names))
    laws = json.loads((cdir / "omip_fixed.json").read_text())
    lnames, onames = list(laws["lqr"]["inputs"]), list(laws["outer"]["inputs"])
    lrows, orows = law_rows(cdir, "lqr"), law_rows(cdir, "outer")
    lsets = "\n".join(f"        {_assign(n, i, 'z')}" for i, n in enumerate(lnames))
    osets = "\n".join(f"        {_assign(n, i, 'z')}" for i, n in enumerate(onames))
    return f"""/* fixed-point on-target harness (written by tests/targets/fixed_harness.py) */
#include <stdint.h>
#include <string.h>
#ifndef OMIP_Q_STUB
#include "omip_fixed.c"
#else
#include "omip_fixed.h"
#include "omip.h"
#define omip_q_period(s, r, v, t, c, d) ((void)(s), (void)(r), (void)(v), (void)(t), \\
    memset((c), 0, sizeof *(c)), memset((d), 0, sizeof(int32_t) * OMIP_Q_N_WHEELS), 0)
#endif
{prelude}
#define N_ROWS {len(rows_)}
#define N_IN {len(names)}
#define N_PAIRS {len(pairs_)}
#ifndef OMIP_Q_LAWS_ONLY
static const int32_t ROWS[N_ROWS][N_IN] FLASH = {{
{_table(rows_)}
}};
#endif
#if !defined(OMIP_Q_PERIOD_ONLY) && !defined(OMIP_Q_STUB)
static const int32_t PAIRS[N_PAIRS][2] FLASH = {{
{_table(pairs_)}
}};
#ifndef OMIP_Q_OUTER_ONLY
static const int32_t LQR_ROWS[{len(lrows)}][{len(lnames)}] FLASH = {{
{_table(lrows)}
}};
#endif
#ifndef OMIP_Q_LQR_ONLY
static const int32_t OUTER_ROWS[{len(orows)}][{len(onames)}] FLASH = {{
{_table(orows)}
}};
#endif
#endif

{harness.STACK_AND_HEX}
/* One line: the tag, the status, the cycles, the stack, the command and the duty cycles. */
static void report(char tag, int status, uint32_t cycles, uint32_t stack,
                   const omip_q_command *c, const int32_t *duty, const omip_q_filter *next)
{{
    int k;
    put(tag);
    hex32((uint32_t)status);
    hex32(cycles);
    hex32(stack);
    hex32((uint32_t)c->F_x); hex32((uint32_t)c->F_y); hex32((uint32_t)c->N_z);
    for (k = 0; k < OMIP_Q_N_WHEELS; ++k) {{
        hex32((uint32_t)c->F_w[k]);
    }}
    hex32((uint32_t)c->lhat_x); hex32((uint32_t)c->lhat_y);
    for (k = 0; k < OMIP_Q_N_WHEELS; ++k) {{
        hex32((uint32_t)duty[k]);
    }}
    if (next != 0) {{
        hex32((uint32_t)next->ref_x); hex32((uint32_t)next->refdot_x);
        hex32((uint32_t)next->ref_y); hex32((uint32_t)next->refdot_y);
    }}
    put('\\n');
}}

int main(void)
{{
    int32_t x[N_IN];
    uintptr_t top;
    int r;
    TARGET_INIT();
    top = STACK_NOW();
#ifndef OMIP_Q_LAWS_ONLY
    for (r = 0; r < N_ROWS; ++r) {{
        omip_q_state s;
        omip_q_reference ref;
        omip_q_command c;
        int32_t velocity[2], duty[OMIP_Q_N_WHEELS], dt = 0;
        uint32_t cycles;
        int status;
        READ_ROW(x, ROWS[r], sizeof x);
{sets}
        PAINT(top);
        CYCLES_START();
        status = omip_q_period(&s, &ref, velocity, dt, &c, duty);
        cycles = CYCLES_STOP();
        report('P', status, cycles, used(top), &c, duty, 0);
    }}
#endif
#if !defined(OMIP_Q_PERIOD_ONLY) && !defined(OMIP_Q_STUB) && !defined(OMIP_Q_OUTER_ONLY)
    for (r = 0; r < {len(lrows)}; ++r) {{
        omip_q_state s;
        omip_q_platform pl;
        omip_q_reference ref;
        omip_q_command c;
        int32_t z[{len(lnames)}], duty[OMIP_Q_N_WHEELS];
        uint32_t cycles;
        int status;
        memset(&s, 0, sizeof s);
        READ_ROW(z, LQR_ROWS[r], sizeof z);
{lsets}
        PAINT(top);
        CYCLES_START();
        status = omip_q_lqr_period(&s, &pl, &ref, &c, duty);
        cycles = CYCLES_STOP();
        report('L', status, cycles, used(top), &c, duty, 0);
    }}
#endif
#if !defined(OMIP_Q_PERIOD_ONLY) && !defined(OMIP_Q_STUB) && !defined(OMIP_Q_LQR_ONLY)
    for (r = 0; r < {len(orows)}; ++r) {{
        omip_q_state s;
        omip_q_platform pl;
        omip_q_filter f, next;
        omip_q_reference ref;
        omip_q_command c;
        int32_t z[{len(onames)}], duty[OMIP_Q_N_WHEELS], dt = 0;
        uint32_t cycles;
        int status;
        memset(&s, 0, sizeof s);
        READ_ROW(z, OUTER_ROWS[r], sizeof z);
{osets}
        PAINT(top);
        CYCLES_START();
        status = omip_q_outer_period(&s, &pl, &f, &ref, dt, &c, duty, &next);
        cycles = CYCLES_STOP();
        report('O', status, cycles, used(top), &c, duty, &next);
    }}
#endif
#if !defined(OMIP_Q_PERIOD_ONLY) && !defined(OMIP_Q_STUB) && !defined(OMIP_Q_OUTER_ONLY)
    for (r = 0; r < N_PAIRS; ++r) {{
        int32_t ab[2];
        READ_ROW(ab, PAIRS[r], sizeof ab);
        put('M');
        hex32((uint32_t)ab[0]); hex32((uint32_t)ab[1]);
        hex32((uint32_t)omip_q_mul(ab[0], ab[1]));
        hex32((uint32_t)omip_q_mul_round(ab[0], ab[1]));
#ifdef OMIP_Q_MUL_FAST
        hex32((uint32_t)omip_q_mul_fast(ab[0], ab[1]));
#endif
        put('\\n');
    }}
#endif
    put('E');
    put('\\n');
    TARGET_DONE();
    return 0;
}}
"""


BUILDS = {"": [], "period": ["-DOMIP_Q_PERIOD_ONLY"], "laws": ["-DOMIP_Q_LAWS_ONLY"],
          "lqr": ["-DOMIP_Q_LAWS_ONLY", "-DOMIP_Q_LQR_ONLY"],
          "outer": ["-DOMIP_Q_LAWS_ONLY", "-DOMIP_Q_OUTER_ONLY"], "stub": ["-DOMIP_Q_STUB"]}
"""The harness with everything, with the period only (what a firmware links), with the other
laws and the products only (the rest of everything), with the LQR law and the products, with
the outer loop alone (for a target where everything does not fit one image), with nothing."""


def build(cc: str, flags: Sequence[str], prelude: str, cdir: Path, out: Path,
          rows_: Sequence[Sequence[int]], pairs_: Sequence[tuple[int, int]],
          variant: str = "", link: Sequence[str] = ()) -> Path:
    """Compile the harness by ``cc``; returns the program. Raises
    ``subprocess.CalledProcessError`` with the compiler's output."""
    out.mkdir(parents=True, exist_ok=True)
    src = out / "fixed_harness.c"
    src.write_text(source(cdir, prelude, rows_, pairs_))
    exe = out / (f"fixed-{variant}.elf" if variant else "fixed.elf")
    subprocess.run([cc, *flags, *BUILDS[variant], *link, "-I", str(cdir), "-o", str(exe),
                    str(src)], check=True, capture_output=True, text=True)
    return exe


def on_target(target, cdir: Path, out: Path, rows_: Sequence[Sequence[int]],
              pairs_: Sequence[tuple[int, int]]) -> Lines:
    """The harness's lines on ``target`` (a module of :mod:`tests.targets`), from as many
    images as its flash needs (its ``FIXED_IMAGES``; one by default); ``ended`` only when every
    image ran through."""
    texts = [target.text(target.build_fixed(cdir, out, rows_, pairs_, variant))
             for variant in getattr(target, "FIXED_IMAGES", ("",))]
    lines = parse("\n".join(texts))
    lines.ended = all(parse(t).ended for t in texts)
    return lines


HOST_FLAGS = ("-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2",
              "-DOMIP_Q_WIDE_MUL=0")
"""The host's harness runs the byte sums (the reference the targets are compared with); the
Cortex-M4F's, like any build of a 64-bit host, the word product."""


def host(cdir: Path, out: Path, rows_: Sequence[Sequence[int]],
         pairs_: Sequence[tuple[int, int]]) -> str:
    """The harness's lines on the host (gcc)."""
    exe = build("gcc", HOST_FLAGS, HOST_PRELUDE, cdir, out, rows_, pairs_)
    return subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout


@dataclass
class Lines:
    """What the harness printed."""

    periods: list[tuple[int, int, int, list[int]]] = field(default_factory=list)
    lqr: list[tuple[int, int, int, list[int]]] = field(default_factory=list)
    outer: list[tuple[int, int, int, list[int]]] = field(default_factory=list)
    products: list[tuple[int, ...]] = field(default_factory=list)
    ended: bool = False


def parse(text: str) -> Lines:
    """The harness's lines (``simavr`` ends each UART line with a dot)."""
    out = Lines()
    for raw in text.splitlines():
        line = raw.strip().rstrip(".")
        tag, _, rest = line.partition(" ")
        if line == "E":
            out.ended = True
        if tag not in ("P", "L", "O", "M"):
            continue
        words = [int(w, 16) for w in rest.split()]
        if tag in ("P", "L", "O"):
            lists = {"P": out.periods, "L": out.lqr, "O": out.outer}
            lists[tag].append((words[0], words[1], words[2], words[3:]))
        else:
            out.products.append(tuple(words))
    return out
