"""The command line at every range's edges admits and refuses exactly what the Python API does.

The cases come from the manifest's one range table (one ulp either side of each end, the
integer edges and a fraction for whole numbers), so a range added to the table, and taken by
``--set``, ``--hardware``, an initial-state option or a count, is probed here without a new
test. The study itself is replaced by a stub: what is under test is the checking that runs
before any work (a refusal is exit 2 and one line naming the input), not the run.
"""

from __future__ import annotations

import dataclasses

import pytest

from omip.core import artifacts
from omip.core.params import Initial, ParameterError, Params, check_named
from omip.run.experiment import Hardware
from omip.studies import comparison, reproduction
from tests.values import exit_status, is_number, range_edges

RANGES = artifacts.ranges()
NAME = {"lam": "lambda"}  # the table's name of a field (the message names what was typed)


WHOLE = {"runs", "seed"} | {f.name for f in dataclasses.fields(Hardware)
                            if str(f.type).startswith("int")}
"""The whole-number inputs: the counts and the hardware's integer fields."""


def _edges(name: str) -> list[tuple[float, bool]]:
    r = RANGES[name]
    return range_edges(float(r["low"]), float(r["high"]), r["low_closed"], r["high_closed"],
                       integer=name in WHOLE)


def _numeric(name: str) -> bool:
    r = RANGES.get(name)
    return r is not None and is_number(r["low"]) and is_number(r["high"])


def _api(make, **kw) -> bool:
    try:
        make(**kw)
    except ParameterError:
        return False
    return True


def _hardware(**kw):
    Hardware(**kw).resolved(Params.paper())


CASES = (
    [("reproduce", ["--set", f"{f.name}={v!r}"], f.name, _api(Params.paper, **{f.name: v}))
     for f in dataclasses.fields(Params) if _numeric(NAME.get(f.name, f.name))
     for v, _ in _edges(NAME.get(f.name, f.name))]
    + [("reproduce", [f"--{n}", repr(v)], n, _api(Initial.paper, **{n: v}))
       for n in ("alpha0", "beta0", "lhat0") for v, _ in _edges(n)]
    + [("reproduce", ["--hardware", f"{f.name}={v!r}"], f.name,
        v == int(v) and _api(_hardware, **{f.name: int(v)}) if f.name in WHOLE
        else _api(_hardware, **{f.name: v}))  # a whole-number field refuses a fraction
       for f in dataclasses.fields(Hardware) if _numeric(f.name) for v, _ in _edges(f.name)]
    + [(cmd, ["--duration", repr(v)], "duration", _api(check_named, name="duration", value=v))
       for cmd in ("reproduce", "compare") for v, _ in _edges("duration")]
    + [("compare", [f"--{n}", str(int(v))], n, ok)
       for n in ("runs", "seed") for v, ok in _edges(n) if v == int(v)]
)
"""``(command, arguments, the input's name, whether the Python API admits the value)``."""


class ReachedStudyError(Exception):
    """The command got past its checks to the study."""


@pytest.fixture
def stubbed(monkeypatch):
    def study(*_args, **_kwargs):
        raise ReachedStudyError

    monkeypatch.setattr(reproduction, "reproduce", study)
    monkeypatch.setattr(comparison, "compare", study)


def test_every_numeric_range_that_the_command_line_takes_is_probed():
    names = {name for _, _, name, _ in CASES}
    assert names >= {"M", "m", "l", "g", "K1", "lam", "alpha0", "lhat0", "runs", "seed",
                     "duration", "sample_time", "noise_v"}
    assert all(any(not ok for _, _, n, ok in CASES if n == name) for name in names)
    assert all(any(ok for _, _, n, ok in CASES if n == name) for name in names)


@pytest.mark.usefixtures("stubbed")
@pytest.mark.parametrize(("command", "args", "name", "admitted"), CASES,
                         ids=[f"{c}{''.join(a)}" for c, a, _, _ in CASES])
def test_the_command_line_agrees_with_the_api_at_the_edge(command, args, name, admitted,
                                                          tmp_path, capsys):
    argv = [command, *args, "--out", str(tmp_path / "out")]
    if command == "reproduce" and args[0] != "--hardware":
        argv.append("--no-experiment")
    if admitted:
        with pytest.raises(ReachedStudyError):
            exit_status(argv)
        return
    assert exit_status(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert name in err, err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()  # refused before anything was written
