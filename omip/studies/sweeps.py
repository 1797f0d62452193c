"""Sweeps: many runs of the sampled robot in chunks, on this machine or on a Dask cluster.

A sweep is a :class:`SweepSpec`: for each controller, either a grid over two quantities
(initial conditions ``alpha0, beta0, alphadot0, betadot0`` or plant parameters ``l, M, m``;
the controller keeps the nominal model; no noise), or ``runs`` random scenarios (the Monte
Carlo study of :mod:`omip.studies.robustness`, run by run the same as ``omip compare``'s: plant
``l, M, m`` within +-50 %, sensor noise, angle bias, a command delay in half of the runs).
Its runs are cut into chunks; :func:`run_chunk` computes one chunk from the spec alone, and
every run's inputs (its grid point, its random draws and its noise) come from the run's index
and its own random stream, so the numbers do not depend on the chunking, the number of
workers or which worker ran what. Each run lasts 10 s at the Monte Carlo's period, with the
wheel forces saturated at 2 N and driven through the DC motors.

:func:`sweep` runs the chunks in a local thread pool, or as tasks on a ``dask.distributed``
cluster (``scheduler``); each worker compiles the batch kernel into its own cache (nothing
compiled crosses machines). The client writes each chunk as it arrives, as one Parquet file
(written aside, then renamed: a chunk file is whole or absent), beside ``sweep.json`` (the
spec); an interrupted sweep keeps every chunk written, and ``resume=True`` computes only the
missing ones. :func:`load` reads a sweep back, :func:`figures` draws a grid sweep per
controller.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import json
import logging
import os
import re
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from omip.core import artifacts
from omip.core.params import Initial, ParameterError, Params, check_named
from omip.model.controllers import CONTROLLERS
from omip.model.designs import gains_for
from omip.model.layout import param_layout, param_vector
from omip.run import batch
from omip.run.experiment import Hardware, sample_state
from omip.run.montecarlo import (
    CLASSES,
    DURATION,
    classes,
    draw_scenarios,
    monte_carlo_chunk,
    sample_time,
)

__all__ = ["CLASSES", "GRID_NAMES", "SweepError", "SweepSpec", "connect", "figures", "load",
           "run_chunk", "sweep"]

INITIAL_NAMES = ("alpha0", "beta0", "alphadot0", "betadot0")
PLANT_NAMES = ("l", "M", "m")
GRID_NAMES = INITIAL_NAMES + PLANT_NAMES
"""What a grid axis can be: an initial condition or a parameter of the plant."""
COLUMNS = ("run", "x", "y", "class", "t_alive", "peak_force", "final_alpha", "final_beta")
"""One row per run in every chunk file: the run's index, its grid point (grid sweeps) or its
``l`` and ``M`` factors (random sweeps), its class code (index in ``CLASSES``), the time it
stayed up [s], its peak |wheel force| [N] and its final angles [rad]."""
MAX_RUNS = 10_000_000
ADDRESS = re.compile(r"((tcp|tls|ws|wss|ucx)://)?[\w.\-]+:\d{1,5}|\[[0-9a-fA-F:]+\]:\d{1,5}")
"""A scheduler's address: ``[protocol://]host:port``."""
FORMAT = 1
CONNECT_DEADLINE = 10.0
"""Seconds :func:`connect` waits for a scheduler's answer, whatever the peer does."""


