"""The paper's values as the tests use them: read from the manifest, never retyped.

Port vectors come in the order of the generated functions' ports (their element names), the
C struct in the order of ``omip_params``'s fields.
"""

from __future__ import annotations

import contextlib
import signal

import numpy as np

from omip.core.params import Params


def paper_port(function_name: str, **overrides: float) -> np.ndarray:
    """The parameter port of a generated function at Table 1 (with ``overrides``)."""
    return np.array(Params.paper(**overrides).port_vector(function_name))


def c_fields(**overrides: float) -> dict[str, float]:
    """``omip_params``'s fields at Table 1 and the documented limits (with ``overrides``)."""
    from derive.codegen.spec import PARAMS_FIELDS  # noqa: PLC0415 - the C tests only
    from omip.model.designs import designs  # noqa: PLC0415

    d = designs()
    extra = {**{f"lqr_{k}": v for k, v in d["lqr"]["gain"].items()},
             **{f"outer_{k}": v for k, v in d["outer"].items()}}
    extra.update({k: overrides.pop(k) for k in list(overrides) if k in extra})
    paper = Params.paper(**overrides)
    return {field: extra[key] if key in extra else paper.value(key)
            for field, key, _ in PARAMS_FIELDS}


def exit_status(argv: list[str]) -> int:
    """``omip.cli.main(argv)``'s exit status, argparse's own ``SystemExit`` included."""
    from omip.cli import main  # noqa: PLC0415

    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def range_edges(low: float, high: float, low_closed: bool, high_closed: bool, *,
                integer: bool = False, inside_low: bool = True) -> list[tuple[float, bool]]:
    """``(value, admitted)`` at both ends of a range: each end, the first value beyond it and
    the last one inside (one ulp, or for whole numbers one unit and a fraction).

    ``inside_low=False`` leaves out the value just above the low end (one ulp above zero can
    be admitted by the range and still refused by another rule).
    """
    import math  # noqa: PLC0415

    if integer:
        out = [(low, low_closed), (high, high_closed), (low - 1, False), (high + 1, False),
               (low + 0.5, False)]
    else:
        out = [(low, low_closed), (math.nextafter(low, -math.inf), False),
               (high, high_closed), (math.nextafter(high, math.inf), False),
               (math.nextafter(high, -math.inf), True)]
        if inside_low:
            out.append((math.nextafter(low, math.inf), True))
    return [(v, ok) for v, ok in out if math.isfinite(v)]


def is_number(text: str) -> bool:
    """Whether a range table's bound is a number (not another input's name)."""
    try:
        float(text)
    except ValueError:
        return False
    return True


@contextlib.contextmanager
def no_hang(seconds: int = 120):
    """Fail the block if it has not returned after ``seconds`` (a hang, not a speed limit:
    speed is the bench scripts' business). Main thread, POSIX only."""
    def hung(_signum, _frame):
        raise AssertionError(f"still running after {seconds} s: hung")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
