"""The robot as a moving picture: a stored simulation drawn in 3-D, as a GIF, MP4 or filmstrip.

:func:`save` stores a :class:`omip.Simulation` as ``simulation.npz`` (times, every state and
signal by name, and what the drawing needs of the robot: its wheel angles, the wheel distance
``L`` and the rod's ``l``), without pickles; :func:`load` reads one back, only when the file
is the user's own and nobody else can write it or replace it (the artifacts' rule).
:func:`animate` draws the platform disk at its position and heading with its wheels at their
angles, the rod from the joint at the platform's centre (its direction from the two projection
angles: ``tan alpha`` and ``tan beta`` are its x and y slopes), the path the platform has
traced (and, dashed, the reference it follows when the run has one: ``omip track``) and a
time stamp, with the camera following the platform (the paper's loop lets it
drift for metres); it writes an animated GIF (Pillow), and an MP4 as well when ``ffmpeg`` is
installed. :func:`filmstrip` puts a few frames side by side in one PNG for reports.

The frames are at a fixed rate on the simulation's time (resampled from its step grid);
after an :class:`omip.run.simulation.Event` the picture stops where the run stopped.
"""

from __future__ import annotations

import json
import re
import shutil
import stat
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from omip.core import artifacts

__all__ = ["AnimationError", "Stored", "animate", "auto_fps", "check_frames", "filmstrip",
           "frame_times", "load", "save",
           "write"]

FORMAT = 1
MAX_FRAMES = 2000


class AnimationError(ValueError):
    """A stored simulation that cannot be read or drawn (one line, naming the file)."""


@dataclass(frozen=True)
class Stored:
    """A simulation as stored for drawing.

    Attributes
    ----------
    t : numpy.ndarray
        Times [s].
    x : dict
        Each closed-loop state on ``t``.
    s : dict
        Each signal on ``t``.
    meta : dict
        ``controller``, ``plant``, ``wheel_angles_deg``, ``L`` [m], ``l`` [m], ``event``.
    """

    t: np.ndarray
    x: dict
    s: dict
    meta: dict


