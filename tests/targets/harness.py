"""The on-target golden harness, common to every microcontroller target.

Not generated: test tooling. :func:`source` writes one C program for a target: the golden rows
of ``omip_control_step`` (``golden/control_step.csv``) and of the motor command
(``golden/motor_command.csv``) as tables in flash; it calls ``omip_init`` once on the robot's
defaults, then ``omip_step`` on every control row and ``omip_duty`` on every motor row, and
prints one line per call with the status, the cycles the call took (0 where the target has
no cycle counter), the deepest stack the call used (painting: the free RAM below the stack is
filled with a pattern before the call, and the lowest overwritten byte found after it) and
each output's IEEE-754 bits in hex::

    I <status> <cycles> <stack> <sizeof(omip_controller)>      omip_init
    R <status> <cycles> <stack> F_x F_y N_z F_w... lhat_x lhat_y   omip_step, per control row
    D <status> <cycles> <stack> duty...                            omip_duty, per motor row
    P <status> <cycles> <stack> F_x ... lhat_y duty...              omip_period, per control row
    Q <status> 0 0 duty...          omip_duty apart on P's forces, at P's heading and velocity
    L <status> <cycles> <stack> F_x ... lhat_y ref_x ... refdot_y   omip_step, OMIP_LAW_LQR
    O <status> <cycles> <stack> F_x ... lhat_y ref_x ... refdot_y   omip_step, OMIP_LAW_OUTER
    E

The ``L`` and ``O`` rows are the golden tables ``control_step_lqr.csv`` and
``control_step_outer.csv``, after ``omip_init`` on the defaults with ``law`` set.

``omip_period`` runs each control row at the velocity of the motor row of the same index
(cyclically).

A target supplies a prelude (:attr:`Target.prelude`) that defines ``FLASH`` (the attribute
that puts a table in flash), ``READ_ROW(dst, src, size)``, ``put(char)``, ``TARGET_INIT()``,
``CYCLES_START()``, ``CYCLES_STOP()`` (a ``uint32_t``), ``STACK_NOW()`` (the stack pointer),
``RAM_FLOOR`` (the lowest free RAM address), ``PAINT_WINDOW`` and ``TARGET_DONE()``.
:func:`parse` reads the lines back. Built with ``-DOMIP_HARNESS_STUB`` the program calls no
controller, with ``-DOMIP_HARNESS_PERIOD_ONLY`` only ``omip_init`` and ``omip_period``, so the
difference of two builds' sizes is the controller's flash and static RAM as a firmware links it
(with the floating-point and libm routines it pulls in).
"""

from __future__ import annotations

import re
import shutil
import struct
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

CONTROL_TABLE = "control_step.csv"
MOTOR_TABLE = "motor_command.csv"
LAW_TABLES = {"L": ("control_step_lqr.csv", "OMIP_LAW_LQR"),
              "O": ("control_step_outer.csv", "OMIP_LAW_OUTER")}
"""The other controllers' golden tables, by the harness's line tag, and their ``law``."""


def table(cdir: Path, name: str) -> tuple[list[str], list[list[str]]]:
    """The columns and rows of the golden table ``name`` in ``cdir/golden``."""
    lines = (cdir / "golden" / name).read_text().splitlines()
    return lines[1].split(","), [r.split(",") for r in lines[2:]]


def control_inputs(cdir: Path, name: str = CONTROL_TABLE) -> int:
    """How many leading columns of a control table are inputs (up to ``status``)."""
    return table(cdir, name)[0].index("status")


def motor_inputs(cdir: Path) -> int:
    """How many leading columns of the motor table are inputs (up to ``duty[0]``)."""
    return table(cdir, MOTOR_TABLE)[0].index("duty[0]")


_STATE = ("alpha", "alphadot", "beta", "betadot", "lhat_x", "lhat_y", "psi", "psidot",
          "x", "y", "xdot", "ydot", "ref_x", "refdot_x", "ref_y", "refdot_y")


