"""The runtime's layers: a module imports only from its own layer and the layers below.

From the bottom, in the order data flows: ``core`` (artifacts, parameters, compiling) <
``model`` (controllers, layout, loop, designs ...) < ``run`` (one run, the virtual robot,
batches, metrics) < ``show`` (figures, animation, report text) < ``studies`` < the top (the
command line and ``omip/__init__``'s re-exports). No module imports another's private names,
and the runtime never imports the generator or sympy.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

RANK = {"core": 0, "model": 1, "run": 2, "show": 3, "studies": 4, "": 5}
TOP = {"__init__", "__main__", "cli"}
FORBIDDEN = ("derive", "sympy")


def layer_of(module: str) -> str:
    """The layer of a dotted module name under ``omip`` ("" for the top)."""
    parts = module.split(".")
    assert parts[0] == "omip", module
    return parts[1] if len(parts) > 1 and parts[1] in RANK else ""


def imports(tree: ast.AST) -> list[tuple[int, str, str]]:
    """``(line, module, name)`` of every import; ``name`` is "" for ``import module``."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name, "") for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found += [(node.lineno, node.module, a.name) for a in node.names]
    return found


def violations(module: str, source: str) -> list[str]:
    """The imports of ``module`` that reach a higher or forbidden layer or a private name."""
    tree = ast.parse(source)
    mine, bad = layer_of(module), []
    aliases = {}
    for line, target, name in imports(tree):
        root = target.split(".")[0]
        if root in FORBIDDEN:
            bad.append(f"{module}:{line} imports {target} (the runtime never does)")
            continue
        if root != "omip":
            continue
        theirs = layer_of(f"{target}.{name}" if name else target)
        if theirs != mine and RANK[theirs] > RANK[mine]:
            bad.append(f"{module}:{line} imports {target} ({theirs or 'top'} is above {mine})")
        if name.startswith("_") and not name.startswith("__"):
            bad.append(f"{module}:{line} imports the private {target}.{name}")
        if name:
            aliases[name] = target
    for node in ast.walk(tree):  # module._private through an imported module
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in aliases and node.attr.startswith("_")
                and not node.attr.startswith("__")):
            bad.append(f"{module}:{node.lineno} reads the private "
                       f"{aliases[node.value.id]}.{node.value.id}.{node.attr}")
    return bad


def runtime_modules(root: Path) -> dict[str, Path]:
    return {".".join(p.relative_to(root).with_suffix("").parts): p
            for p in sorted((root / "omip").rglob("*.py"))
            if "_generated" not in p.parts}


def test_every_runtime_module_sits_in_a_layer(root):
    for module in runtime_modules(root):
        parts = module.split(".")
        if len(parts) == 2:
            assert parts[1] in TOP, f"{module}: only {sorted(TOP)} live at the top of omip/"
        else:
            assert parts[1] in RANK, f"{module}: {parts[1]} is not a layer ({sorted(RANK)})"


def test_no_module_imports_a_higher_layer_or_a_private_name(root):
    problems = [v for module, path in runtime_modules(root).items()
                for v in violations(module, path.read_text())]
    assert not problems, "\n".join(problems)


def test_the_test_tree_mirrors_the_sub_packages(root):
    for pkg in (p for p in RANK if p):
        modules = {p.stem for p in (root / "omip" / pkg).glob("*.py") if p.stem != "__init__"}
        tests = root / "tests" / "omip" / pkg
        assert tests.is_dir(), f"tests/omip/{pkg}/ is missing"
        stray = [t.name for t in tests.glob("test_*.py")
                 if not any(t.stem.removeprefix("test_").startswith(m) for m in modules)]
        assert not stray, f"tests/omip/{pkg}/ tests no module of omip/{pkg}/: {stray}"


@pytest.mark.parametrize(("module", "source"), [
    ("omip.core.params", "from omip.model import designs\n"),
    ("omip.model.loop", "from omip.run.simulation import simulate\n"),
    ("omip.run.batch", "def f():\n    from omip.studies import sweeps\n"),
    ("omip.show.figures", "import omip.studies.claims\n"),
    ("omip.studies.sweeps", "from omip.run.montecarlo import _draws\n"),
    ("omip.studies.sweeps", "from omip.run import montecarlo\nx = montecarlo._draws\n"),
    ("omip.run.simulation", "import sympy\n"),
    ("omip.model.loop", "from derive.model import symbols\n"),
])
def test_an_upward_import_or_a_private_name_is_reported(module, source):
    assert violations(module, source)


@pytest.mark.parametrize(("module", "source"), [
    ("omip.studies.sweeps", "from omip.run.montecarlo import draw_scenarios\n"),
    ("omip.run.simulation", "from omip.run.driver import Run\n"),
    ("omip.cli", "from omip.studies import sweeps\n"),
])
def test_a_downward_or_sideways_import_passes(module, source):
    assert not violations(module, source)
