"""Figures of a reproduction run, numbered as the paper's Figs. 11-16.

Uses matplotlib's object API (no pyplot, no global backend switch). Every plotted array is
checked to be finite first: a NaN never reaches a figure.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from omip.run.simulation import Simulation

__all__ = ["plot_finite", "write_figures"]


def _finite(*arrays: np.ndarray) -> None:
    for a in arrays:
        if not np.all(np.isfinite(a)):
            raise ValueError("refusing to plot non-finite data")


def plot_finite(ax, t: np.ndarray, y: np.ndarray, **kw) -> None:
    """``ax.plot(t, y)``, refusing non-finite data.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    t, y : numpy.ndarray
        The data.
    **kw
        Passed to ``ax.plot``.

    Raises
    ------
    ValueError
        When ``t`` or ``y`` holds NaN or infinity.
    """
    _finite(t, y)
    ax.plot(t, y, **kw)


def _save(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def _new(title: str, ylabel: str, rows: int = 1) -> tuple[Figure, list]:
    fig = Figure(figsize=(7.0, 2.6 * rows + 0.6))
    axes = [fig.add_subplot(rows, 1, i + 1) for i in range(rows)]
    axes[0].set_title(title, fontsize=10)
    for ax in axes:
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    return fig, axes


def _angle_figure(name: str, label: str, sim: Simulation, exp: Simulation | None,
                  out: Path) -> Path:
    fig, (ax,) = _new(f"{label} (paper Fig. {'12' if name == 'alpha' else '13'})",
                      f"{label} [rad]")
    plot_finite(ax, sim.t, sim.x[name], label="simulation")
    if exp is not None:
        plot_finite(ax, exp.t, exp.x[name], label="virtual experiment", lw=0.8)
        ref = np.interp(exp.t, sim.t, sim.x[name])
        ax.fill_between(exp.t, ref - 0.025, ref + 0.025, alpha=0.15,
                        label="simulation +- 0.025 rad (paper's experiment)")
    ax.legend(fontsize=8)
    return _save(fig, out / f"fig{'12' if name == 'alpha' else '13'}_{name}.png")


def _wheel_figure(sim: Simulation, out: Path, number: int, what: str,
                  band: float | None = None) -> Path:
    fig, (ax,) = _new(f"wheel forces, {what} (paper Fig. {number})", "F_i [N]")
    for name in sim.wheels:
        plot_finite(ax, sim.t, sim.s[name], label=name, lw=0.9)
    if band is not None:
        ax.axhspan(-band, band, color="k", alpha=0.1, label=f"+-{band:g} (paper's experiment)")
    ax.legend(fontsize=8)
    return _save(fig, out / f"fig{number}_wheel_forces_{what.replace(' ', '_')}.png")


def _lines(ax, xs: Iterable[float], **kw) -> None:
    for x in xs:
        ax.axhline(x, **kw)


def write_figures(out: Path, sim: Simulation, exp: Simulation | None,
                  sweep: list[dict]) -> list[Path]:
    """Write the PNG figures of a reproduction into ``out``.

    Parameters
    ----------
    out : pathlib.Path
        The directory.
    sim : Simulation
        The paper's scenario.
    exp : Simulation or None
        The virtual experiment.
    sweep : list of dict
        The l^(0) sweep.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    out = Path(out)
    paths = []
    fig, axes = _new("backstepping errors e_b (paper Fig. 11)", "e_b [rad/s]", rows=2)
    for ax, name, plane in zip(axes, ("e_b_x", "e_b_y"), ("x-z", "y-z"), strict=True):
        plot_finite(ax, sim.t, sim.s[name], label=f"{plane} plane")
        ax.legend(fontsize=8)
    paths.append(_save(fig, out / "fig11_e_b.png"))
    paths.append(_angle_figure("alpha", "alpha", sim, exp, out))
    paths.append(_angle_figure("beta", "beta", sim, exp, out))
    paths.append(_wheel_figure(sim, out, 14, "simulation"))
    if exp is not None:
        paths.append(_wheel_figure(exp, out, 15, "virtual experiment", band=0.04))
    fig, (ax,) = _new("estimates l^ (paper Fig. 16)", "l^ [m]")
    for name, plane in (("lhat_x", "x-z"), ("lhat_y", "y-z")):
        plot_finite(ax, sim.t, sim.x[name], label=f"{plane}, simulation")
        if exp is not None:
            plot_finite(ax, exp.t, exp.x[name], label=f"{plane}, virtual experiment", lw=0.8)
    ax.axhline(sim.params.l, color="k", ls=":", label="true l")
    _lines(ax, (0.57, 0.18), color="r", ls="--", lw=0.7)
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / "fig16_lhat.png"))
    if sweep:
        fig, (ax,) = _new("final l^ against the initial estimate l^(0)", "final l^ [m]")
        x = np.array([r["lhat0"] for r in sweep])
        for plane, paper in (("xz", 0.57), ("yz", 0.18)):
            plot_finite(ax, x, np.array([r[f"final_lhat_{plane}"] for r in sweep]), marker="o",
                  label=f"{plane[0]}-{plane[1]} plane")
            ax.axhline(paper, ls="--", lw=0.7, color="r")
        ax.set_xlabel("l^(0) [m]")
        ax.legend(fontsize=8)
        paths.append(_save(fig, out / "sweep_lhat0.png"))
    fig, (ax,) = _new("platform path (the paper's loop does not regulate it)", "y [m]")
    plot_finite(ax, sim.x["x"], sim.x["y"], label="simulation")
    ax.set_xlabel("x [m]")
    paths.append(_save(fig, out / "platform_path.png"))
    return paths