def _control_assign(column: str, i: int, buf: str = "x") -> str:
    """The C statement that puts input column ``column`` (read into ``buf[i]``) in place."""
    if column in _STATE:
        return f"s.{column} = {buf}[{i}];"
    if column == "psi_r" or re.fullmatch(r"(alpha|beta)_r\[\d\]", column):
        return f"ref.{column} = {buf}[{i}];"
    if column == "dt":
        return f"dt = {buf}[{i}];"
    raise ValueError(f"control_step.csv: no C field for input column {column!r}")


def _motor_assign(column: str, i: int) -> str:
    if column.startswith("F_w["):
        return f"F_w{column[3:]} = y[{i}];"
    motion = {"v[0]": "xdot", "v[1]": "ydot", "psi": "psi", "psidot": "psidot"}
    if column in motion:
        return f"m.{motion[column]} = y[{i}];"
    if column.startswith("p["):
        return ""  # the robot's defaults: the host side checks the table was made with them
    raise ValueError(f"motor_command.csv: no C field for input column {column!r}")


STACK_AND_HEX = r"""#define PATTERN 0xA5u

/* Fill the free RAM below the caller's stack (down to RAM_FLOOR, at most PAINT_WINDOW bytes)
 * with the pattern; inlined, so that it has no frame of its own, and through a volatile
 * pointer, so that the compiler cannot make it a call to memset (whose own frame, below the
 * stack pointer, it would paint over). */
#define PAINT(top) do { \
        volatile uint8_t *q_ = (volatile uint8_t *)((top) - PAINT_WINDOW > RAM_FLOOR \
                                                    ? (top) - PAINT_WINDOW : RAM_FLOOR); \
        while ((uintptr_t)q_ + 8u < (top)) { \
            *q_++ = PATTERN; \
        } \
    } while (0)

/* The bytes a call used below ``top``: from the lowest byte no longer the pattern. */
static uint32_t used(uintptr_t top)
{
    const uint8_t *q = (const uint8_t *)(top - PAINT_WINDOW > RAM_FLOOR ? top - PAINT_WINDOW
                                                                        : RAM_FLOOR);
    if (PAINT_WINDOW == 0u) { /* no painting (the host) */
        return 0u;
    }
    while (*q == PATTERN && (uintptr_t)q < top) {
        ++q;
    }
    return (uint32_t)(top - (uintptr_t)q);
}

static void hex32(uint32_t v)
{
    int k;
    put(' ');
    for (k = 7; k >= 0; --k) {
        const uint8_t d = (uint8_t)((v >> (4 * k)) & 0xFu);
        put((char)(d < 10 ? '0' + d : 'a' + d - 10));
    }
}
"""
"""The C both harnesses share: the stack painting (``PAINT``, ``used``) and ``hex32``."""


def _rows(rows: list[list[str]], n: int) -> str:
    return ",\n".join("    {" + ", ".join(f"{float(v)!r}f" for v in r[:n]) + "}" for r in rows)


