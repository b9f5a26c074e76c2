"""``scripts/test-vcan`` on a host without vcan: says the vcan tests did not run, and fails
only when ``ARMCAL_REQUIRE_VCAN=1`` (CI)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def no_vcan_path(tmp_path: Path) -> str:
    """A PATH whose ``ip`` finds no vcan0 and that holds no user-mode-linux."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "ip").write_text("#!/bin/sh\necho 'Device \"vcan0\" does not exist.' >&2\nexit 1\n")
    (bin_dir / "ip").chmod(0o755)
    for tool in ("dirname", "env"):
        found = shutil.which(tool)
        assert found is not None
        (bin_dir / tool).symlink_to(found)
    return str(bin_dir)


def run_test_vcan(path: str, require: str | None) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "ARMCAL_REQUIRE_VCAN"}
    env["PATH"] = path
    if require is not None:
        env["ARMCAL_REQUIRE_VCAN"] = require
    bash = shutil.which("bash")
    assert bash is not None
    return subprocess.run(
        [bash, str(ROOT / "scripts" / "test-vcan")],
        env=env,
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )


def test_without_vcan_passes_and_says_what_did_not_run(no_vcan_path):
    done = run_test_vcan(no_vcan_path, require=None)
    assert done.returncode == 0
    assert "vcan tests (pytest -m vcan) did not run" in done.stderr
    assert "user-mode-linux" in done.stderr


def test_without_vcan_fails_when_ci_requires_it(no_vcan_path):
    done = run_test_vcan(no_vcan_path, require="1")
    assert done.returncode == 1
    assert "FAILED: the vcan tests did not run" in done.stderr


def test_a_linux_uml_hidden_by_a_non_executable_file_counts_as_missing(no_vcan_path):
    """As when a bind mount hides the binary: found on PATH, but not something to run."""
    hidden = Path(no_vcan_path) / "linux.uml"
    hidden.write_text("")
    hidden.chmod(0o644)
    done = run_test_vcan(no_vcan_path, require=None)
    assert done.returncode == 0, done.stderr
    assert "user-mode-linux (linux.uml) is not installed" in done.stderr
