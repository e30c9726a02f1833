"""The import graph, read statically from the source (AST, nothing imported).

Every ``import`` and ``from ... import`` of every module of ``atm_dnf``, ``autopilot``
and ``analysis`` (at any depth: a function-level import counts) is an edge between
modules. The graph must have no cycle, ``autopilot`` must import nothing of
``atm_dnf``, and the validation layers must import plainly: no ``importlib``, no
``getattr`` on a module to find out whether a function exists.

A package's ``__init__`` running before its submodules is not an edge (it is how
Python imports); ``from package import name`` is an edge to ``package.name`` when
that is a module, else to the package.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("atm_dnf", "autopilot", "analysis")
PLAIN_IMPORT_PACKAGES = (
    "atm_dnf/validation",
    "atm_dnf/scenario",
    "atm_dnf/profiles",
    "atm_dnf/generators",
    "atm_dnf/batch/study.py",
    "atm_dnf/cli/validate.py",
)


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    found: dict[str, Path] = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            found[_module_name(path)] = path
    return found


def _resolve(name: str, module: str, is_package: bool, level: int) -> str:
    if level == 0:
        return name
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join([*base, name] if name else base)


def _imports(module: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """Modules of ours that ``module`` imports at run time (anywhere in its source, not
    counting ``if TYPE_CHECKING:`` blocks, which never run)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"
    typing_only = {
        id(inner)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
        for stmt in node.body
        for inner in ast.walk(stmt)
    }
    out: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(node.module or "", module, is_package, node.level)
            targets = [
                f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                for alias in node.names
            ]
        else:
            continue
        for target in targets:
            while target and target not in modules:  # ``import a.b.c`` of a non-module name
                target = target.rpartition(".")[0]
            if target and target != module:
                out.add(target)
    return out


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = 0

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_walk_sees_the_known_edges() -> None:
    graph = _graph()
    assert len(graph) > 60
    assert "atm_dnf.scenario.consistency" in graph["atm_dnf.scenario.loader"]
    assert "atm_dnf.profiles" in graph["atm_dnf.scenario.consistency"]
    assert "atm_dnf.validation.problems" in graph["atm_dnf.validation.tables"]
    assert "autopilot" in graph["atm_dnf.profiles.model"]


def test_no_import_cycle_between_modules() -> None:
    assert _cycles(_graph()) == []


def test_a_cycle_would_be_found() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c"]]


def test_autopilot_imports_nothing_of_atm_dnf() -> None:
    graph = _graph()
    offending = {
        (module, target)
        for module, targets in graph.items()
        if module.split(".")[0] == "autopilot"
        for target in targets
        if target.split(".")[0] == "atm_dnf"
    }
    assert offending == set()


def test_the_validation_layers_import_plainly() -> None:
    """No importlib and no ``getattr(module, ...)`` probing in the layers that check input."""
    offending = []
    for entry in PLAIN_IMPORT_PACKAGES:
        root = REPO / entry
        for path in [root] if root.suffix == ".py" else sorted(root.rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"))
            for node in ast.walk(tree):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                    if "importlib" in names:
                        offending.append(f"{path.name}:{node.lineno} importlib")
                if (
                    isinstance(node, ast.Call)
                    and isinstance(node.func, ast.Name)
                    and node.func.id == "getattr"
                    and isinstance(node.args[0], ast.Name)
                    and node.args[0].id.endswith(("module", "profiles"))
                ):
                    offending.append(f"{path.name}:{node.lineno} getattr on a module")
    assert offending == []


def _package(module: str) -> str:
    """``atm_dnf.scenario.loader`` -> ``atm_dnf.scenario``; top-level modules stay whole."""
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == "atm_dnf" and len(parts) > 1 else parts[0]


INPUT_LAYERS: dict[str, set[str]] = {
    "atm_dnf.validation": {"atm_dnf.errors"},
    "atm_dnf.profiles": {"atm_dnf.errors", "atm_dnf.validation", "atm_dnf.paths", "atm_dnf.state"},
    "atm_dnf.scenario": {
        "atm_dnf.errors",
        "atm_dnf.validation",
        "atm_dnf.paths",
        "atm_dnf.state",
        "atm_dnf.profiles",
    },
}
"""What each input layer may import of atm_dnf (besides itself): the layers below it."""


@pytest.mark.parametrize("layer", sorted(INPUT_LAYERS))
def test_the_input_layers_import_only_the_layers_below(layer: str) -> None:
    graph = _graph()
    reached = {
        _package(target)
        for module, targets in graph.items()
        if _package(module) == layer
        for target in targets
        if target.startswith("atm_dnf") and _package(target) != layer
    }
    assert reached <= INPUT_LAYERS[layer], reached - INPUT_LAYERS[layer]
