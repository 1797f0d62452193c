"""``omip reproduce``'s ablation: each row removes one assumed effect, and removes it."""

from __future__ import annotations

import dataclasses

import pytest

from omip.run.experiment import Hardware
from omip.studies import reproduction as R


@pytest.mark.parametrize(("label", "change"), R.ABLATION, ids=[a for a, _ in R.ABLATION])
def test_each_ablation_is_a_valid_hardware_that_differs_where_it_says(label, change):
    """The change builds a valid :class:`Hardware` (a value outside its range would stop the
    report), touches only the fields it names, and sets each to what removes the effect."""
    base = Hardware()
    changed = dataclasses.replace(base, **change)
    differ = {f.name for f in dataclasses.fields(Hardware)
              if getattr(changed, f.name) != getattr(base, f.name)}
    assert differ <= set(change), label
    removes = {"platform_friction": 0.0, "noise_v": 0.0, "motors": False}
    assert all(removes[k] == v for k, v in change.items()), label
    assert ("friction" in label) == ("platform_friction" in change) or label == "neither"
    assert ("noise" in label) == ("noise_v" in change) or label == "neither"
