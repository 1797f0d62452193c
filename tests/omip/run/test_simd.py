"""The vectorized Monte Carlo kernel (omip.run.simd)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from omip.model.controllers import CONTROLLERS
from omip.run import batch, simd
from omip.run import montecarlo as MC

TS = MC.sample_time()
SAMPLES = round(MC.DURATION / TS)
WIDE = [n for n in simd.LANES if n > 1]


def _lanes_or_skip(lanes: int) -> None:
    if lanes > simd.best_lanes():
        pytest.skip(f"this CPU has no {simd._CPU[lanes]} for the {lanes}-lane kernel")


def _mixed_runs(controller: str):
    """11 runs (not a multiple of any width): noisy, delayed, biased; one falls (1 rad), one
    trips the guard (its controller's model has g = NaN), the others settle."""
    p = MC.Params.paper()
    starts = (0.05, -0.1, 1.0, 0.02, 0.3, -0.25, 0.1, 0.0, 0.15, -0.05, 0.2)
    w0 = np.stack([MC.sample_state(MC.Initial.paper(alpha0=a, lhat0=0.3)) for a in starts], 1)
    P = np.stack([MC.param_vector(p.with_(l=0.2 + 0.02 * k), saturate=True,
                                  controller_params=p, controller=controller,
                                  lqr=MC.gains_for(controller, p), motors=True)
                  for k in range(len(starts))], 1)
    P[MC.param_layout().index("model", "g"), 4] = np.nan  # run 4's command is not finite
    H = np.stack([MC.hardware_vector(0.01 * (k % 3 - 1), k % 2) for k in range(len(starts))], 1)
    noise = 0.005 * np.random.default_rng(3).standard_normal((2, len(starts) * SAMPLES))
    return w0, P, H, noise


@pytest.mark.parametrize("lanes", WIDE)
@pytest.mark.parametrize("controller", ["backstepping", "lqr"])
def test_every_width_gives_the_one_lane_kernels_numbers_bit_for_bit(controller, lanes):
    _lanes_or_skip(lanes)
    w0, P, H, noise = _mixed_runs(controller)
    one = batch.runner(controller, TS, SAMPLES, "simd", 1)(w0, P, H, noise, chunk_size=5)
    wide = batch.runner(controller, TS, SAMPLES, "simd", lanes)(w0, P, H, noise,
                                                                    chunk_size=5)
    for a, b in zip(one, wide, strict=True):
        assert np.array_equal(a, b)
    if controller == "backstepping":
        assert set(one[1][0]) == {0.0, 1.0, 4.0}  # settled, fell, tripped the guard
        assert one[1][0, 2] == 1
        assert one[1][0, 4] == 4


def _classes(controller: str, kernel: str, runs: int, force_max: float | None) -> np.ndarray:
    """The Monte Carlo's classes of ``runs`` runs (seed 4), the wheels clipped at
    ``force_max`` (None: the robot's own limit)."""
    w0, P, H, sensed = MC.inputs(controller, runs, 4, 0, runs)
    if force_max is not None:
        P[MC.param_layout()["force_max"]] = force_max
    finals, info = batch.runner(controller, TS, SAMPLES, kernel)(
        w0, P, H, sensed, 250)
    return MC.classes(finals, info[0])


@pytest.mark.parametrize("controller", ["adaptive", "lqr"])
def test_the_simd_kernel_is_the_casadi_kernels_physics(controller):
    """Not bit for bit (its sine is its own, and the ADC turns a last-bit difference into
    another code now and then), but the same robot. On 600 runs of the Monte Carlo with the
    wheels clipped at 2 N, where the runs are tame, the classes agree in at least 98 %; at
    the robot's own limit, where many runs are violent (a fall, a runaway l^) and a last bit
    can decide one, the failure rates agree within their 95 % intervals."""
    ok = MC.CLASSES.index("ok")
    tame = [_classes(controller, k, 600, 2.0) for k in batch.KERNELS]
    assert np.sum(tame[0] != tame[1]) <= 0.02 * 600
    own = [_classes(controller, k, 600, None) for k in batch.KERNELS]
    fails = [int(np.sum(c != ok)) for c in own]
    for a, b in (fails, fails[::-1]):
        low, high = MC.failure_interval(a, 600)
        assert low <= b / 600 <= high


def _trig_kernel(lanes: int):
    """A step whose state after one sample is (sin x, cos x): the kernel's own trig."""
    w, P, H, e = (ca.SX.sym(n, k) for n, k in (("w", 2), ("P", 1), ("H", 1), ("e", 2)))
    step = ca.Function("omip_trig_probe", [w, P, H, e],
                       [ca.vertcat(ca.sin(w[0]), ca.cos(w[0])), ca.vertcat(0, 0)])
    lib = batch._kernel(step, "simd", lanes)
    if lib is None:
        pytest.skip("no C compiler for the SIMD kernel")
    return lib


@pytest.mark.parametrize("lanes", simd.LANES)
def test_the_kernels_sine_and_cosine_are_within_4_ulp_of_libm(lanes):
    _lanes_or_skip(lanes)
    lib = _trig_kernel(lanes)
    x = np.concatenate([np.linspace(-60.0, 60.0, 4001),
                        np.pi / 2 * np.arange(-40, 41) + 1e-9, [0.0, -0.0, 1e-300, 8000.0]])
    n = x.size
    final, _ = batch._call(lib, 1, 0.01, np.stack([x, np.zeros(n)]), np.zeros((1, n)),
                           np.zeros((1, n)), np.zeros((2, n)))
    for got, want in ((final[0], np.sin(x)), (final[1], np.cos(x))):
        ulp = np.spacing(np.maximum(np.abs(want), np.finfo(float).tiny))
        assert np.max(np.abs(got - want) / ulp) <= 4


def test_an_operation_without_a_simd_form_is_named():
    w, p, h, e = (ca.SX.sym(n, 2) for n in "wphe")
    step = ca.Function("omip_atan2_probe", [w, p, h, e], [ca.atan2(w, p), h])
    with pytest.raises(NotImplementedError, match="no SIMD form of OP_ATAN2"):
        simd.kernel_source(step, 4)


def test_a_width_that_is_not_offered_is_refused():
    w, p, h, e = (ca.SX.sym(n) for n in "wphe")
    with pytest.raises(ValueError, match="lanes = 2 is not one of 1, 4, 8"):
        simd.kernel_source(ca.Function("f", [w, p, h, e], [w, p]), 2)


def test_an_unknown_kernel_is_refused():
    with pytest.raises(ValueError, match="kernel = 'gpu' is not one of casadi, simd"):
        batch.runner("lqr", TS, 10, "gpu")


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_over_a_few_samples_the_simd_kernel_is_the_casadi_kernel_to_rounding(controller):
    """Twenty samples of the Monte Carlo's noisy, delayed, biased runs: before an ADC code
    can flip, the two kernels differ only by the sines' last bits."""
    w0, P, H, noise = MC.inputs(controller, 300, 9, 0, 16)
    samples = 20
    noise = np.hstack([noise(k, k + 1)[:, :samples] for k in range(16)])
    a = batch.runner(controller, TS, samples, "casadi")(w0, P, H, noise)
    b = batch.runner(controller, TS, samples, "simd")(w0, P, H, noise)  # the widest lanes
    np.testing.assert_allclose(b[0], a[0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(b[1], a[1], rtol=1e-9, atol=1e-12)  # status, time up, peak
    fell = batch.runner(controller, TS, samples, "simd", 1)(
        w0[:, :2], P[:, :2], H[:, :2], np.zeros((2, 2 * samples)))[1]
    assert np.all(fell[1] == samples * TS)  # alive the whole time: every sample counted


def test_falls_and_guard_trips_come_at_the_casadi_kernels_samples():
    """On the mixed runs (most fall: known-l backstepping with the motors) both kernels stop
    each run at the same sample with the same status."""
    w0, P, H, noise = _mixed_runs("backstepping")
    a = batch.runner("backstepping", TS, SAMPLES, "casadi")(w0, P, H, noise)[1]
    b = batch.runner("backstepping", TS, SAMPLES, "simd")(w0, P, H, noise)[1]
    np.testing.assert_array_equal(b[:2], a[:2])  # status, time up
    assert np.sum(a[0] == 1) >= 5
    assert np.all(a[1][a[0] == 1] < MC.DURATION)


def test_a_width_this_cpu_cannot_run_is_refused_before_it_is_loaded(monkeypatch):
    monkeypatch.setattr(simd, "best_lanes", lambda: 1)
    w, p, h, e = (ca.SX.sym(n) for n in "wphe")
    with pytest.raises(ValueError, match="lanes = 4: this CPU has no avx2; at most 1 here"):
        simd.library(ca.Function("omip_width_probe", [w, p, h, e], [w, p]), 4)


def _event_probe():
    """A step that counts its samples and sums its first noise channel, with an event
    (status 4) at the sample its run's P gives, then none: the real step freezes its state
    on an event (as here), and a kernel that ran on would count the later samples."""
    w, P, H, e = ca.SX.sym("w", 2), ca.SX.sym("P"), ca.SX.sym("H"), ca.SX.sym("e", 2)
    status = ca.if_else(w[0] == P, 4, 0)
    new = ca.vertcat(w[0] + 1, w[1] + e[0])
    return ca.Function("omip_event_probe", [w, P, H, e],
                       [ca.if_else(status == 0, new, w), ca.vertcat(w[0], -2 * e[1], 0, status)])


@pytest.mark.parametrize("kernel", ["casadi", 1, *WIDE])
def test_a_run_ends_at_its_first_event_and_its_lane_takes_the_next(kernel):
    """11 runs of 20 samples with an event at sample 0, 1, 3, 5, 12, 19 or none (P = 99): each
    run's status is its event's, its time alive the samples before it, its peak force the
    peak up to and including it, its final state the frozen one; in every width, whichever
    lane."""
    if kernel != "casadi":
        _lanes_or_skip(kernel)
    samples = 20
    lib = batch._kernel(_event_probe(), "casadi" if kernel == "casadi" else "simd",
                        None if kernel == "casadi" else kernel)
    if lib is None:
        pytest.skip("no C compiler for the batch kernels")
    at = [3, 99, 0, 19, 3, 99, 5, 0, 99, 12, 1]
    n = len(at)
    noise = np.random.default_rng(8).standard_normal((2, n * samples))
    final, info = batch._call(lib, samples, 0.5, np.zeros((2, n)), np.array([at], float),
                              np.zeros((1, n)), noise)
    for k, a in enumerate(at):
        lived = min(a, samples)
        e = noise[:, k * samples:(k + 1) * samples]
        assert info[0, k] == (4.0 if a < samples else 0.0)
        assert info[1, k] == 0.5 * lived
        assert info[2, k] == max(np.abs(2 * e[1, :lived + 1]).max(), min(a, samples - 1))
        assert final[0, k] == lived
        assert final[1, k] == sum(e[0, :lived].tolist())  # summed in sample order


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_over_the_studys_3000_draws_the_kernels_failure_rates_agree(controller):
    """The study ``omip compare`` runs by default (3,000 draws, seed 1), once per kernel: each
    kernel's failure rate lies within the other's 95 % interval."""
    from omip.studies.robustness import monte_carlo  # noqa: PLC0415

    a, b = (monte_carlo(controller, 3000, 1, kernel=k) for k in batch.KERNELS)
    assert a["runs"] == b["runs"] == 3000
    for x, y in ((a, b), (b, a)):
        low, high = x["interval95"]
        assert low <= y["failure_rate"] <= high, (controller, a["counts"], b["counts"])


@pytest.mark.parametrize("exponent", [-2.5, -1.5, -1.0, 0.5, 2.0, 3.5])
def test_a_constant_power_is_within_two_ulp_of_numpys(exponent):
    """The model's Jacobian has ``x ** -1.5`` and ``x ** -2.5``: products and a square root."""
    w, P, H, e = (ca.SX.sym(n, k) for n, k in (("w", 2), ("P", 1), ("H", 1), ("e", 2)))
    step = ca.Function(f"omip_pow_probe_{abs(int(4 * exponent))}", [w, P, H, e],
                       [ca.vertcat(w[0] ** exponent, w[1]), ca.vertcat(0, 0)])
    lib = batch._kernel(step, "simd", simd.best_lanes())
    if lib is None:
        pytest.skip("no C compiler for the SIMD kernel")
    x = np.geomspace(1e-3, 1e3, 501)
    final, _ = batch._call(lib, 1, 0.01, np.stack([x, np.zeros(x.size)]), np.zeros((1, x.size)),
                           np.zeros((1, x.size)), np.zeros((2, x.size)))
    want = x ** exponent
    assert np.all(np.abs(final[0] - want) <= 2 * np.spacing(want))


def test_a_power_a_lane_cannot_take_is_refused():
    x = ca.SX.sym("x")
    with pytest.raises(NotImplementedError, match=r"constant power 0\.3"):
        simd.function_source(ca.Function("f", [x], [x ** 0.3]), "f")
