"""The single-call driver: the same steps as the chunked path, bit for bit, in one call."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from omip.core.params import Initial, Params
from omip.model.designs import gains_for
from omip.model.layout import param_vector
from omip.run import simulation

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


def _both(plant, controller, joint, params, initial, duration, tol=(1e-9, 1e-11, 0.5),
          progress=None, saturate=False):
    P = param_vector(params, controller=controller, saturate=saturate,
                     lqr=gains_for(controller, params))
    z0 = np.array(initial.vector())
    one = simulation._dopri(plant, controller, joint, z0, P, duration, tol, progress)
    chunked = simulation._dopri(plant, controller, joint, z0, P, duration, tol, chunked=True)
    return one, chunked


@pytest.mark.parametrize(("plant", "controller", "joint", "initial"), [
    ("decoupled", "adaptive", True, Initial.paper()),
    ("coupled", "backstepping-outer", False, Initial.paper()),
    ("decoupled", "lqr", False, Initial.paper(alpha0=0.5, beta0=-0.3)),
])
@pytest.mark.parametrize("weak", [False, True])  # True: wheels saturated at 0.5 N, a fall
def test_the_driver_takes_the_chunked_paths_steps_bit_for_bit(plant, controller, joint,
                                                               initial, weak):
    params = Params.paper(force_max=0.5) if weak else Params.paper()
    one, chunked = _both(plant, controller, joint and not weak, params, initial, 20.0,
                         saturate=weak)
    for a, b in zip(one[:3], chunked[:3], strict=True):
        assert a.shape == b.shape
        assert np.array_equal(a, b)
    assert one[3] == chunked[3]


def test_a_fall_ends_the_run_with_the_envelope_event():
    one, _ = _both("coupled", "adaptive", False, Params.paper(force_max=0.5),
                   Initial.paper(alpha0=0.5), 20.0, saturate=True)
    t, _, _, status = one
    assert status == 1
    assert t[-1] < 20.0


def test_the_driver_is_one_call_for_a_paper_run_and_reports_progress_when_asked(monkeypatch):
    calls = []
    real = simulation._run_driver("decoupled", "adaptive", True)
    assert real is not None

    def counting(*args, **kwargs):
        calls.append(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(simulation, "_run_driver", lambda *_: counting)
    seen = []
    sim = simulation.simulate(Params.paper(), Initial.paper())
    assert calls == [{"start": True}]  # the first point's rate and signals in C as well
    assert sim.t[-1] == pytest.approx(20.0)
    calls.clear()
    simulation.simulate(Params.paper(), Initial.paper(), duration=200.0, progress=seen.append)
    assert len(calls) == len(seen) > 1
    assert [c["start"] for c in calls] == [True] + [False] * (len(calls) - 1)
    assert seen == sorted(seen)


def test_the_step_budget_stops_the_driver(monkeypatch):
    monkeypatch.setattr(simulation, "MAX_STEPS", 2 * simulation.CHUNK)  # whole chunks
    one, chunked = _both("decoupled", "adaptive", True, Params.paper(), Initial.paper(), 20.0)
    assert one[3] == chunked[3] == 3
    assert np.array_equal(one[0], chunked[0])


def test_the_driver_stops_at_an_event_instead_of_spending_its_budget():
    params = Params.paper(force_max=0.5)
    P = np.asarray(param_vector(params, controller="adaptive", saturate=True), dtype=float)
    z0 = np.array(Initial.paper(alpha0=0.5).vector())
    rhs = simulation._rhs_function("coupled", "adaptive", False)
    dz0 = np.asarray(rhs(z0, P)[0]).ravel()
    w = np.concatenate([[0.0, 1e-3, 0.0], z0, dz0])
    driver = simulation._run_driver("coupled", "adaptive", False)
    t, _, _, used = driver(w, np.array([20.0, 1e-9, 1e-11, 0.5]), P, 8192,
                           simulation.MAX_STEPS)
    assert w[2] == 1  # the envelope: a fall
    assert used < 2 * len(t) + 10  # a few rejected steps, none after the event


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_start_that_is_not_finite_ends_both_paths_at_once_alike(bad):
    """The driver's own first evaluation guards t = 0 as the chunked path's does."""
    z0 = np.array(Initial.paper().vector())
    z0[2] = bad  # xdot
    P = param_vector(Params.paper(), controller="adaptive")
    one = simulation._dopri("decoupled", "adaptive", True, z0, P, 20.0, (1e-9, 1e-11, 0.5))
    chunked = simulation._dopri("decoupled", "adaptive", True, z0, P, 20.0,
                                (1e-9, 1e-11, 0.5), chunked=True)
    assert one[3] == chunked[3] == 2
    for a, b in zip(one[:3], chunked[:3], strict=True):
        assert a.shape == b.shape
        assert np.array_equal(a, b, equal_nan=True)
    assert np.array_equal(one[0], [0.0])
    assert not one[2].any()


def test_each_run_owns_its_arrays_though_the_driver_reuses_its_buffer():
    """The records are copied out of the driver's buffer: a later run changes no earlier one,
    and a run keeps only its own points (not the buffer's 8192)."""
    first = simulation.simulate(Params.paper(), Initial.paper())
    kept = {k: v.copy() for k, v in (*first.x.items(), *first.s.items(), ("t", first.t))}
    simulation.simulate(Params.paper(), Initial.paper(alpha0=0.3, beta0=-0.1))
    for k, v in (*first.x.items(), *first.s.items(), ("t", first.t)):
        assert np.array_equal(v, kept[k]), k
    assert first.t.base is None or first.t.base.size <= first.t.size * 40  # no 8192-point block


def test_threads_running_at_once_get_the_numbers_of_runs_one_after_another():
    from concurrent.futures import ThreadPoolExecutor  # noqa: PLC0415

    starts = [Initial.paper(alpha0=a, beta0=-a / 2) for a in (0.05, 0.1, 0.2, 0.3)] * 3
    alone = [simulation.simulate(Params.paper(), s) for s in starts]
    with ThreadPoolExecutor(4) as pool:
        together = list(pool.map(lambda s: simulation.simulate(Params.paper(), s), starts))
    for a, b in zip(alone, together, strict=True):
        assert np.array_equal(a.t, b.t)
        for k in a.x:
            assert np.array_equal(a.x[k], b.x[k]), k


@pytest.mark.parametrize(("w_size", "q_size", "capacity"), [(34, 4, 10), (35, 3, 10),
                                                             (35, 4, -1)])
def test_the_driver_refuses_inputs_of_the_wrong_size(w_size, q_size, capacity):
    driver = simulation._run_driver("decoupled", "adaptive", True)
    P = np.asarray(param_vector(Params.paper(), controller="adaptive"), dtype=float)
    with pytest.raises(ValueError, match="w needs 35 values, Q 4 and capacity >= 0"):
        driver(np.zeros(w_size), np.zeros(q_size), P, capacity, 10)


def test_the_driver_refuses_a_w_it_cannot_write():
    driver = simulation._run_driver("decoupled", "adaptive", True)
    P = np.asarray(param_vector(Params.paper(), controller="adaptive"), dtype=float)
    w = np.zeros(35)
    w.flags.writeable = False
    with pytest.raises(TypeError, match="w must be writable"):
        driver(w, np.array([20.0, 1e-9, 1e-11, 0.5]), P, 10, 10)
