"""Imports flow one way: base, then the rooms, then the workflow, then the faces (docs/layout.md).

Every module's imports (at any depth in the file, lazy ones included) are read with ``ast``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "armcal"

#: What each part of armcal may import from armcal (besides itself).
ALLOWED = {
    "base": set(),
    "calib": {"base"},
    "drivers": {"base"},
    "acquisition": {"base", "calib", "drivers"},
    "sim_fixtures": {"base", "calib", "drivers"},
    "workflow": {"base", "calib", "drivers", "acquisition", "sim_fixtures"},
    "faces": {"base", "calib", "drivers", "acquisition", "sim_fixtures", "workflow"},
}
WORKFLOW = {"api", "events", "records", "report", "change"}
FACES = {"cli", "commands", "tui", "__main__"}


def part(module: str) -> str:
    """The layer of ``armcal.x.y``: a room's name, ``workflow`` or ``faces``."""
    head = module.split(".")[1] if "." in module else "__init__"
    if head in ALLOWED:
        return head
    if head in WORKFLOW:
        return "workflow"
    if head in FACES:
        return "faces"
    return "base" if head in {"__init__", "__version__"} else "unknown"


def modules() -> list[tuple[str, Path]]:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        relative = path.relative_to(PACKAGE).with_suffix("")
        found.append((".".join(("armcal", *relative.parts)).removesuffix(".__init__"), path))
    return found


def imported(path: Path, module: str) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")[: -node.level]
                names.add(".".join([*base, node.module or ""]).rstrip("."))
            elif node.module:
                names.add(node.module)
                if node.module == "armcal":
                    names.update(f"armcal.{alias.name}" for alias in node.names)
    return {n for n in names if n.startswith("armcal.")}


@pytest.mark.parametrize(("module", "path"), modules(), ids=[m for m, _ in modules()])
def test_no_module_imports_a_layer_above_it(module, path):
    own = part(module)
    assert own != "unknown", f"{module}: add it to a layer in this test and in docs/layout.md"
    wrong = sorted(
        name
        for name in imported(path, module)
        if part(name) != own and part(name) not in ALLOWED[own] and name != "armcal"
    )
    assert not wrong, f"{module} ({own}) imports {wrong}"


def test_the_layer_rule_catches_an_upward_import(tmp_path):
    planted = tmp_path / "planted.py"
    planted.write_text("def f():\n    from armcal.api import acquire\n")
    assert imported(planted, "armcal.calib.planted") == {"armcal.api"}
    assert "workflow" not in ALLOWED[part("armcal.calib.planted")]
