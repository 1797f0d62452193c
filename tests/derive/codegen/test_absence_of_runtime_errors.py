"""Frama-C's Eva on the fixed-point period (``tests/targets/eva.py``), over every input of
``int32_t``: the alarms left are no more than the recorded ones, and a removed guard is
caught.

Not yet zero: the alarms left are left shifts after products, where the interval domain
loses what the generator's own reasoning keeps (the Horner polynomials of the sine over a
whole octant, the Newton steps of the reciprocals, ``c^2 + s^2 = 1``); one checked by hand,
``v19`` on the paper's robot, is at most 58,297,262 over the tilts where Eva allows
150,994,946 (docs/firmware.rst). The test keeps their number from growing.
"""

from __future__ import annotations

import shutil

import pytest

from tests.targets import eva

pytestmark = pytest.mark.slow

RECORDED = {"paper": 15, "five_wheels": 19}
"""The statements with an alarm on 2026-12-24, by robot (``python3 dev.py eva`` lists them;
the four-wheel robot's 12 are left to the command: its analysis alone is the suite's
slowest test)."""


@pytest.fixture(scope="module", autouse=True)
def tool():
    if eva.missing():
        pytest.skip(f"{', '.join(eva.missing())} not installed: the absence of runtime errors "
                    "was not analysed (python3 dev.py test installs it as root)")


def _statements(found) -> set[int]:
    return {line for line, _ in found}


@pytest.fixture(scope="module")
def paper_anywhere(root, tmp_path_factory):
    """The paper's period with every input over all of ``int32_t``."""
    return eva.alarms(root / "generated" / "c", tmp_path_factory.mktemp("eva"), whole=True)


def test_the_papers_period_has_no_more_alarms_than_recorded_for_any_input(paper_anywhere, root,
                                                                           tmp_path):
    assert len(_statements(paper_anywhere)) <= RECORDED["paper"], paper_anywhere
    assert all("overflow" in text for _, text in paper_anywhere), paper_anywhere
    # the guard refuses what lies outside the envelope: no alarm more for any int32_t input
    inside = eva.alarms(root / "generated" / "c", tmp_path)
    assert _statements(paper_anywhere) == _statements(inside)


def test_another_robots_period_has_no_more_alarms_than_recorded(five_wheels, tmp_path):
    found = eva.alarms(five_wheels / "c", tmp_path, whole=True)
    assert len(_statements(found)) <= RECORDED["five_wheels"], found


def test_eva_catches_the_envelope_guard_removed(paper_anywhere, root, tmp_path):
    cdir = tmp_path / "c"
    shutil.copytree(root / "generated" / "c", cdir)
    src = cdir / "omip_fixed.c"
    text = src.read_text()
    assert "    if (s->alpha < " in text
    src.write_text(text.replace("    if (s->alpha < ", "    if (0 && s->alpha < ", 1))
    found = eva.alarms(cdir, tmp_path / "mutant", whole=True)
    assert len(_statements(found)) > len(_statements(paper_anywhere))
