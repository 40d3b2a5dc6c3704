"""The planning layer's shape: numpy, nothing from the simulator, the dynamics or the controllers.

A planner that solves a small QP of its own (the crawl's sway) does it through qpsolvers, the
project's QP library, imported where it solves; never through wbc's controllers or solvers.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import wbc.locomotion

PACKAGE = Path(wbc.locomotion.__file__).parent
MODULES = sorted(PACKAGE.glob("*.py"))
ALLOWED = {"__future__", "collections", "csv", "dataclasses", "enum", "math", "numpy", "pathlib", "qpsolvers", "typing"}
ALLOWED_WBC = {"wbc._validation", "wbc.exceptions"}


def imported(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            names.add(node.module or "")
    return names


def test_the_walk_sees_the_modules():
    assert len(MODULES) >= 12
    assert "numpy" in imported(PACKAGE / "dcm.py")


@pytest.mark.parametrize("path", MODULES, ids=lambda p: p.name)
def test_imports_only_numpy_and_the_library_core(path):
    offenders = {
        name for name in imported(path)
        if name.split(".")[0] not in ALLOWED and name not in ALLOWED_WBC and not name.startswith("wbc.locomotion")
    }
    assert not offenders, f"{path.name} imports {sorted(offenders)}"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: p.name)
def test_modules_stay_small(path):
    assert len(path.read_text().splitlines()) <= 250


def test_every_public_name_is_exported():
    for name in wbc.locomotion.__all__:
        assert hasattr(wbc.locomotion, name), name
