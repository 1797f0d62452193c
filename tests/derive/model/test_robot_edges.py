"""The robot file at every range's edges: each key of the schema, its range's ends and one ulp
beyond them, from the one table (a key or range added is probed without a new test), and a
fraction where a whole number is required."""

from __future__ import annotations

import copy
import re
import tomllib

import pytest

from derive.model import robot as R
from derive.model import scenario as SC
from tests.values import is_number, range_edges


def _cases() -> list[tuple[R.Key, float, bool]]:
    out = []
    for key in R.SCHEMA:
        r = SC.RANGES[key.range_key]
        if not (is_number(r.low) and is_number(r.high)):
            continue
        ends = range_edges(float(r.low), float(r.high), r.low_closed, r.high_closed,
                           integer=key.integer, inside_low=False)
        out += [(key, v, ok) for v, ok in ends]
    return out


CASES = _cases()


@pytest.fixture(scope="module")
def paper(root) -> dict:
    return tomllib.loads((root / "robots" / "viet2012.toml").read_text())


@pytest.mark.parametrize(("key", "value", "admitted"), CASES,
                         ids=[f"{k.path}-{v!r}" for k, v, _ in CASES])
def test_each_key_admits_its_last_value_and_refuses_the_next(paper, key, value, admitted):
    data = copy.deepcopy(paper)
    data.setdefault(key.section, {})[key.name] = int(value) if value.is_integer() \
        and key.integer else value
    mine = re.compile(rf"\[{key.section}\] {re.escape(key.name)} = \S+ is (out of range|not "
                      "a whole number)")
    try:
        R.parse(data, "edge.toml")
        message = ""
    except R.RobotError as err:
        message = str(err)
    if admitted:  # parsed, or refused by another rule of the file, never by this range
        assert not mine.search(message), message
    else:
        assert mine.search(message), f"[{key.section}] {key.name} = {value!r}: {message!r}"


def test_every_numeric_key_is_probed():
    probed = {k.path for k, _, _ in CASES}
    assert len(probed) >= 25, sorted(probed)
