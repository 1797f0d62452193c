"""The generated artifacts the runtime reads: ``manifest.json`` and the CasADi functions.

The runtime never imports sympy. It finds ``generated/`` next to the package in a source
checkout, or ``omip/_generated`` in an installed wheel, or the directory named by the
environment variable ``OMIP_GENERATED``, or the tree chosen by :func:`use` (a robot of one's
own: ``python -m derive generate --robot FILE --out DIR``, then ``use(DIR)`` or
``omip ... --generated DIR``). The manifest is checked against the SHA-256 in
``manifest.sha256`` (outside the manifest, so an edit of the manifest cannot also fix its
digest), and every CasADi file against the SHA-256 in the manifest before it is loaded: a
hand-edited or stale file is refused. A generated tree, like a Python package, is code: every
file read must be a regular file (not a symbolic link) of the current user, writable by no
one else, and checked on the open file; a CasADi function must be one plain SX function (no
``External``, no just-in-time compilation), checked on the hashed bytes, which are then the
ones deserialized. Every problem with the artifacts is one
:class:`ArtifactError` with a one-line message.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import stat
from collections.abc import Callable
from functools import cache, lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["ArtifactError", "cached", "function", "generated_dir", "manifest", "ranges",
           "robot", "robot_line", "scenario", "state_order", "use", "wheel_count"]


class ArtifactError(RuntimeError):
    """``generated/`` is missing, incomplete or does not match its manifest."""


def untrusted(path: Path, *, directory: bool) -> str:
    """Why ``path`` may not be trusted (``""`` when it may): kind, owner, write permissions.

    Parameters
    ----------
    path : pathlib.Path
        A file or directory to load from.
    directory : bool
        Whether it must be a directory (else a regular file); a symbolic link is neither.

    Returns
    -------
    str
        The reason, e.g. ``"is writable by group or others"``; empty when it is ours.
    """
    try:
        st = path.lstat()
    except OSError as exc:
        return f"cannot be read ({exc.strerror})"
    return _untrusted_stat(st, directory)


def _untrusted_stat(st: os.stat_result, directory: bool) -> str:
    """:func:`untrusted` of a file's status (of an open file: no race with its path)."""
    kind_ok = stat.S_ISDIR(st.st_mode) if directory else stat.S_ISREG(st.st_mode)
    if not kind_ok:
        return "is not a directory" if directory else "is not a regular file"
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        return f"is owned by uid {st.st_uid}, not by you (uid {os.getuid()})"
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return "is writable by group or others"
    return ""


_CHOSEN: list[Path] = []
_CACHES: list = []
_SWITCHES = [0]
"""How often :func:`use` began or ended switching the tree (odd while it switches): a read
that fails across a change of it failed because of the switch, not because of the tree."""


def cached(fn: Callable | None = None, *, maxsize: int | None = None) -> Callable:
    """:func:`functools.cache`, cleared when :func:`use` switches the generated tree.

    Parameters
    ----------
    fn : callable, optional
        A function of the artifacts (it reads the manifest or a generated function). Without
        it, the decorator with ``maxsize``.
    maxsize : int, optional
        Keep only the most recent ``maxsize`` results (:func:`functools.lru_cache`); default
        all of them.

    Returns
    -------
    callable
        The cached function (or the decorator that makes it).
    """
    if fn is None:
        return lambda f: cached(f, maxsize=maxsize)
    wrapped = cache(fn) if maxsize is None else lru_cache(maxsize)(fn)
    _CACHES.append(wrapped)
    return wrapped


def use(path: Path | str | None) -> Path | None:
    """Read the generated tree in ``path`` from now on (``None``: the default again).

    Every cache of the artifacts is cleared, so nothing of the previous tree is reused. The
    choice is process-wide, like the working directory: switch trees only while no other
    thread is running a simulation or a study: those read the tree as they go, and a read
    that a switch broke fails with an :class:`ArtifactError` that says so (not a false hash
    alarm). For several robots at once, use one process per tree (``--generated DIR``, or a
    Dask task, which calls :func:`ensure`).

    Parameters
    ----------
    path : pathlib.Path or str or None
        A directory written by ``python -m derive generate --out DIR``.

    Returns
    -------
    pathlib.Path or None
        The directory now in use.

    Raises
    ------
    ArtifactError
        When ``path`` holds no ``manifest.json``, or when the tree, its ``casadi/``, its
        manifest or the manifest's digest is not the current user's or others can write it
        (the files are then checked against the manifest's hashes as they are loaded).
    """
    chosen = None if path is None else Path(path).resolve()
    if chosen is not None and not (chosen / "manifest.json").is_file():
        raise ArtifactError(f"{chosen} holds no manifest.json; write a generated tree there "
                            "with `python -m derive generate --robot FILE --out DIR`")
    if chosen is not None:
        _check_trusted(chosen)
    _SWITCHES[0] += 1
    try:
        _CHOSEN[:] = [] if chosen is None else [chosen]
        for fn in _CACHES:
            fn.cache_clear()
    finally:
        _SWITCHES[0] += 1
    return chosen


