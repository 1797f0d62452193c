"""The generated artifacts the runtime reads: ``manifest.json`` and the CasADi functions.

The runtime never imports sympy. It finds ``generated/`` next to the package in a source
checkout, or ``omip/_generated`` in an installed wheel, or the directory named by the
environment variable ``OMIP_GENERATED``. Every CasADi file is checked against the SHA-256 in
the manifest before it is loaded, so a hand-edited or stale file is refused.
"""

from __future__ import annotations

import hashlib
import json
import os
from functools import cache
from pathlib import Path

import casadi as ca

__all__ = ["ArtifactError", "function", "generated_dir", "manifest", "scenario", "state_order"]


class ArtifactError(RuntimeError):
    """``generated/`` is missing, incomplete or does not match its manifest."""


def generated_dir() -> Path:
    """Directory holding ``manifest.json`` and ``casadi/``."""
    here = Path(__file__).resolve().parent
    env = os.environ.get("OMIP_GENERATED")
    candidates = [Path(env)] if env else [here / "_generated", here.parent / "generated"]
    for path in candidates:
        if (path / "manifest.json").is_file():
            return path
    raise ArtifactError("generated artifacts not found in " + ", ".join(map(str, candidates))
                        + "; run `python3 dev.py generate` in the source tree")


@cache
def manifest() -> dict:
    """The generator's manifest (ports, units, state orderings, scenario, hashes)."""
    return json.loads((generated_dir() / "manifest.json").read_text())


@cache
def function(name: str) -> ca.Function:
    """Load the generated CasADi function ``name`` after checking its hash."""
    entry = manifest()["functions"].get(name)
    if entry is None:
        known = ", ".join(sorted(manifest()["functions"]))
        raise ArtifactError(f"no generated function {name!r}; known: {known}")
    path = generated_dir() / entry["file"]
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    if digest != manifest()["files"][entry["file"]]:
        raise ArtifactError(f"{path} does not match its manifest hash; regenerate it with "
                            "`python3 dev.py generate`")
    return ca.Function.load(str(path))


def state_order(kind: str) -> tuple[str, ...]:
    """State names of ``kind`` ('planar', 'omip' or 'closed_loop'), from the manifest."""
    return tuple(manifest()["state_order"][kind])


def scenario() -> dict:
    """The paper's Tables 1-2 and the documented choices, from the manifest."""
    return manifest()["scenario"]
