"""Compile CasADi functions to native code with the system C compiler, cached on disk.

:func:`compiled` generates C for a CasADi function (``CodeGenerator``), compiles it with
``$CC`` (default ``gcc``) into ``$OMIP_CACHE`` (default ``~/.cache/omip``) under a name
derived from the SHA-256 of the source, and loads it with ``casadi.external``. A compiler
failure falls back to CasADi's virtual machine with a warning, never silently.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from functools import cache
from pathlib import Path

import casadi as ca

__all__ = ["c_source", "cache_dir", "compiled", "shared_library"]

FLAGS = ("-O2", "-shared", "-fPIC", "-fno-math-errno")


def cache_dir() -> Path:
    """Where compiled functions are kept."""
    return Path(os.environ.get("OMIP_CACHE", Path.home() / ".cache" / "omip"))


@cache
def _compiler() -> str | None:
    cc = os.environ.get("CC", "gcc")
    return cc if shutil.which(cc) else None


def compiled(fun: ca.Function, *, openmp: bool = False) -> ca.Function:
    """``fun`` as a compiled external function (same inputs and outputs).

    ``openmp=True`` compiles with ``-fopenmp`` (for ``map(..., "openmp", n)`` functions).
    """
    if os.environ.get("OMIP_NO_JIT"):
        return fun
    name = fun.name()
    target = shared_library(name, c_source(fun), openmp=openmp)
    return fun if target is None else ca.external(name, str(target))


def c_source(fun: ca.Function) -> str:
    """CasADi's C for ``fun`` (one file, no header)."""
    name = fun.name()
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        gen.add(fun)
        gen.generate(tmp + os.sep)
        return (Path(tmp) / f"{name}.c").read_text()


def shared_library(name: str, source: str, *, openmp: bool = False) -> Path | None:
    """Compile C ``source`` into the cache and return the library's path.

    None when ``OMIP_NO_JIT`` is set, and (with a warning: the caller then falls back to
    CasADi's virtual machine) when there is no compiler or compiling fails.
    """
    if os.environ.get("OMIP_NO_JIT"):
        return None
    cc = _compiler()
    if cc is None:
        warnings.warn("no C compiler found: using CasADi's virtual machine (slower)",
                      RuntimeWarning, stacklevel=3)
        return None
    flags = (*FLAGS, "-fopenmp") if openmp else FLAGS
    key = hashlib.sha256((source + " ".join((cc, *flags))).encode()).hexdigest()[:20]
    target = cache_dir() / f"{name}-{key}.so"
    if not target.is_file():
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
            src = Path(tmp) / f"{name}.c"
            src.write_text(source)
            out = Path(tmp) / target.name
            proc = subprocess.run([cc, *flags, "-o", str(out), str(src), "-lm"],
                                  capture_output=True, text=True, check=False)
            if proc.returncode != 0:
                warnings.warn(f"compiling {name} failed ({proc.stderr.strip()[:200]}); "
                              "using CasADi's virtual machine", RuntimeWarning, stacklevel=3)
                return None
            out.replace(target)  # atomic: concurrent runs never see a partial file
    return target
