"""The Cortex-M4F target: the golden harness built with arm-none-eabi-gcc, run in QEMU.

Not generated: test tooling. The board is QEMU's ``mps2-an386`` (a Cortex-M4 with the
single-precision FPU, code at 0, RAM at 0x20000000). The common harness
(:mod:`tests.targets.harness`) gets this target's prelude: the output through semihosting
(``SYS_WRITEC``), the FPU switched on, the end of static RAM ``_end`` for the painting, and
``SYS_EXIT`` to end the run; a fault prints ``F`` and exits. QEMU counts no cycles, so the
harness prints 0 for them: this target reports its code size (``arm-none-eabi-size``), and
:func:`instructions` counts the instructions each measured call executes, from QEMU's trace.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

from tests.targets import fixed_harness, harness

SIZE = "arm-none-eabi-size"
NM = "arm-none-eabi-nm"
TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-size", "arm-none-eabi-nm", "qemu-system-arm")
NAME = "Cortex-M4F"
MACHINE = "mps2-an386"

PRELUDE = r"""#define FLASH
#define READ_ROW(dst, src, size) memcpy((dst), (src), (size))
extern uint8_t _end; /* the end of .data and .bss */
#define RAM_FLOOR ((uintptr_t)&_end)
#define PAINT_WINDOW 4096u
static inline uintptr_t stack_now(void)
{
    uintptr_t sp;
    __asm volatile("mov %0, sp" : "=r"(sp));
    return sp;
}
#define STACK_NOW() stack_now()
static int semihost(int op, const void *arg)
{
    register int r0 __asm("r0") = op;
    register const void *r1 __asm("r1") = arg;
    __asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}
static void put(char c)
{
    semihost(0x03, &c); /* SYS_WRITEC */
}
static void leave(void)
{
    semihost(0x18, (const void *)0x20026); /* SYS_EXIT, ADP_Stopped_ApplicationExit */
    for (;;) {
    }
}
#define TARGET_INIT() ((void)0)
/* QEMU counts no cycles: the two marks are where :func:`instructions` counts from and to */
__attribute__((noipa)) void omip_mark_start(void);
__attribute__((noipa)) unsigned omip_mark_stop(void);
void omip_mark_start(void)
{
    __asm volatile("");
}
unsigned omip_mark_stop(void)
{
    return 0u;
}
#define CYCLES_START() omip_mark_start()
#define CYCLES_STOP() omip_mark_stop()
#define TARGET_DONE() leave()

int main(void);
extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
void reset(void);
void fault(void);
void reset(void)
{
    uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata) {
        *dst++ = *src++;
    }
    for (dst = &_sbss; dst < &_ebss; ++dst) {
        *dst = 0;
    }
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20; /* CPACR: CP10 and CP11, the FPU */
    __asm volatile("dsb\n\tisb");
    main();
    leave();
}
void fault(void)
{
    put('F');
    put('\n');
    leave();
}
__attribute__((section(".vectors"), used)) static void (*const VECTORS[16])(void) = {
    (void (*)(void))&_estack, reset, fault, fault, fault, fault, fault, 0, 0, 0, 0,
    fault, fault, 0, fault, fault};
"""

LINKER = """MEMORY
{
    FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 4M
    RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 64K
}
SECTIONS
{
    .text : { KEEP(*(.vectors)) *(.text*) *(.rodata*) . = ALIGN(4); } > FLASH
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH
    _sidata = LOADADDR(.data);
    .data : { _sdata = .; *(.data*) . = ALIGN(4); _edata = .; } > RAM AT > FLASH
    .bss (NOLOAD) : { _sbss = .; *(.bss*) *(COMMON) . = ALIGN(4); _ebss = .; } > RAM
    _end = .;
    end = .;
    _estack = ORIGIN(RAM) + LENGTH(RAM);
}
"""

FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-Os",
         "-std=c99", "-Wall", "-Wextra", "-DOMIP_SINGLE", "-ffunction-sections",
         "-fdata-sections", "-Wl,--gc-sections", "--specs=nano.specs", "-nostartfiles")
"""How the controller is built for the Cortex-M4F (single precision in the FPU, -Os)."""


def linker(out: Path) -> Path:
    """This board's linker script, written into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "link.ld").write_text(LINKER)
    return out / "link.ld"


