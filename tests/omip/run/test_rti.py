"""The compiled NMPC (omip.run.rti) against the Python path (omip.model.nmpc), its reference.

Two implementations of one real-time iteration: the Python path hands the QP to HPIPM through
``casadi.conic`` (with the +-1e3 boxes that interface needs); the C fills HPIPM's OCP QP stage
by stage. They must give the same commands within the interior-point solver's tolerance, on
samples and on whole runs that reach the bounds, off heading zero, with a reference, on the
paper's robot and on one with five wheels at irregular angles.
"""

from __future__ import annotations

import numpy as np
import pytest

from omip import use_generated
from omip.core.params import Initial, ParameterError, Params
from omip.model import nmpc as N
from omip.model.paths import ReferencePath
from omip.run import montecarlo, rti, sampled
from omip.run.experiment import Hardware

pytestmark = pytest.mark.skipif(bool(rti.available()), reason=rti.available() or "available")

FORCE = 1e-4  # [N]: both stop at HPIPM's tolerance; the commands are of order 1 N
BOUND = 2.0


def _pair(params=None, **options):
    mpc = N.Nmpc(params or Params.paper(force_max=BOUND), 0.01, N.NmpcOptions(**options))
    return mpc, rti.CompiledNmpc(N.Nmpc(mpc.params, 0.01, mpc.options))


def _states(rng, n):
    """Leaning starts, some near the angle bound, moving, anywhere on the floor."""
    s = np.zeros((n, 8))
    s[:, :2] = rng.uniform(-1, 1, (n, 2))
    s[:, 2:4] = rng.uniform(-0.3, 0.3, (n, 2))
    s[:, 4:] = rng.uniform(-0.5, 0.5, (n, 4))
    return s


@pytest.mark.parametrize(("psi", "nz"), [(0.0, 0.0), (0.9, 0.05), (-2.6, -0.1)])
def test_every_sample_is_the_python_paths_off_heading_zero(psi, nz):
    """Warm-up from rest, then samples along a moving state, at three headings."""
    rng = np.random.default_rng(7)
    py, c = _pair()
    state = _states(rng, 1)[0]
    for k in range(12):
        a, b = py(state, psi, nz, 0.01 * k), c(state, psi, nz, 0.01 * k)
        assert a.ok
        assert b.ok
        assert b.status == "solved"
        np.testing.assert_allclose(b.force, a.force, atol=FORCE)
        np.testing.assert_allclose(c.guess(), py._guess, atol=10 * FORCE)
        state = py.predicted()[0][1] + rng.normal(0, 1e-3, 8)


def test_the_wheel_bound_binds_in_both_and_neither_breaks_it():
    py, c = _pair(warm_up=5)
    state = np.array([0.0, 0.0, 0.25, -0.2, 0.0, 0.0, 0.0, 0.0])
    a, b = py(state, 0.4), c(state, 0.4)
    np.testing.assert_allclose(b.force, a.force, atol=FORCE)
    wheels = _wheels(b.force, 0.4, py.params.L)
    assert np.abs(wheels).max() == pytest.approx(BOUND, rel=1e-5)  # on the bound, not past


def _shortcut_pair(params, **options):
    """The same compiled controller twice: the shortcut on (default) and HPIPM on every QP."""
    _, c = _pair(params, **options)
    ref = rti.CompiledNmpc(N.Nmpc(c.mpc.params, 0.01, c.mpc.options))
    ref.shortcut = False
    return c, ref


def _wheels(force, psi, L):
    """The wheel forces of a world-frame platform force at heading ``psi`` (no yaw moment)."""
    body = np.asarray(N.artifacts.function("world_to_body")(force, psi)).ravel()
    return np.asarray(N.artifacts.function("wheel_forces")(np.r_[body, 0.0], L)).ravel()


def _binds(c, psi):
    """Whether the guess HPIPM just gave rides a wheel bound or an angle bound anywhere."""
    g = c.guess()
    u = np.array([g[10 * k + 8:10 * k + 10] for k in range(c.horizon)])
    s = np.array([g[10 * k:10 * k + 8] for k in range(1, c.horizon + 1)])
    wheels = np.array([_wheels(f, psi, c.mpc.params.L) for f in u])
    return (np.abs(wheels).max() > c.mpc.params.force_max - 1e-4
            or np.abs(s[:, 2:4]).max() > c.mpc.options.angle_bound - 1e-6)


