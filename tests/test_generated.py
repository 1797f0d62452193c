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


def test_generated_tree_is_fresh(root, tmp_path):
    generate.generate(tmp_path)
    expected = {p.relative_to(tmp_path).as_posix(): p.read_bytes()
                for p in tmp_path.rglob("*") if p.is_file()}
    problems = generate.compare_directory(expected, root / "generated")
    assert not problems, f"{UPDATE}\n" + "\n".join(problems)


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


@pytest.mark.slow
@pytest.mark.parametrize("seed", ["4242"])
def test_generation_is_independent_of_hash_seed(root, tmp_path, seed):
    env = {**os.environ, "PYTHONHASHSEED": seed}
    subprocess.run([sys.executable, "-m", "derive", "generate", "--out", str(tmp_path)],
                   cwd=root, env=env, check=True, capture_output=True)
    expected = {p.relative_to(tmp_path).as_posix(): p.read_bytes()
                for p in tmp_path.rglob("*") if p.is_file()}
    problems = generate.compare_directory(expected, root / "generated")
    assert not problems, f"PYTHONHASHSEED={seed}: {UPDATE}\n" + "\n".join(problems)


def test_derive_modules_import_without_side_effects(root, tmp_path):
    """Importing every derivation unit writes nothing and prints nothing."""
    mods = sorted(p.stem for p in (root / "derive").glob("*.py") if p.stem != "__main__")
    code = "import sys; sys.path.insert(0, sys.argv[1])\n" + "".join(
        f"import derive.{m}\n" for m in mods if m != "__init__")
    out = subprocess.run([sys.executable, "-c", code, str(root)], cwd=tmp_path,
                         capture_output=True, text=True, check=True)
    assert out.stdout == ""
    assert list(tmp_path.iterdir()) == []
