"""Shared fixtures."""

from __future__ import annotations

import fcntl
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


def _tree(tmp_path_factory, robot: str) -> Path:
    """The generated tree of ``robots/ROBOT.toml``, made once per test run.

    Under pytest-xdist every worker has its own base temp directory below one shared by the
    run: the first worker to ask generates the tree there (a lock keeps the others waiting),
    the rest read it. Generating takes a minute or two.
    """
    base = tmp_path_factory.getbasetemp()
    shared = base.parent if base.name.startswith("popen-gw") else base
    out = shared / f"tree-{robot}"
    with (shared / f"tree-{robot}.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (out / "manifest.sha256").is_file():
            partial = shared / f"tree-{robot}.partial"
            shutil.rmtree(partial, ignore_errors=True)
            subprocess.run([sys.executable, "-m", "derive", "generate", "--robot",
                            str(ROOT / "robots" / f"{robot}.toml"), "--out", str(partial)],
                           cwd=ROOT, check=True, capture_output=True)
            partial.rename(out)
    return out


@pytest.fixture(scope="session")
def four_wheels(tmp_path_factory) -> Path:
    """A generated tree for ``robots/four_wheel.toml`` (the paper's robot on four wheels)."""
    return _tree(tmp_path_factory, "four_wheel")


@pytest.fixture(scope="session")
def five_wheels(tmp_path_factory) -> Path:
    """A generated tree for ``robots/five_wheel.toml``: a robot unlike the paper's in every
    respect (irregular wheels, masses, rod, motors, a 300-degree potentiometer, a 12-bit ADC,
    other gains), most of its hardware left to the defaults."""
    return _tree(tmp_path_factory, "five_wheel")