def source(cdir: Path, prelude: str) -> str:
    """The harness's C source for the golden tables in ``cdir``, after a target's prelude."""
    ccols, crows = table(cdir, CONTROL_TABLE)
    mcols, mrows = table(cdir, MOTOR_TABLE)
    nc, nm = control_inputs(cdir), motor_inputs(cdir)
    iv = [mcols.index("v[0]"), mcols.index("v[1]")]
    cset = "\n".join(f"        {_control_assign(c, i)}" for i, c in enumerate(ccols[:nc]))
    mset = "\n".join(f"        {a}" for a in (_motor_assign(c, i) for i, c in
                                              enumerate(mcols[:nm])) if a)
    laws, loops = [], []
    for tag, (name, law) in LAW_TABLES.items():
        lcols, lrows = table(cdir, name)
        nl = control_inputs(cdir, name)
        lset = "\n".join(f"        {_control_assign(c, i, 'z')}" for i, c in enumerate(lcols[:nl]))
        laws.append(f"static const float LAW_{tag}[{len(lrows)}][{nl}] FLASH = {{\n"
                    f"{_rows(lrows, nl)}\n}};")
        loops.append(_law_loop(tag, law, len(lrows), nl, lset))
    return f"""/* on-target golden harness (written by tests/targets/harness.py) */
#include <stdint.h>
#include <string.h>
#include "omip.h"
#if defined(OMIP_HARNESS_STUB) || defined(OMIP_HARNESS_PERIOD_ONLY)
/* the harness alone (or with omip_init and omip_period only, what a firmware links): the
 * controller's size by difference */
#define omip_step(c, s, r, t, o) \\
    ((void)(c), (void)(s), (void)(r), (void)(t), memset((o), 0, sizeof *(o)), 0)
#define omip_duty(c, m, f, d) \\
    ((void)(c), (void)(m), (void)(f), memset((d), 0, sizeof(float) * OMIP_N_WHEELS), 0)
#endif
#ifdef OMIP_HARNESS_STUB
#define omip_init(p, c) ((void)(p), memset((c), 0, sizeof *(c)), 0)
#define omip_period(c, s, r, v, t, o, d) ((void)(c), (void)(s), (void)(r), (void)(v), \\
    (void)(t), memset((o), 0, sizeof *(o)), memset((d), 0, sizeof(float) * OMIP_N_WHEELS), 0)
#endif
{prelude}
#define N_CONTROL {len(crows)}
#define N_CONTROL_IN {nc}
#define N_MOTOR {len(mrows)}
#define N_MOTOR_IN {nm}
static const float CONTROL[N_CONTROL][N_CONTROL_IN] FLASH = {{
{_rows(crows, nc)}
}};
static const float MOTOR[N_MOTOR][N_MOTOR_IN] FLASH = {{
{_rows(mrows, nm)}
}};
{chr(10).join(laws)}

{STACK_AND_HEX}
static void bits(float f)
{{
    uint32_t v;
    memcpy(&v, &f, sizeof v);
    hex32(v);
}}

static void head(char tag, int status, uint32_t cycles, uint32_t stack)
{{
    put(tag);
    hex32((uint32_t)status);
    hex32(cycles);
    hex32(stack);
}}

int main(void)
{{
    static omip_controller ctl; /* static: the firmware's RAM, counted apart from the stack */
    const omip_params p = OMIP_ROBOT_DEFAULTS;
    float x[N_CONTROL_IN], y[N_MOTOR_IN];
    uintptr_t top;
    uint32_t cycles;
    int r, k, status;
    TARGET_INIT();
    top = STACK_NOW();
    PAINT(top);
    CYCLES_START();
    status = omip_init(&p, &ctl);
    cycles = CYCLES_STOP();
    head('I', status, cycles, used(top));
    hex32((uint32_t)sizeof ctl);
    put('\\n');
    for (r = 0; r < N_CONTROL; ++r) {{
        omip_state s;
        omip_reference ref;
        omip_command c;
        float dt = 0.0f;
        READ_ROW(x, CONTROL[r], sizeof x);
{cset}
        PAINT(top);
        CYCLES_START();
        status = omip_step(&ctl, &s, &ref, dt, &c);
        cycles = CYCLES_STOP();
        head('R', status, cycles, used(top));
        bits(c.F_x); bits(c.F_y); bits(c.N_z);
        for (k = 0; k < OMIP_N_WHEELS; ++k) {{
            bits(c.F_w[k]);
        }}
        bits(c.lhat_x); bits(c.lhat_y);
        put('\\n');
    }}
    for (r = 0; r < N_MOTOR; ++r) {{
        omip_motion m;
        float F_w[OMIP_N_WHEELS], duty[OMIP_N_WHEELS];
        READ_ROW(y, MOTOR[r], sizeof y);
{mset}
        PAINT(top);
        CYCLES_START();
        status = omip_duty(&ctl, &m, F_w, duty);
        cycles = CYCLES_STOP();
        head('D', status, cycles, used(top));
        for (k = 0; k < OMIP_N_WHEELS; ++k) {{
            bits(duty[k]);
        }}
        put('\\n');
    }}
    for (r = 0; r < N_CONTROL; ++r) {{
        omip_state s;
        omip_reference ref;
        omip_command c;
        omip_motion m;
        float dt = 0.0f, velocity[2], duty[OMIP_N_WHEELS], apart[OMIP_N_WHEELS];
        READ_ROW(x, CONTROL[r], sizeof x);
{cset}
        READ_ROW(y, MOTOR[r % N_MOTOR], sizeof y);
        velocity[0] = y[{iv[0]}];
        velocity[1] = y[{iv[1]}];
        PAINT(top);
        CYCLES_START();
        status = omip_period(&ctl, &s, &ref, velocity, dt, &c, duty);
        cycles = CYCLES_STOP();
        head('P', status, cycles, used(top));
        bits(c.F_x); bits(c.F_y); bits(c.N_z);
        for (k = 0; k < OMIP_N_WHEELS; ++k) {{
            bits(c.F_w[k]);
        }}
        bits(c.lhat_x); bits(c.lhat_y);
        for (k = 0; k < OMIP_N_WHEELS; ++k) {{
            bits(duty[k]);
        }}
        put('\\n');
        m.xdot = velocity[0];
        m.ydot = velocity[1];
        m.psi = s.psi;
        m.psidot = s.psidot;
        head('Q', omip_duty(&ctl, &m, c.F_w, apart), 0u, 0u);
        for (k = 0; k < OMIP_N_WHEELS; ++k) {{
            bits(apart[k]);
        }}
        put('\\n');
    }}
{"".join(loops)}    put('E');
    put('\\n');
    TARGET_DONE();
    return 0;
}}
"""


