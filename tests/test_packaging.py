"""`pip install .` (not editable) into a new venv, then `omip reproduce` without sympy.

The new venv sees the dependencies of this project's environment through a path file (no
download), has sympy blocked, and gets omip only from the built wheel.
"""

from __future__ import annotations

import subprocess
import sys
import sysconfig
import venv
from pathlib import Path


def test_wheel_installs_and_runs_without_sympy_or_the_source_tree(root, tmp_path):
    wheels = tmp_path / "wheels"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(wheels),
                    str(root)], check=True, cwd=tmp_path)
    (wheel,) = wheels.glob("omip-*.whl")
    env_dir = tmp_path / "fresh"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", ("import sysconfig; print(sysconfig.get_paths()"
                                "['purelib'])")], capture_output=True, text=True,
                               check=True).stdout.strip())
    deps = sysconfig.get_paths()["purelib"]  # numpy, casadi, control, ... of this env
    (site / "zz_deps.pth").write_text(f"{deps}\nimport sys; sys.modules['sympy'] = None\n")
    subprocess.run([*pip, "--python", str(py), "install", "--no-deps", str(wheel)], check=True)
    run_dir = tmp_path / "elsewhere"
    run_dir.mkdir()
    proc = subprocess.run([str(env_dir / "bin" / "omip"), "reproduce", "--out", "out",
                           "--duration", "3"], cwd=run_dir, capture_output=True, text=True,
                          check=False, env={"PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr
    assert (run_dir / "out" / "report.md").is_file()
    where = subprocess.run([str(py), "-c", "import omip.artifacts as a; print(a.generated_dir())"],
                           capture_output=True, text=True, check=True, cwd=run_dir).stdout
    assert Path(where.strip()).is_relative_to(site)
    blocked = subprocess.run([str(py), "-c", "import sympy"], capture_output=True, check=False)
    assert blocked.returncode != 0