def save(sim, path: Path) -> Path:
    """Store ``sim`` (a :class:`omip.Simulation`) for :func:`animate`.

    Parameters
    ----------
    sim : omip.Simulation
        The run.
    path : pathlib.Path
        The ``.npz`` file to write.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    robot = artifacts.robot()
    meta = {"format": FORMAT, "controller": sim.controller, "plant": sim.plant,
            "wheel_angles_deg": [float(a) for a in robot["wheels"]["angles_deg"]],
            "L": float(sim.params.L), "l": float(sim.params.l),
            "event": None if sim.event is None else sim.event.describe()}
    arrays = {"t": np.asarray(sim.t, dtype=float),
              **{f"x.{k}": np.asarray(v, dtype=float) for k, v in sim.x.items()},
              **{f"s.{k}": np.asarray(v, dtype=float) for k, v in sim.s.items()},
              "meta": np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)}
    path = Path(path)
    with path.open("wb") as fh:
        np.savez_compressed(fh, **arrays)
    return path


def load(path: Path) -> Stored:
    """A simulation stored by :func:`save`.

    Parameters
    ----------
    path : pathlib.Path
        The ``.npz`` file.

    Returns
    -------
    Stored
        The run.

    Raises
    ------
    AnimationError
        The file is missing, not the user's own or writable by others, or not a stored run.
    """
    path = Path(path)
    if not path.is_file():
        raise AnimationError(f"{path}: no such file")
    why = artifacts.untrusted(path, directory=False)
    folder = path.resolve().parent.stat()
    if not why and folder.st_mode & stat.S_IWOTH and not folder.st_mode & stat.S_ISVTX:
        why = "is in a directory anyone can write to"  # and so replace the file
    if why:
        raise AnimationError(f"{path}: {why}; not loaded")
    try:
        arrays = _members(path)
        meta = json.loads(arrays.pop("meta").tobytes().decode())
        t = arrays.pop("t")
    except AnimationError as err:
        raise AnimationError(f"{path}: not a stored simulation ({err})") from None
    except (KeyError, UnicodeDecodeError, ValueError, RecursionError) as err:
        reason = str(err).splitlines()[0] if str(err).strip() else type(err).__name__
        raise AnimationError(f"{path}: not a stored simulation ({reason[:120]})") from None
    x = {k[2:]: v for k, v in arrays.items() if k.startswith("x.")}
    s = {k[2:]: v for k, v in arrays.items() if k.startswith("s.")}
    if (not isinstance(meta, dict) or meta.get("format") != FORMAT
            or not {"x", "y", "alpha", "beta", "psi"} <= set(x) or not _meta_ok(meta)):
        raise AnimationError(f"{path}: not a stored simulation of this version")
    drawn = (*x.values(), *(s[k] for k in ("x_ref", "y_ref") if k in s))
    finite = (all(np.shape(v) == np.shape(t) for v in drawn)
              and all(np.all(np.isfinite(v)) for v in (t, *drawn)))
    if len(t) < 2 or not finite or np.any(np.diff(t) <= 0):
        raise AnimationError(f"{path}: times or states are not finite and increasing")
    return Stored(t=t, x=x, s=s, meta=meta)


MAX_MEMBERS = 256
"""At most this many arrays in a stored run (a run stores about 40)."""
MAX_SAMPLES = 20_000_000
"""At most this many samples per array (a day at 200 Hz)."""
MAX_META = 65_536
"""At most this many bytes of metadata."""
_MEMBER = re.compile(r"(meta|t|[xs]\.[A-Za-z_][A-Za-z0-9_]{0,63})\.npy")


def _members(path: Path) -> dict[str, np.ndarray]:
    """The arrays of a stored run, each checked before it is read.

    Each member's name, its array header (a 1-D, little-endian float64 array, or the
    metadata's bytes), and its size (the header's shape against the member's size in the
    archive, and the caps above) are checked first, so a hostile file neither allocates more
    than it holds nor draws a complex or integer array as something else.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            infos = archive.infolist()
            if len(infos) > MAX_MEMBERS:
                raise AnimationError(f"{len(infos)} arrays, more than {MAX_MEMBERS}")
            out = {}
            for info in infos:
                match = _MEMBER.fullmatch(info.filename)
                if match is None or match.group(1) in out:
                    raise AnimationError(f"an unexpected member {info.filename[:80]!r}")
                name = match.group(1)
                with archive.open(info) as fh:
                    version = np.lib.format.read_magic(fh)
                    readers = {(1, 0): np.lib.format.read_array_header_1_0,
                               (2, 0): np.lib.format.read_array_header_2_0}
                    if version not in readers:
                        raise AnimationError(f"{name}: array format {version}")
                    shape, fortran, dtype = readers[version](fh, max_header_size=1024)
                    want = np.dtype("u1") if name == "meta" else np.dtype("<f8")
                    cap = MAX_META if name == "meta" else MAX_SAMPLES
                    if dtype != want or len(shape) != 1 or fortran or shape[0] > cap:
                        raise AnimationError(f"{name}: {dtype}, shape {shape}; expected a "
                                             f"1-D {want} array of at most {cap} values")
                    body = info.file_size - fh.tell()
                    if body != shape[0] * want.itemsize:
                        raise AnimationError(f"{name}: {body} bytes for {shape[0]} values")
                    out[name] = np.frombuffer(fh.read(body), dtype=want).copy()
                    if out[name].size != shape[0]:
                        raise AnimationError(f"{name}: truncated")
            return out
    except AnimationError:
        raise
    except (OSError, EOFError, ValueError, zipfile.BadZipFile, zlib.error,
            NotImplementedError, RuntimeError) as err:
        reason = str(err).splitlines()[0] if str(err).strip() else type(err).__name__
        raise AnimationError(reason[:120]) from None


def _meta_ok(meta: dict) -> bool:
    """What the drawing reads of the metadata is there and sane."""
    def length(v) -> bool:
        return isinstance(v, (int, float)) and np.isfinite(v) and 0 < v < 100

    angles = meta.get("wheel_angles_deg")
    return (isinstance(meta.get("controller"), str) and isinstance(meta.get("plant"), str)
            and length(meta.get("L")) and length(meta.get("l")) and isinstance(angles, list)
            and 3 <= len(angles) <= 64
            and all(isinstance(a, (int, float)) and np.isfinite(a) for a in angles))