@dataclass
class Calls:
    """What the harness printed: one ``(status, cycles, stack, outputs)`` per call."""

    init: tuple[int, int, int] = (0, 0, 0)
    controller_bytes: int = 0
    steps: list[tuple[int, int, int, list[float]]] = field(default_factory=list)
    duties: list[tuple[int, int, int, list[float]]] = field(default_factory=list)
    periods: list[tuple[int, int, int, list[float]]] = field(default_factory=list)
    apart: list[tuple[int, int, int, list[float]]] = field(default_factory=list)
    laws: dict[str, list[tuple[int, int, int, list[float]]]] = field(default_factory=dict)
    ended: bool = False


def parse(text: str) -> Calls:
    """The calls in a harness's output (``simavr`` ends each UART line with a dot)."""
    out = Calls()
    for raw in text.splitlines():
        line = raw.strip().rstrip(".")
        tag, _, rest = line.partition(" ")
        if line == "E":
            out.ended = True
        if tag not in ("I", "R", "D", "P", "Q", *LAW_TABLES):
            continue
        words = rest.split()
        status, cycles, stack = (int(w, 16) for w in words[:3])
        values = [struct.unpack("<f", bytes.fromhex(w)[::-1])[0] for w in words[3:]]
        if tag == "I":
            out.init = (status, cycles, stack)
            out.controller_bytes = int(words[3], 16)
        else:
            lists = {"R": out.steps, "D": out.duties, "P": out.periods, "Q": out.apart}
            if tag in LAW_TABLES:
                out.laws.setdefault(tag, []).append((status, cycles, stack, values))
            else:
                lists[tag].append((status, cycles, stack, values))
    return out


