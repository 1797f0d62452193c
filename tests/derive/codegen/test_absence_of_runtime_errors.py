"""Frama-C's Eva on the fixed-point period (``tests/targets/eva.py``): no alarm for any
``int32_t`` input on the paper's robot, and the analysis sees the bugs it is there for.

Over all of ``int32_t`` covers the envelope too: the guard refuses what lies outside it, so
every input that passes it lies inside. The other periods and the other robots' trees (the
four- and five-wheel robots: 0 alarms in each period on 2026-12-25) are left to
``python3 dev.py eva TREE``, for the suite's time (each analysis is 12 to 24 s of one core).

The mutants are written into a copy of the tree, each one a bug of the kind the generator
could make: the envelope guard removed, a saturation dropped (l^ no longer projected onto
its range), a format one bit too narrow (a left shift by one more). Each must raise an alarm
(the analysis stops at the first: all three lie before or in the plane law, which Eva
analyses first, so they cost a second or two each).
"""

from __future__ import annotations

import re
import shutil

import pytest

from tests.targets import eva

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module", autouse=True)
def tool():
    if eva.missing():
        pytest.skip(f"{', '.join(eva.missing())} not installed: the absence of runtime errors "
                    "was not analysed (python3 dev.py test installs it as root)")


def test_the_papers_period_has_no_runtime_error_for_any_input(root, tmp_path):
    assert eva.alarms(root / "generated" / "c", tmp_path, whole=True) == []


def _guard_removed(text: str) -> str:
    assert "    if (s->alpha < " in text
    return text.replace("    if (s->alpha < ", "    if (0 && s->alpha < ", 1)


def _saturation_dropped(text: str) -> str:
    """l^ no longer projected onto ``[l_min, l_max]`` before the law uses it."""
    m = re.compile(r"lx = omip_q_clamp\(s->lhat_x, INT32_C\(\d+\), INT32_C\(\d+\)\);").search(
        text, text.index("int omip_q_period("))
    assert m is not None
    return text[:m.start()] + "lx = s->lhat_x;" + text[m.end():]


def _format_narrowed(text: str) -> str:
    """The plane law's first left shift by one bit more than its range allows."""
    m = re.compile(r"omip_q_asl\((v\d+), (\d)\)").search(text,
                                                         text.index(" void plane_law("))
    assert m is not None
    return text[:m.start()] + f"omip_q_asl({m.group(1)}, {int(m.group(2)) + 1})" + text[m.end():]


@pytest.mark.parametrize("mutant", [_guard_removed, _saturation_dropped, _format_narrowed],
                         ids=["guard removed", "saturation dropped", "format narrowed"])
def test_eva_catches_a_bug(mutant, root, tmp_path):
    cdir = tmp_path / "c"
    shutil.copytree(root / "generated" / "c", cdir)
    src = cdir / "omip_fixed.c"
    src.write_text(mutant(src.read_text()))
    assert eva.alarms(cdir, tmp_path / "run", whole=True, first=True)


def test_the_float_controllers_alarms_are_non_finite_results_only(root, tmp_path):
    """Single precision, every parameter over ``params_ok``'s range, every input any finite
    float: the alarms are results beyond the type (an overflow to an infinity, or NaN from
    one), each of which the controller tests by its bits before it leaves
    (docs/firmware.rst). No conversion, shift, division or access alarm. At this analysis's
    precision one uninitialised read in ``finite_n`` is left from joined states
    (``FLOAT_PRECISION`` removes it: ``python3 dev.py eva --float``)."""
    cdir = root / "generated" / "c"
    found = eva.float_alarms(cdir, tmp_path)
    assert len(found) > 50  # the analysis reached the law and the duty cycles
    kinds = {text.split(".")[0] for _, _, text in found}
    assert kinds <= {"non-finite float value", "accessing uninitialized left-value"}, kinds
    where = {eva.enclosing(cdir, f, line) for f, line, text in found
             if text.startswith("accessing uninitialized")}
    assert where <= {"finite_n"}, where
