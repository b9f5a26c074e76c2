"""The wheel: complete from a checkout with its symbolic links, refused, naming the links and the
mend, from one without (``core.symlinks=false``), never a wheel without the rooms. Each is built
for real, by pip, from a clone of the committed tree."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ROOMS = ("calib", "drivers", "acquisition", "tui", "sim_fixtures")

pytestmark = pytest.mark.skipif(
    shutil.which("git") is None or not (ROOT / ".git").exists(), reason="needs a git checkout"
)


def clone(tmp_path: Path, *config: str) -> Path:
    where = tmp_path / "clone"
    subprocess.run(
        ["git", "clone", "-q", *config, str(ROOT), str(where)], check=True, timeout=120
    )
    return where


def pip_wheel(checkout: Path, out: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(out), "."],
        cwd=checkout,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_a_checkout_with_its_links_builds_a_wheel_of_every_tracked_file(tmp_path):
    checkout = clone(tmp_path)
    built = pip_wheel(checkout, tmp_path / "wheels")
    assert built.returncode == 0, built.stderr
    (wheel,) = (tmp_path / "wheels").glob("armcal-*.whl")
    names = {n for n in zipfile.ZipFile(wheel).namelist() if ".dist-info/" not in n}
    tracked = subprocess.run(
        ["git", "ls-files"], cwd=checkout, capture_output=True, text=True, check=True
    ).stdout.split()
    expected = {f"armcal/{f}" for f in tracked if f.split("/")[0] in ROOMS}
    expected |= {f for f in tracked if f.startswith("armcal/") and f.split("/")[1] not in ROOMS}
    assert names == expected  # every module, profile, .tcss, example config and sim data file
    assert {"armcal/calib/profiles/table1.toml", "armcal/tui/armcal.tcss"} <= names


def test_a_checkout_without_links_is_refused_naming_them_and_the_mend(tmp_path):
    checkout = clone(tmp_path, "-c", "core.symlinks=false")
    assert (checkout / "armcal" / "calib").is_file()  # git wrote the link as an 8-byte file
    built = pip_wheel(checkout, tmp_path / "wheels")
    assert built.returncode != 0
    said = " ".join(built.stderr.split())
    for room in ROOMS:
        assert f"armcal/{room} is a file of" in said
    assert "git config --global core.symlinks true" in said and "clone the repository again" in said
    assert not list((tmp_path / "wheels").glob("*.whl"))

    setup = subprocess.run(
        ["bash", "scripts/setup"], cwd=checkout, capture_output=True, text=True, timeout=120
    )
    assert setup.returncode != 0
    assert "setup: armcal cannot be built from this checkout" in setup.stderr
    assert "armcal/calib is a file of 8 bytes holding '../calib'" in setup.stderr
    assert not (checkout / ".venv").exists()  # checked before anything was installed
