"""generated/ is exactly what the generator writes now (file list and bytes)."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys

import mpmath
import pytest

from derive import generate

UPDATE = f"generated/ is stale; update it with: {generate.UPDATE_COMMAND}"


def _tree(directory):
    return {p.relative_to(directory).as_posix(): p.read_bytes()
            for p in directory.rglob("*") if p.is_file()}


@pytest.mark.slow
def test_generated_tree_is_fresh_under_two_hash_seeds(root, tmp_path):
    """Regenerate in-process and, in parallel, in a subprocess with another PYTHONHASHSEED.

    The in-process run has mpmath's global precision lowered: a number the generator takes at
    the caller's precision instead of its own would change the bytes.
    """
    seeded, here = tmp_path / "seeded", tmp_path / "here"
    env = {**os.environ, "PYTHONHASHSEED": "4242"}
    proc = subprocess.Popen([sys.executable, "-m", "derive", "generate", "--out", str(seeded)],
                            cwd=root, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        with mpmath.workdps(8):
            generate.generate(here)
    finally:
        _, err = proc.communicate(timeout=1200)
    assert proc.returncode == 0, err
    for label, directory in (("in-process", here), ("PYTHONHASHSEED=4242", seeded)):
        problems = generate.compare_directory(_tree(directory), root / "generated")
        assert not problems, f"{label}: {UPDATE}\n" + "\n".join(problems)


def test_every_generated_file_has_a_banner(root):
    """Text files carry the banner; CasADi's format cannot, so the manifest hashes them."""
    manifest = json.loads((root / "generated" / "manifest.json").read_text())
    for path in (root / "generated").rglob("*"):
        if not path.is_file():
            continue
        rel = path.relative_to(root / "generated").as_posix()
        if path.suffix == ".casadi":
            assert manifest["files"][rel] == hashlib.sha256(path.read_bytes()).hexdigest()
        else:
            assert "do not edit" in path.read_text()[:300], path


def test_derive_modules_import_without_side_effects(root, tmp_path):
    """Importing every derivation unit writes nothing and prints nothing."""
    mods = sorted(p.stem for p in (root / "derive").glob("*.py") if p.stem != "__main__")
    code = "import sys; sys.path.insert(0, sys.argv[1])\n" + "".join(
        f"import derive.{m}\n" for m in mods if m != "__init__")
    out = subprocess.run([sys.executable, "-c", code, str(root)], cwd=tmp_path,
                         capture_output=True, text=True, check=True)
    assert out.stdout == ""
    assert list(tmp_path.iterdir()) == []


def test_manifest_records_the_pinned_toolchain(root):
    """The manifest's versions are the project's version and the derive extra's exact pins."""
    import tomllib  # noqa: PLC0415

    project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    pins = dict(req.split("==") for req in project["optional-dependencies"]["derive"])
    versions = json.loads((root / "generated" / "manifest.json").read_text())["versions"]
    assert versions == {"omip": project["version"], **pins}
