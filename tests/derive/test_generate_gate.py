"""``python -m derive generate`` runs every check first and writes nothing when one fails."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from derive import __main__ as cli
from derive import generate
from derive.verify import checks_control, checks_model
from derive.verify.consistency import Consistency


def _broken() -> Consistency:
    return Consistency("a broken self-consistency check", False, "difference is x")


def _raises():
    raise ZeroDivisionError("the method broke")


@pytest.fixture
def out(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "manifest.json").write_text("an older tree")  # a tree it may replace, after the gate
    (out / "keep.txt").write_text("untouched")
    return out


def _assert_untouched(out: Path):
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt", "manifest.json"]
    assert (out / "keep.txt").read_text() == "untouched"


@pytest.fixture
def only(monkeypatch):
    """Run only the checks a test names: the gate's behaviour, not the whole derivation's
    (every real check passes the gate in the freshness and prose tests)."""
    def choose(verdicts: dict, consistency: tuple) -> None:
        monkeypatch.setattr(checks_model, "CHECKS", verdicts)
        monkeypatch.setattr(checks_control, "CHECKS", {})
        monkeypatch.setattr(generate, "CONSISTENCY", consistency)
    return choose


def test_failed_consistency_check_writes_nothing(out, only, capsys):
    only({"5": checks_model.CHECKS["5"]}, (generate.CONSISTENCY[0], _broken))
    assert cli.main(["generate", "--out", str(out)]) == 1
    _assert_untouched(out)
    err = capsys.readouterr().err.splitlines()
    assert err == ["FAILED: a broken self-consistency check: difference is x"]


def test_errored_verdict_method_writes_nothing(out, only, capsys):
    only({"5": checks_model.CHECKS["5"], "9": _raises}, (generate.CONSISTENCY[0],))
    assert cli.main(["generate", "--out", str(out)]) == 1
    _assert_untouched(out)
    err = capsys.readouterr().err
    assert "FAILED: verdict of Eq. 9 errored: ZeroDivisionError: the method broke" in err


def test_verify_and_check_are_gated_too(only, capsys):
    only({"5": checks_model.CHECKS["5"]}, (generate.CONSISTENCY[0], _broken))
    assert cli.main(["verify"]) == 1
    assert "[FAILED] a broken self-consistency check" in capsys.readouterr().out
    assert cli.main(["check"]) == 1
    assert "FAILED: a broken self-consistency check" in capsys.readouterr().err


def test_a_printed_equation_that_does_not_hold_is_a_result_not_a_failure():
    verdicts, consistency = generate.run_checks()
    assert verdicts["19:1/3"].kind.value == "does not hold"
    assert generate.gate_problems(consistency) == []


def _simplify_comparisons(path: Path) -> list[int]:
    """Lines where a comparison has a ``simplify(...)`` call on either side."""
    tree = ast.parse(path.read_text())
    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Compare):
            for side in (node.left, *node.comparators):
                if (isinstance(side, ast.Call) and getattr(side.func, "attr",
                                                           getattr(side.func, "id", ""))
                        == "simplify"):
                    lines.append(node.lineno)
    return lines


def test_no_identity_is_decided_by_simplify_equals(root):
    """simplify(...) == x cannot prove "not equal" (it fails to denest sqrt(2 +- sqrt(3))):
    every identity goes through the project's zero test."""
    found = {str(p.relative_to(root)): lines
             for folder in ("derive", "omip", "tests", "bench")
             for p in sorted((root / folder).rglob("*.py"))
             if (lines := _simplify_comparisons(p))}
    assert found == {}
