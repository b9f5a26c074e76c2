"""The lint step guards the layout: ruff refuses the old top-level names, and mypy checks the
rooms' real files (a type error planted in one fails it) — docs/layout.md."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
ROOMS = ("calib", "drivers", "acquisition", "tui", "sim_fixtures")


@pytest.mark.parametrize("line", ["import calib", "from drivers.base import EncoderSource",
                                  "import sim_fixtures.arm", "from tui import app"])  # fmt: skip
def test_ruff_refuses_an_old_top_level_name(tmp_path, line):
    # planted outside the tree (other workers lint and copy it), judged by the checkout's config
    planted = tmp_path / "planted.py"
    planted.write_text(f'"""Planted."""\n\n{line}\n\n__all__ = ["x"]\n')
    ruff = subprocess.run(
        [str(BIN / "ruff"), "check", "--config", str(ROOT / "pyproject.toml"), "--select", "TID251",
         str(planted)],
        cwd=ROOT, capture_output=True, text=True,
    )  # fmt: skip
    assert ruff.returncode == 1 and "TID251" in ruff.stdout, ruff.stdout


def test_mypy_fails_on_a_type_error_planted_in_any_room(tmp_path):
    """A copy of the checkout (rooms as symlinks, as committed) with an error planted in each."""
    copy = tmp_path / "checkout"
    copy.mkdir()
    shutil.copy(ROOT / "pyproject.toml", copy)
    for name in ("armcal", *ROOMS):
        shutil.copytree(ROOT / name, copy / name, symlinks=True,
                        ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    for room in ROOMS:
        (copy / room / "planted.py").write_text('x: int = "not a number"\n')
    if (ROOT / ".mypy_cache").is_dir():  # scripts/test ran mypy first: only the copy's changes
        shutil.copytree(ROOT / ".mypy_cache", tmp_path / "cache")  # checked (by hash) anew
    mypy = subprocess.run(
        [str(BIN / "mypy"), "--cache-dir", str(tmp_path / "cache")],
        cwd=copy, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert mypy.returncode == 1, mypy.stdout
    for room in ROOMS:
        assert f"armcal/{room}/planted.py:1: error: Incompatible types" in mypy.stdout


def test_the_tui_shows_text_only_through_plain():
    """Every text a screen shows is ``armcal.tui.widgets.plain`` (control characters escaped,
    never markup): a string given to ``Static``, ``Label``, ``update`` or ``notify`` is parsed
    as Textual markup (``[/]`` in a file name ended the app), and ``Content`` of a name sends
    its ESC raw to the terminal. ``Content`` itself only of literals (``Content("\\n").join``)."""
    import ast

    shown_by = {"Static", "Label", "update", "notify"}
    found = []
    for path in sorted((ROOT / "tui").glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and node.name == "plain":
                node.body = []  # the one place that makes a Content of outside text
        for node in ast.walk(tree):
            if not isinstance(node, ast.Call):
                continue
            func = node.func
            name = func.id if isinstance(func, ast.Name) else getattr(func, "attr", "")
            owner = getattr(getattr(func, "value", None), "id", None)
            if "Content" in (name, owner):
                literal = all(isinstance(a, ast.Constant) for a in node.args)
                if not literal:
                    found.append(f"{path.name}:{node.lineno} Content of a non-literal")
            elif name in shown_by and node.args:
                first = node.args[0]
                text = isinstance(first, ast.JoinedStr) or (
                    isinstance(first, ast.Constant) and isinstance(first.value, str) and first.value
                )
                if text:
                    found.append(f"{path.name}:{node.lineno} {name} of a string (markup)")
    assert not found, found