def _check_trusted(tree_dir: Path) -> None:
    """Refuse a tree that is not the current user's alone.

    Another user's tree could hold any code: a generated tree, like a Python package, is code.
    """
    for part, is_dir in ((tree_dir, True), (tree_dir / "casadi", True),
                         (tree_dir / "manifest.json", False), (tree_dir / DIGEST, False)):
        problem = untrusted(part, directory=is_dir)
        if problem:
            raise ArtifactError(f"refusing the generated tree {tree_dir}: {part.name} "
                                f"{problem}")


_TRUSTED_ENV: dict[str, Path] = {}
"""``$OMIP_GENERATED`` values already checked by :func:`_check_trusted` in this process."""


def generated_dir() -> Path:
    """Directory holding ``manifest.json`` and ``casadi/``.

    The tree chosen by :func:`use`, else ``$OMIP_GENERATED`` (refused, as by :func:`use`,
    unless it is the current user's and nobody else can write it), else the wheel's copy
    (``omip/_generated``) when installed, else the checkout's ``generated/``.

    Returns
    -------
    pathlib.Path
        The directory of the generated artifacts.

    Raises
    ------
    ArtifactError
        When no tree is found, or ``$OMIP_GENERATED`` names one that is not trusted.
    """
    if _CHOSEN:
        return _CHOSEN[0]
    here = Path(__file__).resolve().parents[1]  # the omip package (this is omip/core/)
    env = os.environ.get("OMIP_GENERATED")
    if env and env in _TRUSTED_ENV:
        return _TRUSTED_ENV[env]
    if env and (Path(env) / "manifest.json").is_file():  # the same trust rule as use()
        chosen = Path(env).resolve()
        _check_trusted(chosen)
        _TRUSTED_ENV[env] = chosen
        return chosen
    candidates = [Path(env)] if env else [here / "_generated", here.parent / "generated"]
    for path in candidates:
        if (path / "manifest.json").is_file():
            return path
    raise ArtifactError("generated artifacts not found in " + ", ".join(map(str, candidates))
                        + "; run `python3 dev.py generate` in the source tree")


DIGEST = "manifest.sha256"
"""The manifest's SHA-256, written by the generator beside it."""


