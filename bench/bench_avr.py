"""The controller on the ATmega328P (16 MHz, simavr): cycles per step, flash and RAM.

Not a test: prints, asserts nothing. Runs the golden rows of ``omip_control_step`` through
the harness of ``tests/targets/avr.py`` (Timer1 counts CPU cycles around each call; the RAM
is painted first, and the deepest stack found afterwards), and builds a minimal program
that only calls ``omip_control_step`` to measure the controller's flash. Targets of the
microcontroller issue: at most 12,000 cycles per step, 8 KiB of flash, 512 B of RAM.

Usage: ``.venv/bin/python bench/bench_avr.py``
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests.targets import avr  # noqa: E402

MINIMAL = """#include "omip.h"
volatile omip_real sink;
int main(void)
{
    const omip_params p = OMIP_ROBOT_DEFAULTS;
    omip_state s = {0};
    omip_reference r = OMIP_REFERENCE_UPRIGHT;
    omip_command c;
    s.lhat_x = s.lhat_y = OMIP_R(0.5);
#ifdef WITH_STEP
    omip_control_step(&p, &s, &r, OMIP_R(0.01), &c);
    sink = c.F_x;
#else
    (void)p; (void)r; (void)c;
    sink = s.lhat_x;
#endif
    return 0;
}
"""


def _text_size(cdir: Path, tmp: Path, with_step: bool) -> int:
    src = tmp / "minimal.c"
    src.write_text(MINIMAL)
    elf = tmp / f"minimal{int(with_step)}.elf"
    subprocess.run(["avr-gcc", f"-mmcu={avr.MCU}", "-Os", "-std=c99", "-DOMIP_SINGLE",
                    *(["-DWITH_STEP"] if with_step else []), "-ffunction-sections",
                    "-fdata-sections", "-Wl,--gc-sections", "-I", str(cdir), "-o", str(elf),
                    str(src), str(cdir / "omip_model.c"), str(cdir / "omip_controller.c"),
                    "-lm"], check=True)
    out = subprocess.run(["avr-size", str(elf)], capture_output=True, text=True, check=True)
    text, data, _bss = (int(v) for v in out.stdout.splitlines()[1].split()[:3])
    return text + data


def main() -> int:
    """Measure and print the table row of the ATmega328P."""
    gone = avr.missing()
    if gone:
        print(f"bench_avr: {', '.join(gone)} not installed (python3 dev.py test installs them)")
        return 1
    cdir = ROOT / "generated" / "c"
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        text = avr.run(avr.build(cdir, tmp))
        cycles = [c for _, c, _ in avr.parse(text)]
        stack, static = avr.ram(text)
        flash = _text_size(cdir, tmp, True) - _text_size(cdir, tmp, False)
    worst = max(cycles)
    print(f"ATmega328P at {avr.F_CPU / 1e6:g} MHz, single precision, avr-gcc -Os, "
          f"{len(cycles)} golden inputs:")
    print(f"  cycles per omip_control_step: min {min(cycles)}, median "
          f"{statistics.median(cycles):.0f}, max {worst} (target <= 12000)")
    print(f"  highest control rate (worst case): {avr.F_CPU / worst:.0f} Hz")
    print(f"  controller flash: {flash} B (target <= 8192 B)")
    print(f"  RAM: deepest stack {stack} B (harness main included) + static {static} B "
          "(target <= 512 B)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
