"""omip.core.jit: the compile cache never loads what another user could have written."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import casadi as ca
import pytest

from omip.core import jit

pytestmark = pytest.mark.skipif(jit.compiler() is None, reason="needs a C compiler")

SOURCE = "double omip_jit_probe(double x) { return 2.0 * x + 1.0; }\n"
PLANTED = r"""
#include <stdio.h>
__attribute__((constructor)) static void planted(void)
{
    FILE *f = fopen(getenv("OMIP_MARKER"), "w");
    if (f) { fputs("planted code ran", f); fclose(f); }
}
double omip_jit_probe(double x) { return -1.0; }
"""


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A fresh cache directory for this test; the process's own is restored afterwards."""
    path = tmp_path / "cache"
    monkeypatch.setenv("OMIP_CACHE", str(path))
    jit.cache_dir.cache_clear()
    yield path
    jit.cache_dir.cache_clear()


def _probe(path: Path) -> float:
    code = ("import ctypes, sys; lib = ctypes.CDLL(sys.argv[1]); "
            "f = lib.omip_jit_probe; f.restype = ctypes.c_double; "
            "f.argtypes = [ctypes.c_double]; print(f(3.0))")
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                         text=True, check=True)
    return float(out.stdout)


def test_cache_directory_is_created_private(cache):
    assert jit.cache_dir() == cache
    assert stat.S_IMODE(cache.stat().st_mode) == 0o700


def test_library_carries_its_hash_and_computes(cache):
    lib = jit.shared_library("omip_jit_probe", SOURCE)
    assert lib.parent == cache
    record = lib.with_name(lib.name + ".sha256").read_text().strip()
    assert record == jit._digest(lib)
    assert _probe(lib) == 7.0


@pytest.mark.parametrize("mode", [0o777, 0o770, 0o722])
def test_a_shared_cache_directory_is_refused(cache, mode):
    cache.mkdir()
    cache.chmod(mode)
    with pytest.warns(RuntimeWarning, match="writable by group or others"):
        used = jit.cache_dir()
    assert used != cache
    assert stat.S_IMODE(used.stat().st_mode) == 0o700


@pytest.mark.skipif(not hasattr(os, "chown") or os.geteuid() != 0, reason="needs root")
def test_a_cache_directory_of_another_user_is_refused(cache):
    cache.mkdir(mode=0o700)
    os.chown(cache, 65534, 65534)
    with pytest.warns(RuntimeWarning, match="owned by uid 65534"):
        assert jit.cache_dir() != cache


@pytest.mark.usefixtures("cache")
def test_a_planted_library_is_never_loaded(tmp_path, monkeypatch):
    """Another user's library under the predictable name: recompiled, its code never runs."""
    lib = jit.shared_library("omip_jit_probe", SOURCE)
    planted_src = tmp_path / "planted.c"
    planted_src.write_text(PLANTED)
    subprocess.run(["gcc", "-shared", "-fPIC", "-o", str(lib), str(planted_src)], check=True)
    marker = tmp_path / "marker"
    monkeypatch.setenv("OMIP_MARKER", str(marker))
    again = jit.shared_library("omip_jit_probe", SOURCE)
    assert again == lib
    assert _probe(again) == 7.0
    assert not marker.exists()


@pytest.mark.parametrize("damage", ["truncate", "empty", "flip"])
@pytest.mark.usefixtures("cache")
def test_a_corrupted_library_is_compiled_again(damage):
    lib = jit.shared_library("omip_jit_probe", SOURCE)
    data = bytearray(lib.read_bytes())
    if damage == "truncate":
        data = data[: len(data) // 2]
    elif damage == "empty":
        data = bytearray()
    else:
        data[len(data) // 2] ^= 0x01
    lib.write_bytes(bytes(data))
    again = jit.shared_library("omip_jit_probe", SOURCE)
    assert jit._trusted(again)
    assert _probe(again) == 7.0


@pytest.mark.usefixtures("cache")
def test_a_group_writable_library_is_compiled_again():
    lib = jit.shared_library("omip_jit_probe", SOURCE)
    lib.chmod(0o777)
    again = jit.shared_library("omip_jit_probe", SOURCE)
    assert stat.S_IMODE(again.stat().st_mode) & 0o022 == 0


def test_a_home_that_cannot_hold_the_cache_falls_back(monkeypatch):
    monkeypatch.delenv("OMIP_CACHE", raising=False)
    monkeypatch.setenv("HOME", "/proc/omip-no-such-home")
    jit.cache_dir.cache_clear()
    try:
        with pytest.warns(RuntimeWarning, match="cannot create the compile cache"):
            used = jit.cache_dir()
        assert stat.S_IMODE(used.stat().st_mode) == 0o700
        fun = ca.Function("omip_jit_home", [x := ca.SX.sym("x")], [2 * x])
        assert float(jit.compiled(fun)(3.0)) == 6.0
    finally:
        jit.cache_dir.cache_clear()


def test_no_home_at_all_falls_back(monkeypatch):
    monkeypatch.delenv("OMIP_CACHE", raising=False)

    def no_home():
        raise RuntimeError("Could not determine home directory.")

    monkeypatch.setattr(Path, "home", staticmethod(no_home))
    jit.cache_dir.cache_clear()
    try:
        with pytest.warns(RuntimeWarning, match="cannot create the compile cache"):
            jit.cache_dir()
    finally:
        jit.cache_dir.cache_clear()


@pytest.mark.slow
def test_four_processes_racing_on_one_cache_all_get_a_verified_library(cache):
    code = ("import sys; from omip.core import jit; "
            f"src = {SOURCE!r}; "
            "lib = jit.shared_library('omip_jit_race', src); "
            "print(lib if lib is not None and jit._trusted(lib) else 'UNTRUSTED')")
    env = {**os.environ, "OMIP_CACHE": str(cache)}
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(4)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    paths = {out.strip() for out, _ in outs}
    assert len(paths) == 1
    assert "UNTRUSTED" not in paths
    assert _probe(Path(paths.pop())) == 7.0


@pytest.mark.usefixtures("cache")
def test_a_permissive_umask_still_gives_a_trusted_library():
    old = os.umask(0o002)  # group-writable files by default, as on some systems
    try:
        lib = jit.shared_library("omip_jit_probe", SOURCE)
    finally:
        os.umask(old)
    assert lib is not None
    assert jit._trusted(lib)
