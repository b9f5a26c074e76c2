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
    planted = ROOT / "tests" / f"_planted_{tmp_path.name}.py"
    planted.write_text(f'"""Planted."""\n\n{line}\n\n__all__ = ["x"]\n')
    try:
        ruff = subprocess.run(
            [str(BIN / "ruff"), "check", "--select", "TID251", str(planted)],
            cwd=ROOT, capture_output=True, text=True,
        )  # fmt: skip
    finally:
        planted.unlink()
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
