"""The Monte Carlo study's definition: its draws, one chunk of runs, and how a run is classed.

What the study is (:func:`omip.studies.robustness.monte_carlo` runs it and summarizes it; a
sweep, :mod:`omip.studies.sweeps`, runs the same robot over a grid): the sampled robot of
:mod:`omip.run.experiment` on the robot's model plant, Table 2's start, :data:`DURATION`
seconds at the robot's control period, each run's plant ``l, M, m`` drawn within +-50 % of
the robot's while the controller keeps the nominal model, with potentiometer noise, an angle
bias and, in half of the runs, a one-sample command delay (:class:`Scenarios`). Each run's
noise comes from its own random stream (the study's seed and the run's index), so a chunk
``a..b`` gives the same numbers whatever the chunking (:func:`monte_carlo_chunk`, what a Dask
task computes). Every run ends in one of :data:`CLASSES` (:func:`classify`).
"""

from __future__ import annotations

import math
import os
import queue
import sys
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from omip.core import artifacts
from omip.core.params import Initial, Params
from omip.model.controllers import NMPC
from omip.model.designs import gains_for
from omip.model.layout import param_layout, param_vector, signals, wheel_names
from omip.model.nmpc import Nmpc
from omip.run import batch, noise, rti, sampled
from omip.run.experiment import HARDWARE_SIGNALS, Hardware, sample_state

__all__ = ["BATCH", "CLASSES", "DURATION", "NMPC_BATCH", "NMPC_RUNS", "Scenarios", "classes",
           "classify", "draw_scenarios", "evaluate", "failure_interval", "hardware_vector",
           "inputs", "monte_carlo_chunk", "nmpc_chunk", "progress_bar", "run_noise",
           "sample_time"]

DURATION, BATCH = 10.0, 250
NMPC_BATCH = 25
"""The NMPC's runs per Dask task (each a fraction of a second compiled)."""
CLASSES = ("ok", "fall", "guard trip", "divergence", "qp failure")
NMPC_RUNS = None
"""The NMPC's default Monte Carlo runs: None, all of the study's (compiled, :mod:`omip.run.rti`,
a run is a fraction of a second; a number takes the first of the same draws)."""


def classify(final: np.ndarray, status: float) -> str:
    """The class of one run (module docstring): ``ok``, ``fall``, ``guard trip``, ``divergence``.

    Parameters
    ----------
    final : numpy.ndarray
        The run's final closed-loop state.
    status : float
        The batch kernel's status of the event that ended the run (0: it ran to the end).

    Returns
    -------
    str
        One of :data:`CLASSES`.
    """
    return CLASSES[int(classes(np.asarray(final, dtype=float)[:, None], [status])[0])]


_CODES = {1: "fall", 4: "guard trip", 2: "divergence", 6: "qp failure"}
"""The classes a kernel's status names; status 0 is ``ok`` or ``divergence`` by the state."""


def classes(finals: np.ndarray, status) -> np.ndarray:
    """:func:`classify` of many runs at once, as indices into :data:`CLASSES`.

    Parameters
    ----------
    finals : numpy.ndarray
        The final closed-loop states, one column per run.
    status : array_like
        The kernel's status of the event that ended each run (0: it ran to the end).

    Returns
    -------
    numpy.ndarray
        One index per run (integers).
    """
    i = {n: k for k, n in enumerate(artifacts.state_order("closed_loop"))}
    code = np.asarray(status, dtype=float).astype(int)
    with np.errstate(invalid="ignore"):  # a NaN state is not below any bound
        unsettled = ~(np.maximum(abs(finals[i["alpha"]]), abs(finals[i["beta"]])) <= 0.05)
        runaway = ~(np.maximum(abs(finals[i["lhat_x"]]), abs(finals[i["lhat_y"]])) <= 100)
    out = np.where(unsettled | runaway, CLASSES.index("divergence"), CLASSES.index("ok"))
    for c, name in _CODES.items():
        out[code == c] = CLASSES.index(name)
    return out


