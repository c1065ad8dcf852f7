"""The package's modules form a layered graph: each layer imports only the layers below it,
no import cycle, and each module imports on its own."""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "search"


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports_of(name: str) -> set[str]:
    """Every search.* module that ``name`` imports, at the top or inside a function (imports
    under ``if TYPE_CHECKING:`` are for annotations and never run)."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    tree = ast.parse(path.read_text())
    typing_only = {id(inner) for node in ast.walk(tree)
                   if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING"
                   for inner in ast.walk(node)}   # annotations only: never run
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                stem = ".".join(base + ([node.module] if node.module else []))
            else:
                stem = node.module or ""
            targets = [stem] + [f"{stem}.{alias.name}" for alias in node.names]
        else:
            continue
        found |= {t for t in targets if t in MODULES and t != name}
    # a package's __init__ is imported on the way to its modules; not an edge of its own
    return {t for t in found if not name.startswith(t + ".")}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for target in sorted(graph[node]):
            if state.get(target) == 1:
                return stack[stack.index(target):] + [target]
            if target not in state:
                cycle = visit(target)
                if cycle:
                    return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


def test_no_import_cycle():
    """Every import counts, function-local ones too: a local import hides a cycle, not ends it."""
    graph = {name: imports_of(name) for name in MODULES}
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


#: The layers of the package, lowest first. A module may import its own layer and the layers
#: below; modules directly in ``search/`` (the CLI, ``python -m search``, the package's API)
#: sit on top of all of them.
LAYERS = ("dynamics", "trajectories", "problem", "algorithms", "config", "results", "figures",
          "runs")


def layer_of(name: str) -> int:
    parts = name.split(".")
    if len(parts) > 1 and parts[1] in LAYERS:
        return LAYERS.index(parts[1])
    return len(LAYERS)


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    return [f"{name} -> {target}" for name, targets in sorted(graph.items())
            for target in sorted(targets) if layer_of(target) > layer_of(name)]


def test_every_module_sits_in_a_layer():
    """A new folder in ``search/`` must be given its place in LAYERS."""
    folders = {path.parent.name for path in PACKAGE.rglob("*.py") if path.parent != PACKAGE}
    assert folders <= set(LAYERS), sorted(folders - set(LAYERS))


def test_no_import_from_a_higher_layer():
    graph = {name: imports_of(name) for name in MODULES}
    assert upward_imports(graph) == []


def test_the_layer_check_finds_an_upward_import():
    assert upward_imports({"search.dynamics.arm": {"search.config.schema"},
                           "search.config.schema": {"search.dynamics.arm"},
                           "search.cli": {"search.runs.runner"}}) == [
        "search.dynamics.arm -> search.config.schema"]


def test_the_cycle_check_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


@pytest.mark.parametrize("name", sorted(MODULES))
def test_each_module_imports_alone(name):
    """In a fresh interpreter, with nothing imported before it."""
    result = subprocess.run([sys.executable, "-c", f"import {name}"], capture_output=True,
                            text=True, cwd=PACKAGE.parent, timeout=120)
    assert result.returncode == 0, result.stderr
