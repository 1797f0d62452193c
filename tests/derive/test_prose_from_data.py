"""Every number and layout in the generated reports comes from the data it describes.

A scratch copy of the generator gets another wheel layout (every wheel turned by 15 deg) and
another gain (K1 = 7 in Table 1), in the paper's data and in the paper's robot file alike,
regenerates into a scratch tree, and no generated file may still state the old layout or
gain; the new ones must be there.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest


def _edit(path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, (path, old)
    path.write_text(text.replace(old, new))


@pytest.mark.slow
def test_a_changed_layout_and_gain_leave_no_stale_text(root, tmp_path):
    src = tmp_path / "src"
    shutil.copytree(root / "derive", src / "derive",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(root / "robots", src / "robots")
    shutil.copy(root / "pyproject.toml", src / "pyproject.toml")
    _edit(src / "robots" / "viet2012.toml", "angles_deg = [90, -30, 210]",
          "angles_deg = [105, -15, 225]")
    _edit(src / "robots" / "viet2012.toml", 'K1 = { value = 5, source = "Table 1" }',
          'K1 = { value = 7, source = "Table 1" }')
    _edit(src / "derive" / "model" / "wheels.py",
          "WHEEL_ANGLES = (sp.pi / 2, -sp.pi / 6, sp.pi + sp.pi / 6)",
          "WHEEL_ANGLES = tuple(a + sp.pi / 12 for a in (sp.pi / 2, -sp.pi / 6, "
          "sp.pi + sp.pi / 6))")
    _edit(src / "derive" / "model" / "scenario.py", "S.K1: 5,", "S.K1: 7,")
    out = tmp_path / "generated"
    env = {**os.environ, "PYTHONPATH": str(src)}
    proc = subprocess.run([sys.executable, "-m", "derive", "generate", "--out", str(out)],
                          cwd=src, env=env, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    texts = {p.relative_to(out).as_posix(): p.read_text(errors="replace")
             for p in out.rglob("*") if p.is_file() and p.suffix != ".casadi"}
    stale = ["90, -30, 210", "K1 = K2 = 5"]
    for name, text in texts.items():
        for old in stale:
            assert old not in text, f"{name} still says {old!r}"
    report = texts["VERIFICATION.md"]
    assert "105, -15, 225" in report
    assert "K1 = 7, K2 = 5" in report
    assert json.loads(texts["manifest.json"])["scenario"]["parameters"]["K1"]["value"] == 7.0