def missing() -> list[str]:
    """The tools of this target that are not installed."""
    return harness.missing(TOOLS)


def build(cdir: Path, out: Path, stub: str = "") -> Path:
    """The harness's ELF file for the Cortex-M4F (:func:`tests.targets.harness.build`), with
    this board's linker script."""
    return harness.build("arm-none-eabi-gcc", FLAGS, PRELUDE, cdir, out, stub,
                         link=["-T", str(linker(out))])


def text(elf: Path, timeout: float = 120.0) -> str:
    """What a program printed in QEMU (through semihosting)."""
    res = subprocess.run(["qemu-system-arm", "-M", MACHINE, "-nographic", "-monitor", "none",
                          "-serial", "none", "-semihosting-config", "enable=on,target=native",
                          "-kernel", str(elf)],
                         capture_output=True, text=True, timeout=timeout, check=False)
    return res.stdout + res.stderr


def instructions(elf: Path, timeout: float = 300.0) -> list[int]:
    """The instructions each measured call executed, in the harness's order.

    QEMU runs one instruction per translation block (``-singlestep``) and logs each block it
    executes (``-d exec,nochain``); a call's count is the lines between the entry of
    ``omip_mark_start`` (one ``bx lr``) and the entry of ``omip_mark_stop``: the call with its
    argument moves, its return and the ``bl`` to the stop mark. An instruction an IT block
    skips counts (the core issues it too).
    """
    symbols = subprocess.run([NM, str(elf)], capture_output=True, text=True, check=True).stdout
    marks = {name: int(addr, 16) & ~1 for addr, _, name in
             (line.split() for line in symbols.splitlines() if len(line.split()) == 3)
             if name in ("omip_mark_start", "omip_mark_stop")}
    if len(marks) != 2:
        raise ValueError(f"{elf}: the counting marks omip_mark_start/omip_mark_stop are not in "
                         "the image")
    log = elf.with_suffix(".trace")
    subprocess.run(["qemu-system-arm", "-M", MACHINE, "-nographic", "-monitor", "none",
                    "-serial", "none", "-semihosting-config", "enable=on,target=native",
                    "-singlestep", "-d", "exec,nochain", "-D", str(log), "-kernel", str(elf)],
                   capture_output=True, text=True, timeout=timeout, check=True)
    counts, since = [], None
    with log.open() as trace:
        for line in trace:
            if not line.startswith("Trace"):
                continue
            pc = int(line.split("[", 1)[1].split("/", 2)[1], 16)
            if since is not None:
                since += 1
            if pc == marks["omip_mark_start"]:
                since = 0
            elif pc == marks["omip_mark_stop"] and since is not None:
                counts.append(since - 1)  # the lines after the start mark's bx lr
                since = None
    log.unlink()
    return counts


def run(elf: Path, timeout: float = 120.0) -> harness.Calls:
    """The calls the harness made in QEMU."""
    return harness.parse(text(elf, timeout))


def build_fixed(cdir: Path, out: Path, rows, pairs, variant: str = "") -> Path:
    """The fixed-point harness's ELF file, with this board's linker script."""
    return fixed_harness.build("arm-none-eabi-gcc", FLAGS, PRELUDE, cdir, out, rows, pairs,
                               variant, link=["-T", str(linker(out))])



def firmware_size(cdir: Path, out: Path, fixed: bool = False) -> tuple[int, int]:
    """``(flash, static RAM)`` the controller adds to a minimal firmware for the Cortex-M4F
    (:func:`tests.targets.harness.firmware_size`), with this board's linker script."""
    return harness.firmware_size("arm-none-eabi-gcc", FLAGS, PRELUDE, cdir, out, SIZE, fixed,
                                 link=["-T", str(linker(out))])
