"""The controller on the microcontroller targets: flash, RAM, cycles per step, control rate.

Not a test: prints, asserts nothing. Builds the golden harness of ``tests/targets`` for the
ATmega328P (16 MHz, simavr, cycle-accurate: Timer1 counts CPU cycles around each call) and
the Cortex-M4F (QEMU, which counts no cycles: the instructions each call executes are counted
from QEMU's trace instead), runs it, and prints one table row per target:

- flash: the controller's code and constant data as a firmware links it: a minimal ``main``
  that runs one period (``omip_init`` and ``omip_period``, or ``omip_q_period``) from
  volatile inputs, less the same ``main`` without the calls, the controller compiled apart as
  a firmware's build compiles it (:func:`tests.targets.harness.firmware_size`), the
  floating-point and libm routines it pulls in included; beside it the harness's difference
  (its golden tables and output code in both builds, the controller in the harness's own
  translation unit for the fixed point);
- RAM: the controller's static data (by the same difference), ``omip_controller`` (the
  firmware's one static object) and the deepest stack of ``omip_step`` and ``omip_duty``
  (painted: measured below the caller's frame);
- cycles of ``omip_step``, ``omip_duty`` and ``omip_period`` (the two in one call, sharing
  the heading's sine and cosine: one full control period) over the golden inputs (min, median,
  max), and the highest control rate the worst period allows.

Targets of the microcontroller issue, for the ATmega328P: at most 12,000 cycles per full step,
8 KiB of flash, 512 B of RAM.

Usage: ``.venv/bin/python bench/bench_targets.py``
"""

from __future__ import annotations

import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests.targets import avr, cortex_m4, fixed_harness, harness  # noqa: E402


def _spread(values: list[int]) -> str:
    return f"{min(values)} / {statistics.median(values):.0f} / {max(values)}"


def _by_difference(linked: tuple[int, int, int], stub: tuple[int, int, int]) -> tuple[int, int]:
    """``(flash, static RAM)`` of what a build links beyond the harness's stub build."""
    return ((linked[0] + linked[1]) - (stub[0] + stub[1]),
            (linked[1] + linked[2]) - (stub[1] + stub[2]))


def measure(target, cdir: Path, tmp: Path) -> dict:
    """Flash, RAM and cycles of the controller on ``target``."""
    elf = target.build(cdir, tmp / "full")
    calls = target.run(elf)
    stub = harness.size(target.SIZE, target.build(cdir, tmp / "stub", stub="all"))
    linked = harness.size(target.SIZE, target.build(cdir, tmp / "period", stub="period"))
    step, duty, period = calls.steps, calls.duties, calls.periods
    flash, _ = _by_difference(linked, stub)
    fw_flash, fw_static = target.firmware_size(cdir, tmp / "fw")
    return {"ok": calls.ended and len(step) > 0 and len(duty) > 0 and len(period) > 0,
            "flash": fw_flash, "static": fw_static, "harness_flash": flash,
            "controller": calls.controller_bytes,
            "stack": max(s for _, _, s, _ in step + duty + period),
            "init": calls.init[1],
            "step": [c for _, c, _, _ in step], "duty": [c for _, c, _, _ in duty],
            "period": [c for _, c, _, _ in period],
            "instructions": _instructions(target, elf, [1, len(step), len(duty), len(period)])}


def _instructions(target, elf: Path, sizes: list[int]) -> list[list[int]] | None:
    """The Cortex-M4F's instructions of each measured call (QEMU's trace), cut into the
    harness's groups of ``sizes`` calls, in its order; None on a target that counts cycles."""
    if target is not cortex_m4:
        return None
    counts, out = cortex_m4.instructions(elf), []
    for n in sizes:
        out.append(counts[:n])
        counts = counts[n:]
    return out


