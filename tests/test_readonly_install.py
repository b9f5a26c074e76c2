"""A read-only install: the package directory and HOME not writable, as on a read-only root
filesystem or a system-wide install run by an unprivileged user. numba must not crash."""

from __future__ import annotations

import json
import logging
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from armcal.calib import jitcache

ROOT = Path(__file__).resolve().parents[1]
POSES = ROOT / "sim_fixtures" / "data" / "table1_A60.csv"
# 60 poses in one seat predict a worst point of about 36 um as a 95 % upper bound (issue 26),
# over the 25 um default; these tests are about the read-only install, not the verdict: 50 um.
LOOSE = ("--tol-point-mm", "0.05", "--tol-length-mm", "0.05")


@pytest.fixture(scope="module")
def readonly_install(tmp_path_factory) -> Iterator[dict[str, Path]]:
    """A copy of the installed package (the symlinked rooms copied as folders) and a HOME, both
    read-only; a TMPDIR the runner may write.

    Read-only means a read-only mount as root (root writes through file modes), file modes
    otherwise: either way the checkout's own folder and its mode do not matter.
    """
    top = tmp_path_factory.mktemp("readonly")
    paths = {"packages": top / "site", "home": top / "home", "tmp": top / "tmp"}
    shutil.copytree(ROOT / "armcal", paths["packages"] / "armcal", ignore=_no_bytecode)
    paths["home"].mkdir()
    paths["tmp"].mkdir()
    if os.geteuid() != 0:
        for path in [*paths["packages"].rglob("*"), paths["packages"], paths["home"]]:
            path.chmod(path.stat().st_mode & ~0o222)
    yield paths
    for path in [paths["packages"], *paths["packages"].rglob("*"), paths["home"]]:
        if path.is_dir():
            path.chmod(0o755)


def _no_bytecode(directory: str, names: list[str]) -> list[str]:
    return [n for n in names if n == "__pycache__"]


def run_readonly(paths: dict[str, Path], *args: str) -> subprocess.CompletedProcess[str]:
    """``python -m armcal ARGS`` from the read-only copy (as root: in a mount namespace where the
    copy and HOME are mounted read-only)."""
    env = {
        "PATH": os.environ.get("PATH", "/usr/bin:/bin"),
        "HOME": str(paths["home"]),
        "TMPDIR": str(paths["tmp"]),
        "PYTHONPATH": str(paths["packages"]),
    }
    command = [sys.executable, "-P", "-m", "armcal", *args]
    if os.geteuid() == 0:
        unshare = shutil.which("unshare")
        if unshare is None:
            pytest.fail("running as root without unshare (util-linux): cannot mount read-only")
        mounts = " && ".join(
            f"mount --bind -o ro {paths[name]} {paths[name]}" for name in ("packages", "home")
        )
        command = [unshare, "--mount", "sh", "-c", f'{mounts} && exec "$@"', "sh", *command]
    return subprocess.run(
        command, env=env, cwd=paths["tmp"], capture_output=True, text=True, timeout=300
    )


def test_solve_and_fk_run_from_a_readonly_install(readonly_install):
    imported = run_readonly(readonly_install, "fk", "--help")
    assert imported.returncode == 0, imported.stderr
    probe = readonly_install["packages"] / "armcal" / "probe"
    written = run_readonly(readonly_install, "fk", "--poses", str(POSES), "--out", str(probe))
    assert written.returncode == 2 and not probe.exists()  # the copy really is read-only

    solved = run_readonly(
        readonly_install, "solve", str(POSES), "--algo", "lm", "--seed", "1", "--json", *LOOSE
    )
    assert solved.returncode == 0, solved.stderr
    assert len(json.loads(solved.stdout)["parameters"]["a_mm"]) == 6
    (warning,) = solved.stderr.strip().splitlines()  # one line, naming the fallback
    assert "not writable" in warning and str(readonly_install["tmp"]) in warning

    tips = run_readonly(readonly_install, "fk", "--poses", str(POSES))
    assert tips.returncode == 0, tips.stderr
    lines = tips.stdout.strip().splitlines()
    assert lines[0] == "x_mm,y_mm,z_mm" and len(lines) == 61
    assert len(tips.stderr.strip().splitlines()) == 1
    assert not list(readonly_install["packages"].rglob("*.nbi"))  # nothing cached in the tree


def test_solve_with_a_readonly_home_writes_its_files_and_warns_it_is_not_recorded(
    readonly_install,
):
    out = readonly_install["tmp"] / "p.toml"
    args = ["solve", str(POSES), "--algo", "lm", "--seed", "1", "--out", str(out), *LOOSE]
    solved = run_readonly(readonly_install, *args)
    assert solved.returncode == 0, solved.stderr
    (warning,) = [line for line in solved.stderr.splitlines() if "not recorded" in line]
    assert str(readonly_install["home"]) in warning and warning.endswith("; pass --db")
    assert out.exists() and (out.with_suffix(".report") / "report.pdf").exists()
    assert "recorded as" not in solved.stdout
    assert not list(readonly_install["home"].rglob("*"))  # nothing made in the home


def test_no_writable_directory_at_all_compiles_in_memory(tmp_path, monkeypatch, caplog):
    blocked = tmp_path / "a-file"
    blocked.write_text("")  # a directory below a file cannot be made, even by root
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("HOME", str(blocked / "home"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocked / "cache"))
    monkeypatch.setattr(tempfile, "tempdir", str(blocked / "tmp"))
    with caplog.at_level(logging.WARNING, logger="armcal.calib.jitcache"):
        assert jitcache._choose_cache(blocked / "__pycache__") is False
    (record,) = caplog.records
    assert "compiling the kernels in memory" in record.getMessage()
