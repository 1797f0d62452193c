"""The symbols' assumptions, the range table and Table 1 agree with each other and with the
paper's robot file: each fact is typed once per source, and the sources are compared here."""

from __future__ import annotations

import dataclasses
import tomllib
from fractions import Fraction

import pytest

from derive.model import robot, scenario
from derive.model import symbols as S

_BY_NAME = {info.name: sym for sym, info in S.DESCRIPTIONS.items()}
_RANGED = sorted(set(_BY_NAME) & set(scenario.RANGES))


def test_the_range_table_names_symbols():
    assert len(_RANGED) >= 20  # the parameters the derivation and the inputs share


@pytest.mark.parametrize("name", _RANGED)
def test_a_symbol_is_positive_exactly_when_its_range_is(name):
    """SymPy simplifies by a symbol's sign (sqrt(K_t^2) = K_t): a parameter whose admitted
    range excludes zero and the negatives must say so, one that admits them must not."""
    rng, sym = scenario.RANGES[name], _BY_NAME[name]
    low = Fraction(rng.low)
    positive = low > 0 or (low == 0 and not rng.low_closed)
    assert bool(sym.is_positive) == positive, (name, rng.text())
    if low >= 0:
        assert sym.is_nonnegative, (name, rng.text())


def test_the_range_is_immutable():
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.RANGES["M"].low = "0"  # a shared table: no caller may change it


def test_table1_is_the_papers_robot_file():
    """Table 1 as the verification reads it (exact rationals) and as the generator reads it
    (``robots/viet2012.toml``, the values whose source is Table 1) are the same numbers."""
    data = tomllib.loads(robot.PAPER_FILE.read_text())
    from_file = {}
    for section in data.values():
        if isinstance(section, dict):
            for key, entry in section.items():
                if isinstance(entry, dict) and entry.get("source") == "Table 1":
                    from_file[key] = Fraction(str(entry["value"]))
    table = {sym.name: Fraction(str(v)) for sym, v in scenario.TABLE1.items()
             if sym.name in from_file}
    assert set(table) == set(from_file) == {sym.name for sym in scenario.TABLE1}
    assert table == from_file
