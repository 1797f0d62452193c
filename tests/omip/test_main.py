"""``python -m omip`` is the console script: its exit codes and its output."""

from __future__ import annotations

import subprocess
import sys


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "omip", *args], capture_output=True, text=True,
                          check=False)


def test_help_exits_zero_and_names_the_commands():
    out = _run("--help")
    assert out.returncode == 0
    assert "reproduce" in out.stdout
    assert "compare" in out.stdout


def test_a_bad_option_is_one_line_and_exit_2():
    out = _run("reproduce", "--duration", "-1")
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1
    assert "duration" in out.stderr


def test_every_commands_help_formats():
    """argparse expands ``%`` in help strings: a bare ``95 % i...`` once crashed ``omip
    --help`` with a traceback."""
    import argparse  # noqa: PLC0415

    from omip import cli  # noqa: PLC0415

    top = cli._parser()
    subs = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction))
    assert len(subs.choices) >= 6
    for name, parser in subs.choices.items():
        text = parser.format_help()
        assert f"omip {name}" in text, name
    assert "95 % intervals" in " ".join(top.format_help().split())