class SweepError(ValueError):
    """A sweep that cannot start: bad spec, a different sweep in the directory, no cluster."""


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep.

    Attributes
    ----------
    controllers : tuple of str
        Controllers, each of :data:`omip.model.controllers.CONTROLLERS`.
    x, y : tuple or None
        Grid axes ``(name, low, high, points)``, ``name`` in :data:`GRID_NAMES`; ``None`` for
        a random sweep. Run ``k`` of a grid is the point ``(k // points_y, k % points_y)``.
    runs : int
        Random scenarios per controller (random sweeps; a grid has ``points_x * points_y``).
    seed : int
        Seed of the random sweep's streams.
    chunk : int
        Runs per chunk (a task, and a file).
    kernel : str
        The batch kernel, one of :data:`omip.run.batch.KERNELS` (the numbers are each kernel's
        own, so a sweep is resumed only with its kernel); by default the fastest on this CPU
        (:func:`omip.run.batch.fastest_kernel`).
    """

    controllers: tuple[str, ...]
    x: tuple[str, float, float, int] | None = None
    y: tuple[str, float, float, int] | None = None
    runs: int = 0
    seed: int = 1
    chunk: int = 250
    kernel: str = field(default_factory=batch.fastest_kernel)

    @property
    def grid(self) -> bool:
        """Whether this is a grid sweep."""
        return self.x is not None

    @property
    def size(self) -> int:
        """Runs per controller."""
        return self.x[3] * self.y[3] if self.grid else self.runs

    def chunks(self) -> list[tuple[str, int, int]]:
        """The chunks of the sweep.

        Returns
        -------
        list of tuple
            ``(controller, first run, end)`` of every chunk, in order.
        """
        return [(c, a, min(a + self.chunk, self.size)) for c in self.controllers
                for a in range(0, self.size, self.chunk)]

    def to_json(self) -> dict:
        """The spec as JSON data.

        Returns
        -------
        dict
            What ``sweep.json`` holds.
        """
        return {"format": FORMAT, **asdict(self)}

    @classmethod
    def from_json(cls, data: dict) -> SweepSpec:
        """The spec of :meth:`to_json`'s data.

        Parameters
        ----------
        data : dict
            What :meth:`to_json` gave.

        Returns
        -------
        SweepSpec
            The spec.
        """
        return cls(controllers=tuple(data["controllers"]),
                   x=None if data["x"] is None else tuple(data["x"]),
                   y=None if data["y"] is None else tuple(data["y"]),
                   runs=int(data["runs"]), seed=int(data["seed"]), chunk=int(data["chunk"]),
                   kernel=str(data.get("kernel", "casadi")))

    def check(self) -> SweepSpec:
        """Check every field against its range.

        Returns
        -------
        SweepSpec
            The spec itself.

        Raises
        ------
        SweepError
            Naming the field and its range.
        """
        if not self.controllers:
            raise SweepError("no controller given")
        for c in self.controllers:
            if c not in CONTROLLERS:
                raise SweepError(f"controller {c!r}: not one of {', '.join(CONTROLLERS)}")
        if (self.x is None) != (self.y is None):
            raise SweepError("a grid needs two axes")
        if self.grid:
            for axis in (self.x, self.y):
                _check_axis(axis)
            if self.x[0] == self.y[0]:
                raise SweepError(f"both axes are {self.x[0]}")
        elif not 1 <= self.runs <= MAX_RUNS:
            raise SweepError(f"runs {self.runs}: not in [1, {MAX_RUNS}]")
        if not 1 <= self.chunk <= 100_000:
            raise SweepError(f"chunk {self.chunk}: not in [1, 100000]")
        if self.kernel not in batch.KERNELS:
            raise SweepError(f"kernel {self.kernel!r}: not one of {', '.join(batch.KERNELS)}")
        try:
            check_named("seed", self.seed)
        except ParameterError as err:
            raise SweepError(str(err)) from None
        return self


def _check_axis(axis: tuple) -> None:
    name, low, high, points = axis
    if name not in GRID_NAMES:
        raise SweepError(f"axis {name!r}: not one of {', '.join(GRID_NAMES)}")
    if not 2 <= int(points) <= 1000:
        raise SweepError(f"axis {name}: {points} points, not in [2, 1000]")
    if not low < high:
        raise SweepError(f"axis {name}: low {low} is not below high {high}")
    for value in (low, high):
        try:
            _initial({name: value}) if name in INITIAL_NAMES else Params.paper(**{name: value})
        except ParameterError as err:
            raise SweepError(f"axis {name}: {err}") from None


def _initial(values: dict) -> Initial:
    nominal = Params.paper()
    base = {"alpha0": 0.0, "beta0": 0.0, "lhat0": nominal.l}
    return Initial.paper(**{**base, **values})


def _axis(axis: tuple) -> np.ndarray:
    return np.linspace(float(axis[1]), float(axis[2]), int(axis[3]))


def _grid_inputs(spec: SweepSpec, controller: str, a: int, b: int):
    xs, ys = _axis(spec.x), _axis(spec.y)
    nominal = Params.paper()
    n = b - a
    w0 = np.empty((len(sample_state(_initial({}))), n))
    P = np.empty((param_layout().size, n))
    coords = np.empty((2, n))
    lqr = gains_for(controller, nominal)  # the controller keeps the nominal model
    for j, k in enumerate(range(a, b)):
        x, y = xs[k // len(ys)], ys[k % len(ys)]
        coords[:, j] = (x, y)
        values = {spec.x[0]: x, spec.y[0]: y}
        w0[:, j] = sample_state(_initial({name: v for name, v in values.items()
                                          if name in INITIAL_NAMES}))
        plant = nominal.with_(**{name: v for name, v in values.items() if name in PLANT_NAMES})
        P[:, j] = param_vector(plant, saturate=True, controller_params=nominal,
                               controller=controller, lqr=lqr, motors=True)
    H = np.repeat(np.array(Hardware().vector())[:, None], n, axis=1)
    samples = round(DURATION / sample_time())
    return coords, w0, P, H, np.zeros((2, n * samples))


def run_chunk(spec: dict, controller: str, a: int, b: int,
              tree: tuple[str, str] | None = None) -> dict[str, np.ndarray]:
    """Runs ``a..b-1`` of ``controller`` in the sweep ``spec`` (:meth:`SweepSpec.to_json`).

    A pure function of its arguments (what a Dask task runs): the same numbers wherever and
    in whatever chunks it runs.

    Parameters
    ----------
    spec : dict
        The sweep, as :meth:`SweepSpec.to_json` data.
    controller : str
        One of the spec's controllers.
    a, b : int
        The chunk's first run and its end.
    tree : tuple of str, optional
        The client's generated tree (:func:`omip.core.artifacts.tree`): a worker uses it too, and
        refuses to run on another.

    Returns
    -------
    dict
        :data:`COLUMNS` to arrays of ``b - a`` values.
    """
    if tree is not None:
        artifacts.ensure(tree)
    s = SweepSpec.from_json(spec)
    if s.grid:
        coords, w0, P, H, noise = _grid_inputs(s, controller, a, b)
        ts = sample_time()
        finals, info = batch.runner(controller, ts, round(DURATION / ts), s.kernel)(
            w0, P, H, noise, chunk_size=b - a)
    else:  # the Monte Carlo study's runs a..b-1, the same numbers as omip compare's
        coords = draw_scenarios(s.runs, s.seed).factors[a:b, :2].T
        finals, info = monte_carlo_chunk(controller, s.runs, s.seed, a, b, kernel=s.kernel)
    i = {n: j for j, n in enumerate(artifacts.state_order("closed_loop"))}
    return {"run": np.arange(a, b, dtype=np.int64), "x": coords[0], "y": coords[1],
            "class": classes(finals, info[0]).astype(np.int8), "t_alive": info[1].copy(),
            "peak_force": info[2].copy(), "final_alpha": finals[i["alpha"]].copy(),
            "final_beta": finals[i["beta"]].copy()}


def _chunk_path(out: Path, controller: str, a: int, b: int) -> Path:
    return out / "chunks" / controller / f"{a:09d}-{b:09d}.parquet"


def _sweep_digest(spec: SweepSpec) -> str:
    """What a chunk belongs to: the spec and the generated tree its numbers come from."""
    text = json.dumps(spec.to_json(), sort_keys=True) + " " + artifacts.tree()[1]
    return hashlib.sha256(text.encode()).hexdigest()


def _columns_digest(columns: dict[str, np.ndarray]) -> str:
    """SHA-256 of the columns' names, types and bytes, in :data:`COLUMNS`' order."""
    h = hashlib.sha256()
    for k in COLUMNS:
        a = np.ascontiguousarray(columns[k])
        h.update(f"{k}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _chunk_name(controller: str, a: int, b: int) -> str:
    return f"{controller} {a} {b}"


def _write_chunk(path: Path, digest: str, job: tuple[str, int, int],
                 columns: dict[str, np.ndarray]) -> None:
    """Write a chunk, tied to its sweep (``digest``) and itself, with its data's SHA-256."""
    import pyarrow as pa  # noqa: PLC0415 - the sweep extra
    import pyarrow.parquet as pq  # noqa: PLC0415

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    table = pa.table({k: columns[k] for k in COLUMNS})
    stored = {k: table.column(k).to_numpy() for k in COLUMNS}  # as a reader will see them
    table = table.replace_schema_metadata({"omip.sweep": digest,
                                           "omip.chunk": _chunk_name(*job),
                                           "omip.sha256": _columns_digest(stored)})
    pq.write_table(table, tmp, write_page_checksum=True)
    tmp.replace(path)  # atomic: a chunk file is whole or absent


def _read_chunk(path: Path, digest: str, job: tuple[str, int, int]
                ) -> dict[str, np.ndarray] | None:
    """The chunk's columns, or None when the file is absent, damaged, or not this chunk.

    Its recorded sweep, chunk and SHA-256 are checked, and Parquet's page checksums.
    """
    import pyarrow.parquet as pq  # noqa: PLC0415

    if not (path.exists() or path.is_symlink()):
        return None
    if path.is_symlink() or not path.is_file():
        raise SweepError(f"{path} is not a chunk file; remove it and resume")
    try:  # a damaged file can raise any of Arrow's errors: then it is computed again
        table = pq.read_table(path, page_checksum_verification=True)
        meta = {k.decode(errors="replace"): v.decode(errors="replace")
                for k, v in (table.schema.metadata or {}).items()}
        if meta.get("omip.sweep") != digest or meta.get("omip.chunk") != _chunk_name(*job):
            return None
        cols = {k: table.column(k).to_numpy() for k in COLUMNS}
    except Exception:
        return None
    if meta.get("omip.sha256") != _columns_digest(cols):
        return None
    _, a, b = job
    return cols if np.array_equal(cols["run"], np.arange(a, b)) else None


def _recorded(out: Path) -> SweepSpec:
    """The spec in ``out/sweep.json``."""
    try:
        return SweepSpec.from_json(json.loads((out / "sweep.json").read_text()))
    except (OSError, ValueError, KeyError, TypeError):
        raise SweepError(f"{out}: no sweep.json of a sweep there") from None


def _prepare(out: Path, spec: SweepSpec, resume: bool) -> None:
    record = out / "sweep.json"
    if record.is_file():
        if _recorded(out) != spec:
            raise SweepError(f"{out} holds a different sweep; use another --out")
        if not resume:
            raise SweepError(f"{out} holds this sweep already; add --resume to finish it")
    out.mkdir(parents=True, exist_ok=True)
    record.write_text(json.dumps(spec.to_json(), indent=2) + "\n")


class _Bar:
    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.done, self.enabled = total, 0, enabled and total > 0
        self.start = time.monotonic()

    def step(self, runs: int) -> None:
        self.done += runs
        if self.enabled:
            rate = self.done / max(time.monotonic() - self.start, 1e-9)
            print(f"\romip sweep [{'#' * (30 * self.done // self.total):<30}] "
                  f"{self.done}/{self.total} runs, {rate:.0f}/s", end="", file=sys.stderr,
                  flush=True)

    def close(self) -> None:
        if self.enabled:
            print(file=sys.stderr)


def _local(todo: Sequence[tuple[str, int, int]], spec: dict,
           workers: int) -> Iterator[tuple[tuple[str, int, int], dict]]:
    with ThreadPoolExecutor(max_workers=workers) as pool:  # ctypes releases the GIL
        futures = {pool.submit(run_chunk, spec, *job): job for job in todo}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()


def connect(address: str):
    """A ``distributed.Client`` of the scheduler at ``address``.

    Parameters
    ----------
    address : str
        The scheduler's address, e.g. ``tcp://10.0.0.5:8786``.

    Returns
    -------
    distributed.Client
        The connected client (close it when done).

    Raises
    ------
    SweepError
        One line: dask.distributed is not installed, or no scheduler answered at
        ``address`` within :data:`CONNECT_DEADLINE` (nothing there, another kind of
        service, a protocol without its setup).
    """
    try:
        from distributed import Client  # noqa: PLC0415 - the sweep extra
    except ImportError:
        raise SweepError("--scheduler needs dask.distributed: pip install 'omip[sweep]'"
                         ) from None
    if not ADDRESS.fullmatch(address.strip()):
        raise SweepError(f"--scheduler {address}: not an address like tcp://HOST:PORT")
    deadline = CONNECT_DEADLINE
    box: dict = {}
    abandoned = threading.Event()

    async def probe() -> None:  # an asynchronous client, closed whatever happens
        trial = Client(address.strip(), asynchronous=True, timeout=deadline / 2,
                       set_as_default=False)
        try:
            await trial
        finally:
            with contextlib.suppress(Exception):  # the first error is the one to tell
                await trial.close()

    def attempt() -> None:  # in a thread: a peer that never answers cannot hold the caller
        try:
            asyncio.run(probe())
            client = Client(address.strip(), timeout=deadline / 2, set_as_default=False)
        except BaseException as err:
            box["error"] = err
            return
        if abandoned.is_set():  # the caller gave up: close what was built late
            client.close()
        box["client"] = client

    quiet = logging.getLogger("distributed")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)  # its retries' logs: our one line says it
    try:
        worker = threading.Thread(target=attempt, name="omip-connect", daemon=True)
        worker.start()
        worker.join(deadline)
    finally:
        quiet.setLevel(level)
    if worker.is_alive():
        abandoned.set()
        raise SweepError(f"--scheduler {address}: no Dask scheduler answered within "
                         f"{deadline:g} s")
    if "error" in box:
        err = box["error"]
        reason = str(err).splitlines()[0] if str(err).strip() else type(err).__name__
        raise SweepError(f"--scheduler {address}: no Dask scheduler there ({reason})")
    return box["client"]


