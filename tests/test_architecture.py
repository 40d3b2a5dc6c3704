"""The shape of the package: the library never imports the applications, and no module imports itself back.

Every import statement in ``wbc/`` counts, function-local ones and those
under ``TYPE_CHECKING`` included (a cycle that only type checkers see still
ties two modules together).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "wbc"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def resolve(name: str) -> str | None:
    """The wbc module an import names (a submodule, or the package that defines the name)."""
    while name:
        if name in MODULES:
            return name
        name = name.rpartition(".")[0]
    return None


def imports_of(module: str) -> set[str]:
    path = MODULES[module]
    tree = ast.parse(path.read_text(), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            names = [f"{base}.{alias.name}" for alias in node.names] + [base]
        else:
            continue
        for name in names:
            target = resolve(name) if name.startswith("wbc") else None
            if target is not None and target != module:
                found.add(target)
    return found


GRAPH = {module: imports_of(module) for module in MODULES}


def is_application(module: str) -> bool:
    return module == "wbc.apps" or module.startswith("wbc.apps.")


def test_the_walk_sees_the_package():
    """Non-vacuity: the graph holds the library and the applications, with edges."""
    assert {"wbc", "wbc.qp_controller", "wbc.stack", "wbc.apps.runner", "wbc.apps.cli"} <= set(GRAPH)
    assert "wbc.stack" in GRAPH["wbc.qp_controller"]
    assert "wbc.apps.runner" in GRAPH["wbc.apps.scenario"]
    assert sum(len(edges) for edges in GRAPH.values()) > 100


def test_the_library_imports_no_application():
    offenders = sorted(
        f"{module} imports {target}"
        for module, targets in GRAPH.items()
        if not is_application(module)
        for target in targets
        if is_application(target)
    )
    assert not offenders, "library modules reach into wbc.apps:\n" + "\n".join(offenders)


def test_only_the_cli_imports_the_cli():
    offenders = sorted(
        f"{module} imports {target}"
        for module, targets in GRAPH.items()
        if not module.startswith("wbc.apps.cli")
        for target in targets
        if target.startswith("wbc.apps.cli")
    )
    assert not offenders, "\n".join(offenders)


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in graph.get(node, ()):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                item = stack.pop()
                on_stack.discard(item)
                component.append(item)
                if item == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def package_edges(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The graph without the edges from a package's ``__init__`` to its own submodules (re-exports)."""
    return {m: {t for t in ts if not t.startswith(m + ".")} for m, ts in graph.items()}


def test_no_import_cycles():
    found = cycles(package_edges(GRAPH))
    assert not found, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in found)


def test_the_cycle_finder_finds_a_cycle():
    """The check can fail: a planted cycle is found."""
    planted = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(planted) == [["a", "b", "c"]]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_reads_a_private_attribute_of_another_object(module):
    """No ``other._name`` access: a module touches only ``self._x`` (and ``cls._x``) of the private names."""
    tree = ast.parse(MODULES[module].read_text())
    offenders = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            owner = node.value
            if isinstance(owner, ast.Name) and owner.id in ("self", "cls"):
                continue
            offenders.append(f"line {node.lineno}: .{node.attr}")
    assert not offenders, f"{module} reads private attributes of other objects: {offenders}"


def private_imports(module: str, source: str) -> list[str]:
    """``from <another wbc module> import _name`` statements in ``source`` (``module``'s text)."""
    path = MODULES.get(module)
    package = module if path is not None and path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.ImportFrom):
            continue
        base = node.module or ""
        if node.level:
            anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
            base = ".".join([*anchor, base] if base else anchor)
        if not (base == "wbc" or base.startswith("wbc.")) or base == module:
            continue
        found += [f"line {node.lineno}: from {base} import {alias.name}"
                  for alias in node.names
                  if alias.name.startswith("_") and not alias.name.startswith("__")
                  and f"{base}.{alias.name}" not in MODULES]  # ``from wbc import _io``: a module, not a name
    return found


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_imports_a_private_name_of_another(module):
    """A name another module needs is public in its module: ``from wbc.x import _name`` ties two modules' insides."""
    offenders = private_imports(module, MODULES[module].read_text())
    assert not offenders, f"{module} imports private names of other modules: {offenders}"


def test_the_private_import_check_finds_one():
    """The check can fail: a planted private import is found; a module's own, and ``wbc._io`` as a module, are not."""
    planted = "from wbc._validation import _hidden, vector\nfrom wbc import _io\nfrom . import _own\n"
    assert private_imports("wbc.tasks.com_task", planted) == [
        "line 1: from wbc._validation import _hidden", "line 3: from wbc.tasks import _own",
    ]
    assert private_imports("wbc._validation", "from wbc._validation import _hidden\n") == []


#: The longest a module of ``wbc/`` may be [lines]: one module does one thing a newcomer can name.
MAX_LINES = 600


def test_no_module_is_over_600_lines():
    lengths = {name: len(path.read_text().splitlines()) for name, path in MODULES.items()}
    long = {name: n for name, n in lengths.items() if n > MAX_LINES}
    assert not long, f"modules over {MAX_LINES} lines (split them along their seams): {long}"
