"""`pip install .` (not editable) into a new venv, then `omip reproduce` without sympy.

The wheel is built from a copy of the checkout's files (tracked or not ignored) in which the C
simulator has been built, so a build output lying in generated/ would show up in it. The new
venv sees the dependencies of this project's environment through a path file (no download),
has sympy blocked, and gets omip only from the built wheel.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

PIP = [sys.executable, "-m", "pip", "--disable-pip-version-check"]


def checkout_files(root: Path) -> list[str]:
    proc = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                          cwd=root, capture_output=True, check=False)
    if proc.returncode:
        pytest.skip("the packaging test needs a git checkout (git ls-files failed)")
    return [name for name in proc.stdout.decode().split("\0") if name and (root / name).is_file()]


@pytest.fixture(scope="module")
def built(root, tmp_path_factory):
    """The wheel, its build log and the files it was built from."""
    tmp = tmp_path_factory.mktemp("packaging")
    src = tmp / "src"
    files = checkout_files(root)
    for name in files:
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / name, src / name)
    subprocess.run(["make", "-s", "-C", str(src / "generated" / "c"), "sim"], check=True,
                   capture_output=True)
    assert (src / "generated" / "c" / "omip_sim").is_file()
    wheels = tmp / "wheels"
    proc = subprocess.run([*PIP, "wheel", "-v", "--no-deps", "--no-build-isolation", "-w",
                           str(wheels), str(src)], cwd=tmp, capture_output=True, text=True,
                          check=True)
    (wheel,) = wheels.glob("omip-*.whl")
    return wheel, proc.stdout + proc.stderr, files


def test_the_wheel_holds_the_runtime_and_the_generated_files_only(built):
    wheel, _, files = built
    names = set(zipfile.ZipFile(wheel).namelist())
    tops = {name.split("/")[0] for name in names}
    assert tops == {"omip", next(t for t in tops if t.endswith(".dist-info"))}, tops
    generated = {f"omip/_generated/{name.removeprefix('generated/')}" for name in files
                 if name.startswith("generated/")}
    assert {n for n in names if n.startswith("omip/_generated/")} == generated
    runtime = {name for name in files if re.fullmatch(r"omip/\w+\.py", name)}
    assert {n for n in names if re.fullmatch(r"omip/\w+\.py", n)} == runtime


def test_the_build_raises_no_setuptools_warning(built):
    _, log, _ = built
    warnings = [line for line in log.splitlines() if re.search(r"Warning|warning:", line)
                and "byte-compiling is disabled" not in line]
    assert not warnings, "\n".join(warnings)


@pytest.mark.slow  # several seconds; CI runs it
def test_wheel_installs_and_runs_without_sympy_or_the_source_tree(built, tmp_path):
    wheel, _, _ = built
    env_dir = tmp_path / "fresh"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", ("import sysconfig; print(sysconfig.get_paths()"
                                "['purelib'])")], capture_output=True, text=True,
                               check=True).stdout.strip())
    deps = sysconfig.get_paths()["purelib"]  # numpy, casadi, control, ... of this env
    (site / "zz_deps.pth").write_text(f"{deps}\nimport sys; sys.modules['sympy'] = None\n")
    own = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # pip sees the new env
    subprocess.run([*PIP, "-q", "--python", str(py), "install", "--no-deps", str(wheel)],
                   check=True, env=own)
    run_dir = tmp_path / "elsewhere"
    run_dir.mkdir()
    bare = {"PATH": "/usr/bin:/bin"}  # no PYTHONPATH of the caller's: only the install
    proc = subprocess.run([str(env_dir / "bin" / "omip"), "reproduce", "--out", "out",
                           "--duration", "3"], cwd=run_dir, capture_output=True, text=True,
                          check=False, env=bare)
    assert proc.returncode == 0, proc.stderr
    assert (run_dir / "out" / "report.md").is_file()
    probe = ("import importlib.metadata as m, omip, omip.core.artifacts as a; "
             "print(a.generated_dir()); print(omip.__version__ == m.version('omip'))")
    where, same = subprocess.run([str(py), "-c", probe], capture_output=True, text=True,
                                 check=True, cwd=run_dir, env=bare).stdout.split()
    assert Path(where).is_relative_to(site)
    assert same == "True"
    for module in ("sympy", "derive"):
        blocked = subprocess.run([str(py), "-c", f"import {module}"], capture_output=True,
                                 check=False, cwd=run_dir, env=bare)
        assert blocked.returncode != 0, module
