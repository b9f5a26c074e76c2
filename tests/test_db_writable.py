"""The records database is checked before the work, for real: an explicit ``--db`` that cannot be
written is refused (exit 2, nothing written, nothing identified), the default location that
cannot be written is a warning ("not recorded: ...; pass --db") before the work, and the check
itself makes no database.

Read-only means a read-only bind mount in a mount namespace as root (root writes through file
modes), file modes otherwise, as in test_readonly_install.py.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from armcal import api
from armcal.base.errors import ConfigError
from armcal.records import Records

POSES = Path(__file__).resolve().parents[1] / "sim_fixtures" / "data" / "table1_A60.csv"
SOLVE = ["solve", str(POSES), "--algo", "lm", "--seed", "1"]
# 60 poses in one seat predict a worst point of about 36 um as a 95 % upper bound (issue 26),
# over the 25 um default; where a solve must succeed, the verdict is not the subject: 50 um.
LOOSE = ["--tol-point-mm", "0.05", "--tol-length-mm", "0.05"]


def run_readonly(folder: Path, *args: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    """``python -m armcal ARGS`` with ``folder`` (or a file) read-only."""
    command = [sys.executable, "-m", "armcal", *args]
    if os.geteuid() == 0:
        unshare = shutil.which("unshare")
        if unshare is None:
            pytest.fail("running as root without unshare (util-linux): cannot mount read-only")
        mount = f"mount --bind -o ro {folder} {folder}"
        command = [unshare, "--mount", "sh", "-c", f'{mount} && exec "$@"', "sh", *command]
    else:
        folder.chmod(0o555)
    try:
        return subprocess.run(
            command, env={**os.environ, **env}, capture_output=True, text=True, timeout=300
        )
    finally:
        folder.chmod(0o755)


def test_an_explicit_db_that_cannot_be_written_is_refused_before_the_work(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    out = tmp_path / "p.toml"
    new = locked / "new.sqlite"  # not there yet, in a folder that takes no file
    done = run_readonly(locked, *SOLVE, "--db", str(new), "--out", str(out), env={})
    assert done.returncode == 2, done.stderr
    assert f"records database {new}: cannot be made in {locked}" in done.stderr
    assert "iteration" not in done.stderr  # refused before the identification
    assert not out.exists() and not new.exists() and not out.with_suffix(".report").exists()

    existing = locked / "records.sqlite"
    Records(existing).close()  # a database of the current schema
    before = existing.read_bytes()
    done = run_readonly(locked, *SOLVE, "--db", str(existing), "--out", str(out), env={})
    assert done.returncode == 2, done.stderr
    assert f"records database {existing}" in done.stderr and "iteration" not in done.stderr
    assert not out.exists() and existing.read_bytes() == before
    assert sorted(p.name for p in locked.iterdir()) == ["records.sqlite"]

    alone = tmp_path / "alone.sqlite"  # the file read-only in a folder that takes files:
    Records(alone).close()  # it opens, and even takes the write lock, but cannot be written
    done = run_readonly(alone, *SOLVE, "--db", str(alone), "--out", str(out), env={})
    assert done.returncode == 2, done.stderr
    assert f"records database {alone}: not writable" in done.stderr
    assert "iteration" not in done.stderr and not out.exists()


def test_the_default_db_that_cannot_be_written_is_a_warning_before_the_work(tmp_path):
    data_home = tmp_path / "data"
    data_home.mkdir()
    out = tmp_path / "p.toml"
    env = {"XDG_DATA_HOME": str(data_home), "ARMCAL_DB": ""}
    done = run_readonly(data_home, *SOLVE, *LOOSE, "--out", str(out), env=env)
    assert done.returncode == 0, done.stderr
    first = done.stderr.splitlines()[0]  # before the identification's progress
    assert first.startswith(f"armcal: not recorded: records database {data_home}/armcal/")
    assert first.endswith("; pass --db")
    assert out.exists() and "recorded as" not in done.stdout
    assert not list(data_home.iterdir())


def test_the_check_makes_no_database(tmp_path):
    db = tmp_path / "records.sqlite"
    checked = api.check_outputs(api.Outputs(tmp_path / "p.toml", db=db))
    assert checked.outputs.record and checked.warning is None and not db.exists()
    with pytest.raises(ConfigError, match="no folder"):
        api.check_outputs(api.Outputs(tmp_path / "p.toml", db=tmp_path / "typo" / "r.sqlite"))
    assert not (tmp_path / "typo").exists()