def frame_times(run: Stored, fps: float) -> np.ndarray:
    """The simulated times of the animation's frames: from the start, every ``1/fps`` s.

    Parameters
    ----------
    run : Stored
        The run.
    fps : float
        Frames per simulated second (1 to 60).

    Returns
    -------
    numpy.ndarray
        The times [s].
    """
    if not 1 <= fps <= 60:
        raise AnimationError(f"fps {fps}: not in [1, 60]")
    n = int(np.floor((run.t[-1] - run.t[0]) * fps)) + 1
    if n > MAX_FRAMES:
        raise AnimationError(f"{n} frames at {fps:g} fps: more than {MAX_FRAMES}; lower --fps")
    return run.t[0] + np.arange(n) / fps


def auto_fps(run: Stored) -> float:
    """Frames per simulated second for ``--animate``: 10, or fewer for a long run.

    Fewer where 10 would pass :data:`MAX_FRAMES`; the GIF then plays faster than the simulated
    time.

    Parameters
    ----------
    run : Stored
        The run.

    Returns
    -------
    float
        At most 10, and at most ``(MAX_FRAMES - 1)`` frames over the run's span.
    """
    span = float(run.t[-1] - run.t[0])
    return 10.0 if span <= 0 else min(10.0, (MAX_FRAMES - 1) / span)


def _at(run: Stored, times: np.ndarray) -> dict[str, np.ndarray]:
    return {"t": times, **{k: np.interp(times, run.t, run.x[k])
                           for k in ("x", "y", "alpha", "beta", "psi")}}


class _Scene:
    """One 3-D axes with the platform, its wheels, the rod, the path and the time."""

    def __init__(self, ax, run: Stored) -> None:
        self.ax, self.run = ax, run
        self.L, self.rod = run.meta["L"], 2 * run.meta["l"]
        self.span = 1.1 * max(self.L, self.rod)  # the camera follows the platform
        self.angles = np.radians(run.meta["wheel_angles_deg"])
        ax.set_zlim(0.0, 1.2 * self.rod)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("x [m]", fontsize=7)
        ax.set_ylabel("y [m]", fontsize=7)
        ax.tick_params(labelsize=6)
        (self.disk,) = ax.plot([], [], [], color="0.3", lw=1.5)
        self.wheels = [ax.plot([], [], [], color="tab:blue", lw=3)[0] for _ in self.angles]
        (self.rod_line,) = ax.plot([], [], [], color="tab:red", lw=2.5)
        (self.trace,) = ax.plot([], [], [], color="tab:green", lw=0.8)
        (self.path,) = ax.plot([], [], [], color="0.5", lw=0.8, ls="--")
        self.reference = (run.s["x_ref"], run.s["y_ref"]) if "x_ref" in run.s else None
        self.stamp = ax.text2D(0.02, 0.95, "", transform=ax.transAxes, fontsize=8)

    def draw(self, k: int, state: dict[str, np.ndarray], label: str) -> None:
        x, y, psi = state["x"][k], state["y"][k], state["psi"][k]
        self.ax.set_xlim(x - self.span, x + self.span)
        self.ax.set_ylim(y - self.span, y + self.span)
        ring = np.linspace(0, 2 * np.pi, 60)
        self.disk.set_data_3d(x + self.L * np.cos(ring), y + self.L * np.sin(ring),
                              np.zeros_like(ring))
        half = 0.25 * self.L
        for line, a in zip(self.wheels, self.angles, strict=True):
            c = np.array([np.cos(a + psi), np.sin(a + psi)])
            tangent = np.array([-c[1], c[0]])
            ends = np.array([x, y]) + self.L * c + np.outer([-half, half], tangent)
            line.set_data_3d(ends[:, 0], ends[:, 1], [0.0, 0.0])
        d = np.array([np.tan(state["alpha"][k]), np.tan(state["beta"][k]), 1.0])
        tip = np.array([x, y, 0.0]) + self.rod * d / np.linalg.norm(d)
        self.rod_line.set_data_3d([x, tip[0]], [y, tip[1]], [0.0, tip[2]])
        near = self.run.t <= state["t"][k]  # the whole path so far, clipped to the view
        px, py = self.run.x["x"][near], self.run.x["y"][near]
        keep = (np.abs(px - x) <= self.span) & (np.abs(py - y) <= self.span)
        self.trace.set_data_3d(px[keep], py[keep], np.zeros(int(keep.sum())))
        if self.reference is not None:  # the whole reference path, clipped to the view
            rx, ry = self.reference
            keep = (np.abs(rx - x) <= self.span) & (np.abs(ry - y) <= self.span)
            self.path.set_data_3d(rx[keep], ry[keep], np.zeros(int(keep.sum())))
        self.stamp.set_text(label)


