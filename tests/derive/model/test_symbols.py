"""The symbols' assumptions against the range table: a parameter SymPy takes as positive is one
the table admits only above zero, and the other way round."""

from __future__ import annotations

from fractions import Fraction

import pytest

from derive.model import scenario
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
