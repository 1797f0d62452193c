#!/usr/bin/env python3
"""Bootstrap and run omip from a fresh clone with nothing but Python 3.11+ and gcc.

Usage::

    python3 dev.py run      # the main job: omip reproduce --out out/reproduce
    python3 dev.py test     # lint + the whole test suite (what CI runs), one pytest worker
                            # per core (pytest-xdist; pass -n N to choose); as root it
                            # first installs the on-target tests' Debian packages when missing
    python3 dev.py test --fast  # the same without the tests marked slow (the edit loop)
    python3 dev.py generate # rewrite generated/ from derive/
    python3 dev.py mutate   # mutation testing by cosmic-ray on a seeded sample (hours; not
                            # part of the tests): installs the mutation extra, runs
                            # bench/mutation.py with the arguments given
    python3 dev.py wcet     # the fixed-point periods' and omip_init's static cycle bounds on
                            # the ATmega328P (tests/targets/wcet.py), each with its worst path
    python3 dev.py eva      # Frama-C's Eva on omip_q_period over its inputs: the alarms
                            # (wcet and eva, as root, first install their Debian packages)
    python3 dev.py shell    # print the path of the environment's python

The first call creates ``.venv/`` beside this file and installs the project with its
``derive`` and ``dev`` extras from ``pyproject.toml``; later calls reuse it unless
``pyproject.toml`` changed. The checkout itself goes on the environment's path (a ``.pth``
file), so the generator ``derive/`` imports there although the runtime wheel leaves it out.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
STAMP = VENV / ".omip-installed"
_QUIET = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}


def _python() -> Path:
    return VENV / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def _want_stamp() -> str:
    return hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()


def _checkout_on_path(py: Path) -> None:
    """Put this checkout on the environment's path (a ``.pth`` file).

    The generator (``derive/``), which the runtime wheel does not carry, then imports from
    anywhere in the environment, e.g. a notebook kernel.
    """
    probe = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    site = subprocess.run([str(py), "-c", probe], capture_output=True, text=True, check=True)
    pth = Path(site.stdout.strip()) / "omip_checkout.pth"
    if not pth.exists() or pth.read_text() != f"{ROOT}\n":
        pth.write_text(f"{ROOT}\n")


def ensure_env() -> Path:
    """Create and populate the project's virtual environment when needed."""
    py = _python()
    if py.exists() and STAMP.exists() and STAMP.read_text() == _want_stamp():
        _checkout_on_path(py)
        return py
    if not py.exists():
        print(f"dev.py: creating {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    pip = [str(py), "-m", "pip", "--disable-pip-version-check", "-q"]
    print("dev.py: installing the project and its extras (first run only)", flush=True)
    subprocess.run([*pip, "install", "--upgrade", "pip"], check=True)
    subprocess.run([*pip, "install", "-e", f"{ROOT}[derive,dev]"], check=True)
    _checkout_on_path(py)
    STAMP.write_text(_want_stamp())
    return py


TARGET_PACKAGES = {"avr-gcc": "gcc-avr", "avr-size": "binutils-avr", "simavr": "simavr",
                   "/usr/lib/avr/include/avr/io.h": "avr-libc",
                   "avr-objcopy": "binutils-avr", "make": "make",
                   "/usr/include/simavr/sim_avr.h": "libsimavr-dev",
                   "frama-c": "frama-c-base",
                   "arm-none-eabi-gcc": "gcc-arm-none-eabi",
                   "arm-none-eabi-size": "binutils-arm-none-eabi",
                   "/usr/lib/arm-none-eabi/newlib/thumb/v7e-m+fp/hard/libm.a":
                       "libnewlib-arm-none-eabi",
                   "qemu-system-arm": "qemu-system-arm"}
"""Debian packages of the on-target tests (the ATmega328P in simavr, the Cortex-M4F in QEMU,
the reference firmware in the loop through libsimavr) and of the static analysis (Frama-C's
Eva), by the tool (or, for a library, the file) they give."""


def ensure_target_tools() -> None:
    """Install the on-target tests' Debian packages when missing and possible (root, apt-get).

    One line either way; a failure never stops the tests (they skip with a line of their own).
    """
    import shutil  # noqa: PLC0415

    wanted = sorted({pkg for probe, pkg in TARGET_PACKAGES.items()
                     if not (Path(probe).is_file() if probe.startswith("/")
                             else shutil.which(probe))})
    if not wanted:
        return
    if os.geteuid() != 0 or shutil.which("apt-get") is None:
        print(f"dev.py: not root or no apt-get: {', '.join(wanted)} not installed; the "
              "on-target tests will be skipped", file=sys.stderr)
        return
    apt = ["apt-get", "install", "-y", "-qq", "--no-install-recommends", *wanted]
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    ok = subprocess.call(apt, env=env, **_QUIET) == 0 or (
        subprocess.call(["apt-get", "update", "-qq"], env=env, **_QUIET) == 0
        and subprocess.call(apt, env=env, **_QUIET) == 0)
    print(f"dev.py: {'installed' if ok else 'could not install'} {', '.join(wanted)} for the "
          "on-target tests", file=sys.stderr)


def main(argv: list[str]) -> int:
    """Dispatch ``run``, ``test``, ``generate``, ``mutate``, ``wcet``, ``eva`` or ``shell``."""
    if not argv or argv[0] not in {"run", "test", "generate", "mutate", "wcet", "eva",
                                   "shell"}:
        print(__doc__, file=sys.stderr)
        return 2
    py = str(ensure_env())
    cmd, rest = argv[0], argv[1:]
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    if cmd == "shell":
        print(py)
        return 0
    if cmd in ("wcet", "eva"):
        ensure_target_tools()
    if cmd in ("run", "generate", "mutate", "wcet", "eva"):
        return subprocess.call(_command(py, cmd, rest), cwd=ROOT, env=env)
    lint = subprocess.call([py, "-m", "ruff", "check", "."], cwd=ROOT, env=env)
    if lint:
        return lint
    fast = "--fast" in rest
    rest = [a for a in rest if a != "--fast"]
    if not fast:
        ensure_target_tools()
    tier = ["-m", "not slow"] if fast else []
    return subprocess.call([py, "-m", "pytest", *_workers(rest), *tier, *rest], cwd=ROOT,
                           env=env)


def _command(py: str, cmd: str, rest: list[str]) -> list[str]:
    """The command line of ``run``, ``generate``, ``wcet`` or ``mutate``.

    ``mutate`` first installs the ``mutation`` extra when it is missing.
    """
    if cmd == "run":
        return [py, "-m", "omip", "reproduce", "--out", "out/reproduce", *rest]
    if cmd == "generate":
        return [py, "-m", "derive", "generate", *rest]
    if cmd in ("wcet", "eva"):
        return [py, "-m", f"tests.targets.{cmd}", *rest]
    if subprocess.call([py, "-c", "import cosmic_ray, pytest_cov"], **_QUIET):
        print("dev.py: installing the mutation extra", flush=True)
        subprocess.run([py, "-m", "pip", "--disable-pip-version-check", "-q", "install",
                        "-e", f"{ROOT}[derive,dev,mutation]"], check=True)
    return [py, str(ROOT / "bench" / "mutation.py"), *rest]


def _workers(rest: list[str]) -> list[str]:
    """``-n CORES --dist worksteal`` (pytest-xdist), unless the arguments choose the workers.

    Also none when they turn xdist off. Work stealing: an idle worker takes tests queued for
    the other, so that a few long ones scheduled late do not leave a core idle at the end.
    """
    if any(a.startswith(("-n", "--numprocesses", "--dist")) or "no:xdist" in a for a in rest):
        return []
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return ["-n", str(cores or 1), "--dist", "worksteal"]


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
