"""Quick commands stay quick: ``armcal CMD --help``, ``armcal --version`` and ``history`` on an
empty database load none of the heavy libraries (their time is measured by bench/startup.py, not
here), and :mod:`armcal.api` loads each part only when it is used."""

from __future__ import annotations

import ast
import importlib.metadata
import json
import subprocess
import sys
from pathlib import Path

import pytest

import armcal.api
from armcal.cli import COMMANDS

HEAVY = ("scipy", "matplotlib", "numba", "textual", "weasyprint", "psycopg")

PROBE = """
import contextlib, io, json, sys
from armcal.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    try:
        main(sys.argv[1:])
    except SystemExit:
        pass
print(json.dumps(sorted({name.split(".")[0] for name in sys.modules})))
"""


def loaded(*argv: str) -> set[str]:
    """The top-level modules ``armcal ARGV`` has imported when it ends."""
    done = subprocess.run(
        [sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    return set(json.loads(done.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize("command", [*COMMANDS, None])
def test_help_loads_no_heavy_library(command):
    argv = ["--help"] if command is None else [command, "--help"]
    assert loaded(*argv).isdisjoint(HEAVY)


def test_version_is_the_installed_one_and_loads_nothing_heavy():
    done = subprocess.run(
        [sys.executable, "-m", "armcal", "--version"], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0
    assert done.stdout.strip() == f"armcal {importlib.metadata.version('armcal')}"
    assert loaded("--version").isdisjoint(HEAVY)


def test_history_of_an_empty_database_loads_no_identification(tmp_path):
    assert loaded("history", "--db", str(tmp_path / "records.sqlite")).isdisjoint(HEAVY)


def test_every_api_name_is_declared_once_and_resolves():
    """The lazy package's table, its type checkers' imports and ``__all__`` name the same
    things, and each name loads from the module the table says."""
    source = Path(armcal.api.__file__).read_text(encoding="utf-8")
    checked = {
        alias.name: node.module
        for node in ast.walk(ast.parse(source))
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0
        for alias in node.names
        if node.module not in ("__future__", "typing")
    }
    assert checked == armcal.api._HOME
    assert sorted(armcal.api.__all__) == sorted(armcal.api._HOME)
    for name, home in armcal.api._HOME.items():
        assert getattr(armcal.api, name) is getattr(importlib.import_module(home), name)


def test_a_part_named_like_its_function_does_not_hide_it():
    """``armcal.api.finish`` the module, once imported, leaves ``api.finish`` the function."""
    import armcal.api.finish as _module  # noqa: F401

    assert callable(armcal.api.finish) and armcal.api.finish.__name__ == "finish"
