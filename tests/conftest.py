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


TREES = ("four_wheel", "five_wheel")
"""The robots of ``robots/`` whose trees the tests generate (beside the paper's own)."""

_GENERATE_ALL = """import sys
from pathlib import Path
from derive import generate
from derive.model.robot import load
for robot, out in zip(sys.argv[1::2], sys.argv[2::2]):
    generate.generate(Path(out), robot=load(Path(robot)))
"""


def _tree(tmp_path_factory, robot: str) -> Path:
    """The generated tree of ``robots/ROBOT.toml``, made once per test run.

    Under pytest-xdist every worker has its own base temp directory below one shared by the
    run: the first worker to ask generates the trees there (a lock keeps the others waiting),
    the rest read them. All of :data:`TREES` are generated together, by one process: the
    paper's checks, which every tree's gate runs, and the derivation are then computed once
    (the trees are the same bytes as one ``derive generate --robot`` each).
    """
    if robot not in TREES:
        raise ValueError(f"no test tree for {robot!r}; add it to TREES")
    base = tmp_path_factory.getbasetemp()
    shared = base.parent if base.name.startswith("popen-gw") else base
    with (shared / "trees.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not all((shared / f"tree-{name}" / "manifest.sha256").is_file() for name in TREES):
            partial = {name: shared / f"tree-{name}.partial" for name in TREES}
            args = []
            for name, path in partial.items():
                shutil.rmtree(path, ignore_errors=True)
                shutil.rmtree(shared / f"tree-{name}", ignore_errors=True)
                args += [str(ROOT / "robots" / f"{name}.toml"), str(path)]
            subprocess.run([sys.executable, "-c", _GENERATE_ALL, *args], cwd=ROOT, check=True,
                           capture_output=True)
            for name, path in partial.items():
                path.rename(shared / f"tree-{name}")
    return shared / f"tree-{robot}"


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
