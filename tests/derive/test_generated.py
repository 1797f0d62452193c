"""generated/ is exactly what the generator writes now (file list and bytes)."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys

import pytest

from derive import generate

UPDATE = f"generated/ is stale; update it with: {generate.UPDATE_COMMAND}"


def _tree(directory):
    return {p.relative_to(directory).as_posix(): p.read_bytes()
            for p in directory.rglob("*") if p.is_file()}


LOW_PRECISION = ("import sys, mpmath; from derive.__main__ import main; mpmath.mp.dps = 8; "
                 "sys.exit(main(sys.argv[1:]))")
"""The generator's command line, its modules imported, then mpmath's global precision lowered
to 8 digits."""


@pytest.mark.slow
def test_generated_tree_is_fresh_under_another_hash_seed_and_precision(root, tmp_path):
    """Regenerate in a subprocess under ``PYTHONHASHSEED=4242`` with mpmath's global precision
    at 8 digits, and compare with the committed tree (written under another seed, at the
    default precision): a set iterated in hash order, or a number the generator takes at the
    caller's precision instead of its own, would change the bytes."""
    out = tmp_path / "seeded"
    env = {**os.environ, "PYTHONHASHSEED": "4242"}
    proc = subprocess.run([sys.executable, "-c", LOW_PRECISION, "generate", "--out", str(out)],
                          cwd=root, env=env, capture_output=True, text=True, check=False,
                          timeout=1200)
    assert proc.returncode == 0, proc.stderr
    problems = generate.compare_directory(_tree(out), root / "generated")
    assert not problems, "PYTHONHASHSEED=4242, mpmath at 8 digits: " + UPDATE + "\n" + \
        "\n".join(problems)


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
