"""numpydoc docstrings on every public callable of the runtime and the generator's entry points.

In the style of python-control's docstring test: a public function or method documents every
parameter in a ``Parameters`` section and, unless it returns nothing, what it returns in a
``Returns`` (or ``Yields``) section; a public class documents its fields in ``Attributes`` or
``Parameters``. Public means: not underscored, defined in the module (not imported).
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import re
import typing

import pytest

import omip

GENERATOR_ENTRY_POINTS = ("derive.generate", "derive.__main__", "derive.verify.checks")


def _runtime_modules() -> list[str]:
    return ["omip", *(m.name for m in pkgutil.walk_packages(omip.__path__, "omip.")
                      if not m.name.endswith("__main__") and "_generated" not in m.name)]


def _sections(doc: str) -> dict[str, str]:
    """Section title -> body of a numpydoc docstring."""
    parts = re.split(r"^\s*(\w[\w ]*)\n\s*-{3,}\s*$", doc, flags=re.M)
    return {parts[i].strip(): parts[i + 1] for i in range(1, len(parts) - 1, 2)}


def _documented_names(body: str) -> set[str]:
    names = set()
    for line in body.splitlines():
        m = re.match(r"^\s{0,8}(\*{0,2}[\w, *]+?)\s*(:.*)?$", line)
        if m and line.strip() and not line.startswith(" " * 9):
            names |= {n.strip().lstrip("*") for n in m.group(1).split(",")}
    return names


def _callable_problems(qualname: str, fn: typing.Any) -> list[str]:
    doc = inspect.getdoc(fn) or ""
    if not doc:
        return [f"{qualname}: no docstring"]
    sections = _sections(doc)
    params = [p for p in inspect.signature(fn).parameters.values()
              if p.name not in ("self", "cls")]
    problems = []
    if params:
        listed = _documented_names(sections.get("Parameters", ""))
        missing = [p.name for p in params if p.name not in listed]
        if missing:
            problems.append(f"{qualname}: Parameters does not document {missing}")
    ret = inspect.signature(fn).return_annotation
    if ret not in ("None", None, inspect.Signature.empty) and not (
            {"Returns", "Yields"} & set(sections)):
        problems.append(f"{qualname}: no Returns section")
    return problems


def _class_problems(qualname: str, cls: type) -> list[str]:
    doc = inspect.getdoc(cls) or ""
    if not doc:
        return [f"{qualname}: no docstring"]
    problems = []
    if dataclasses.is_dataclass(cls):
        sections = _sections(doc)
        listed = (_documented_names(sections.get("Attributes", ""))
                  | _documented_names(sections.get("Parameters", "")))
        missing = [f.name for f in dataclasses.fields(cls) if f.name not in listed]
        if missing:
            problems.append(f"{qualname}: Attributes does not document {missing}")
    for name, member in vars(cls).items():
        if name.startswith("_") and name != "__call__":
            continue
        fn = member.__func__ if isinstance(member, (staticmethod, classmethod)) else member
        if isinstance(fn, property):
            if not inspect.getdoc(fn):
                problems.append(f"{qualname}.{name}: no docstring")
        elif inspect.isfunction(fn):
            problems += _callable_problems(f"{qualname}.{name}", fn)
    return problems


def _public(module_name: str) -> list[tuple[str, typing.Any]]:
    module = importlib.import_module(module_name)
    out = []
    for name, obj in vars(module).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != module_name:
            continue
        if inspect.isclass(obj) or inspect.isfunction(obj):
            out.append((f"{module_name}.{name}", obj))
    return out


def problems_of(module_name: str) -> list[str]:
    found = []
    for qualname, obj in _public(module_name):
        if inspect.isclass(obj):
            if issubclass(obj, Exception):
                found += [] if inspect.getdoc(obj) else [f"{qualname}: no docstring"]
            else:
                found += _class_problems(qualname, obj)
        else:
            found += _callable_problems(qualname, obj)
    return found


@pytest.mark.parametrize("module_name", [*_runtime_modules(), *GENERATOR_ENTRY_POINTS])
def test_public_callables_have_numpydoc_parameters_and_returns(module_name):
    problems = problems_of(module_name)
    assert not problems, "\n".join(problems)


def test_every_public_name_of_omip_is_documented_and_exported():
    for name in omip.__all__:
        obj = getattr(omip, name)
        if callable(obj):
            assert inspect.getdoc(obj), name
    assert omip.__version__


def test_the_checker_finds_an_undocumented_parameter():
    def f(a: int, b: int) -> int:
        """Sum.

        Parameters
        ----------
        a : int
            One.

        Returns
        -------
        int
            The sum.
        """
        return a + b

    assert _callable_problems("f", f) == ["f: Parameters does not document ['b']"]

    def g(a: int) -> int:
        """Twice.

        Parameters
        ----------
        a : int
            One.
        """
        return 2 * a

    assert _callable_problems("g", g) == ["g: no Returns section"]