def _far(times):
    """A reference 1.4 m away, at rest: reaching it leans the rod (about 0.07 rad)."""
    s = np.zeros((len(times), 8))
    s[:, :2] = 1.0, -1.0
    return s, np.zeros((len(times), 2))


@pytest.mark.parametrize(("force_max", "bound", "psi", "start", "reference"),
                         [(BOUND, 0.6, 0.0, (0.2, -0.3), None),
                          (BOUND, 0.6, 1.1, (0.2, -0.3), None),
                          (50.0, 0.05, -0.7, (0.0, 0.0), _far)],
                         ids=["wheels", "wheels-turned", "lean"])
def test_the_unconstrained_shortcut_is_hpipms_answer_and_yields_where_a_bound_binds(
        force_max, bound, psi, start, reference):
    """Along a run that starts on a bound (the wheels' at 2 N from a lean; with strong wheels,
    the lean's 0.05 rad on the way to a far reference): while a bound binds anywhere on the
    horizon, HPIPM answers (the unconstrained minimizer breaks it); where none does, the
    Riccati recursion answers, with HPIPM's forces and the same guess."""
    c, ref = _shortcut_pair(Params.paper(force_max=force_max), angle_bound=bound)
    state = np.array([0.1, -0.2, *start, 0.0, 0.1, 0.0, 0.0])
    binding, used = [], []
    for k in range(150):
        t = 0.01 * k
        a, b = c(state, psi, 0.0, t, reference), ref(state, psi, 0.0, t, reference)
        assert a.ok
        assert b.ok
        np.testing.assert_allclose(a.force, b.force, atol=1e-5)
        np.testing.assert_allclose(c.guess(), ref.guess(), atol=1e-4)
        assert not ref.stats()["unconstrained"]
        stats = c.stats()
        assert (stats["qp_iterations"] == 0) == stats["unconstrained"]
        used.append(stats["unconstrained"])
        binding.append(_binds(ref, psi))
        state = ref.guess()[10:18]  # the predicted next state, s_1
    binding, used = np.array(binding), np.array(used)
    assert binding[:3].all()  # the start needs the bound
    assert not (binding & used).any()  # where a bound binds, the shortcut is not taken
    assert used[~binding].mean() > 0.9  # and it answers nearly every other sample


def test_a_reference_is_tracked_the_same():
    path = ReferencePath("circle", size=0.5, speed=0.3, ramp=0.5)
    model = Params.paper(force_max=BOUND)
    py, c = _pair(model)

    def reference(times):
        return path.reference(times, model)

    state = np.zeros(8)
    for k in range(8):
        a, b = py(state, 0.0, 0.0, 0.01 * k, reference), c(state, 0.0, 0.0, 0.01 * k, reference)
        np.testing.assert_allclose(b.force, a.force, atol=FORCE)
        state = py.predicted()[0][1]
    assert np.abs(a.force).max() > 1e-3  # the reference moves it


@pytest.mark.parametrize("horizon", [5, 200])
def test_the_horizons_edges_agree(horizon):
    py, c = _pair(horizon=horizon, warm_up=1)
    state = np.array([0.1, -0.2, 0.15, 0.1, 0.0, 0.1, -0.2, 0.0])
    np.testing.assert_allclose(c(state).force, py(state).force, atol=FORCE)


def test_a_non_finite_state_gets_no_command_and_forgets_the_guess():
    _, c = _pair()
    c(np.full(8, 0.01))
    step = c(np.array([0.0, 0, np.nan, 0, 0, 0, 0, 0]))
    assert not step.ok
    assert np.all(step.force == 0)
    assert "not 8 finite numbers" in step.status
    assert c.guess() is None
    assert not c(np.array([0.0, 0, 0, np.inf, 0, 0, 0, 0])).ok


def test_reset_starts_from_rest_again():
    _, c = _pair()
    state = np.array([0.0, 0.0, 0.2, 0.1, 0.0, 0.0, 0.0, 0.0])
    first = c(state).force
    c(state * 0.5)
    c.reset()
    np.testing.assert_array_equal(c(state).force, first)  # deterministic, from rest


@pytest.mark.parametrize(("alpha", "beta"), [(0.55, 0.0), (0.1, -0.55), (-0.55, 0.2),
                                            (-0.2, 0.55)])
def test_an_infeasible_start_is_a_qp_failure_in_both(alpha, beta):
    """Leaning 0.55 rad, either way, either axis, with 0.05 N per wheel: no command keeps the
    rod within 0.6 rad. The other axis leans too, so each bound is its own angle's."""
    py, c = _pair(Params.paper(force_max=0.05))
    state = np.array([0.0, 0.0, alpha, beta, 0.0, 0.0, 0.0, 0.0])
    a, b = py(state), c(state)
    assert not a.ok
    assert not b.ok
    assert np.all(b.force == 0)
    assert b.status in ("maximum iterations", "minimum step length", "NaN in the solution")