def measure_fixed(target, cdir: Path, tmp: Path) -> dict:
    """Flash, RAM and cycles of the fixed-point period (``omip_fixed.c``) on ``target``, and
    whether every row gave the host's integers."""
    rows, pairs = fixed_harness.rows(cdir), fixed_harness.pairs()
    calls = fixed_harness.on_target(target, cdir, tmp / "fx", rows, pairs)
    counted = {}
    if target is cortex_m4:  # the word product (the default there) and the byte sums
        for wide in (1, 0):
            elf = fixed_harness.build("arm-none-eabi-gcc",
                                      (*cortex_m4.FLAGS, f"-DOMIP_Q_WIDE_MUL={wide}"),
                                      cortex_m4.PRELUDE, cdir, tmp / f"fw{wide}", rows, pairs[:1],
                                      "period", link=["-T", str(cortex_m4.linker(tmp / "ld"))])
            counted[bool(wide)] = cortex_m4.instructions(elf)
    host = fixed_harness.parse(fixed_harness.host(cdir, tmp / "host", rows, pairs))
    linked = harness.size(target.SIZE, target.build_fixed(cdir, tmp / "fp", rows, pairs,
                                                          "period"))
    stub = harness.size(target.SIZE, target.build_fixed(cdir, tmp / "fs", rows, pairs, "stub"))
    same = ([(s, o) for s, _, _, o in calls.periods + calls.lqr + calls.outer]
            == [(s, o) for s, _, _, o in host.periods + host.lqr + host.outer])
    flash, _ = _by_difference(linked, stub)
    fw_flash, fw_static = target.firmware_size(cdir, tmp / "fw", fixed=True)
    return {"ok": calls.ended and same and calls.products == host.products,
            "flash": fw_flash, "static": fw_static, "harness_flash": flash,
            "stack": max(s for _, _, s, _ in calls.periods),
            "period": [c for _, c, _, _ in calls.periods], "rows": len(calls.periods),
            "lqr": [c for _, c, _, _ in calls.lqr],
            "outer": [c for _, c, _, _ in calls.outer], "instructions": counted}


def _fixed_row(target, cdir: Path) -> None:
    with tempfile.TemporaryDirectory() as name:
        m = measure_fixed(target, cdir, Path(name))
    print(f"{target.NAME} fixed point (omip_q_period, 32-bit integers): {m['rows']} rows, "
          f"{'the host integers bit for bit' if m['ok'] else 'DIFFERENT FROM THE HOST'}")
    print(f"  flash {m['flash']} B (in the harness: {m['harness_flash']} B); RAM "
          f"{m['static'] + m['stack']} B = static {m['static']} + deepest stack {m['stack']} "
          "(no controller object: the parameters are built in)")
    if target is avr:
        worst = max(m["period"])
        print(f"  cycles min / median / max: omip_q_period {_spread(m['period'])}, "
              f"omip_q_lqr_period {_spread(m['lqr'])}, omip_q_outer_period "
              f"{_spread(m['outer'])}; omip_q_period's worst "
              f"{worst / avr.F_CPU * 1e3:.2f} ms, at most {avr.F_CPU / worst:.0f} Hz "
              "(targets: 12000 cycles, 8192 B, 512 B)")
    else:
        wide, byte = m["instructions"][True], m["instructions"][False]
        print(f"  instructions min / median / max: omip_q_period {_spread(wide)} with the word "
              f"product (SMULL), {_spread(byte)} with the byte sums (OMIP_Q_WIDE_MUL=0): "
              f"{max(byte) / max(wide):.1f}x")


def main() -> int:
    """Measure and print each installed target's rows (floating point, then fixed point)."""
    cdir = ROOT / "generated" / "c"
    for target in (avr, cortex_m4):
        gone = target.missing()
        if gone:
            print(f"{target.NAME}: {', '.join(gone)} not installed "
                  "(python3 dev.py test installs them)")
            continue
        with tempfile.TemporaryDirectory() as name:
            m = measure(target, cdir, Path(name))
        ram = m["static"] + m["stack"]  # the static omip_controller included
        print(f"{target.NAME} (single precision, -Os): golden run "
              f"{'complete' if m['ok'] else 'INCOMPLETE'}")
        print(f"  flash {m['flash']} B (in the harness: {m['harness_flash']} B); RAM {ram} B = "
              f"static {m['static']} (omip_controller {m['controller']} of it) + deepest "
              f"stack {m['stack']}")
        if target is avr:
            worst = max(m["period"])
            print(f"  cycles min / median / max: omip_step {_spread(m['step'])}, omip_duty "
                  f"{_spread(m['duty'])}, omip_period {_spread(m['period'])}; omip_init "
                  f"{m['init']} (once)")
            print(f"  full control period (omip_period, worst case): {worst} cycles = "
                  f"{worst / avr.F_CPU * 1e3:.2f} ms at {avr.F_CPU / 1e6:g} MHz, at most "
                  f"{avr.F_CPU / worst:.0f} Hz (targets: 12000 cycles, 8192 B, 512 B)")
        else:
            init, step, duty, period = m["instructions"]
            print(f"  instructions min / median / max: omip_step {_spread(step)}, omip_duty "
                  f"{_spread(duty)}, omip_period {_spread(period)}; omip_init {init[0]} (once)")
        _fixed_row(target, cdir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
