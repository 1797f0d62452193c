"""Shared fixtures."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def four_wheels(root, tmp_path_factory) -> Path:
    """A generated tree for ``robots/four_wheel.toml`` (one per session: it takes a minute)."""
    out = tmp_path_factory.mktemp("four-wheel")
    subprocess.run([sys.executable, "-m", "derive", "generate", "--robot",
                    str(root / "robots" / "four_wheel.toml"), "--out", str(out)], cwd=root,
                   check=True, capture_output=True)
    return out
