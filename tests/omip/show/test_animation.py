"""The robot as a moving picture (``omip/show/animation.py``, ``omip animate``, ``--animate``)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image, ImageChops

import omip
from omip.cli import main
from omip.show import animation as A
from tests.values import no_hang


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    sim = omip.simulate(omip.Params.paper(), omip.Initial.paper(), controller="adaptive",
                        duration=2.0)
    path = tmp_path_factory.mktemp("anim") / "simulation.npz"
    A.save(sim, path)
    return path, sim


def test_a_stored_run_reads_back_as_it_was(stored):
    path, sim = stored
    run = A.load(path)
    assert np.array_equal(run.t, sim.t)
    assert all(np.array_equal(run.x[k], sim.x[k]) for k in sim.x)
    assert run.meta["wheel_angles_deg"] == [90.0, -30.0, 210.0]
    assert run.meta["L"] == sim.params.L


def test_the_gif_has_a_frame_per_tenth_of_a_second_and_the_robot_moves(stored, tmp_path):
    path, _ = stored
    times = A.frame_times(A.load(path), 10)
    np.testing.assert_allclose(times, np.arange(21) / 10, rtol=0, atol=1e-12)
    files = A.animate(A.load(path), tmp_path / "a.gif", fps=10)
    assert files[0] == tmp_path / "a.gif"
    with Image.open(files[0]) as im:
        assert im.n_frames == 21  # 0 to 2 s at 10 frames per second
        im.seek(0)
        first = im.convert("RGB")
        im.seek(20)
        last = im.convert("RGB")
    assert ImageChops.difference(first, last).getbbox() is not None  # the rod moved


def test_the_filmstrip_puts_the_frames_side_by_side(stored, tmp_path):
    path, _ = stored
    out = A.filmstrip(A.load(path), tmp_path / "f.png", frames=4)
    with Image.open(out) as im:
        width, height = im.size
    assert width > 3 * height


def test_a_file_others_can_write_is_not_loaded(stored, tmp_path):
    path, _ = stored
    mine = tmp_path / "s.npz"
    mine.write_bytes(path.read_bytes())
    mine.chmod(0o666)
    with pytest.raises(A.AnimationError, match="writable"):
        A.load(mine)


def test_anything_else_is_refused_in_one_line(stored, tmp_path):
    path, _ = stored
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(A.AnimationError, match="not a stored simulation"):
        A.load(bad)
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["x.alpha"] = arrays["x.alpha"].copy()
    arrays["x.alpha"][3] = np.nan  # no NaN reaches a picture
    nan = tmp_path / "nan.npz"
    np.savez(nan, **arrays)
    with pytest.raises(A.AnimationError, match="not finite"):
        A.load(nan)
    arrays["x.alpha"][3] = 0.0
    arrays["meta"] = np.frombuffer(b'{"format": 1, "L": -1}', dtype=np.uint8)
    np.savez(nan, **arrays)
    with pytest.raises(A.AnimationError, match="this version"):
        A.load(nan)
    with pytest.raises(A.AnimationError, match="fps"):
        A.animate(A.load(path), tmp_path / "x.gif", fps=0.5)


def test_the_command_writes_the_gif_and_the_filmstrip(stored, tmp_path, capsys):
    path, _ = stored
    assert main(["animate", str(path), "--out", str(tmp_path), "--fps", "5"]) == 0
    assert "animation.gif" in capsys.readouterr().out
    assert (tmp_path / "animation.gif").is_file()
    assert (tmp_path / "filmstrip.png").is_file()
    assert main(["animate", str(tmp_path / "none.npz")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_reproduce_animate_writes_a_20_s_run_under_5_mb(tmp_path):
    assert main(["reproduce", "--no-experiment", "--animate", "--out", str(tmp_path)]) == 0
    gif = tmp_path / "animation.gif"
    assert gif.stat().st_size < 5 * 2**20
    with Image.open(gif) as im:
        assert im.n_frames == 201
    assert (tmp_path / "filmstrip.png").is_file()
    assert A.load(tmp_path / "simulation.npz").t[-1] == pytest.approx(20.0)


def test_a_run_longer_than_the_frame_budget_is_drawn_at_a_lower_rate(tmp_path, monkeypatch):
    """--animate on a run with more frames than MAX_FRAMES at 10 fps: drawn with fewer frames
    a second, not refused after the work (which lost the report)."""
    monkeypatch.setattr(A, "MAX_FRAMES", 25)
    sim = omip.simulate(duration=5.0)  # 51 frames at 10 fps
    names = A.write(sim, tmp_path, drawn=True)
    assert "animation.gif" in names
    with Image.open(tmp_path / "animation.gif") as gif:
        assert 2 < gif.n_frames <= 25
    run = A.load(tmp_path / "simulation.npz")
    assert A.auto_fps(run) == pytest.approx(24 / 5.0)
    with pytest.raises(A.AnimationError, match="more than 25"):
        A.frame_times(run, 10.0)  # an explicit --fps is still held to the budget


def test_animate_checks_every_option_before_drawing(stored, tmp_path, capsys):
    code = main(["animate", str(stored[0]), "--out", str(tmp_path / "o"), "--frames", "20"])
    assert code == 2
    assert "frames 20: not in [2, 12]" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # nothing written, not even the GIF


def _arrays(stored) -> dict:
    with np.load(stored[0]) as data:
        return {k: data[k] for k in data.files}


def _hostile(kind: str, stored, tmp_path):
    """A damaged or hostile ``simulation.npz`` of one kind; the path."""
    import zipfile  # noqa: PLC0415

    out = tmp_path / f"{kind}.npz"
    good = stored[0].read_bytes()
    arrays = _arrays(stored)
    if kind == "empty":
        out.write_bytes(b"")
    elif kind == "truncated":
        out.write_bytes(good[: len(good) // 2])
    elif kind == "bad-crc":
        with zipfile.ZipFile(out, "w") as z:  # stored uncompressed, one byte changed after
            z.writestr("t.npy", b"x" * 10)
        raw = bytearray(out.read_bytes())
        raw[raw.index(b"x" * 10) + 3] ^= 1
        out.write_bytes(bytes(raw))
    elif kind == "deep-json":
        arrays["meta"] = np.frombuffer(b"[" * 100_000 + b"]" * 100_000, dtype=np.uint8)[:60_000]
        np.savez(out, **arrays)
    elif kind == "integer-states":
        arrays["x.alpha"] = arrays["x.alpha"].astype(np.int64)
        np.savez(out, **arrays)
    elif kind == "complex-states":
        arrays["x.alpha"] = arrays["x.alpha"] + 1j
        np.savez(out, **arrays)
    elif kind == "two-d":
        arrays["t"] = np.stack([arrays["t"], arrays["t"]])
        np.savez(out, **arrays)
    elif kind == "object-array":
        arrays["x.alpha"] = np.array([{"a": 1}] * 3, dtype=object)
        np.savez(out, **arrays)  # pickled: never loaded
    elif kind == "long-name":
        arrays["x." + "a" * 60_000] = arrays["t"]  # (a zip name holds at most 65,535)
        np.savez(out, **arrays)
    elif kind == "huge-header":
        # a 4 MB file whose header promises 4 GB of float64 (half a billion values)
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
            for name, value in arrays.items():
                if name != "t":
                    with z.open(f"{name}.npy", "w") as fh:
                        np.lib.format.write_array(fh, value)
            header = {"descr": "<f8", "fortran_order": False, "shape": (500_000_000,)}
            with z.open("t.npy", "w") as fh:
                np.lib.format.write_array_header_1_0(fh, header)
                fh.write(b"\0" * 4_000_000)
    return out


@pytest.mark.parametrize("kind", ["empty", "truncated", "bad-crc", "deep-json",
                                  "integer-states", "complex-states", "two-d", "object-array",
                                  "long-name", "huge-header"])
def test_a_damaged_or_hostile_stored_run_is_one_line(kind, stored, tmp_path, capsys):
    """Each refused in one line, without hanging (a 100,000-character name once did) or
    reading more than the file holds."""
    import resource  # noqa: PLC0415

    path = _hostile(kind, stored, tmp_path)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with no_hang(), pytest.raises(A.AnimationError) as err:
        A.load(path)
    assert "\n" not in str(err.value)
    assert len(str(err.value)) < 400
    grown_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024
    assert grown_mb < 200, grown_mb  # not the 4 GB a header promises
    capsys.readouterr()
    assert main(["animate", str(path), "--out", str(tmp_path / "gif")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def _synthetic(stored) -> A.Stored:
    """The stored run with the platform driven along a line and a wide reference, so that the
    path leaves the view in x and in y."""
    path, _ = stored
    run = A.load(path)
    t = run.t
    x = {**run.x, "x": 2.0 * t / t[-1], "y": -3.0 * (t / t[-1]) ** 2,
         "alpha": 0.3 * np.sin(3 * t), "beta": -0.2 * np.cos(2 * t), "psi": 0.7 * t}
    s = {**run.s, "x_ref": x["x"] + 1.5 * np.sin(5 * t), "y_ref": x["y"] - 1.5 * np.cos(4 * t)}
    return A.Stored(t, x, s, run.meta)


def _inside(u, v, box):
    x0, x1, y0, y1 = box
    return (u >= x0) & (u <= x1) & (v >= y0) & (v <= y1)


def test_a_drawn_frame_is_the_robot_in_view_with_the_visible_path(stored):
    """Frame by frame, from the artists: the rod is 2 l long along (tan alpha, tan beta, 1),
    the platform and the rod's tip are inside the view, the trace is exactly the past path
    inside the view and the dashed path the reference inside it, and the stamp is the label."""
    run = _synthetic(stored)
    _, scene = A._figure(run)
    state = A._at(run, A.frame_times(run, 10))
    clipped = []
    for k in range(0, len(state["t"]), 3):
        scene.draw(k, state, f"t = {state['t'][k]:.1f} s")
        x, y = state["x"][k], state["y"][k]
        (x0, x1), (y0, y1) = scene.ax.get_xlim(), scene.ax.get_ylim()
        assert x0 < x < x1
        assert y0 < y < y1
        rx, ry, rz = (np.asarray(v) for v in scene.rod_line.get_data_3d())
        tip = np.array([rx[1] - rx[0], ry[1] - ry[0], rz[1] - rz[0]])
        assert np.linalg.norm(tip) == pytest.approx(2 * run.meta["l"], rel=1e-12)
        d = np.array([np.tan(state["alpha"][k]), np.tan(state["beta"][k]), 1.0])
        np.testing.assert_allclose(tip / np.linalg.norm(tip), d / np.linalg.norm(d), atol=1e-12)
        for px, py in ((rx[1], ry[1]), *zip(*scene.disk.get_data_3d()[:2], strict=True)):
            assert x0 <= px <= x1
            assert y0 <= py <= y1
        past = run.t <= state["t"][k]
        box = (x0, x1, y0, y1)
        want = _inside(run.x["x"], run.x["y"], box) & past
        tx, ty, _ = scene.trace.get_data_3d()
        np.testing.assert_array_equal(tx, run.x["x"][want])
        np.testing.assert_array_equal(ty, run.x["y"][want])
        ref = _inside(run.s["x_ref"], run.s["y_ref"], box)
        clipped.append(0 < ref.sum() < ref.size)
        np.testing.assert_array_equal(scene.path.get_data_3d()[0], run.s["x_ref"][ref])
        assert scene.stamp.get_text() == f"t = {state['t'][k]:.1f} s"
    assert not want.all()  # the path has left the view by the end
    assert sum(clipped) >= 3  # frames where the reference is partly in view: a real clip