def _dask(todo: Sequence[tuple[str, int, int]], spec: dict,
          client) -> Iterator[tuple[tuple[str, int, int], dict]]:
    from distributed import as_completed as dask_completed  # noqa: PLC0415

    tree = artifacts.tree()  # every worker runs on the client's generated tree, or refuses
    futures = {client.submit(run_chunk, spec, *job, tree, pure=False, retries=3): job
               for job in todo}
    for fut in dask_completed(list(futures), loop=client.loop):  # this client, not a default
        try:
            columns = fut.result()
        except Exception as err:  # whatever failed there, one line here
            reason = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise SweepError(f"runs {futures[fut][1]}.. of {futures[fut][0]} failed on the "
                             f"cluster: {reason}") from None
        yield futures[fut], columns


def sweep(spec: SweepSpec, out: Path, *, scheduler: str | None = None, client=None,
          resume: bool = False, workers: int | None = None, progress: bool = False,
          done: Callable[[int], None] | None = None) -> dict:
    """Run a sweep into ``out`` (chunk files and ``sweep.json``).

    Parameters
    ----------
    spec : SweepSpec
        What to run.
    out : pathlib.Path
        The directory of the results.
    scheduler : str, optional
        A Dask scheduler's address: the chunks run there as tasks. Default: this machine.
    client : distributed.Client, optional
        An open client to use instead of ``scheduler``.
    resume : bool, optional
        Finish a sweep begun in ``out``: only the missing chunks run.
    workers : int, optional
        Threads of the local pool (default: the CPU count).
    progress : bool, optional
        A progress bar on stderr.
    done : callable, optional
        Called with the number of chunks written so far, after each one.

    Returns
    -------
    dict
        ``chunks`` (total), ``computed`` (this call), ``runs`` (all controllers).
    """
    spec = spec.check()
    out = Path(out)
    _prepare(out, spec, resume)
    digest = _sweep_digest(spec)
    todo = [job for job in spec.chunks()
            if _read_chunk(_chunk_path(out, *job), digest, job) is None]
    bar = _Bar(sum(b - a for _, a, b in todo), progress)
    data = spec.to_json()
    own = None
    if client is None and scheduler is not None:
        own = client = connect(scheduler)
    try:
        results = (_dask(todo, data, client) if client is not None
                   else _local(todo, data, workers or os.cpu_count() or 1))
        for count, ((controller, a, b), columns) in enumerate(results, start=1):
            _write_chunk(_chunk_path(out, controller, a, b), digest, (controller, a, b),
                         columns)
            bar.step(b - a)
            if done is not None:
                done(count)
    finally:
        bar.close()
        if own is not None:
            own.close()
    return {"chunks": len(spec.chunks()), "computed": len(todo),
            "runs": spec.size * len(spec.controllers)}