def _figure(run: Stored, size: float = 4.0):
    fig = Figure(figsize=(size, size), layout="constrained")
    return fig, _Scene(fig.add_subplot(projection="3d"), run)


def animate(run: Stored, out: Path, fps: float | None = 10.0, dpi: int = 60) -> list[Path]:
    """Write the run as an animated GIF (``out``), and beside it an MP4 when ffmpeg is there.

    Parameters
    ----------
    run : Stored
        The run (:func:`load`, or :func:`save` then :func:`load`).
    out : pathlib.Path
        The ``.gif`` file.
    fps : float or None, optional
        Frames per simulated second (1 to 60), or None: :func:`auto_fps`'s, played at 10
        frames a second.
    dpi : int, optional
        Resolution of the 4-inch square frames.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter  # noqa: PLC0415

    if fps is None:  # as many frames as fit, played at 10 a second
        sample = auto_fps(run)
        times = run.t[0] + np.arange(int(np.floor((run.t[-1] - run.t[0]) * sample)) + 1) / sample
        fps = 10.0
    else:
        times = frame_times(run, fps)
    state = _at(run, times)
    fig, scene = _figure(run)
    title = f"{run.meta['controller']} on the {run.meta['plant']} plant"

    def frame(k: int):
        scene.draw(k, state, f"{title}\nt = {times[k]:5.2f} s")
        return []

    frame(0)  # lay the figure out once, at the first frame: the frames then keep one layout
    fig.draw_without_rendering()  # (and drawing them skips the layout, a third of the work)
    fig.set_layout_engine("none")
    anim = FuncAnimation(fig, frame, frames=len(times), blit=False)
    out = Path(out)
    anim.save(out, writer=PillowWriter(fps=fps), dpi=dpi)
    written = [out]
    if shutil.which("ffmpeg"):
        mp4 = out.with_suffix(".mp4")
        anim.save(mp4, writer=FFMpegWriter(fps=fps), dpi=dpi)
        written.append(mp4)
    return written


def check_frames(frames: int) -> None:
    """Refuse a filmstrip of other than 2 to 12 pictures.

    Parameters
    ----------
    frames : int
        The pictures asked for.

    Raises
    ------
    AnimationError
        When ``frames`` is not in [2, 12].
    """
    if not 2 <= frames <= 12:
        raise AnimationError(f"frames {frames}: not in [2, 12]")


def filmstrip(run: Stored, out: Path, frames: int = 5, dpi: int = 80) -> Path:
    """A row of ``frames`` evenly spaced pictures of the run in one PNG.

    Parameters
    ----------
    run : Stored
        The run.
    out : pathlib.Path
        The ``.png`` file.
    frames : int, optional
        How many pictures (2 to 12).
    dpi : int, optional
        Resolution.

    Returns
    -------
    pathlib.Path
        ``out``.
    """
    check_frames(frames)
    times = np.linspace(run.t[0], run.t[-1], frames)
    state = _at(run, times)
    fig = Figure(figsize=(2.4 * frames, 2.8), layout="constrained")
    for k in range(frames):
        scene = _Scene(fig.add_subplot(1, frames, k + 1, projection="3d"), run)
        scene.draw(k, state, f"t = {times[k]:.1f} s")
    fig.savefig(out, dpi=dpi)
    return Path(out)


def write(sim, out: Path, drawn: bool) -> list[str]:
    """Store ``sim`` as ``out/simulation.npz`` and, when ``drawn``, draw it there.

    What ``omip reproduce`` and ``omip track`` write for ``omip animate`` and ``--animate``.

    Parameters
    ----------
    sim : omip.Simulation
        The run.
    out : pathlib.Path
        The directory.
    drawn : bool
        Also write ``animation.gif`` (and ``.mp4`` with ffmpeg) and ``filmstrip.png``.

    Returns
    -------
    list of str
        The names of the pictures written (none unless ``drawn``).
    """
    stored = save(sim, Path(out) / "simulation.npz")
    if not drawn:
        return []
    run = load(stored)  # any length: the frame rate fits the run (auto_fps)
    names = [p.name for p in animate(run, Path(out) / "animation.gif", fps=None)]
    return [*names, filmstrip(run, Path(out) / "filmstrip.png").name]
