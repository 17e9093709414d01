"""The packages' layering: the simulation (`sim`) is the bottom layer and imports none of the layers above it."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: The packages built on `sim`: nothing in `sim` may import them.
ABOVE_SIM = ("planner", "passage", "haptics", "review", "bench")


def _imported(path: Path) -> set[str]:
    """The top-level package of every module ``path`` imports, at any depth in it (a function's own imports too)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


@pytest.mark.parametrize("path", sorted((REPO / "sim").rglob("*.py")), ids=lambda p: p.name)
def test_no_module_of_sim_imports_a_layer_above_it(path: Path) -> None:
    assert not _imported(path) & set(ABOVE_SIM)