def load(out: Path) -> tuple[SweepSpec, dict[str, dict[str, np.ndarray]]]:
    """A finished sweep: its spec and, per controller, :data:`COLUMNS` over all its runs.

    Parameters
    ----------
    out : pathlib.Path
        The sweep's directory.

    Returns
    -------
    tuple
        ``(spec, {controller: columns})``.
    """
    out = Path(out)
    spec = _recorded(out)
    results, digest = {}, _sweep_digest(spec)
    for controller in spec.controllers:
        parts = []
        for c, a, b in spec.chunks():
            if c != controller:
                continue
            cols = _read_chunk(_chunk_path(out, c, a, b), digest, (c, a, b))
            if cols is None:
                raise SweepError(f"{out}: runs {a}..{b - 1} of {c} are missing; "
                                 "finish the sweep with --resume")
            parts.append(cols)
        results[controller] = {k: np.concatenate([p[k] for p in parts]) for k in COLUMNS}
    return spec, results


def figures(out: Path) -> list[str]:
    """The region-of-attraction image of a grid sweep: one panel per controller.

    Each grid point is coloured by the time the rod stayed up, with the boundary of the
    recovered runs outlined in white; written as ``roa.png`` in ``out``.

    Parameters
    ----------
    out : pathlib.Path
        The sweep's directory.

    Returns
    -------
    list of str
        The file names written.
    """
    spec, results = load(out)
    if not spec.grid:
        raise SweepError(f"{out}: a random sweep has no grid to draw")
    xs, ys = _axis(spec.x), _axis(spec.y)
    n = len(spec.controllers)
    fig = Figure(figsize=(3.6 * n + 1.2, 3.6), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    image = None
    for ax, controller in zip(axes, spec.controllers, strict=True):
        cols = results[controller]
        alive = cols["t_alive"].reshape(len(xs), len(ys)).T
        ok = (cols["class"] == CLASSES.index("ok")).reshape(len(xs), len(ys)).T
        if not np.all(np.isfinite(alive)):
            raise SweepError(f"{out}: non-finite times in {controller}'s results")
        image = ax.pcolormesh(xs, ys, alive, shading="nearest", vmin=0.0, vmax=DURATION,
                              cmap="viridis")
        ax.contour(xs, ys, ok.astype(float), levels=[0.5], colors="white", linewidths=1.2)
        ax.set_title(f"{controller}: {ok.mean():.0%} recovered", fontsize=9)
        ax.set_xlabel(spec.x[0])
        ax.set_ylabel(spec.y[0])
    fig.colorbar(image, ax=list(axes), label="time up [s] (white: recovered boundary)")
    fig.savefig(Path(out) / "roa.png", dpi=110)
    return ["roa.png"]
