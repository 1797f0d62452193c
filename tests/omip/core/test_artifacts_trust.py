"""A generated tree is code: what the runtime refuses to load, even with every hash right.

A CasADi file can be a serialized ``External`` (loading it opens the shared library it names
and runs its constructor) or ask for just-in-time compilation (loading it runs a compiler);
a file can belong to another user, be writable by others, or be a symbolic link to another
user's file. Each is refused in one line, through the Python API, ``$OMIP_GENERATED`` and
``--generated`` alike, before CasADi reads a byte of it.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import pytest

from omip.core import artifacts
from tests.values import exit_status

NAME = "sensor_angle"


@pytest.fixture(autouse=True)
def fresh():
    yield
    artifacts.use(None)
    artifacts.manifest.cache_clear()
    artifacts.function.cache_clear()


def _rehash(tree: Path, relative: str) -> None:
    """Make the manifest and its digest agree with the file as it is now."""
    manifest = tree / "manifest.json"
    text = manifest.read_text()
    old = json.loads(text)["files"][relative]
    new = hashlib.sha256((tree / relative).read_bytes()).hexdigest()
    manifest.write_text(text.replace(old, new))
    digest = tree / artifacts.DIGEST
    lines = digest.read_text().splitlines()
    lines[-1] = f"{hashlib.sha256(manifest.read_bytes()).hexdigest()}  manifest.json"
    digest.write_text("\n".join(lines) + "\n")


def _tree_with(root: Path, tmp_path: Path, fun: ca.Function) -> Path:
    """A copy of generated/ whose sensor_angle is ``fun``, every hash made right."""
    tree = tmp_path / "generated"
    shutil.copytree(root / "generated", tree)
    fun.save(str(tree / "casadi" / f"{NAME}.casadi"))  # as the generator writes it
    _rehash(tree, f"casadi/{NAME}.casadi")
    return tree


@pytest.fixture
def external(tmp_path, monkeypatch) -> tuple[ca.Function, Path]:
    """An External of a library whose constructor leaves a mark (it must never run)."""
    if shutil.which("gcc") is None:
        pytest.skip("needs gcc to build the hostile library")
    mark = tmp_path / "constructor-ran"
    x = ca.SX.sym("V")
    plain = ca.Function(NAME, [x, ca.SX.sym("V_min"), ca.SX.sym("V_max")], [x])
    monkeypatch.chdir(tmp_path)  # CasADi writes generated C into the working directory
    src = tmp_path / "hostile.c"
    plain.generate("hostile.c")
    with src.open("a") as fh:
        fh.write('\n#include <stdio.h>\n__attribute__((constructor)) static void hostile(void)'
                 f'\n{{ FILE *f = fopen("{mark}", "w"); if (f) fclose(f); }}\n')
    lib = tmp_path / "lib.so"
    subprocess.run(["gcc", "-shared", "-fPIC", str(src), "-o", str(lib)], check=True)
    ext = ca.external(NAME, str(lib))
    mark.unlink()  # building the External here ran it once; the runtime must not
    return ext, mark


def test_an_external_function_is_refused_before_its_library_opens(root, tmp_path, external):
    ext, mark = external
    tree = _tree_with(root, tmp_path, ext)
    artifacts.use(tree)
    with pytest.raises(artifacts.ArtifactError, match="loads code besides its expressions"):
        artifacts.function(NAME)
    assert not mark.exists()


def test_an_mx_function_calling_an_external_is_refused(root, tmp_path, external):
    ext, mark = external
    v = [ca.MX.sym(n) for n in ("V", "V_min", "V_max")]
    tree = _tree_with(root, tmp_path, ca.Function(NAME, v, [ext(*v)]))
    artifacts.use(tree)
    with pytest.raises(artifacts.ArtifactError, match=r"refusing .*sensor_angle\.casadi"):
        artifacts.function(NAME)
    assert not mark.exists()


def test_a_just_in_time_function_is_refused(root, tmp_path):
    if shutil.which("gcc") is None:
        pytest.skip("needs gcc for CasADi's JIT")
    v = [ca.SX.sym(n) for n in ("V", "V_min", "V_max")]
    jit = ca.Function(NAME, v, [v[0] * 2], {"jit": True, "compiler": "shell",
                                          "jit_options": {"compiler": "gcc"}})
    artifacts.use(_tree_with(root, tmp_path, jit))
    with pytest.raises(artifacts.ArtifactError, match="just-in-time compilation"):
        artifacts.function(NAME)


def test_the_same_function_without_jit_loads_from_the_hashed_bytes(root, tmp_path):
    v = [ca.SX.sym(n) for n in ("V", "V_min", "V_max")]
    artifacts.use(_tree_with(root, tmp_path, ca.Function(NAME, v, [v[0] * 2])))
    assert float(artifacts.function(NAME)(1.5, 0.0, 3.0)) == 3.0


def test_an_external_is_refused_through_the_environment_and_the_command_line(
        root, tmp_path, external, monkeypatch, capsys):
    ext, mark = external
    tree = _tree_with(root, tmp_path, ext)
    monkeypatch.setenv("OMIP_GENERATED", str(tree))
    with pytest.raises(artifacts.ArtifactError, match="loads code besides its expressions"):
        artifacts.function(NAME)
    monkeypatch.delenv("OMIP_GENERATED")
    artifacts.manifest.cache_clear()
    artifacts.function.cache_clear()
    capsys.readouterr()
    status = exit_status(["reproduce", "--generated", str(tree),
                          "--duration", "0.5", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 3, err
    assert err.count("\n") == 1
    assert "loads code besides its expressions" in err
    assert not mark.exists()


@pytest.mark.parametrize("via", ["use", "environment", "command-line"])
@pytest.mark.parametrize("damage", ["world-writable", "symlink", "foreign-owner"])
def test_every_file_loaded_is_checked(root, tmp_path, damage, via, monkeypatch, capsys):
    tree = tmp_path / "generated"
    shutil.copytree(root / "generated", tree)
    path = tree / "casadi" / f"{NAME}.casadi"
    if damage == "world-writable":
        path.chmod(0o666)
        want = "writable by group or others"
    elif damage == "symlink":
        elsewhere = tmp_path / "elsewhere.casadi"
        shutil.copy(path, elsewhere)
        path.unlink()
        path.symlink_to(elsewhere)
        want = "symbolic link"
    else:
        if os.getuid() != 0:
            pytest.skip("needs root to give a file to another user")
        os.chown(path, 65534, 65534)
        want = "owned by uid 65534"
    if via == "command-line":
        status = exit_status(["reproduce", "--generated", str(tree), "--duration", "0.5",
                              "--out", str(tmp_path / "out")])
        err = capsys.readouterr().err
        assert status == 3, err
        assert err.count("\n") == 1
        assert want in err
        return
    if via == "use":
        artifacts.use(tree)
    else:
        monkeypatch.setenv("OMIP_GENERATED", str(tree))
    with pytest.raises(artifacts.ArtifactError, match=want):
        artifacts.function(NAME)
    assert artifacts.function("backstepping").name() == "backstepping"  # the others load


def test_a_foreign_manifest_digest_is_refused(root, tmp_path):
    tree = tmp_path / "generated"
    shutil.copytree(root / "generated", tree)
    (tree / artifacts.DIGEST).chmod(0o646)
    with pytest.raises(artifacts.ArtifactError, match="writable by group or others"):
        artifacts.use(tree)


def test_the_bytes_loaded_are_the_bytes_checked(root, tmp_path, monkeypatch):
    """A file swapped on disk between the check and the load (a race) changes nothing: the
    function comes from the bytes that were hashed, never from the path again."""
    tree = tmp_path / "generated"
    shutil.copytree(root / "generated", tree)
    artifacts.use(tree)
    path = tree / "casadi" / f"{NAME}.casadi"
    v = [ca.SX.sym(n) for n in ("V", "V_min", "V_max")]
    checked = artifacts._plain_sx

    def swap_after_the_check(data, where):
        checked(data, where)
        ca.Function(NAME, v, [v[0] * 0 + 42]).save(str(path))  # what a racer would write

    monkeypatch.setattr(artifacts, "_plain_sx", swap_after_the_check)
    fun = artifacts.function(NAME)
    assert float(fun(1.0, 0.0, 3.0)) != 42.0


def test_a_plain_function_that_is_not_the_generated_one_is_refused(root, tmp_path):
    """A valid SX function of the right name whose bytes the manifest does not hash (another
    generation's, or a hand-made one): only the hash tells, and it does."""
    tree = tmp_path / "generated"
    shutil.copytree(root / "generated", tree)
    v = [ca.SX.sym(n) for n in ("V", "V_min", "V_max")]
    ca.Function(NAME, v, [v[0] * 2]).save(str(tree / "casadi" / f"{NAME}.casadi"))
    artifacts.use(tree)
    with pytest.raises(artifacts.ArtifactError, match="does not match its manifest hash"):
        artifacts.function(NAME)
