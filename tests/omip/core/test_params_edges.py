"""Every range of the one table, probed at both ends: the last value admitted and the first
refused, one ulp either side, open against closed, through the runtime's check and
``omip.Params``. The ranges come from the manifest, so a new range is probed without a new
test."""

from __future__ import annotations

import dataclasses

import pytest

from omip.core import artifacts
from omip.core.params import ParameterError, Params, check_named
from tests.values import is_number, range_edges

RANGES = artifacts.ranges()


def _edges(r: dict, low: float) -> list[tuple[float, bool]]:
    return range_edges(low, float(r["high"]), r["low_closed"], r["high_closed"])


CASES = [(name, value, ok) for name, r in sorted(RANGES.items()) if is_number(r["high"])
         for value, ok in _edges(r, float(r["low"]) if is_number(r["low"]) else 0.05)]
"""Every numeric range's edges; a range whose low end is another input (``l_max`` in
``[l_min, 10]``) is probed with that input at 0.05."""


@pytest.mark.parametrize(("name", "value", "admitted"), CASES,
                         ids=[f"{n}-{v!r}" for n, v, _ in CASES])
def test_every_range_admits_its_last_value_and_refuses_the_next(name, value, admitted):
    r = RANGES[name]
    bounds = {} if is_number(r["low"]) else {r["low"]: 0.05}
    if admitted:
        assert check_named(name, value, **bounds) == value
    else:
        with pytest.raises(ParameterError, match=rf"^{name} = .* is out of range; allowed "):
            check_named(name, value, **bounds)


def test_every_range_is_probed():
    """No range of the table slips past the probes (a bound that is neither a number nor
    another input's name would)."""
    assert {n for n, _, _ in CASES} == set(RANGES)


PARAMS_KEYS = {f.name: {"lam": "lambda"}.get(f.name, f.name) for f in dataclasses.fields(Params)
               if {"lam": "lambda"}.get(f.name, f.name) in RANGES
               and f.name not in ("l_min", "l_max")}  # a pair with an order of its own


@pytest.mark.parametrize("field", sorted(PARAMS_KEYS))
def test_params_refuses_one_ulp_beyond_each_end_and_admits_the_edge(field):
    """The same edges through :class:`omip.Params`: the public way in."""
    r = RANGES[PARAMS_KEYS[field]]
    paper = Params.paper()
    low = float(r["low"]) if is_number(r["low"]) else getattr(paper, r["low"])
    for value, admitted in _edges(r, low):
        if field == "l" and value > paper.l_max:  # the rod beyond the projection: its own rule
            continue
        if admitted:
            assert getattr(paper.with_(**{field: value}), field) == value
        else:
            with pytest.raises(ParameterError, match="out of range"):
                paper.with_(**{field: value})