def test_only_hpipm_is_compiled():
    mpc = N.Nmpc(Params.paper(), 0.01, N.NmpcOptions(qp_solver="osqp"))
    with pytest.raises(ParameterError, match="hpipm only"):
        rti.CompiledNmpc(mpc)
    assert sampled.engine(mpc.options) == "python"
    with pytest.raises(ParameterError, match="cannot run here"):
        sampled.engine(mpc.options, "compiled")
    with pytest.raises(ParameterError, match=r"nmpc_engine = 'c' is not one of compiled, python"):
        sampled.engine(mpc.options, "c")


def test_without_the_compiled_path_the_default_warns_and_runs_python(monkeypatch):
    monkeypatch.setattr(rti, "available", lambda: "no C compiler (test)")
    options = N.NmpcOptions()
    with pytest.warns(RuntimeWarning, match="the NMPC runs in Python: no C compiler"):
        assert sampled.engine(options) == "python"
    with pytest.raises(ParameterError, match="no C compiler"):
        sampled.engine(options, "compiled")


def _bounded(engine, **kw):
    p = Params.paper(force_max=kw.pop("force_max", BOUND))
    return sampled.run("nmpc", p, kw.pop("initial", Initial.paper()),
                       hardware=Hardware.ideal(p.force_max), sensing="true", saturate=False,
                       nmpc_engine=engine, **kw)


def test_a_whole_run_on_the_bounds_is_the_python_loops():
    """The true state, wheels on their bound at the start: the compiled loop's states and
    commands are the Python loop's, sample by sample."""
    a, b = _bounded("python", duration=2.0), _bounded("compiled", duration=2.0)
    assert a.meta["nmpc"]["engine"] == "python"
    assert b.meta["nmpc"]["engine"] == "compiled"
    assert a.event is None
    assert b.event is None
    for name in a.x:
        np.testing.assert_allclose(b.x[name], a.x[name], atol=1e-6, err_msg=name)
    wa = np.vstack([a.s[n] for n in a.wheels])
    wb = np.vstack([b.s[n] for n in b.wheels])
    assert np.abs(wa).max() > 0.999 * BOUND
    np.testing.assert_allclose(wb, wa, atol=FORCE)
    assert len(b.meta["nmpc"]["solve_times"]) == len(b.t)


def test_a_run_on_the_bounds_off_heading_zero_is_the_python_loops():
    """At heading 0.9 (held there), wheels on their 2 N bound: the wheel rows are the body
    frame's, so both paths must be told the heading, and the same one."""
    kw = {"duration": 1.0, "initial": Initial.paper(psi0=0.9), "psi_ref": 0.9}
    a, b = _bounded("python", **kw), _bounded("compiled", **kw)
    wa = np.vstack([a.s[n] for n in a.wheels])
    assert np.abs(wa).max() > 0.999 * BOUND
    for name in a.x:
        np.testing.assert_allclose(b.x[name], a.x[name], atol=1e-6, err_msg=name)


def test_a_run_where_the_lean_bound_binds_holds_it_in_both():
    """Falling sideways (beta) while leaning forward (alpha), with a 0.36 rad bound: both runs
    ride beta on the bound, never past it, and agree sample by sample."""
    kw = {"force_max": 3.0, "initial": Initial.paper(alpha0=0.25, beta0=-0.3, betadot0=-1.5),
          "duration": 1.0, "nmpc": N.NmpcOptions(angle_bound=0.36)}
    a, b = _bounded("python", **kw), _bounded("compiled", **kw)
    assert a.event is None
    assert b.event is None
    assert np.abs(a.x["beta"]).max() == pytest.approx(0.36, abs=1e-6)
    assert np.abs(b.x["beta"]).max() <= 0.36 + 1e-6
    assert np.abs(a.x["alpha"]).max() < 0.3  # the other bound is not what holds it
    for name in a.x:
        np.testing.assert_allclose(b.x[name], a.x[name], atol=1e-6, err_msg=name)


def test_a_qp_failure_ends_both_runs_at_the_same_sample_with_the_same_words():
    kw = {"force_max": 0.05, "initial": Initial.paper(alpha0=0.55, beta0=0.0), "duration": 2.0}
    a, b = _bounded("python", **kw), _bounded("compiled", **kw)
    assert a.event.kind == b.event.kind == "qp failure"
    assert a.t[-1] == b.t[-1]
    assert "hpipm" in b.event.describe()


