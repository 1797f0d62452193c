"""The identification's pieces against hand computations on constructed inputs: the weighted
residuals of several logs, the heading fixed where a log cannot see it, and the periods near
a motor's limit."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from omip import Hardware, Initial, Params, read_log, run_experiment, write_log
from omip.studies import identify as I


def test_the_weighted_residuals_of_several_logs_are_each_outputs_over_its_noise():
    """Three logs with 3, 3 and 6 outputs: each output's residual divided by that log's own
    noise of that output, stacked log by log, column-major within each (numpy here)."""
    rng = np.random.default_rng(4)
    shapes = [(3, 5), (3, 4), (6, 2)]
    model = [rng.normal(size=s) for s in shapes]
    meas = [rng.normal(size=s) for s in shapes]
    sigma = [rng.uniform(0.5, 2.0, s[0]) for s in shapes]
    problem = SimpleNamespace(residuals=[ca.DM(m) for m in model], measured=meas)
    got = np.asarray(ca.evalf(I._weighted(problem, I._inverse(sigma)))).ravel()
    want = np.concatenate([((m - y) / s[:, None]).ravel(order="F")
                           for m, y, s in zip(model, meas, sigma, strict=True)])
    np.testing.assert_allclose(got, want, rtol=1e-15)


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """Two short logs of the virtual robot, one with its wheels' encoders and one without."""
    out = tmp_path_factory.mktemp("parts")
    read = []
    for k, psi0 in enumerate((0.0, 0.4)):
        sim = run_experiment(initial=Initial.paper(alpha0=0.05, psi0=psi0), duration=0.6,
                             hardware=Hardware(seed=3 + k), controller="lqr")
        read.append(read_log(write_log(sim, out / f"log{k}.csv")))
    return read[0], dataclasses.replace(read[1], speeds=None)


def test_the_heading_is_fixed_at_zero_only_where_a_log_cannot_see_it(logs):
    """Without encoders the heading is unobservable: the log's frame is its start, so its
    first node's psi is bounded to [0, 0]; nothing else of either log is fixed."""
    seen, unseen = logs
    names = ("l",)
    problem = I._problem([seen, unseen], Params.paper(), names, np.ones(1), 2, True, I.WINDOW)
    fixed = np.flatnonzero(problem.lbw == problem.ubw)
    first = len(names) + len(I.STATE) * seen.rows  # the second log's first node
    assert list(fixed) == [first + I.STATE.index("psi")]
    assert problem.lbw[fixed[0]] == problem.ubw[fixed[0]] == 0.0


def test_every_period_at_a_limit_and_its_neighbours_are_marked(logs, monkeypatch):
    """A constant limit of +-10 N and commands at it for rows 20 to 40: those periods and one
    either side are integrated finely, the others not (the limits at both ends of a period are
    the same here, so a test of 'near at one end only' would mark none)."""
    seen, _ = logs
    n = seen.inputs.shape[1]
    limits = np.r_[np.full(n, -10.0), np.full(n, 10.0)]

    class Limits:
        def map(self, rows):
            return lambda *_: np.repeat(limits[:, None], rows, axis=1)

    monkeypatch.setattr(I, "_limit_function", Limits)
    inputs = np.zeros_like(seen.inputs)
    inputs[20:41, 0] = 10.0
    log = dataclasses.replace(seen, inputs=inputs)
    near = I._near_limit(log, None, Params.paper(), motors=True)
    assert near.shape == (log.rows - 1,)
    np.testing.assert_array_equal(np.flatnonzero(near), np.arange(19, 42))
