"""The ATmega328P target: the golden harness built with avr-gcc and run in simavr.

Not generated: test tooling. The common harness (:mod:`tests.targets.harness`) gets this
target's prelude: the tables in flash (``PROGMEM``, read with ``memcpy_P``), the UART for the
output, Timer1 at prescaler 1 counting CPU cycles (simavr is cycle-accurate), the stack
pointer ``SP`` and the end of static RAM ``_end`` for the painting, and a sleep with
interrupts off to end the run.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

from tests.targets import fixed_harness, harness

MCU = "atmega328p"
F_CPU = 16_000_000
SIZE = "avr-size"
TOOLS = ("avr-gcc", "avr-size", "simavr")
NAME = "ATmega328P"

PRELUDE = r"""#include <avr/io.h>
#include <avr/interrupt.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#define FLASH PROGMEM
#define READ_ROW(dst, src, size) memcpy_P((dst), (src), (size))
extern uint8_t _end; /* the end of .data and .bss: the stack grows down towards it */
#define RAM_FLOOR ((uintptr_t)&_end)
#define PAINT_WINDOW 1536u
#define STACK_NOW() ((uintptr_t)SP)
static void put(char c)
{
    loop_until_bit_is_set(UCSR0A, UDRE0);
    UDR0 = c;
}
#define TARGET_INIT() do { UCSR0B = _BV(TXEN0); TCCR1A = 0; TCCR1B = _BV(CS10); } while (0)
/* Timer1 from zero: an overflow flag then means exactly 65536 more cycles */
#define CYCLES_START() do { TCNT1 = 0; TIFR1 = _BV(TOV1); } while (0)
static uint32_t cycles_stop(void)
{
    const uint16_t t = TCNT1;
    return (uint32_t)t + ((TIFR1 & _BV(TOV1)) ? 65536UL : 0UL);
}
#define CYCLES_STOP() cycles_stop()
#define TARGET_DONE() do { cli(); sleep_cpu(); } while (0) /* simavr ends the run */
"""

FLAGS = ("-mmcu=" + MCU, f"-DF_CPU={F_CPU}UL", "-Os", "-mcall-prologues", "-mrelax",
         "-std=c99", "-Wall", "-Wextra", "-DOMIP_SINGLE", "-ffunction-sections",
         "-fdata-sections", "-Wl,--gc-sections")
"""How the controller is built for the ATmega328P: single precision, optimized for size with
the usual AVR firmware flags (shared prologues, relaxed calls: 9.2 KB instead of 10.0)."""


def missing() -> list[str]:
    """The tools of this target that are not installed."""
    return harness.missing(TOOLS)


def build(cdir: Path, out: Path, stub: str = "") -> Path:
    """The harness's ELF file for the ATmega328P (:func:`tests.targets.harness.build`)."""
    return harness.build("avr-gcc", FLAGS, PRELUDE, cdir, out, stub)


def text(elf: Path, timeout: float = 120.0) -> str:
    """What a program printed in simavr (its colour codes and carriage returns removed)."""
    res = subprocess.run(["simavr", "-m", MCU, "-f", str(F_CPU), str(elf)],
                         capture_output=True, text=True, timeout=timeout, check=False)
    return re.sub(r"\x1b\[[0-9;]*m", "", res.stdout + res.stderr).replace("\r", "")


def run(elf: Path, timeout: float = 120.0) -> harness.Calls:
    """The calls the harness made in simavr."""
    return harness.parse(text(elf, timeout))


FIXED_IMAGES = ("period", "lqr", "outer")
"""The fixed-point harness in three images, one law each: the three laws with every row do
not fit the ATmega328P's 32 KB of flash in one (the products written where they are called,
for the cycles); a firmware links one law."""


def build_fixed(cdir: Path, out: Path, rows, pairs, variant: str = "") -> Path:
    """The fixed-point harness's ELF file (:func:`tests.targets.fixed_harness.build`)."""
    return fixed_harness.build("avr-gcc", FLAGS, PRELUDE, cdir, out, rows, pairs, variant)



def firmware_size(cdir: Path, out: Path, fixed: bool = False) -> tuple[int, int]:
    """``(flash, static RAM)`` the controller adds to a minimal firmware for the ATmega328P
    (:func:`tests.targets.harness.firmware_size`)."""
    return harness.firmware_size("avr-gcc", FLAGS, PRELUDE, cdir, out, SIZE, fixed)