def failure_interval(failures: int, n: int) -> tuple[float, float]:
    """95 % interval of a failure rate: Wilson's score, or the rule of three at zero.

    Parameters
    ----------
    failures : int
        Failed runs.
    n : int
        All runs.

    Returns
    -------
    tuple of float
        ``(low, high)``, fractions.
    """
    if failures == 0:
        return 0.0, 3.0 / n
    z = 1.959963984540054
    p = failures / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def progress_bar(label: str | None, n: int) -> Callable | None:
    """A progress bar on stderr for ``n`` runs, or None without a label.

    Parameters
    ----------
    label : str or None
        The bar's label (None: no bar).
    n : int
        The number of runs.

    Returns
    -------
    callable or None
        ``bar(done)`` that redraws the bar after ``done`` runs.
    """
    if not label:
        return None

    def bar(done: int) -> None:
        print(f"\r{label:<26} [{'#' * (30 * done // n):<30}] {done}/{n}", end="",
              file=sys.stderr, flush=True)

    return bar


def sample_time() -> float:
    """The studies' control period [s]: the robot's (``[virtual] sample_time``).

    Returns
    -------
    float
        The period.
    """
    return Hardware().sample_time


def evaluate(controller: str, w0: np.ndarray, P: np.ndarray, H: np.ndarray,
             sensed: np.ndarray | Callable, progress: str | None,
             kernel: str = "casadi") -> tuple[np.ndarray, np.ndarray]:
    """Evaluate columns of runs (:mod:`omip.run.batch`), with a progress bar when labelled.

    Parameters
    ----------
    controller : str
        One of :data:`omip.model.controllers.CONTROLLERS`.
    w0, P, H : numpy.ndarray
        The runs' sampled states, parameter vectors and hardware vectors, one column each.
    sensed : numpy.ndarray or callable
        The sensor noise (2, runs * samples), or a function of a span of runs giving it.
    progress : str or None
        A progress bar's label (None: no bar).
    kernel : str, optional
        One of :data:`omip.run.batch.KERNELS`.

    Returns
    -------
    tuple of numpy.ndarray
        The final states and the per-run statistics (:mod:`omip.run.batch`).
    """
    ts = sample_time()
    out = batch.runner(controller, ts, round(DURATION / ts), kernel)(
        w0, P, H, sensed, BATCH, progress_bar(progress, w0.shape[1]))
    if progress:
        print(file=sys.stderr)
    return out


def hardware_vector(bias: float, delay: int) -> list[float]:
    """The robot's hardware vector with a run's angle bias and command delay.

    Parameters
    ----------
    bias : float
        The angle bias [rad].
    delay : int
        The command delay [samples], 0 or 1.

    Returns
    -------
    list of float
        :meth:`omip.run.experiment.Hardware.vector`.
    """
    return Hardware(bias=float(bias), delay=delay).vector()


@dataclass(frozen=True)
class Scenarios:
    """The random draws of a Monte Carlo study, one entry per run.

    Attributes
    ----------
    factors : numpy.ndarray
        (runs, 3): the plant's ``l, M, m`` as multiples of the robot's, uniform in [0.5, 1.5].
    noise_v : numpy.ndarray
        Potentiometer noise [V], uniform in 0-2 steps of the robot's ADC.
    bias : numpy.ndarray
        Angle bias [rad], uniform in [-0.01, 0.01].
    delay : numpy.ndarray
        One-sample command delay (0 or 1), in half of the runs.
    """

    factors: np.ndarray
    noise_v: np.ndarray
    bias: np.ndarray
    delay: np.ndarray


def draw_scenarios(runs: int, seed: int) -> Scenarios:
    """The :class:`Scenarios` of a study of ``runs`` runs with ``seed``.

    Parameters
    ----------
    runs : int
        The number of runs.
    seed : int
        The study's seed.

    Returns
    -------
    Scenarios
        One draw per run.
    """
    return _draws(int(runs), int(seed))