def test_off_the_path_ends_both_runs_at_the_same_sample():
    path = ReferencePath("circle", size=0.5, speed=0.3, ramp=2.0)
    kw = {"path": path, "duration": 3.0, "off_path": 0.004, "sensing": "true"}
    a, b = (sampled.run("nmpc", Params.paper(), Initial.paper(), nmpc_engine=e, **kw)
            for e in ("python", "compiled"))
    assert a.event.kind == b.event.kind == "off the path"
    assert a.t[-1] == b.t[-1] < 3.0
    assert "more than off_path = 0.004 m" in b.event.describe()


def test_the_monte_carlos_runs_do_not_depend_on_the_threads_chunking():
    """Each run resets its thread's controller: a chunk's numbers are the runs' own."""
    whole = montecarlo.nmpc_chunk(3000, 1, 0, 6, engine="compiled")
    parts = [montecarlo.nmpc_chunk(3000, 1, a, a + 2, engine="compiled") for a in (0, 2, 4)]
    np.testing.assert_array_equal(whole[0], np.hstack([p[0] for p in parts]))
    np.testing.assert_array_equal(whole[1], np.hstack([p[1] for p in parts]))


@pytest.mark.slow
def test_a_robot_with_five_irregular_wheels_agrees(five_wheels):
    use_generated(five_wheels)
    try:
        py, c = _pair(Params.paper(), warm_up=3)
        state = np.array([0.0, 0.0, 0.2, -0.15, 0.1, 0.0, 0.0, 0.3])
        for psi in (0.0, 1.1):
            np.testing.assert_allclose(c(state, psi, 0.02).force, py(state, psi, 0.02).force,
                                       atol=FORCE)
            state = py.predicted()[0][1]
    finally:
        use_generated(None)


def test_on_the_virtual_robot_the_measured_run_is_the_python_loops():
    """The robot's sensors (ADC, filter, delay): over 0.3 s, before a last-bit difference
    can turn into another ADC code, the compiled loop's commands are the Python loop's."""
    a, b = (sampled.run("nmpc", Params.paper(), Initial.paper(), duration=0.3, nmpc_engine=e)
            for e in ("python", "compiled"))
    wa = np.vstack([a.s[n] for n in a.wheels])
    wb = np.vstack([b.s[n] for n in b.wheels])
    assert np.abs(wa).max() > 0.1
    np.testing.assert_allclose(wb, wa, atol=FORCE)
    np.testing.assert_allclose(b.s["alpha_m"], a.s["alpha_m"], atol=1e-12)


def test_a_compiled_controller_of_another_loop_is_refused():
    """Its context's work space is sized for its own library's functions."""
    mpc = N.Nmpc(Params.paper(), 0.01)
    other = rti.CompiledNmpc(mpc, (0.01, 1), "paper")
    w0 = np.zeros(3)
    with pytest.raises(ValueError, match="compiled_mpc holds the loop"):
        rti.loop(mpc, (0.01, 10), "coupled", w0, w0, w0, np.zeros((2, 2)), np.arange(2) * 0.01,
                 compiled_mpc=other)


@pytest.mark.parametrize("ts", [1e-3, 0.05])
def test_the_control_periods_edges_agree(ts):
    py = N.Nmpc(Params.paper(force_max=BOUND), ts, N.NmpcOptions(horizon=10, warm_up=2))
    # the library of the 10 ms loop: a sample's period is an input of its C, not built in
    c = rti.CompiledNmpc(N.Nmpc(py.params, ts, py.options), (0.01, 1), "paper")
    state = np.array([0.0, 0.1, 0.12, -0.08, 0.05, 0.0, 0.2, 0.0])
    np.testing.assert_allclose(c(state, 0.4).force, py(state, 0.4).force, atol=FORCE)


def test_the_fallback_warning_points_at_the_callers_line(monkeypatch):
    """The warning is the caller's (``warnings`` filters and the printed location name the
    line that asked for the run), not a line inside omip."""
    monkeypatch.setattr(rti, "available", lambda: "no C compiler (test)")
    with pytest.warns(RuntimeWarning, match="the NMPC runs in Python") as seen:
        sampled.run("nmpc", Params.paper(), Initial.paper(), duration=0.03,
                    hardware=Hardware.ideal(), sensing="true")
    assert [w.filename for w in seen] == [__file__]
