"""``docs/firmware.rst``'s table of what a firmware compiles is exact.

Each variant builds, links and runs from the listed files alone (strict warnings, its flags),
and fails to build when any one of them is left out; the program calls every controller of
the variant.
"""

from __future__ import annotations

import re
import shutil
import subprocess

import pytest

from derive.codegen.c_library import STRICT_CFLAGS

MAINS = {
    "double": """#include "omip.h"
int main(void)
{
    static const int laws[3] = {OMIP_LAW_ADAPTIVE, OMIP_LAW_LQR, OMIP_LAW_OUTER};
    omip_params p = OMIP_ROBOT_DEFAULTS;
    omip_controller ctl;
    omip_state s = {0};
    omip_reference ref = OMIP_REFERENCE_UPRIGHT;
    omip_command cmd;
    omip_real v[2] = {OMIP_R(0.0), OMIP_R(0.0)}, duty[OMIP_N_WHEELS];
    int k;
    s.alpha = OMIP_R(0.05);
    s.lhat_x = s.lhat_y = OMIP_R(0.3);
    for (k = 0; k < 3; ++k) {
        p.law = laws[k];
        if (omip_init(&p, &ctl) != OMIP_OK
            || omip_period(&ctl, &s, &ref, v, OMIP_R(0.01), &cmd, duty) != OMIP_OK
            || !(cmd.F_x != OMIP_R(0.0))) {
            return 1;
        }
    }
    return 0;
}
""",
    "fixed point": """#include "omip_fixed.h"
#include "omip.h"
int main(void)
{
    omip_q_state s = {0, 0, 0, 0, 0, 0, 0, 0};
    omip_q_reference ref = {{0, 0, 0}, {0, 0, 0}, 0};
    omip_q_platform pl = {0, 0, 0, 0};
    omip_q_command c;
    int32_t v[2] = {0, 0}, duty[OMIP_Q_N_WHEELS];
    s.alpha = omip_q_from(0.05, OMIP_Q_FRAC_ALPHA);
    s.lhat_x = s.lhat_y = omip_q_from(0.3, OMIP_Q_FRAC_LHAT_X);
    if (omip_q_period(&s, &ref, v, omip_q_from(0.01, OMIP_Q_FRAC_DT), &c, duty) != OMIP_OK
        || c.F_x == 0) {
        return 1;
    }
    if (omip_q_lqr_period(&s, &pl, &ref, &c, duty) != OMIP_OK || c.F_x == 0) {
        return 1;
    }
    {
        omip_q_filter f = {0, 0, 0, 0}, next;
        return omip_q_outer_period(&s, &pl, &f, &ref, omip_q_from(0.01, OMIP_Q_FRAC_DT), &c,
                                   duty, &next) != OMIP_OK || c.F_x == 0;
    }
}
""",
}
MAINS["single"] = MAINS["double"]


def _table(root) -> dict[str, dict[str, list[str]]]:
    """The docs' rows: variant to its ``compile``, ``headers`` and ``flags``."""
    text = (root / "docs" / "firmware.rst").read_text()
    section = text.split("Which sources a firmware compiles")[1].split(".. list-table::")[1]
    lines = section.splitlines()[1:]
    end = next(i for i, ln in enumerate(lines) if ln and not ln.startswith(" "))
    body = "\n".join(lines[:end])
    rows = {}
    for row in re.split(r"\n   \* - ", body)[2:]:  # past the header row
        cells = [c.strip() for c in re.split(r"\n     - ", row)]
        names = [re.findall(r"``([^`]+)``", c) for c in cells]
        rows[cells[0]] = {"compile": names[2], "headers": names[3], "flags": names[4]}
    return rows


def _build(files, variant: str, flags: list[str], tmp_path) -> subprocess.CompletedProcess:
    work = tmp_path / "fw"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir()
    for f in files:
        shutil.copy(f, work / f.name)
    (work / "main.c").write_text(MAINS[variant])
    sources = [str(work / "main.c"), *(str(work / f.name) for f in files
                                       if f.suffix == ".c")]
    build = subprocess.run(["gcc", *STRICT_CFLAGS, "-O2", *flags, "-I", str(work), "-o",
                            str(work / "fw"), *sources, "-lm"], capture_output=True, text=True,
                           check=False)
    if build.returncode:
        return build
    return subprocess.run([str(work / "fw")], capture_output=True, text=True, check=False)


def test_the_table_names_every_variant(root):
    assert set(_table(root)) == set(MAINS)


@pytest.mark.parametrize("variant", list(MAINS))
def test_a_variant_builds_from_its_listed_files_alone(root, tmp_path, variant):
    row = _table(root)[variant]
    cdir = root / "generated" / "c"
    files = [cdir / f for f in row["compile"] + row["headers"]]
    ran = _build(files, variant, row["flags"], tmp_path)
    assert ran.returncode == 0, ran.stderr
    for left_out in files:
        rest = [f for f in files if f != left_out]
        assert _build(rest, variant, row["flags"], tmp_path).returncode != 0, left_out.name
