"""``python -m derive generate --out DIR``: a directory it cannot or must not write is one
line and exit 2 before any work; a tree written again keeps no stale file."""

from __future__ import annotations

import os
import time

import pytest

from derive import __main__ as cli
from derive import generate


def _run(argv, capsys) -> tuple[int, str, float]:
    start = time.monotonic()
    try:
        status = cli.main(argv)
    except SystemExit as exc:
        status = int(exc.code)
    return status, capsys.readouterr().err, time.monotonic() - start


@pytest.mark.parametrize("where", ["a-file", "inside-generated", "someone-elses-files"])
def test_an_output_it_must_not_write_is_refused_before_any_work(where, root, tmp_path,
                                                                capsys):
    if where == "a-file":
        out = tmp_path / "file"
        out.write_text("mine")
        want = "is not a directory"
    elif where == "inside-generated":
        out = root / "generated" / "casadi"
        want = "inside generated/"
    else:
        out = tmp_path / "notes"
        out.mkdir()
        (out / "todo.txt").write_text("mine")
        want = "not a generated tree"
    before = sorted(p.name for p in tmp_path.rglob("*"))
    status, err, seconds = _run(["generate", "--out", str(out)], capsys)
    assert status == 2, err
    assert err.count("\n") == 1
    assert want in err
    assert seconds < 10  # refused up front, not after a minute of rendering
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing touched


@pytest.mark.skipif(os.getuid() == 0, reason="root may write anywhere")
def test_an_unwritable_place_is_refused_before_any_work(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    status, err, _ = _run(["generate", "--out", str(locked / "tree")], capsys)
    assert status == 2
    assert "cannot write" in err


def test_writing_a_tree_again_keeps_no_stale_file(tmp_path, monkeypatch):
    trees = iter([{"manifest.json": b"{}", "casadi/a.casadi": b"1", "c/old.c": b"2"},
                  {"manifest.json": b"{}", "casadi/a.casadi": b"3"}])
    monkeypatch.setattr(generate, "render", lambda *_a, **_k: next(trees))
    out = tmp_path / "tree"
    generate.generate(out)
    assert (out / "c" / "old.c").is_file()
    written = generate.generate(out)
    files = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert files == ["casadi/a.casadi", "manifest.json"]
    assert (out / "casadi" / "a.casadi").read_bytes() == b"3"
    assert sorted(written) == sorted(out / f for f in files)
    assert [p.name for p in tmp_path.iterdir()] == ["tree"]  # no temporary left beside it
    assert not (out.stat().st_mode & 0o022)  # nobody else may write it (the trust rule)
