"""The ATmega328P harness: the golden vectors of ``omip_control_step`` in flash, run in simavr.

Not generated: test tooling. :func:`firmware_source` writes a program that reads each golden
row from flash (PROGMEM), runs ``omip_control_step`` on it with Timer1 counting CPU cycles
(prescaler 1), and prints the status, the cycles and each output's IEEE-754 bits in hex on
the UART; :func:`run` builds it with avr-gcc and runs it in simavr (cycle-accurate), and
:func:`parse` reads the lines back.
"""

from __future__ import annotations

import re
import shutil
import struct
import subprocess
from pathlib import Path

MCU = "atmega328p"
F_CPU = 16_000_000
TOOLS = ("avr-gcc", "avr-size", "simavr")


def missing() -> list[str]:
    """The tools of this target that are not installed."""
    return [t for t in TOOLS if shutil.which(t) is None]


def golden_rows(cdir: Path) -> tuple[list[str], list[list[str]]]:
    """The columns and rows of ``golden/control_step.csv``."""
    lines = (cdir / "golden" / "control_step.csv").read_text().splitlines()
    return lines[1].split(","), [r.split(",") for r in lines[2:]]


def firmware_source(cdir: Path) -> str:
    """The harness's C source for the golden rows in ``cdir``."""
    columns, rows = golden_rows(cdir)
    n_in = columns.index("status")
    table = ",\n".join("    {" + ", ".join(f"{float(v)!r}f" for v in r[:n_in]) + "}"
                       for r in rows)
    return f"""/* ATmega328P harness (written by tests/targets/avr.py): golden rows from flash. */
#include <avr/io.h>
#include <avr/interrupt.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <stdint.h>
#include <string.h>
#include "omip.h"

#define N_ROWS {len(rows)}
#define N_IN {n_in}
static const float ROWS[N_ROWS][N_IN] PROGMEM = {{
{table}
}};

extern uint8_t _end; /* the end of .data and .bss: the stack grows down towards it */

/* Paint the free RAM below the current stack, to find the deepest stack afterwards. */
static void paint(void)
{{
    uint8_t *q = &_end;
    while (q < (uint8_t *)SP - 16) {{
        *q++ = 0xA5;
    }}
}}

static uint16_t deepest(void)
{{
    const uint8_t *q = &_end;
    while (*q == 0xA5 && q < (uint8_t *)SP) {{
        ++q;
    }}
    return (uint16_t)(RAMEND - (uint16_t)q + 1);
}}

static void put(char c)
{{
    loop_until_bit_is_set(UCSR0A, UDRE0);
    UDR0 = c;
}}

static void hex32(uint32_t v)
{{
    int k;
    put(' ');
    for (k = 7; k >= 0; --k) {{
        const uint8_t d = (uint8_t)((v >> (4 * k)) & 0xFu);
        put((char)(d < 10 ? '0' + d : 'a' + d - 10));
    }}
}}

static void bits(float f)
{{
    uint32_t v;
    memcpy(&v, &f, sizeof v);
    hex32(v);
}}

int main(void)
{{
    const omip_params p = OMIP_ROBOT_DEFAULTS;
    float x[N_IN];
    int r, k;
    paint();
    UCSR0B = _BV(TXEN0);
    TCCR1A = 0;
    TCCR1B = _BV(CS10); /* Timer1 counts CPU cycles */
    for (r = 0; r < N_ROWS; ++r) {{
        omip_state s;
        omip_reference ref;
        omip_command c;
        uint16_t t0, t1;
        uint32_t cycles;
        int status;
        memcpy_P(x, ROWS[r], sizeof x);
        s.alpha = x[0]; s.alphadot = x[1]; s.beta = x[2]; s.betadot = x[3];
        s.lhat_x = x[4]; s.lhat_y = x[5]; s.psi = x[6]; s.psidot = x[7];
        for (k = 0; k < 3; ++k) {{
            ref.alpha_r[k] = x[8 + k];
            ref.beta_r[k] = x[11 + k];
        }}
        ref.psi_r = x[14];
        TIFR1 = _BV(TOV1);
        t0 = TCNT1;
        status = omip_control_step(&p, &s, &ref, x[15], &c);
        t1 = TCNT1;
        cycles = (uint16_t)(t1 - t0) + ((TIFR1 & _BV(TOV1)) ? 65536UL : 0UL);
        put('R');
        hex32((uint32_t)status);
        hex32(cycles);
        bits(c.F_x); bits(c.F_y); bits(c.N_z);
        for (k = 0; k < OMIP_N_WHEELS; ++k) {{
            bits(c.F_w[k]);
        }}
        bits(c.lhat_x); bits(c.lhat_y);
        put('\\n');
    }}
    put('S');
    hex32((uint32_t)deepest());
    hex32((uint32_t)(uint16_t)&_end - RAMSTART);
    put('\\n');
    put('E');
    put('\\n');
    cli();
    sleep_cpu(); /* simavr ends the run: sleeping with interrupts off */
    return 0;
}}
"""


def build(cdir: Path, out: Path) -> Path:
    """Compile the harness and the controller for the ATmega328P (single precision, -Os).

    Returns the ELF file; raises ``subprocess.CalledProcessError`` with the compiler's output.
    """
    src = out / "harness.c"
    src.write_text(firmware_source(cdir))
    elf = out / "harness.elf"
    flags = ["-mmcu=" + MCU, f"-DF_CPU={F_CPU}UL", "-Os", "-std=c99", "-Wall", "-Wextra",
             "-DOMIP_SINGLE", "-ffunction-sections", "-fdata-sections", "-Wl,--gc-sections",
             "-I", str(cdir)]
    subprocess.run(["avr-gcc", *flags, "-o", str(elf), str(src), str(cdir / "omip_model.c"),
                    str(cdir / "omip_controller.c"), "-lm"], check=True, capture_output=True,
                   text=True)
    return elf


def run(elf: Path, timeout: float = 120.0) -> str:
    """The UART output of the harness in simavr."""
    res = subprocess.run(["simavr", "-m", MCU, "-f", str(F_CPU), str(elf)],
                         capture_output=True, text=True, timeout=timeout, check=False)
    return re.sub(r"\x1b\[[0-9;]*m", "", res.stdout + res.stderr).replace("\r", "")


def ram(text: str) -> tuple[int, int]:
    """``(deepest stack, static RAM)`` in bytes, from the harness's ``S`` line (the stack by
    painting: the lowest byte the run wrote below the stack, measured from the top of RAM)."""
    for raw in text.splitlines():
        line = raw.strip().rstrip(".")
        if line.startswith("S "):
            stack, static = (int(w, 16) for w in line[2:].split())
            return stack, static
    raise ValueError("the harness printed no S line")


def parse(text: str) -> list[tuple[int, int, list[float]]]:
    """``(status, cycles, outputs)`` per row from the harness's output."""
    rows = []
    for raw in text.splitlines():
        line = raw.strip().rstrip(".")  # simavr ends each UART line with a dot
        if not line.startswith("R "):
            continue
        words = line[2:].split()
        status, cycles = int(words[0], 16), int(words[1], 16)
        outs = [struct.unpack("<f", bytes.fromhex(w)[::-1])[0] for w in words[2:]]
        rows.append((status, cycles, outs))
    return rows
