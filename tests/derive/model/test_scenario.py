"""The scenario's tables: the range table is immutable, and Table 1 as the verification reads
it is the paper's robot file's."""

from __future__ import annotations

import dataclasses
import tomllib
from fractions import Fraction

import pytest

from derive.model import robot, scenario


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
