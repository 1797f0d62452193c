"""``omip pil``: the reference firmware on the simulated ATmega328P beside the host's run.

Writes ``report.md`` (what ran, the timing, the back-to-back check, the run's metrics),
``metrics.json`` (with the virtual experiment's metrics of the chip's run,
:func:`omip.run_metrics`), ``pil.png`` (the tilts of both runs, the chip's duty cycles, the
step's cycles per period) and ``wheel_forces.png`` (what the chip's duty cycles made the wheels
give).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from omip.core import artifacts
from omip.core.params import Initial
from omip.run import pil
from omip.run.metrics import run_metrics
from omip.show.figures import plot_finite

__all__ = ["processor_in_the_loop"]


def _figure(chip: pil.PilRun, host: pil.PilRun, path: Path) -> Path:
    fig = Figure(figsize=(7.0, 7.4))
    axes = [fig.add_subplot(3, 1, i + 1) for i in range(3)]
    for nm, ls in (("alpha", "-"), ("beta", "--")):
        plot_finite(axes[0], chip.t, chip.q[nm], ls=ls, label=f"{nm}, ATmega328P (simavr)")
        plot_finite(axes[0], host.t, host.q[nm], ls=ls, lw=0.8, label=f"{nm}, host")
    axes[0].set_ylabel("tilt [rad]")
    axes[0].set_title("the firmware in the loop: the chip beside the host", fontsize=10)
    for k in range(chip.duty.shape[1]):
        plot_finite(axes[1], chip.t, chip.duty[:, k], label=f"motor {k + 1}")
    axes[1].set_ylabel("duty cycle")
    steps = chip.frames["step_cycles"][1:len(chip.t) + 1].astype(float)
    plot_finite(axes[2], chip.t[:len(steps)], steps, label="omip_fw_step")
    axes[2].set_ylabel("cycles")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def _wheels(sim, path: Path) -> Path:
    fig = Figure(figsize=(7.0, 3.2))
    ax = fig.add_subplot(1, 1, 1)
    for name in sim.wheels:
        plot_finite(ax, sim.t, sim.s[name], label=name, lw=0.9)
    ax.set_title("wheel forces on the chip's duty cycles", fontsize=10)
    ax.set_ylabel("F_i [N]")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def processor_in_the_loop(out: Path, *, duration: float = 20.0, initial: Initial | None = None,
                          variant: str = "fixed", law: str = "lqr") -> dict:
    """Run the firmware on the chip and on the host; write the report, metrics and figure.

    Parameters
    ----------
    out : pathlib.Path
        The output directory (exists).
    duration : float, optional
        Simulated time [s].
    initial : Initial, optional
        The initial state (default: Table 2).
    variant, law : str, optional
        The firmware's (:data:`omip.run.pil.VARIANTS`, :data:`omip.run.pil.LAWS`).

    Returns
    -------
    dict
        The metrics written to ``metrics.json``.
    """
    chip = pil.run_pil(duration, initial, variant=variant, law=law)
    work = chip.frames["work_cycles"][1:]
    latency = float(np.median(work)) / pil.F_CPU if len(work) else 0.0
    host = pil.run_sil(duration, initial, variant=variant, law=law,
                       latency=min(latency, 0.999 / chip.rate))
    check = pil.agree(chip, host)
    sim = pil.simulation(chip)
    timing = chip.timing()
    status = int(np.bitwise_or.reduce(chip.frames["status"])) if len(chip.frames["status"]) else 0
    late = chip.t >= min(3.0, duration / 2)  # after the recovery
    settled = float(max(np.max(np.abs(chip.q[nm][late]), initial=0.0) for nm in ("alpha", "beta")))
    metrics = {"robot": artifacts.robot()["name"], "variant": variant, "law": law,
               "rate_hz": chip.rate, "duration": duration, "periods": len(chip.t),
               "completed": len(chip.t) == round(duration * chip.rate),
               "status": [name for name, bit in pil.STATUS_BITS.items() if status & bit],
               "settled_tilt": settled, "timing": timing, "back_to_back": check,
               "simulation": run_metrics(sim),
               "figures": [_figure(chip, host, out / "pil.png").name,
                           _wheels(sim, out / "wheel_forces.png").name]}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n")
    step, work_c = timing.get("step_cycles", {}), timing.get("work_cycles", {})
    horizon = min(3.0, duration / 2)
    ran = "all" if metrics["completed"] else "the run ended: the rod fell"
    replayed = "bit for bit" if check["replay"] else "DIFFERS"
    verdict = "agree" if check["ok"] else "DISAGREE"
    lines = [
        f"# The firmware in the loop: {metrics['robot']}", "",
        (f"`firmware/avr` ({variant}, law {law}) at {chip.rate} Hz on the simulated "
         f"ATmega328P (simavr, 16 MHz), {duration:g} s from the initial tilt."), "",
        f"- periods run: {len(chip.t)} ({ran})",
        f"- tilt after {horizon:g} s: within {settled:.3g} rad",
        f"- status bits seen: {', '.join(metrics['status']) or 'none'}",
        (f"- omip_fw_step cycles: min {step.get('min')}, median {step.get('median')}, "
         f"max {step.get('max')}"),
        (f"- a period's work (inputs, step, PWM): max {work_c.get('max')} cycles, a CPU "
         f"load of {100 * timing.get('load', 0):.1f} %"),
        (f"- timer jitter: {timing.get('jitter_cycles', 0):g} cycles; overrun: "
         f"{'yes' if timing['overrun'] else 'no'}"),
        (f"- back to back with the host: replay {replayed}, largest tilt difference "
         f"{check['angle_difference']:.3g} rad (tolerance {pil.ANGLE_TOLERANCE:g}): {verdict}"),
        (f"- peak wheel force {metrics['simulation']['peak_wheel_force']:.3g} N; final "
         f"platform position ({sim.x['x'][-1]:.3g}, {sim.x['y'][-1]:.3g}) m"),
        "", "![pil](pil.png)", "", "![wheel forces](wheel_forces.png)", ""]
    (out / "report.md").write_text("\n".join(lines))
    return metrics
