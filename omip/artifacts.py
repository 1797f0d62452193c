"""The generated artifacts the runtime reads: ``manifest.json`` and the CasADi functions.

The runtime never imports sympy. It finds ``generated/`` next to the package in a source
checkout, or ``omip/_generated`` in an installed wheel, or the directory named by the
environment variable ``OMIP_GENERATED``. The manifest is checked against the SHA-256 in
``manifest.sha256`` (outside the manifest, so an edit of the manifest cannot also fix its
digest), and every CasADi file against the SHA-256 in the manifest before it is loaded: a
hand-edited or stale file is refused. Every problem with the artifacts is one
:class:`ArtifactError` with a one-line message.
"""

from __future__ import annotations

import hashlib
import json
import os
from functools import cache
from pathlib import Path

import casadi as ca

__all__ = ["ArtifactError", "function", "generated_dir", "manifest", "ranges", "scenario",
           "state_order"]


class ArtifactError(RuntimeError):
    """``generated/`` is missing, incomplete or does not match its manifest."""


def generated_dir() -> Path:
    """Directory holding ``manifest.json`` and ``casadi/``.

    The wheel's copy (``omip/_generated``) when installed, else the checkout's ``generated/``.

    Returns
    -------
    pathlib.Path
        The directory of the generated artifacts.
    """
    here = Path(__file__).resolve().parent
    env = os.environ.get("OMIP_GENERATED")
    candidates = [Path(env)] if env else [here / "_generated", here.parent / "generated"]
    for path in candidates:
        if (path / "manifest.json").is_file():
            return path
    raise ArtifactError("generated artifacts not found in " + ", ".join(map(str, candidates))
                        + "; run `python3 dev.py generate` in the source tree")


DIGEST = "manifest.sha256"
"""The manifest's SHA-256, written by the generator beside it."""


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise ArtifactError(f"cannot read {path}: {exc.strerror}; regenerate with "
                            "`python3 dev.py generate`") from None


@cache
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


@cache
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
    path = generated_dir() / entry["file"]
    digest = hashlib.sha256(_read(path)).hexdigest()
    if digest != manifest()["files"].get(entry["file"]):
        raise ArtifactError(f"{path} does not match its manifest hash; regenerate it with "
                            "`python3 dev.py generate`")
    return ca.Function.load(str(path))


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