def _law_loop(tag: str, law: str, rows: int, inputs: int, assign: str) -> str:
    """The harness's loop over one law's golden rows (``omip_init`` with ``law`` first)."""
    return f"""    {{
        omip_params q = p;
        float z[{inputs}];
        q.law = {law};
        (void)omip_init(&q, &ctl);
        for (r = 0; r < {rows}; ++r) {{
            omip_state s;
            omip_reference ref;
            omip_command c;
            float dt = 0.0f;
            memset(&s, 0, sizeof s);
            READ_ROW(z, LAW_{tag}[r], sizeof z);
{assign}
            PAINT(top);
            CYCLES_START();
            status = omip_step(&ctl, &s, &ref, dt, &c);
            cycles = CYCLES_STOP();
            head('{tag}', status, cycles, used(top));
            bits(c.F_x); bits(c.F_y); bits(c.N_z);
            for (k = 0; k < OMIP_N_WHEELS; ++k) {{
                bits(c.F_w[k]);
            }}
            bits(c.lhat_x); bits(c.lhat_y);
            bits(c.ref_x); bits(c.refdot_x); bits(c.ref_y); bits(c.refdot_y);
            put('\\n');
        }}
    }}
"""


def size(tool: str, elf: Path) -> tuple[int, int, int]:
    """``(text, data, bss)`` of ``elf`` in bytes, by a binutils ``size`` (``tool``)."""
    out = subprocess.run([tool, str(elf)], capture_output=True, text=True, check=True)
    text, data, bss = (int(v) for v in out.stdout.splitlines()[1].split()[:3])
    return text, data, bss


def missing(tools: Sequence[str]) -> list[str]:
    """The ``tools`` that are not installed."""
    return [t for t in tools if shutil.which(t) is None]


STUBS = {"": [], "all": ["-DOMIP_HARNESS_STUB"], "period": ["-DOMIP_HARNESS_PERIOD_ONLY"]}
"""Builds of the harness: every call real, none (the harness alone), or only ``omip_init`` and
``omip_period`` (what a firmware links)."""


def build(cc: str, flags: Sequence[str], prelude: str, cdir: Path, out: Path, stub: str = "",
          link: Sequence[str] = ()) -> Path:
    """Compile the harness with a target's prelude and the controller by ``cc`` (``stub``: a
    key of :data:`STUBS`); returns the ELF file.

    Raises ``subprocess.CalledProcessError`` with the compiler's output.
    """
    out.mkdir(parents=True, exist_ok=True)
    src = out / "harness.c"
    src.write_text(source(cdir, prelude))
    elf = out / (f"stub-{stub}.elf" if stub else "harness.elf")
    sources = [str(src), str(cdir / "omip_model.c"), str(cdir / "omip_controller.c")]
    subprocess.run([cc, *flags, *STUBS[stub], *link, "-I", str(cdir), "-o", str(elf), *sources,
                    "-lm"], check=True, capture_output=True, text=True)
    return elf


FIRMWARE = r"""/* a minimal firmware (tests/targets/harness.py): one period, volatile inputs */
#include <stdint.h>
#include <string.h>
#include "omip.h"
@FIXED_INCLUDE@
@PRELUDE@
volatile float omip_fw_in[8];
volatile float omip_fw_out[OMIP_N_WHEELS + 1];

int main(void)
{
    int k;
    TARGET_INIT();
@BODY@
    TARGET_DONE();
    return 0;
}
"""

