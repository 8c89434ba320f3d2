"""The package's folders are its layers: no import circle, and no import from a lower layer to a higher one.

Walks every module's imports with ``ast`` (top-level and inside functions alike), so a lazy import
against the order fails too. The facade ``hydromj/__init__.py`` loads its names on first use and is
the one module allowed to name every layer.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "hydromj"

#: Lowest first; a module may import its own layer and the ones before it.
LAYERS = ("foundations", "physics", "controllers", "scenarios", "sim", "analysis", "outputs", "studies", "envs",
          "cli")
FOUNDATIONS = {"params", "units", "measurements", "layout", "_jit"}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer_of(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "facade"
    if parts[1] in FOUNDATIONS:
        return "foundations"
    return parts[1]


def imports_of(path: Path) -> set[str]:
    """The hydromj modules ``path`` imports (resolved to module names, relative imports included)."""
    me = module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "hydromj"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            elif node.module and node.module.split(".")[0] == "hydromj":
                target = node.module
            else:
                continue
            for alias in node.names:  # `from . import plant` names a module; `from .plant import Plant` does not
                candidate = f"{target}.{alias.name}"
                found.add(candidate if _is_module(candidate) else target)
    return {_existing(m) for m in found}


def _is_module(name: str) -> bool:
    path = PACKAGE.parent.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def _existing(name: str) -> str:
    while not _is_module(name):
        name = name.rpartition(".")[0]
    return name


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
GRAPH = {m: imports_of(p) - {m} for m, p in MODULES.items()}


def test_every_module_belongs_to_a_known_layer():
    unknown = {m for m in MODULES if layer_of(m) not in LAYERS + ("facade",)}
    assert not unknown, f"modules outside the layers {LAYERS}: {sorted(unknown)}"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if layer_of(m) != "facade"))
def test_no_import_against_the_layer_order(module):
    rank = LAYERS.index(layer_of(module))
    wrong = sorted(t for t in GRAPH[module] if layer_of(t) == "facade" or LAYERS.index(layer_of(t)) > rank)
    assert not wrong, f"{module} ({layer_of(module)}) imports a higher layer: {wrong}"


def test_no_import_circles():
    # a package's __init__ re-exporting its own modules is the package, not a circle through it
    def edges(m):
        return {t for t in GRAPH[m] if not (MODULES[t].name == "__init__.py" and m.startswith(t + "."))
                and layer_of(t) != "facade"}

    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in sorted(edges(m)):
            if state.get(t) == 1:
                cycle = stack[stack.index(t):] + [t]
                pytest.fail("import circle: " + " -> ".join(cycle))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(m for m in MODULES if layer_of(m) != "facade"):
        if m not in state:
            visit(m)


def test_the_walk_sees_relative_and_lazy_imports():
    # the walk itself must see what it polices: the native engine's userdata layout, the plant's lazy native import
    assert "hydromj.physics.callback" in GRAPH["hydromj.physics.native"]
    assert "hydromj.physics.native" in GRAPH["hydromj.physics.plant"]
    assert "hydromj.physics.linkage" in GRAPH["hydromj.controllers.nominal"]
    assert "hydromj.cli.common" in GRAPH["hydromj.cli.run"]


def test_nothing_but_scripts_imports_the_command_lines():
    users = sorted(m for m, deps in GRAPH.items() if layer_of(m) != "cli" and any(layer_of(t) == "cli" for t in deps))
    assert not users


def test_every_module_says_what_it_is():
    silent = []
    for m, path in MODULES.items():
        doc = ast.get_docstring(ast.parse(path.read_text()))
        if not doc or not doc.strip():
            silent.append(m)
    assert not silent, f"modules without a first-line docstring: {silent}"


def test_the_public_api_is_short_and_importable():
    import hydromj
    from hydromj import NominalModel, Plant, PlantConfig, RunResult, get_scenario, linearize, simulate  # noqa: F401

    for name in hydromj.__all__:
        assert getattr(hydromj, name) is not None, name


def _top_level_names(tree: ast.Module) -> set[str]:
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names |= {n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)}
        elif isinstance(node, (ast.If, ast.Try)):  # a guarded import or definition
            names |= _top_level_names(ast.Module(body=[*node.body, *getattr(node, "orelse", [])], type_ignores=[]))
    return names


def test_every_name_a_module_exports_is_defined_there():
    """``from module import *`` fails on a name in ``__all__`` the module no longer has (outputs.report and
    analysis.modes still exported the ``main`` that moved to cli). The facade's names load lazily: it is left out."""
    stale = {}
    for m, path in MODULES.items():
        if m == "hydromj":
            continue
        tree = ast.parse(path.read_text())
        exported = [n for node in tree.body if isinstance(node, ast.Assign)
                    for t in node.targets if isinstance(t, ast.Name) and t.id == "__all__"
                    for n in ast.literal_eval(node.value)]
        missing = sorted(set(exported) - _top_level_names(tree))
        if missing:
            stale[m] = missing
    assert not stale, f"__all__ names a module does not define: {stale}"
