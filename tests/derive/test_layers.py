"""The generator's layers: a module imports only from its own layer and the layers below.

From the bottom: ``symbolic`` < ``model`` < ``control`` < (``verify``, ``codegen``) < the top
(``generate``, the command line). ``verify`` and ``codegen`` are peers and never import each
other; the runtime (``omip/``) never imports the generator at all.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

RANK = {"symbolic": 0, "model": 1, "control": 2, "verify": 3, "codegen": 3, "": 4}
TOP = {"__init__", "__main__", "generate"}


def layer_of(module: str) -> str:
    """The layer of a dotted module name under ``derive`` ("" for the top)."""
    parts = module.split(".")
    assert parts[0] == "derive", module
    return parts[1] if len(parts) > 1 and parts[1] in RANK else ""


def imported_modules(tree: ast.AST) -> list[tuple[int, str]]:
    """Every ``derive`` module a source imports, with its line (``from derive.x import y``
    counts ``derive.x.y`` when ``y`` is a module of ``derive.x``, else ``derive.x``)."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "derive"]
        elif (isinstance(node, ast.ImportFrom) and node.module and node.level == 0
              and node.module.split(".")[0] == "derive"):
            found += [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
    return found


def violations(module: str, source: str) -> list[str]:
    """The imports of ``module`` that reach a higher layer or a peer layer."""
    mine = layer_of(module)
    bad = []
    for line, target in imported_modules(ast.parse(source)):
        theirs = layer_of(target)
        if theirs != mine and RANK[theirs] >= RANK[mine]:
            bad.append(f"{module}:{line} imports {target} ({theirs or 'top'} is not below {mine})")
    return bad


def derive_modules(root: Path) -> dict[str, Path]:
    return {".".join(p.relative_to(root).with_suffix("").parts): p
            for p in sorted((root / "derive").rglob("*.py"))}


def test_every_generator_module_sits_in_a_layer(root):
    for module in derive_modules(root):
        parts = module.split(".")
        if len(parts) == 2:
            assert parts[1] in TOP, f"{module}: only {sorted(TOP)} live at the top of derive/"
        else:
            assert parts[1] in RANK, f"{module}: {parts[1]} is not a layer ({sorted(RANK)})"


def test_no_module_imports_a_higher_or_peer_layer(root):
    problems = [v for module, path in derive_modules(root).items()
                for v in violations(module, path.read_text())]
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize(("module", "source"), [
    ("derive.model.planar", "from derive.control import backstepping\n"),
    ("derive.symbolic.tidy", "from derive.model import symbols as S\n"),
    ("derive.verify.report", "from derive.codegen.c_library import render\n"),
    ("derive.codegen.golden", "import derive.verify.paper\n"),
    ("derive.control.drift", "def f():\n    from derive import generate\n"),
])
def test_an_upward_or_sideways_import_is_reported(module, source):
    assert violations(module, source)


@pytest.mark.parametrize(("module", "source"), [
    ("derive.control.drift", "from derive.model import planar\nfrom derive.control import FL\n"),
    ("derive.generate", "from derive.verify import report\nfrom derive.codegen import golden\n"),
    ("derive.verify.report", "from derive.symbolic.exact_zero import zero_check\n"),
])
def test_a_downward_import_is_allowed(module, source):
    assert not violations(module, source)


def test_the_runtime_never_imports_the_generator(root):
    for path in sorted((root / "omip").rglob("*.py")):
        for line, target in imported_modules(ast.parse(path.read_text())):
            pytest.fail(f"{path.relative_to(root)}:{line} imports {target}")


BACKENDS = ("casadi_functions", "c_library", "controller_c", "golden", "fixed_point")
"""The code generator's backends; each reads the model from ``derive.codegen.spec``."""
ALLOWED = {"c_library": {"controller_c"},  # the float C embeds the controller's hoisted blocks
           "fixed_point": {"controller_c"},  # the fixed point walks those same blocks
           "golden": {"c_library"}}  # the golden check is a C program calling the C API
"""The backends a backend may build on (its own output, not the model's expressions)."""


def _backend(target: str) -> str | None:
    parts = target.split(".")
    return parts[2] if len(parts) > 2 and parts[:2] == ["derive", "codegen"] \
        and parts[2] in BACKENDS else None


def test_every_backend_reads_the_model_from_the_spec(root):
    problems = []
    for module, path in derive_modules(root).items():
        mine = _backend(module)
        for line, target in imported_modules(ast.parse(path.read_text())):
            theirs = _backend(target)
            if theirs and theirs != mine and module != "derive.generate" \
                    and theirs not in ALLOWED.get(mine, set()):
                problems.append(f"{module}:{line} imports the backend {target}")
    assert not problems, "\n".join(problems)


def test_the_spec_is_sympy_only(root):
    tree = ast.parse((root / "derive" / "codegen" / "spec.py").read_text())
    names = [a.name for node in ast.walk(tree) if isinstance(node, ast.Import) for a in node.names]
    names += [node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
              and node.module]
    assert not [n for n in names if n.split(".")[0] == "casadi" or _backend(n)], names
