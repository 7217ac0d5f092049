"""The package's layers import downward only, without circles (issue 22).

Every module's imports are read with :mod:`ast` (no import is executed): an import inside
``if TYPE_CHECKING:`` is type-only and not an edge. The layers, lowest first, are
:data:`LAYERS`; a module may import its own layer and the layers below it. A function-local
import is allowed only for an optional dependency (:data:`OPTIONAL`), with a comment saying so.
A sub-command's runner named by a :class:`~stewart_dyn.core.lazy.Deferred` (imported when the command
runs, for the command line's start-up time) is an import edge too: it must exist and run downward.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import stewart_dyn

PACKAGE = Path(stewart_dyn.__file__).parent
#: Lowest first; the top-level ``__init__`` (the public facade) and ``cli`` sit above all.
LAYERS = ("core", "hydraulics", "model", "sim", "viz", "control", "identification", "scenario", "tuning",
          "studies", "deploy", "cli", "__init__")
#: Optional dependencies that library code may import inside a function (commented); the
#: viewer package needs meshcat (the ``[viz]`` extra), so it counts as one.
OPTIONAL = ("meshcat", "dask", "distributed", "matplotlib", "jupytext", "h5py", "stewart_dyn.viz")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def layer(module: str) -> int:
    """Rank of ``module`` (``stewart_dyn.x.y``) in :data:`LAYERS`."""
    parts = module.split(".")
    top = parts[1] if len(parts) > 1 else "__init__"
    if top == "__main__":
        top = "cli"
    return LAYERS.index(top)


def _absolute(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _targets(module: str, is_package: bool, node: ast.Import | ast.ImportFrom) -> list[str]:
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    base = _absolute(module, is_package, node)
    return [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]


def _type_checking(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def imports(module: str) -> tuple[set[str], list[tuple[int, str]]]:
    """Run-time imports of the package by ``module`` at module level, and the
    function-local imports (line, target) of any module."""
    path = MODULES[module]
    tree = ast.parse(path.read_text())
    is_package = path.name == "__init__.py"
    top: set[str] = set()
    local: list[tuple[int, str]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if _type_checking(child):
                continue
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                for target in _targets(module, is_package, child):
                    if in_function:
                        local.append((child.lineno, target))
                    elif target.startswith("stewart_dyn"):
                        top.add(target)
            nested = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            visit(child, nested)

    visit(tree, False)
    return top, local


GRAPH = {m: {t for t in imports(m)[0] if t in MODULES and t != m} for m in MODULES}


def test_every_module_is_in_a_layer():
    for module in MODULES:
        assert layer(module) >= 0, module


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_run_downward(module):
    upward = sorted(t for t in GRAPH[module] if layer(t) > layer(module))
    assert not upward, f"{module} (layer {LAYERS[layer(module)]}) imports a higher layer: {upward}"


def _cycle() -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for t in sorted(GRAPH[m]):
            if state.get(t) == 1:
                return stack[stack.index(t):] + [t]
            if t not in state and (found := visit(t)):
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(MODULES):
        if m not in state and (found := visit(m)):
            return found
    return None


def deferred_targets(module: str) -> list[tuple[int, str, str]]:
    """``(line, module, function)`` of every ``Deferred("stewart_dyn....", "name")`` in ``module``."""
    calls = [node for node in ast.walk(ast.parse(MODULES[module].read_text())) if isinstance(node, ast.Call)
             and getattr(node.func, "id", getattr(node.func, "attr", None)) == "Deferred"]
    return [(c.lineno, c.args[0].value, c.args[1].value) for c in calls
            if len(c.args) == 2 and all(isinstance(a, ast.Constant) for a in c.args)]


DEFERRED = {m: deferred_targets(m) for m in MODULES}


@pytest.mark.parametrize("module", sorted(m for m, found in DEFERRED.items() if found))
def test_deferred_runners_exist_and_run_downward(module):
    """A runner deferred for start-up time is still a downward edge, to a function that exists
    (read with ast, as the imports are; the module is not imported here)."""
    for lineno, target, name in DEFERRED[module]:
        assert target in MODULES, f"{module}:{lineno} defers to {target}, not a module of the package"
        assert layer(target) <= layer(module), f"{module}:{lineno} defers upward to {target}"
        defined = {n.name for n in ast.parse(MODULES[target].read_text()).body
                   if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}
        assert name in defined, f"{module}:{lineno}: {target} has no function {name}"


def test_the_cli_defers_its_runners():
    """The walk finds the command line's deferred runners (it is not vacuous)."""
    assert ("stewart_dyn.model.command", "run_info") in {(t, n) for _, t, n in DEFERRED["stewart_dyn.cli"]}


def test_no_import_circles():
    cycle = _cycle()
    assert cycle is None, "import circle: " + " -> ".join(cycle or [])


def test_function_local_imports_are_optional_dependencies_and_commented():
    offenders = []
    for module, path in MODULES.items():
        lines = path.read_text().splitlines()
        for lineno, target in imports(module)[1]:
            optional = any(target == o or target.startswith(o + ".") for o in OPTIONAL)
            commented = "#" in lines[lineno - 1] or lines[lineno - 2].strip().startswith("#")
            if not (optional and commented):
                offenders.append(f"{module}:{lineno} {target}")
    assert not offenders, "function-local imports (allowed: commented optional deps): " + ", ".join(offenders)


def test_the_checker_sees_a_circle_and_an_upward_import():
    """The walk is not vacuous: a planted circle and a planted upward import are found."""
    saved = {m: set(v) for m, v in GRAPH.items()}
    try:
        GRAPH["stewart_dyn.core.atomic"].add("stewart_dyn.core.status")
        GRAPH["stewart_dyn.core.status"].add("stewart_dyn.core.atomic")
        assert _cycle() is not None
    finally:
        GRAPH.clear()
        GRAPH.update(saved)
    assert layer("stewart_dyn.sim.plant") < layer("stewart_dyn.studies.evaluation")
    assert "stewart_dyn.model.kinematics" in GRAPH["stewart_dyn.model.dynamics"]
