"""An ``armcal`` command run as a child process, and waiting for its journal to fill."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from armcal.acquisition.journal import read_journal


def start_armcal(argv: list[str], **popen: Any) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "armcal", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **popen,
    )


def wait_for_poses(journal: Path, poses: int = 1, timeout_s: float = 120.0) -> None:
    """Until ``journal`` holds at least ``poses`` poses (a journal is replaced atomically).
    The timeout only catches a child that never captures: a loaded machine (the suite in
    worker processes beside other jobs) took over 30 s for a first pose."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if journal.exists() and len(read_journal(journal).poses) >= poses:
            return
        time.sleep(0.05)
    raise AssertionError(f"{journal} did not reach {poses} poses in {timeout_s} s")
