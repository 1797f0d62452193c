"""Sweeps (``omip/studies/sweeps.py``, ``omip sweep``): chunked, resumable, the same numbers
locally and on a Dask cluster, whatever the chunking, the workers, or a worker killed mid-sweep."""

from __future__ import annotations

import os
import signal

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from omip.cli import main
from omip.run import montecarlo
from omip.studies import robustness
from omip.studies import sweeps as S

GRID = S.SweepSpec(controllers=("adaptive", "lqr"), x=("alpha0", -0.7, 0.7, 7),
                   y=("beta0", -0.7, 0.7, 5), chunk=6)


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[c][k], b[c][k])
                                        for c in a for k in S.COLUMNS)


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("grid")
    S.sweep(GRID, out, workers=1)
    return out, S.load(out)[1]


def test_a_grid_sweep_recovers_near_upright_and_not_far_from_it(grid_run):
    _, results = grid_run
    ok = S.CLASSES.index("ok")
    xs, ys = np.linspace(-0.7, 0.7, 7), np.linspace(-0.7, 0.7, 5)
    for cols in results.values():
        assert np.array_equal(cols["run"], np.arange(35))
        # run k is grid point (k // points_y, k % points_y): the figure's reshape relies on it
        assert np.array_equal(cols["x"], np.repeat(xs, 5))
        assert np.array_equal(cols["y"], np.tile(ys, 7))
        centre = (cols["x"] == 0.0) & (cols["y"] == 0.0)
        corner = (cols["x"] == -0.7) & (cols["y"] == -0.7)
        assert cols["class"][centre] == ok
        assert cols["class"][corner] != ok  # 0.7 rad in both planes is beyond 2 N of wheels
        assert cols["t_alive"][corner] < 10.0
        assert cols["peak_force"][corner] >= 2.0  # it failed against the wheels' 2 N


def test_the_numbers_do_not_depend_on_the_chunking_or_the_threads(grid_run, tmp_path):
    _, results = grid_run
    other = S.SweepSpec(**{**GRID.__dict__, "chunk": 35})
    S.sweep(other, tmp_path, workers=2)
    assert _same(S.load(tmp_path)[1], results)


def test_resume_computes_only_the_missing_chunks(grid_run, tmp_path):
    _, results = grid_run
    S.sweep(GRID, tmp_path, workers=2)
    files = sorted((tmp_path / "chunks").rglob("*.parquet"))
    assert len(files) == len(GRID.chunks()) == 2 * 6
    files[0].unlink()                           # lost
    files[3].write_bytes(files[3].read_bytes()[:40])  # truncated by a crash
    files[2].write_bytes(files[1].read_bytes())  # whole, but another chunk's runs
    files[5].write_bytes(files[4].read_bytes())  # the last chunk: 5 runs, not 6
    pq.write_table(pa.table({"run": np.arange(6)}), files[6])  # lqr's first, columns missing
    with pytest.raises(S.SweepError, match="missing"):
        S.load(tmp_path)
    with pytest.raises(S.SweepError, match="--resume"):
        S.sweep(GRID, tmp_path)
    done = S.sweep(GRID, tmp_path, resume=True)
    assert done["computed"] == 5
    assert _same(S.load(tmp_path)[1], results)


def test_a_chunk_of_another_sweep_is_recomputed_not_kept(grid_run, tmp_path):
    """A chunk copied from a sweep with a wider axis has the right columns and run indices,
    and another sweep's numbers: its recorded sweep digest sends it back to be computed."""
    _, results = grid_run
    wider = S.SweepSpec(**{**GRID.__dict__, "x": ("alpha0", -0.9, 0.9, 7)})
    S.sweep(wider, tmp_path / "wider", workers=2)
    S.sweep(GRID, tmp_path / "mine", workers=2)
    name = "chunks/adaptive/000000006-000000012.parquet"
    (tmp_path / "mine" / name).write_bytes((tmp_path / "wider" / name).read_bytes())
    assert S.sweep(GRID, tmp_path / "mine", resume=True)["computed"] == 1
    assert _same(S.load(tmp_path / "mine")[1], results)


