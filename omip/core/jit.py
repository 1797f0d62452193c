"""Compile CasADi functions to native code with the system C compiler, cached on disk.

:func:`compiled` generates C for a CasADi function (``CodeGenerator``), compiles it with
``$CC`` (default ``gcc``) into the cache directory under a name derived from the SHA-256 of
the source, and loads it with ``casadi.external``. A compiler failure falls back to CasADi's
virtual machine with a warning, never silently.

Security model: the cache (``$OMIP_CACHE``, default ``~/.cache/omip``) is used only when it is
a directory owned by the current user and writable by nobody else (it is created 0700);
otherwise, or when it cannot be created (a read-only or missing home), a private temporary
directory is used, with a warning. Every library compiled here has its SHA-256 recorded beside
it, and a library is loaded only when it is owned by the current user, writable by nobody
else, and its bytes match that record; anything else (planted, truncated, flipped) is
compiled again.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from functools import cache
from pathlib import Path

import casadi as ca

from omip.core.artifacts import untrusted as _insecure

__all__ = ["c_source", "cache_dir", "compiled", "compiler", "shared_library"]

FLAGS = ("-O2", "-shared", "-fPIC", "-fno-math-errno", "-fno-semantic-interposition",
         "-ffp-contract=off")
"""How every library here is compiled.

