"""The README's Python example and the package docstring's example run as written."""

from __future__ import annotations

import doctest
import re

import omip


def test_the_readme_python_example_runs(root, tmp_path, monkeypatch):
    text = (root / "README.md").read_text()
    (block,) = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(block, "README.md", "exec"), scope)
    assert abs(scope["sim"].final()["alpha"]) < 1e-3
    assert (tmp_path / "out" / "reproduce" / "report.md").is_file()
    assert scope["loop"].nstates == len(omip.core.artifacts.state_order("closed_loop")) == 16


def test_the_package_docstring_example_holds():
    result = doctest.testmod(omip, verbose=False)
    assert result.attempted >= 3
    assert result.failed == 0