_FLOAT_BODY = r"""    {
        static omip_controller ctl;
        omip_params p = OMIP_ROBOT_DEFAULTS;
        omip_state s;
        omip_reference ref = OMIP_REFERENCE_UPRIGHT;
        omip_command cmd;
        omip_real v[2], duty[OMIP_N_WHEELS];
        int status = 0;
        memset(&s, 0, sizeof s);
        s.alpha = omip_fw_in[0];
        s.alphadot = omip_fw_in[1];
        s.beta = omip_fw_in[2];
        s.betadot = omip_fw_in[3];
        s.lhat_x = s.lhat_y = omip_fw_in[4];
        s.psi = omip_fw_in[5];
        v[0] = omip_fw_in[6];
        v[1] = omip_fw_in[7];
        memset(duty, 0, sizeof duty);
        memset(&cmd, 0, sizeof cmd);
#ifndef OMIP_FIRMWARE_STUB
        if (omip_init(&p, &ctl) == OMIP_OK) {
            status = omip_period(&ctl, &s, &ref, v, OMIP_R(0.01), &cmd, duty);
        }
#else
        (void)p;
        (void)ref;
        (void)v;
#endif
        for (k = 0; k < OMIP_N_WHEELS; ++k) {
            omip_fw_out[k] = duty[k];
        }
        omip_fw_out[OMIP_N_WHEELS] = (float)status + cmd.lhat_x;
    }
"""

_FIXED_BODY = r"""    {
        omip_q_state s;
        omip_q_reference ref;
        omip_q_command cmd;
        int32_t v[2], duty[OMIP_Q_N_WHEELS];
        int status = 0;
        memset(&s, 0, sizeof s);
        memset(&ref, 0, sizeof ref);
        s.alpha = (int32_t)omip_fw_in[0];
        s.alphadot = (int32_t)omip_fw_in[1];
        s.beta = (int32_t)omip_fw_in[2];
        s.betadot = (int32_t)omip_fw_in[3];
        s.lhat_x = s.lhat_y = (int32_t)omip_fw_in[4];
        s.psi = (int32_t)omip_fw_in[5];
        v[0] = (int32_t)omip_fw_in[6];
        v[1] = (int32_t)omip_fw_in[7];
        memset(duty, 0, sizeof duty);
        memset(&cmd, 0, sizeof cmd);
#ifndef OMIP_FIRMWARE_STUB
        status = omip_q_period(&s, &ref, v, (int32_t)omip_fw_in[0], &cmd, duty);
#else
        (void)v;
#endif
        for (k = 0; k < OMIP_Q_N_WHEELS; ++k) {
            omip_fw_out[k] = (float)duty[k];
        }
        omip_fw_out[OMIP_Q_N_WHEELS] = (float)status + (float)cmd.lhat_x;
    }
"""


def firmware_size(cc: str, flags: Sequence[str], prelude: str, cdir: Path, out: Path,
                  tool: str, fixed: bool = False, link: Sequence[str] = ()) -> tuple[int, int]:
    """``(flash, static RAM)`` the controller adds to a minimal firmware: a ``main`` that
    runs one period (``omip_init`` and ``omip_period``, or ``omip_q_period`` with ``fixed``)
    from volatile inputs, less the same ``main`` without the calls. No test tables, no
    output code: what a firmware links for the controller, its floating-point and libm
    routines included."""
    out.mkdir(parents=True, exist_ok=True)
    src = out / ("fw_fixed.c" if fixed else "fw.c")
    src.write_text(FIRMWARE.replace("@PRELUDE@", prelude)
                   .replace("@FIXED_INCLUDE@", '#include "omip_fixed.h"' if fixed else "")
                   .replace("@BODY@", _FIXED_BODY if fixed else _FLOAT_BODY))
    lib = [str(cdir / ("omip_fixed.c" if fixed else "omip_controller.c"))]
    sizes = []
    for stub in ([], ["-DOMIP_FIRMWARE_STUB"]):
        elf = out / f"fw{'-stub' if stub else ''}{'-fixed' if fixed else ''}.elf"
        subprocess.run([cc, *flags, *stub, *link, "-I", str(cdir), "-o", str(elf), str(src),
                        *lib, "-lm"], check=True, capture_output=True, text=True)
        sizes.append(size(tool, elf))
    (t1, d1, b1), (t0, d0, b0) = sizes
    return (t1 + d1) - (t0 + d0), (d1 + b1) - (d0 + b0)