def test_another_controllers_chunk_of_the_same_runs_is_recomputed(grid_run, tmp_path):
    """The same sweep, the same runs, another controller's numbers: the chunk's recorded
    identity sends it back."""
    _, results = grid_run
    S.sweep(GRID, tmp_path, workers=2)
    name = "000000006-000000012.parquet"
    chunks = tmp_path / "chunks"
    (chunks / "lqr" / name).write_bytes((chunks / "adaptive" / name).read_bytes())
    assert S.sweep(GRID, tmp_path, resume=True)["computed"] == 1
    assert _same(S.load(tmp_path)[1], results)


def test_a_chunk_whose_numbers_are_not_its_recorded_ones_is_recomputed(grid_run, tmp_path):
    """A chunk rewritten with one value changed and its metadata kept (Parquet's own page
    checksums are then right): the SHA-256 of its columns does not match."""
    _, results = grid_run
    S.sweep(GRID, tmp_path, workers=2)
    path = tmp_path / "chunks" / "lqr" / "000000006-000000012.parquet"
    table = pq.read_table(path)
    alive = table.column("t_alive").to_numpy().copy()
    alive[2] += 1.0
    changed = table.set_column(table.column_names.index("t_alive"), "t_alive", pa.array(alive))
    pq.write_table(changed.replace_schema_metadata(table.schema.metadata), path,
                   write_page_checksum=True)
    assert S.sweep(GRID, tmp_path, resume=True)["computed"] == 1
    assert _same(S.load(tmp_path)[1], results)


def test_a_chunk_whose_runs_are_not_its_own_is_recomputed(grid_run, tmp_path):
    """Recorded as this chunk of this sweep, with a right checksum, but holding other runs
    (what a writer's bug would leave): its run indices send it back."""
    _, results = grid_run
    S.sweep(GRID, tmp_path, workers=2)
    job = ("lqr", 6, 12)
    path = tmp_path / "chunks" / "lqr" / "000000006-000000012.parquet"
    other = S._read_chunk(tmp_path / "chunks" / "lqr" / "000000000-000000006.parquet",
                          S._sweep_digest(GRID), ("lqr", 0, 6))
    S._write_chunk(path, S._sweep_digest(GRID), job, other)
    assert S.sweep(GRID, tmp_path, resume=True)["computed"] == 1
    assert _same(S.load(tmp_path)[1], results)