``-fno-semantic-interposition``: CasADi's C defines its helpers (``casadi_sq``,
``casadi_fabs``, ``casadi_fmin``, ``casadi_fmax``) as global functions; in a ``-fPIC``
library each call would otherwise go through the PLT and never be inlined (about 140 calls
per Dormand-Prince step, about 30 % of its time). ``-ffp-contract=off``: no multiply-add is
fused, on any target, so the numbers are the same wherever the library is built.
"""


def _private_temporary() -> Path:
    path = Path(tempfile.mkdtemp(prefix="omip-cache-"))  # 0700, ours
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


@cache
def cache_dir() -> Path:
    """Where compiled functions are kept: ``$OMIP_CACHE`` or ``~/.cache/omip``, if safe.

    Falls back, with a warning, to a private temporary directory for this process when the
    directory cannot be created or is not private to the current user (module docstring).

    Returns
    -------
    pathlib.Path
        A directory owned by the current user that nobody else can write.
    """
    env = os.environ.get("OMIP_CACHE")
    try:
        wanted = Path(env) if env else Path.home() / ".cache" / "omip"
        wanted.mkdir(mode=0o700, parents=True, exist_ok=True)
    except (OSError, RuntimeError) as exc:  # read-only or missing home, bad path
        warnings.warn(f"cannot create the compile cache ({exc}); using a private temporary "
                      "directory", RuntimeWarning, stacklevel=2)
        return _private_temporary()
    problem = _insecure(wanted, directory=True)
    if problem:
        warnings.warn(f"refusing the compile cache {wanted}: it {problem}; using a private "
                      "temporary directory", RuntimeWarning, stacklevel=2)
        return _private_temporary()
    return wanted


@cache
def compiler() -> str | None:
    """The C compiler every library here is built with: ``$CC`` (default ``gcc``).

    Returns
    -------
    str or None
        Its name, or None when it is not on the ``PATH``.
    """
    cc = os.environ.get("CC", "gcc")
    return cc if shutil.which(cc) else None


def compiled(fun: ca.Function, *, openmp: bool = False) -> ca.Function:
    """``fun`` as a compiled external function (same inputs and outputs).

    Parameters
    ----------
    fun : casadi.Function
        The function to compile.
    openmp : bool, optional
        Compile with ``-fopenmp`` (for ``map(..., "openmp", n)`` functions).

    Returns
    -------
    casadi.Function
        The compiled function, or ``fun`` itself where no compiler is available.
    """
    if os.environ.get("OMIP_NO_JIT"):
        return fun
    name = fun.name()
    target = shared_library(name, c_source(fun), openmp=openmp)
    return fun if target is None else ca.external(name, str(target))


def c_source(fun: ca.Function, *more: ca.Function) -> str:
    """CasADi's C for ``fun`` (and ``more`` functions: one file, no header).

    Parameters
    ----------
    fun : casadi.Function
        The function (its name names the file).
    *more : casadi.Function
        Further functions in the same file.

    Returns
    -------
    str
        The C source.
    """
    name = fun.name()
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        for f in (fun, *more):
            gen.add(f)
        gen.generate(tmp + os.sep)
        return (Path(tmp) / f"{name}.c").read_text()


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _record(target: Path) -> Path:
    return target.with_name(target.name + ".sha256")


def _trusted(target: Path) -> bool:
    """The library and its record are ours, private, and the bytes match the record."""
    record = _record(target)
    if _insecure(target, directory=False) or _insecure(record, directory=False):
        return False
    try:
        return record.read_text().strip() == _digest(target)
    except OSError:
        return False


def _compile(cc: str, flags: tuple[str, ...], name: str, source: str, target: Path,
             libraries: tuple[str, ...] = ()) -> str:
    """Compile into ``target`` and write its record, both atomically; '' or the error."""
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        src = Path(tmp) / f"{name}.c"
        src.write_text(source)
        out = Path(tmp) / target.name
        proc = subprocess.run([cc, *flags, "-o", str(out), str(src), *libraries, "-lm"],
                              capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            return proc.stderr.strip()[:200] or f"exit {proc.returncode}"
        out.chmod(0o700)  # whatever the umask: nobody else may write what gets loaded
        record = Path(tmp) / _record(target).name
        record.write_text(_digest(out) + "\n")
        record.chmod(0o600)
        out.replace(target)  # atomic: concurrent runs never see a partial file
        record.replace(_record(target))
    return ""


def shared_library(name: str, source: str, *, openmp: bool = False,
                   extra_flags: tuple[str, ...] = (),
                   libraries: tuple[str, ...] = ()) -> Path | None:
    """Compile C ``source`` into the cache and return the verified library's path.

    A cached library that fails verification (module docstring) is compiled again; load the
    returned path right away.

    Parameters
    ----------
    name : str
        The library's name in the cache.
    source : str
        The C source.
    openmp : bool, optional
        Compile with ``-fopenmp``.
    extra_flags : tuple of str, optional
        More compiler flags (part of the cache key).
    libraries : tuple of str, optional
        Linker arguments after the source (``-L``, ``-l``; part of the cache key).

    Returns
    -------
    pathlib.Path or None
        The library; None when ``OMIP_NO_JIT`` is set, and (with a warning: the caller then
        falls back to CasADi's virtual machine) when there is no compiler or compiling fails.
    """
    if os.environ.get("OMIP_NO_JIT"):
        return None
    cc = compiler()
    if cc is None:
        warnings.warn("no C compiler found: using CasADi's virtual machine (slower)",
                      RuntimeWarning, stacklevel=3)
        return None
    flags = (*FLAGS, *(("-fopenmp",) if openmp else ()), *extra_flags)
    key = hashlib.sha256((source + " ".join((cc, *flags, *libraries))).encode()).hexdigest()[:20]
    target = cache_dir() / f"{name}-{key}.so"
    for _ in range(2):  # a concurrent writer may replace the pair between two steps
        if _trusted(target):
            return target
        error = _compile(cc, flags, name, source, target, libraries)
        if error:
            warnings.warn(f"compiling {name} failed ({error}); using CasADi's virtual "
                          "machine", RuntimeWarning, stacklevel=3)
            return None
    if _trusted(target):
        return target
    warnings.warn(f"the compiled {target.name} does not verify; using CasADi's virtual "
                  "machine", RuntimeWarning, stacklevel=3)
    return None


def step_driver(step: ca.Function, suffix: str, driver: str,
                others: dict[str, ca.Function] | None = None, *,
                link: tuple[tuple[str, ...], tuple[str, ...]] = ((), ()),
                **sizes: int) -> ctypes.CDLL | None:
    """CasADi's C of ``step`` with a C ``driver`` appended, compiled, verified and loaded.

    The driver sees ``OMIP_STEP`` (the step's C name), ``OMIP_<ROLE>`` (the C name of each of
    ``others``), ``OMIP_SZ_W``, ``OMIP_SZ_IW``, ``OMIP_SZ_ARG``, ``OMIP_SZ_RES`` (work sizes
    enough for every function) and ``OMIP_<NAME>`` for each of ``sizes``.

    Parameters
    ----------
    step : casadi.Function
        The function the driver calls.
    suffix : str
        Appended to the step's name for the library's name in the cache.
    driver : str
        The C source of the driver.
    others : dict of str to casadi.Function, optional
        More functions the driver calls, by role (``{"START": rhs}`` defines ``OMIP_START``).
    link : tuple of two tuples of str, optional
        Extra compiler flags and linker arguments (:func:`shared_library`).
    **sizes : int
        Further ``#define OMIP_<NAME>`` values (array sizes).

    Returns
    -------
    ctypes.CDLL or None
        The library; None when :func:`shared_library` gives none.
    """
    others = others or {}
    funs = (step, *others.values())
    work = {k: max(getattr(f, f"sz_{k[3:].lower()}")() for f in funs)
            for k in ("SZ_W", "SZ_IW", "SZ_ARG", "SZ_RES")}
    names = {"STEP": step.name()} | {role: f.name() for role, f in others.items()}
    defines = "".join(f"#define OMIP_{k} {v}\n" for k, v in {**names, **sizes, **work}.items())
    source = c_source(*funs) + "\n" + defines + driver
    path = shared_library(step.name() + suffix, source, extra_flags=link[0], libraries=link[1])
    return None if path is None else ctypes.CDLL(str(path))
