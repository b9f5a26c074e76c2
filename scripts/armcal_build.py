"""armcal's build backend: setuptools', once the rooms are found to be folders.

The rooms (``armcal/calib`` -> ``../calib``, ...) are committed symbolic links (docs/layout.md).
A checkout made without them (``core.symlinks=false``: Windows without developer mode, some CI
checkouts) has small files holding the link's target where the folders should be, and
setuptools then builds, without a word, a wheel holding none of the rooms. Every build hook
here refuses such a checkout first, naming the rooms and the mend; ``scripts/setup`` runs the
same check (``python3 scripts/armcal_build.py``) before it installs anything.

Only the standard library is imported until a hook runs, so the check needs no setuptools.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

#: The folders at the top of the repository that armcal/ links to, as armcal.<room>.
ROOMS = ("calib", "drivers", "acquisition", "tui", "sim_fixtures")


class RoomsNotLinked(SystemExit):
    """The checkout has files, not folders, where the rooms' symbolic links should be (a
    ``SystemExit``: a build frontend shows the message, not a traceback)."""


def check_rooms(root: Path | None = None) -> None:
    """Refuse a checkout whose ``armcal/<room>`` is not a folder (a link checked out as a file).

    :raises RoomsNotLinked: naming each room that is not a folder and the mend.
    """
    package = (root or Path.cwd()) / "armcal"
    broken = []
    for room in ROOMS:
        path = package / room
        if path.is_dir():
            continue
        if path.is_file() and path.stat().st_size < 256:
            size, target = path.stat().st_size, path.read_text(errors="replace").strip()
            broken.append(f"armcal/{room} is a file of {size} bytes holding {target!r}")
        else:
            broken.append(f"armcal/{room} is missing")
    if broken:
        raise RoomsNotLinked(
            "armcal cannot be built from this checkout: its rooms are committed as symbolic "
            "links (armcal/calib -> ../calib, docs/layout.md), and this checkout was made "
            "without them (git core.symlinks=false): " + "; ".join(broken) + ". Mend: run "
            "`git config --global core.symlinks true` (on Windows, with Developer Mode on), "
            "then clone the repository again"
        )


def _setuptools() -> Any:
    from setuptools import build_meta

    return build_meta


def get_requires_for_build_wheel(config_settings: Any = None) -> Any:
    check_rooms()
    return _setuptools().get_requires_for_build_wheel(config_settings)


def get_requires_for_build_editable(config_settings: Any = None) -> Any:
    check_rooms()
    return _setuptools().get_requires_for_build_editable(config_settings)


def get_requires_for_build_sdist(config_settings: Any = None) -> Any:
    check_rooms()
    return _setuptools().get_requires_for_build_sdist(config_settings)


def prepare_metadata_for_build_wheel(metadata_directory: str, config_settings: Any = None) -> Any:
    return _setuptools().prepare_metadata_for_build_wheel(metadata_directory, config_settings)


def prepare_metadata_for_build_editable(
    metadata_directory: str, config_settings: Any = None
) -> Any:
    return _setuptools().prepare_metadata_for_build_editable(metadata_directory, config_settings)


def build_wheel(
    wheel_directory: str, config_settings: Any = None, metadata_directory: str | None = None
) -> Any:
    check_rooms()
    return _setuptools().build_wheel(wheel_directory, config_settings, metadata_directory)


def build_editable(
    wheel_directory: str, config_settings: Any = None, metadata_directory: str | None = None
) -> Any:
    check_rooms()
    return _setuptools().build_editable(wheel_directory, config_settings, metadata_directory)


def build_sdist(sdist_directory: str, config_settings: Any = None) -> Any:
    check_rooms()
    return _setuptools().build_sdist(sdist_directory, config_settings)


if __name__ == "__main__":  # scripts/setup: the same check before anything is installed
    try:
        check_rooms(Path(__file__).resolve().parents[1])
    except RoomsNotLinked as err:
        print(f"setup: {err}", file=sys.stderr)
        sys.exit(1)