@artifacts.cached(maxsize=4)
def _draws(runs: int, seed: int) -> Scenarios:
    """The draws, made once per process and read-only.

    Every chunk of a study reads its runs from them: one stream serves the whole study, so
    run k's draws are the same whatever the chunking.
    """
    rng = np.random.default_rng(seed)
    hw = Hardware()
    lsb = (hw.v_max - hw.v_min) / (2**hw.adc_bits - 1)
    arrays = (rng.uniform(0.5, 1.5, size=(runs, 3)),
              rng.uniform(0.0, 2 * lsb, size=runs),
              rng.uniform(-0.01, 0.01, size=runs), rng.integers(0, 2, size=runs))
    for a in arrays:
        a.flags.writeable = False  # shared by every caller in this process
    return Scenarios(factors=arrays[0], noise_v=arrays[1], bias=arrays[2], delay=arrays[3])


def run_noise(seed: int, k: int, samples: int, noise_v: float) -> np.ndarray:
    """Run ``k``'s sensor noise, from its own stream ``(seed, k)`` (:mod:`omip.run.noise`).

    So it does not depend on batching or threads: sample ``s``'s two voltages are the run's
    normals ``2 s`` and ``2 s + 1`` times ``noise_v``.

    Parameters
    ----------
    seed : int
        The study's seed.
    k : int
        The run's index.
    samples : int
        The number of control periods.
    noise_v : float
        Standard deviation [V].

    Returns
    -------
    numpy.ndarray
        (2, samples) voltages [V].
    """
    return noise.runs(seed, k, np.array([noise_v]), 2 * samples).reshape(samples, 2).T


def inputs(controller: str, runs: int, seed: int, a: int, b: int) -> tuple:
    """``(w0, P, H, noise)`` of runs ``a..b-1`` of a study of ``runs`` runs.

    The noise is a function of a span of those columns, each run's from its own stream.

    Parameters
    ----------
    controller : str
        One of :data:`omip.model.controllers.ALL_CONTROLLERS`.
    runs : int
        The study's number of runs.
    seed : int
        The study's seed.
    a, b : int
        The chunk's first run and its end.

    Returns
    -------
    tuple
        The sampled states, parameter vectors and hardware vectors (one column per run),
        and the noise as a function ``sensed(lo, hi)`` of a span of those columns.
    """
    nominal = Params.paper()
    samples = round(DURATION / sample_time())
    draws = draw_scenarios(runs, seed)
    n = b - a
    w0 = np.repeat(sample_state(Initial.paper(lhat0=nominal.l))[:, None], n, axis=1)
    # one vector, then each run's plant l, M, m: the only entries its draw changes (the
    # test holds this equal to building every run's vector from its Params)
    P = np.repeat(np.array(param_vector(nominal, saturate=True, controller_params=nominal,
                                        controller=controller, lqr=gains_for(controller, nominal),
                                        motors=True))[:, None], n, axis=1)
    layout = param_layout()
    for col, name in enumerate(("l", "M", "m")):
        P[layout.index("plant", name)] = getattr(nominal, name) * draws.factors[a:b, col]
    # likewise one hardware vector, then each run's bias and delay (both drawn inside
    # Hardware's ranges; the same test holds this equal to one Hardware per run)
    H = np.repeat(np.array(hardware_vector(0.0, 0))[:, None], n, axis=1)
    H[HARDWARE_SIGNALS.index("bias")] = draws.bias[a:b]
    H[HARDWARE_SIGNALS.index("delay")] = draws.delay[a:b]

    def sensed(lo: int, hi: int) -> np.ndarray:  # run k's noise from its own stream
        # (runs, 2 * samples) in each run's stream order (sample-major, both channels) is
        # the batch's (2, runs * samples) in Fortran order
        one = noise.runs(seed, a + lo, draws.noise_v[a + lo:a + hi], 2 * samples)
        return one.reshape(-1, 2).T

    return w0, P, H, sensed