def _read(path: Path) -> bytes:
    """The bytes of a generated file, checked on the open file (no race with its path).

    The file must not be a symbolic link, must be the user's own and writable by no one else.
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError as exc:
        if Path(path).is_symlink():
            raise ArtifactError(f"refusing {path}: it is a symbolic link (a generated tree, "
                                "like a Python package, is code)") from None
        raise ArtifactError(f"cannot read {path}: {exc.strerror}; regenerate with "
                            "`python3 dev.py generate`") from None
    with os.fdopen(fd, "rb") as handle:
        problem = _untrusted_stat(os.fstat(handle.fileno()), directory=False)
        if problem:
            raise ArtifactError(f"refusing {path}: it {problem} (a generated tree, like a "
                                "Python package, is code)")
        return handle.read()


_NOT_PLAIN = (b"External", b"DllLibrary", b"Importer", b"MXFunction", b"Jit", b"Compiler")
"""Class names in a serialized CasADi function that load or run code besides the
expression graph (a shared library, a compiler): none of them is what the generator
writes."""
_JIT_MARK = b"\x06\x00\x00\x00source"
"""The option ``jit_serialize = "source"`` of a serialized function; the byte two before it
is its ``jit`` flag (casadi is pinned; ``tests/omip/core/test_artifacts.py`` holds it)."""


def _plain_sx(data: bytes, path: Path) -> None:
    """Refuse a serialized function that is not one plain SX function without JIT.

    Checked on the bytes, before CasADi deserializes them: deserializing an ``External``
    opens the shared library it names, and a JIT function runs a compiler.
    """
    raw = data.strip()
    letters = raw.translate(None, b"abcdefghijklmnop")  # CasADi's encoding: a nibble a letter
    codes = np.frombuffer(raw[:len(raw) - len(raw) % 2], dtype=np.uint8).astype(np.int16) - 97
    stream = (codes[0::2] | codes[1::2] << 4).astype(np.uint8).tobytes()
    marks = [m.start() for m in re.finditer(re.escape(_JIT_MARK), stream)]
    problem = ("is not a serialized CasADi function" if not raw or letters or len(raw) % 2 else
               "loads code besides its expressions" if any(n in stream for n in _NOT_PLAIN)
               else "is not one SX function" if stream.count(b"SXFunction") != 1
               else "asks for just-in-time compilation" if len(marks) != 1
               or stream[marks[0] - 2] != 0 else "")
    if problem:
        raise ArtifactError(f"refusing {path}: it {problem} (the generator writes plain SX "
                            "functions only)")


def tree() -> tuple[str, str]:
    """The generated tree in use: its directory and its manifest's SHA-256 (verified).

    What a task on another process or machine needs to use the same tree (:func:`ensure`).

    Returns
    -------
    tuple of str
        ``(directory, digest)``.
    """
    manifest()  # verifies the digest against the manifest's bytes
    record = _read(generated_dir() / DIGEST).decode(errors="replace").strip().splitlines()
    return str(generated_dir()), record[-1].split()[0]


def ensure(wanted: tuple[str, str]) -> None:
    """Use the generated tree ``wanted`` (:func:`tree` of the caller) in this process.

    Parameters
    ----------
    wanted : tuple of str
        ``(directory, digest)``.

    Raises
    ------
    ArtifactError
        When that directory is not a trusted tree here, or its manifest is not the caller's.
    """
    path, digest = wanted
    if str(generated_dir()) != path:
        use(path)
    here = tree()
    if here[1] != digest:
        raise ArtifactError(f"the generated tree {path} here is not the caller's (manifest "
                            f"SHA-256 {here[1][:12]}... against {digest[:12]}...)")


@cached
def manifest() -> dict:
    """The generator's manifest (ports, units, state orderings, scenario, hashes), verified.

    Returns
    -------
    dict
        The parsed ``manifest.json``, after its SHA-256 matched ``manifest.sha256``.

    Raises
    ------
    ArtifactError
        When the file is missing, edited by hand or not valid JSON.
    """
    base = generated_dir()
    data = _read(base / "manifest.json")
    record = _read(base / DIGEST).decode(errors="replace").strip().splitlines()
    want = record[-1].split()[0] if record and record[-1].split() else ""
    if hashlib.sha256(data).hexdigest() != want:
        raise ArtifactError(f"{base / 'manifest.json'} does not match {DIGEST} (edited by "
                            "hand?); regenerate it with `python3 dev.py generate`")
    try:
        return json.loads(data)
    except ValueError as exc:
        raise ArtifactError(f"{base / 'manifest.json'} is not valid JSON ({exc})") from None


def text(relative: str) -> str:
    """A generated file's text (``relative`` to the tree, e.g. ``"c/omip_internal.h"``), checked.

    Parameters
    ----------
    relative : str
        A key of the manifest's ``files``.

    Returns
    -------
    str
        The file's text, after its SHA-256 matched the manifest's.

    Raises
    ------
    ArtifactError
        For a file the manifest does not list or whose bytes do not match.
    """
    if relative not in manifest()["files"]:
        raise ArtifactError(f"no generated file {relative!r} in the manifest")
    return _checked(relative).decode()


def _checked(relative: str) -> bytes:
    """The bytes of a generated file, after they matched the manifest's SHA-256.

    A read that fails while :func:`use` switches the tree says so.
    """
    switches = _SWITCHES[0]
    try:
        path = generated_dir() / relative
        data = _read(path)
        if hashlib.sha256(data).hexdigest() != manifest()["files"].get(relative):
            raise ArtifactError(f"{path} does not match its manifest hash; regenerate it with "
                                "`python3 dev.py generate`")
    except ArtifactError:
        if switches % 2 or _SWITCHES[0] != switches:
            raise ArtifactError(f"reading {relative!r}: the generated tree was switched "
                                "(omip.use_generated) during the read; switch trees only "
                                "while no other thread simulates") from None
        raise
    return data


@cached
def function(name: str) -> ca.Function:
    """Load the generated CasADi function ``name`` after checking its hash.

    Parameters
    ----------
    name : str
        A key of the manifest's ``functions`` (e.g. ``"backstepping"``).

    Returns
    -------
    casadi.Function
        The function, with the ports the manifest documents.

    Raises
    ------
    ArtifactError
        For an unknown name or a file that does not match its manifest hash.
    """
    entry = manifest()["functions"].get(name)
    if entry is None:
        known = ", ".join(sorted(manifest()["functions"]))
        raise ArtifactError(f"no generated function {name!r}; known: {known}")
    data = _checked(entry["file"])
    path = generated_dir() / entry["file"]
    _plain_sx(data, path)
    try:  # the very bytes that were hashed and checked, not the path again
        fun = ca.StringDeserializer(data.decode("ascii")).unpack()
    except Exception as exc:  # whatever CasADi raises on a damaged stream, one line here
        raise ArtifactError(f"{path} is not a CasADi function ({str(exc).splitlines()[0]})"
                            ) from None
    if not isinstance(fun, ca.Function) or fun.name() != name:
        raise ArtifactError(f"{path} does not hold the function {name!r}")
    return fun


@cached
def state_order(kind: str) -> tuple[str, ...]:
    """State names of ``kind``, from the manifest.

    Parameters
    ----------
    kind : str
        ``"planar"``, ``"omip"`` (the 3-D state) or ``"closed_loop"`` (the 3-D state, the
        two estimates l^ and the outer loop's reference filter: 14 states).

    Returns
    -------
    tuple of str
        The names in the generated functions' order.
    """
    orders = manifest()["state_order"]
    if kind not in orders:
        raise ArtifactError(f"the manifest has no state order {kind!r}; known: "
                            + ", ".join(sorted(orders)))
    return tuple(orders[kind])


def elements(function_name: str, port: str) -> tuple[str, ...]:
    """The element names of a parameter port, e.g. ``("M", "m", "l", "g")``.

    Parameters
    ----------
    function_name : str
        A generated function (a key of the manifest's ``functions``).
    port : str
        The name of one of its inputs that carries ``elements`` (its parameter vector).

    Returns
    -------
    tuple of str
        The names in the port's order.
    """
    entry = manifest()["functions"].get(function_name)
    ports = {p["name"]: p for p in (entry or {}).get("inputs", ())}
    if port not in ports or "elements" not in ports[port]:
        raise ArtifactError(f"the manifest has no element names for {function_name}.{port}")
    return tuple(ports[port]["elements"])


def ranges() -> dict:
    """The allowed range of every input (the generator's one table), from the manifest.

    Returns
    -------
    dict
        Input name to ``{"low", "high", "low_closed", "high_closed", "unit"}``.
    """
    return manifest()["scenario"]["ranges"]


def scenario() -> dict:
    """The paper's Tables 1-2 and the documented choices, from the manifest.

    Returns
    -------
    dict
        ``parameters`` (Table 1), ``initial`` (Table 2), ``choices`` and ``ranges``.
    """
    return manifest()["scenario"]


def robot() -> dict:
    """The robot the tree was generated for: name, wheels and every value with its note.

    Returns
    -------
    dict
        ``name``, ``description``, ``wheels`` (``count``, ``angles_deg``) and ``values``
        (``section.key`` to ``value``, ``unit``, ``meaning`` and ``source`` or ``assumed``).
    """
    data = manifest().get("robot")
    if data is None:
        raise ArtifactError(f"{generated_dir() / 'manifest.json'} names no robot; regenerate "
                            "it with `python3 dev.py generate`")
    return data


def wheel_count() -> int:
    """The number of wheels of the robot generated for.

    Returns
    -------
    int
        The wheel count (3 for the paper's robot).
    """
    return int(robot()["wheels"]["count"])


def robot_line() -> str:
    """One line for reports: the robot, its wheels and the generated tree.

    Returns
    -------
    str
        E.g. ``Robot `viet2012`: 3 omni-wheels at 90, -30, 210 deg (generated tree `...`).``
    """
    data = robot()
    deg = ", ".join(f"{a:g}" for a in data["wheels"]["angles_deg"])
    return (f"Robot `{data['name']}`: {data['wheels']['count']} omni-wheels at {deg} deg "
            f"(generated tree `{generated_dir()}`).")
