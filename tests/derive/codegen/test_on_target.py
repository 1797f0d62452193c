"""The generated controller on a simulated microcontroller: the golden vectors of
``omip_control_step`` on the ATmega328P (8-bit, no FPU) in simavr, cycle-accurate.

The toolchain (Debian's gcc-avr, avr-libc, simavr) is installed by ``python3 dev.py test``
when it is missing and it can (root and apt-get); otherwise these tests are skipped with a
line saying what is missing.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.targets import avr

pytestmark = pytest.mark.slow

if avr.missing():  # one line in the summary for the whole module
    pytest.skip(f"{', '.join(avr.missing())} not installed: the ATmega328P tests did not run "
                "(python3 dev.py test installs gcc-avr, avr-libc and simavr as root)",
                allow_module_level=True)


@pytest.fixture(scope="module")
def avr_run(root, tmp_path_factory):
    cdir = root / "generated" / "c"
    elf = avr.build(cdir, tmp_path_factory.mktemp("avr"))
    return cdir, avr.parse(avr.run(elf))


def test_the_golden_vectors_pass_on_the_atmega328p(avr_run):
    cdir, rows = avr_run
    columns, golden = avr.golden_rows(cdir)
    n_in = columns.index("status")
    assert len(rows) == len(golden) > 0
    for (status, _, outs), row in zip(rows, golden, strict=True):
        want = np.array([float(v) for v in row[n_in:]])
        assert status == int(want[0])
        scale = max(1.0, float(np.max(np.abs(want[1:]))))
        # single precision through the longest expressions: the error model of make check
        np.testing.assert_allclose(outs, want[1:], rtol=0, atol=2e-3 * scale)


def test_cycles_are_counted(avr_run):
    _, rows = avr_run
    cycles = [c for _, c, _ in rows]
    assert all(1000 < c < 10_000_000 for c in cycles)
