"""``python -m derive generate --out DIR``: a directory it cannot or must not write is one
line and exit 2 before any work; a tree written again keeps no stale file."""

from __future__ import annotations

import os

import pytest

from derive import __main__ as cli
from derive import generate


def _run(argv, capsys, monkeypatch=None) -> tuple[int, str]:
    """The exit status and stderr; with ``monkeypatch``, any rendering fails the test (a
    refusal comes before the work)."""
    if monkeypatch is not None:
        def no_work(*args, **kwargs):
            raise AssertionError(f"the tree was rendered before the refusal: {args} {kwargs}")
        monkeypatch.setattr(generate, "generate", no_work)
    try:
        status = cli.main(argv)
    except SystemExit as exc:
        status = int(exc.code)
    return status, capsys.readouterr().err


@pytest.mark.parametrize("where", ["a-file", "inside-generated", "someone-elses-files"])
def test_an_output_it_must_not_write_is_refused_before_any_work(where, root, tmp_path,
                                                                capsys, monkeypatch):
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
    status, err = _run(["generate", "--out", str(out)], capsys, monkeypatch)
    assert status == 2, err
    assert err.count("\n") == 1
    assert want in err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing touched


@pytest.mark.parametrize("case", ["bad-robot-file", "another-robot-into-generated",
                                  "robot-without-out"])
def test_a_robot_it_must_not_generate_there_is_one_line_and_exit_2(case, root, tmp_path, capsys,
                                                                    monkeypatch):
    """A robot file that does not load, another robot's tree into generated/ (the paper's),
    and --robot without --out: refused before any work, one line, exit 2."""
    bad = tmp_path / "bad.toml"
    bad.write_text("[platform]\nL = 'wide'\n")
    argv, want = {
        "bad-robot-file": (["generate", "--robot", str(bad), "--out", str(tmp_path / "t")],
                           "python -m derive generate: error: "),
        "another-robot-into-generated": (["generate", "--robot",
                                          str(root / "robots" / "four_wheel.toml"), "--out",
                                          str(root / "generated")],
                                         "generated/ is the paper's robot"),
        "robot-without-out": (["generate", "--robot", str(root / "robots" / "four_wheel.toml")],
                              "--robot needs --out DIR"),
    }[case]
    status, err = _run(argv, capsys, monkeypatch)
    assert status == 2, err
    assert err.count("\n") == 1
    assert want in err


@pytest.mark.skipif(os.getuid() == 0, reason="root may write anywhere")
def test_an_unwritable_place_is_refused_before_any_work(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    status, err = _run(["generate", "--out", str(locked / "tree")], capsys)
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
