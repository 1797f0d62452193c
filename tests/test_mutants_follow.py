"""``bench/mutants.py`` follows the code: every mutant's text occurs exactly once in its file,
and every test file that judges it exists (a move that loses one fails here, not in the
hour-long mutation run)."""

from __future__ import annotations

import importlib.util
import sys

import pytest


@pytest.fixture(scope="module")
def mutants(root):
    spec = importlib.util.spec_from_file_location("omip_bench_mutants",
                                                  root / "bench" / "mutants.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    yield module.MUTANTS
    del sys.modules[spec.name]


def test_every_mutant_text_occurs_once_in_its_file(root, mutants):
    problems = []
    for m in mutants:
        path = root / m.path
        count = path.read_text().count(m.old) if path.is_file() else -1
        if count != 1:
            where = "is missing" if count < 0 else f"has it {count} times"
            problems.append(f"{m.name}: {m.path} {where}")
    assert not problems, "\n".join(problems)


def test_every_judging_test_exists(root, mutants):
    missing = sorted({t for m in mutants for t in m.tests
                      if not (root / t.split("::")[0]).is_file()})
    assert not missing, missing


def test_names_are_unique(mutants):
    names = [m.name for m in mutants]
    assert len(set(names)) == len(names)