def monte_carlo_chunk(controller: str, runs: int, seed: int, a: int, b: int,
                      tree: tuple[str, str] | None = None,
                      kernel: str = "casadi") -> tuple[np.ndarray, np.ndarray]:
    """Runs ``a..b-1`` of :func:`monte_carlo`'s study: what a Dask task of it computes.

    Parameters
    ----------
    controller : str
        One of :data:`omip.model.controllers.CONTROLLERS`.
    runs : int
        The study's number of runs.
    seed : int
        The study's seed.
    a, b : int
        The chunk's first run and its end.
    tree : tuple of str, optional
        The caller's generated tree (:func:`omip.core.artifacts.tree`), used here too.
    kernel : str, optional
        One of :data:`omip.run.batch.KERNELS`.

    Returns
    -------
    tuple of numpy.ndarray
        The final states (one column per run) and the per-run statistics (:mod:`omip.run.batch`).
    """
    if tree is not None:
        artifacts.ensure(tree)
    if controller == NMPC:
        return nmpc_chunk(runs, seed, a, b)
    w0, P, H, sensed = inputs(controller, runs, seed, a, b)
    ts = sample_time()
    return batch.runner(controller, ts, round(DURATION / ts), kernel)(w0, P, H, sensed,
                                                                     chunk_size=b - a)


def nmpc_chunk(runs: int, seed: int, a: int, b: int, done: Callable | None = None,
               engine: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The NMPC on runs ``a..b-1``: the statistics :mod:`omip.run.batch` gives the others.

    Compiled (:mod:`omip.run.rti`), the runs go to one thread per core, each run to a
    controller of its own while it runs; in Python, one after the other.

    Parameters
    ----------
    runs : int
        The study's number of runs.
    seed : int
        The study's seed.
    a, b : int
        The chunk's first run and its end.
    done : callable, optional
        Called with the number of runs done, as they complete in order.
    engine : str, optional
        One of :data:`omip.run.rti.ENGINES`; None: compiled where it can be
        (:func:`omip.run.sampled.engine`).

    Returns
    -------
    tuple of numpy.ndarray
        The final states and the per-run statistics, as :func:`monte_carlo_chunk`'s.
    """
    ts = sample_time()
    samples = round(DURATION / ts)
    w0, P, H, sensed = inputs(NMPC, runs, seed, a, b)
    mpc = Nmpc(Params.paper(), ts)
    how = sampled.engine(mpc.options, engine)
    t = ts * np.arange(samples)
    wheels = [signals().index(n) for n in wheel_names()]
    workers = len(os.sched_getaffinity(0)) if how == "compiled" else 1
    contexts: queue.SimpleQueue = queue.SimpleQueue()  # one per worker, built here, not racing
    for _ in range(workers if how == "compiled" else 0):
        contexts.put(rti.CompiledNmpc(mpc, (ts, 1), "paper"))

    def one(j: int) -> tuple[np.ndarray, tuple]:
        if how == "compiled":
            c = contexts.get()  # its guess is its own while it runs
            try:
                _, Y, last, code, _, _, final = rti.loop(
                    mpc, (ts, 1), "paper", w0[:, j], P[:, j], H[:, j], sensed(j, j + 1), t,
                    compiled_mpc=c)
            finally:
                contexts.put(c)
        else:
            mpc.reset()
            _, Y, last, code, _, _, final = sampled.nmpc_loop(
                mpc, (ts, 1), "paper", w0[:, j], P[:, j], H[:, j], sensed(j, j + 1), t)
        alive = last if code else samples
        return final, (code, alive * ts, np.abs(Y[wheels, :last + 1]).max())

    finals, info = np.empty((w0.shape[0], b - a)), np.empty((3, b - a))
    with ThreadPoolExecutor(workers) as pool:
        for j, (final, stats) in enumerate(pool.map(one, range(b - a))):
            finals[:, j] = final
            info[:, j] = stats
            if done is not None:
                done(j + 1)
    return finals, info
