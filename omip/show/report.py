"""Report text several studies share: the NMPC's lines, and the silent progress report.

The studies (:mod:`omip.studies`) write their reports from their own numbers; what two or
more of them print the same way lives here, once.
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["Progress", "nmpc_lines", "quiet"]

Progress = Callable[[str, float], None]
"""A progress report: called with a stage's name and the fraction of the work done."""


def quiet(stage: str, fraction: float) -> None:
    """The default progress report: none.

    Parameters
    ----------
    stage : str
        The stage's name.
    fraction : float
        The fraction of the work done, in [0, 1].
    """


def nmpc_lines(m: dict) -> list[str]:
    """The report's lines on the NMPC's solve times and bounds.

    The summary is :func:`omip.run.sampled.nmpc_summary`'s.

    Parameters
    ----------
    m : dict
        The summary.

    Returns
    -------
    list of str
        Markdown lines.
    """
    ms = 1e3
    return [(f"NMPC ({m.get('engine', 'python')}, {m['qp_solver']}, horizon {m['horizon']} x "
            f"{m['period'] * ms:g} ms, one SQP step per sample): solve time median "
            f"{m['solve_time_median'] * ms:.2f} ms, max "
            f"{m['solve_time_max'] * ms:.2f} ms against the {m['period'] * ms:g} ms period "
            f"({m['samples_over_period']} of {m['samples']} samples over it; the first, "
            f"warm-up sample took {m['solve_time_first'] * ms:.1f} ms). Peak wheel force "
            f"{m['peak_wheel_force']:.3g} N (bound {m['force_bound']:g} N, "
            f"{m['wheel_force_violations']} samples over); peak angle {m['peak_angle']:.3g} rad "
            f"(bound {m['angle_bound']:g} rad, {m['angle_violations']} samples over)."), ""]