def test_no_bit_flip_in_a_chunk_is_kept_with_changed_values(grid_run, tmp_path):
    """Flip single bits all over a chunk file: each read gives the chunk's own numbers, or
    nothing (then it is recomputed); never other numbers."""
    out, _ = grid_run
    job = ("lqr", 6, 12)
    path = out / "chunks" / "lqr" / "000000006-000000012.parquet"
    digest = S._sweep_digest(GRID)
    want = S._read_chunk(path, digest, job)
    assert want is not None
    data = path.read_bytes()
    rng = np.random.default_rng(41)
    kept = 0
    for bit in rng.choice(8 * len(data), size=300, replace=False):
        flipped = bytearray(data)
        flipped[bit // 8] ^= 1 << (bit % 8)
        target = tmp_path / "flipped.parquet"
        target.write_bytes(bytes(flipped))
        got = S._read_chunk(target, digest, job)
        if got is not None:
            kept += 1
            assert all(np.array_equal(got[k], want[k]) for k in S.COLUMNS), bit
    assert kept < 300  # the flips that matter are refused


def test_a_chunk_replaced_by_a_directory_is_one_line_on_resume(tmp_path, capsys):
    S.sweep(GRID, tmp_path, workers=2)
    chunk = tmp_path / "chunks" / "lqr" / "000000000-000000006.parquet"
    chunk.unlink()
    chunk.mkdir()
    with pytest.raises(S.SweepError, match="is not a chunk file"):
        S.sweep(GRID, tmp_path, resume=True)
    argv = ["sweep", "--controller", "adaptive", "--controller", "lqr", "--grid",
            "alpha0:-0.7:0.7:7", "beta0:-0.7:0.7:5", "--chunk", "6", "--out", str(tmp_path),
            "--resume", "--no-progress"]
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "is not a chunk file" in err


def test_a_different_sweep_in_the_directory_is_refused(grid_run):
    out, _ = grid_run
    with pytest.raises(S.SweepError, match="different sweep"):
        S.sweep(S.SweepSpec(**{**GRID.__dict__, "chunk": 5}), out, resume=True)


def test_a_random_sweep_is_the_monte_carlo_of_compare(tmp_path):
    spec = S.SweepSpec(controllers=("adaptive",), runs=60, seed=4, chunk=25)
    S.sweep(spec, tmp_path)
    cols = S.load(tmp_path)[1]["adaptive"]
    mc = robustness.monte_carlo("adaptive", runs=60, seed=4)
    counts = {c: int(np.sum(cols["class"] == k)) for k, c in enumerate(S.CLASSES)}
    assert counts == mc["counts"]
    assert float(np.median(cols["peak_force"])) == mc["median_peak_force"]
    draws = montecarlo.draw_scenarios(60, 4)
    assert np.array_equal(cols["x"], draws.factors[:, 0])


@pytest.mark.parametrize(("bad", "match"), [
    ({"controllers": ()}, "no controller"),
    ({"controllers": ("pid",)}, "pid"),
    ({"x": ("gamma0", 0, 1, 3)}, "gamma0"),
    ({"x": ("alpha0", 1, 0, 3)}, "not below"),
    ({"x": ("alpha0", -2, 0, 3)}, "alpha0"),
    ({"y": ("alpha0", -1, 0, 3)}, "both axes"),
    ({"x": ("alpha0", -1, 0, 1)}, "points"),
    ({"chunk": 0}, "chunk"),
])
def test_a_bad_spec_names_what_is_wrong(bad, match):
    with pytest.raises(S.SweepError, match=match):
        S.SweepSpec(**{**GRID.__dict__, **bad}).check()


def test_the_figure_is_drawn_from_the_stored_results(grid_run, monkeypatch):
    """One panel per controller, titled with its share recovered (the stored results'), each
    drawn about square (the grid's two axes at one scale), beside one colour bar."""
    out, results = grid_run
    drawn = []
    real = S.Figure.savefig

    def keep(fig, *args, **kwargs):
        drawn.append(fig)
        return real(fig, *args, **kwargs)

    monkeypatch.setattr(S.Figure, "savefig", keep)
    assert S.figures(out) == ["roa.png"]
    assert (out / "roa.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (fig,) = drawn
    width, height = fig.get_size_inches()
    panels = [ax for ax in fig.get_axes() if ax.get_title()]
    assert [ax.get_title().split(":")[0] for ax in panels] == list(GRID.controllers)
    for ax, c in zip(panels, GRID.controllers, strict=True):
        ok = np.mean(results[c]["class"] == S.CLASSES.index("ok"))
        assert ax.get_title() == f"{c}: {ok:.0%} recovered"
        box = ax.get_position()
        assert 0.85 < (box.width * width) / (box.height * height) < 1.15, c
    assert len(fig.get_axes()) == len(panels) + 1  # the colour bar


def test_the_command_writes_the_sweep_and_its_figure(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["sweep", "--grid", "alpha0:-0.5:0.5:3", "beta0:-0.5:0.5:3", "--controller",
                 "lqr", "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "lqr:" in text
    assert "roa.png" in text
    assert (out / "roa.png").is_file()
    assert main(["sweep", "--grid", "alpha0:-0.5:0.5:3", "beta0:-0.5:0.5:3", "--controller",
                 "lqr", "--out", str(out), "--no-progress", "--resume"]) == 0
    assert "0 of 1 chunks computed now" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [
    ["sweep", "--random", "10", "--scheduler", "nonsense"],
    ["sweep", "--random", "10", "--scheduler", "tcp://127.0.0.1:1"],
    ["compare", "--scheduler", "tcp://x"],
    ["sweep", "--grid", "alpha0:0:1", "beta0:0:1:3"],
    ["sweep", "--random", "0"],
])
def test_bad_input_is_one_line_and_exit_2(argv, tmp_path, capsys):
    try:
        code = main([*argv, "--out", str(tmp_path / "o")])
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert "error" in err
    assert "Traceback" not in err


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c, \
            distributed.Client(c) as client:
        yield client


@pytest.mark.slow
def test_on_a_dask_cluster_the_numbers_are_the_local_ones(cluster, grid_run, tmp_path):
    _, results = grid_run
    S.sweep(GRID, tmp_path, client=cluster)
    assert _same(S.load(tmp_path)[1], results)
    mc = robustness.monte_carlo("lqr", runs=300, seed=2, client=cluster)
    assert mc == robustness.monte_carlo("lqr", runs=300, seed=2)
    nmpc = robustness.monte_carlo("nmpc", runs=300, seed=2, client=cluster, first=2)
    assert nmpc == robustness.monte_carlo("nmpc", runs=300, seed=2, first=2)


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_loses_nothing(cluster, tmp_path):
    spec = S.SweepSpec(controllers=("adaptive", "lqr"), x=("alpha0", -0.6, 0.6, 8),
                       y=("beta0", -0.6, 0.6, 8), chunk=4)
    pids = list(cluster.run(os.getpid).values())
    assert len(pids) == 2
    killed = []

    def done(count: int) -> None:
        if count == 3 and not killed:
            os.kill(pids[0], signal.SIGKILL)  # the nanny restarts it; its tasks run again
            killed.append(pids[0])

    S.sweep(spec, tmp_path / "dask", client=cluster, done=done)
    assert killed
    got = S.load(tmp_path / "dask")[1]
    for cols in got.values():
        assert np.array_equal(cols["run"], np.arange(64))  # every run exactly once
    S.sweep(spec, tmp_path / "local", workers=1)
    assert _same(got, S.load(tmp_path / "local")[1])


def test_a_task_on_another_generated_tree_refuses(tmp_path):
    """A worker runs on the client's generated tree, or not at all."""
    from omip.core import artifacts  # noqa: PLC0415

    path, digest = artifacts.tree()
    with pytest.raises(artifacts.ArtifactError, match="not the caller's"):
        S.run_chunk(GRID.to_json(), "lqr", 0, 2, tree=(path, "0" * 64))
    with pytest.raises(artifacts.ArtifactError):
        S.run_chunk(GRID.to_json(), "lqr", 0, 2, tree=(str(tmp_path), digest))
    artifacts.use(None)
    cols = S.run_chunk(GRID.to_json(), "lqr", 0, 2, tree=(path, digest))
    assert np.array_equal(cols["run"], [0, 1])


def test_a_sweeps_default_kernel_is_the_fastest_this_cpu_runs():
    assert S.SweepSpec(controllers=("lqr",), runs=4).kernel == S.batch.fastest_kernel()
    assert S.batch.fastest_kernel() == ("simd" if S.batch.simd.best_lanes() > 1 else "casadi")


def test_a_sweep_with_the_simd_kernel_is_resumed_only_with_it(tmp_path):
    spec = S.SweepSpec(controllers=("lqr",), runs=40, seed=3, chunk=20, kernel="simd")
    S.sweep(spec, tmp_path, workers=1)
    _, got = S.load(tmp_path)
    want = robustness.monte_carlo("lqr", runs=40, seed=3, kernel="simd")
    ok = S.CLASSES.index("ok")
    assert int(np.sum(got["lqr"]["class"] != ok)) == len(want["failed_runs"])
    with pytest.raises(S.SweepError):
        S.sweep(S.SweepSpec(controllers=("lqr",), runs=40, seed=3, chunk=20, kernel="casadi"),
                tmp_path, resume=True)
    with pytest.raises(S.SweepError, match="kernel 'gpu': not one of casadi, simd"):
        S.SweepSpec(controllers=("lqr",), runs=40, kernel="gpu").check()
