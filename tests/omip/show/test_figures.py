"""The reproduction's figures, from their artists: every line drawn is visible, the time axis
is named where it is read, each wheel has its trace; and the report's NMPC line states the
summary's numbers in the units it names."""

from __future__ import annotations

import re

import numpy as np
import pytest

import omip
from omip.show import figures as F
from omip.show import report


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    """Every figure ``write_figures`` makes for a short run and a virtual experiment, kept
    instead of saved."""
    sim = omip.simulate(omip.Params.paper(), omip.Initial.paper(), duration=0.5)
    exp = omip.run_experiment(initial=omip.Initial.paper(), duration=0.5)
    sweep = [{"lhat0": v, "final_lhat_xz": 0.4, "final_lhat_yz": 0.3} for v in (0.2, 0.5)]
    kept = {}

    def keep(fig, path):
        kept[path.name] = fig
        return path

    mp = pytest.MonkeyPatch()
    mp.setattr(F, "_save", keep)
    try:
        F.write_figures(tmp_path_factory.mktemp("fig"), sim, exp, sweep)
    finally:
        mp.undo()
    return kept, sim, exp


def test_every_line_is_visible_and_the_bottom_axes_is_time(drawn):
    kept, _, _ = drawn
    assert len(kept) >= 6
    for name, fig in kept.items():
        axes = fig.get_axes()
        assert axes[-1].get_xlabel(), name
        if name.startswith(("fig11", "fig12", "fig13", "fig14", "fig15", "fig16")):
            assert axes[-1].get_xlabel() == "t [s]", name  # the paper's time plots
        for ax in axes[:-1]:
            assert ax.get_xlabel() == "", name  # one time label, under the last panel
        for ax in axes:
            for line in ax.get_lines():
                assert line.get_linewidth() > 0, (name, line.get_label())
                assert np.isfinite(np.asarray(line.get_ydata(), dtype=float)).all(), name


def test_each_wheel_has_its_trace(drawn):
    kept, sim, exp = drawn
    for number, run in ((14, sim), (15, exp)):
        (fig,) = [f for n, f in kept.items() if n.startswith(f"fig{number}_")]
        labels = [ln.get_label() for ln in fig.get_axes()[0].get_lines()]
        assert [lb for lb in labels if lb.startswith("F")] == list(run.wheels)


def test_the_nmpc_line_states_the_summary_in_its_units():
    m = {"engine": "compiled", "qp_solver": "hpipm", "horizon": 30, "period": 0.01,
         "solve_time_median": 2.5e-5, "solve_time_max": 3.1e-4, "samples_over_period": 2,
         "samples": 2000, "solve_time_first": 0.0123, "peak_wheel_force": 4.56,
         "force_bound": 50.0, "wheel_force_violations": 0, "peak_angle": 0.2,
         "angle_bound": 0.5, "angle_violations": 1}
    text = report.nmpc_lines(m)[0]
    assert "horizon 30 x 10 ms" in text
    assert "median 0.03 ms, max 0.31 ms against the 10 ms period" in text
    assert "2 of 2000 samples" in text
    assert "warm-up sample took 12.3 ms" in text
    assert re.search(r"Peak wheel force 4\.56 N \(bound 50 N, 0 samples over\)", text)
    assert "peak angle 0.2 rad (bound 0.5 rad, 1 samples over)" in text
