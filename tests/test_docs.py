"""The Sphinx documentation (user guide and API reference) builds with warnings as errors."""

from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.mark.slow  # several seconds; CI runs it
def test_sphinx_builds_without_warnings(root, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b",
                           "html", str(root / "docs"), str(tmp_path / "html")],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    index = (tmp_path / "html" / "api.html").read_text()
    for name in ("omip.simulate", "omip.Params", "omip.closed_loop_iosys", "omip.reproduce"):
        assert name in index, name


def test_robot_schema_table_is_current(root):
    from derive.model.robot import schema_table  # noqa: PLC0415 - the generator's schema

    text = (root / "docs" / "robots.rst").read_text()
    assert text.endswith(schema_table()), ("docs/robots.rst's schema table is stale: replace "
                                           "it with derive.model.robot.schema_table()")
