"""Output rules (armcal.base.atomicfile), the run lock (armcal.base.runlock) and the claim of a
command's files (armcal.base.outputs): what may be written, and that two runs cannot share a
file."""

from __future__ import annotations

import os
import socket
import subprocess
import sys

import pytest
from child_helpers import start_armcal, wait_for_poses

from armcal import cli
from armcal.acquisition.journal import read_journal
from armcal.base.atomicfile import (
    BACKUP_GENERATIONS,
    atomic_write_bytes,
    backup_paths,
    check_output,
    clean_stale_temporaries,
)
from armcal.base.errors import OutputError
from armcal.base.outputs import CommandFiles, check_files, claim
from armcal.base.runlock import RunLock, lock_path


def test_a_symlink_is_written_through_and_kept(tmp_path):
    target = tmp_path / "real.toml"
    target.write_text("old")
    link = tmp_path / "link.toml"
    link.symlink_to(target)
    atomic_write_bytes(link, b"new")
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text() == "new"
    assert (tmp_path / "real.toml.bak").read_text() == "old"


@pytest.mark.parametrize("kind", ["folder", "fifo", "socket", "device", "hard link"])
def test_an_output_that_is_not_a_lone_regular_file_is_refused_untouched(tmp_path, kind):
    path = tmp_path / "out"
    if kind == "folder":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "socket":
        server = socket.socket(socket.AF_UNIX)
        server.bind(str(path))
        server.close()
    elif kind == "device":
        if os.geteuid() != 0:
            pytest.skip("creating a device node needs root")
        os.mknod(path, 0o600 | 0o020000, os.makedev(1, 3))  # a second /dev/null
    else:
        path.write_text("shared")
        os.link(path, tmp_path / "other-name")
    before = os.lstat(path)
    message = {
        "folder": "is a folder",
        "fifo": "is a FIFO",
        "socket": "is a socket",
        "device": "is a character device",
        "hard link": "has 2 hard links",
    }[kind]
    with pytest.raises(OutputError, match=message):
        atomic_write_bytes(path, b"new")
    after = os.lstat(path)
    assert (after.st_ino, after.st_mode, after.st_size) == (
        before.st_ino,
        before.st_mode,
        before.st_size,
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["out", *(["other-name"] if kind == "hard link" else [])]
    )


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: d / "missing" / "p.toml", "folder .*missing does not exist"),
        (lambda d: (d / "f").write_text("") or d / "f" / "p.toml", "is not a folder"),
    ],
)
def test_an_output_in_no_folder_is_refused(tmp_path, make, message):
    with pytest.raises(OutputError, match=message):
        check_output(make(tmp_path))


def test_backups_are_bounded_and_shift_one_generation_per_write(tmp_path):
    path = tmp_path / "params.toml"
    for n in range(BACKUP_GENERATIONS + 3):
        atomic_write_bytes(path, f"v{n}".encode())
    assert path.read_text() == f"v{BACKUP_GENERATIONS + 2}"
    assert [p.read_text() for p in backup_paths(path)] == [
        f"v{BACKUP_GENERATIONS + 1 - i}" for i in range(BACKUP_GENERATIONS)
    ]
    assert len(list(tmp_path.iterdir())) == 1 + BACKUP_GENERATIONS


def test_a_backup_that_cannot_be_kept_is_named_and_the_old_file_stays(tmp_path):
    path = tmp_path / "params.toml"
    path.write_text("old")
    (tmp_path / "params.toml.bak").mkdir()
    with pytest.raises(
        OutputError, match=r"cannot keep the previous params.toml as params.toml.bak"
    ):
        atomic_write_bytes(path, b"new")
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["params.toml", "params.toml.bak"]


def test_a_full_disk_is_a_message_and_the_old_file_stays(tmp_path, monkeypatch):
    path = tmp_path / "params.toml"
    path.write_text("old")

    def full(fd, data):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "write", full)
    with pytest.raises(OutputError, match=r"cannot write .*params.toml: the disk is full"):
        atomic_write_bytes(path, b"new")
    monkeypatch.undo()
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["params.toml"]


def test_temporaries_of_a_dead_writer_are_cleaned_and_a_live_ones_kept(tmp_path):
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    stale = tmp_path / f".params.toml.{dead.stdout.strip()}.abc123.tmp"
    stale_bak = tmp_path / f".params.toml.bak.{dead.stdout.strip()}.x_y.tmp"
    live = tmp_path / f".params.toml.{os.getpid()}.def456.tmp"
    other = tmp_path / f".poses.csv.{dead.stdout.strip()}.abc123.tmp"
    for p in (stale, stale_bak, live, other):
        p.write_text("")
    atomic_write_bytes(tmp_path / "params.toml", b"x")
    assert not stale.exists() and not stale_bak.exists()
    assert live.exists() and other.exists()
    assert clean_stale_temporaries(tmp_path / "poses.csv") == [other]


def test_a_lock_is_exclusive_names_its_holder_and_goes_with_its_release(tmp_path):
    target = tmp_path / "session.json"
    first = RunLock.acquire(target, "--journal session.json")
    with pytest.raises(OutputError, match=rf"in use by another armcal run \(process {os.getpid()}"):
        RunLock.acquire(target, "--journal session.json")
    first.release()
    first.release()
    assert not lock_path(target).exists()
    RunLock.acquire(target, "again").release()


def test_a_killed_holder_does_not_block(tmp_path):
    target = tmp_path / "session.json"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys; from pathlib import Path; from armcal.base.runlock import "
            "RunLock; RunLock.acquire(Path(sys.argv[1]), 'x'); print('held', flush=True); "
            "sys.stdin.read()",
            str(target),
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert holder.stdout.readline() == "held\n"
    with pytest.raises(OutputError, match=f"process {holder.pid}"):
        RunLock.acquire(target, "--journal")
    holder.kill()
    holder.wait()
    assert lock_path(target).exists()  # left behind by the kill, and harmless
    RunLock.acquire(target, "--journal").release()


def test_outputs_must_differ_from_each_other_and_from_the_inputs(tmp_path):
    poses = tmp_path / "q.csv"
    poses.write_text("theta1\n")
    link = tmp_path / "link.csv"
    link.symlink_to(poses)
    with pytest.raises(OutputError, match=r"--out .*is also the input --poses"):
        check_files(CommandFiles({"--out": str(link)}, {"--poses": str(poses)}))
    with pytest.raises(OutputError, match="--poses-out and --journal name the same file"):
        check_files(CommandFiles({"--journal": "j.json", "--poses-out": "./j.json"}))
    with claim(CommandFiles({"--out": str(tmp_path / "new.csv")}, {"--poses": str(poses)})):
        assert lock_path(tmp_path / "new.csv").exists()
    assert not lock_path(tmp_path / "new.csv").exists()
    assert poses.read_text() == "theta1\n"


def test_a_second_run_on_one_journal_is_refused_and_the_first_finishes(tmp_path, capsys):
    journal = tmp_path / "session.json"
    argv = [
        "acquire",
        "--simulate",
        "--sim-move-s",
        "0.1",
        "--sim-hold-s",
        "0.2",
        "--hold-s",
        "0.1",
        "--poses-per-seat",
        "6",
        "--journal",
        str(journal),
    ]
    first = start_armcal(argv)
    wait_for_poses(journal)
    csv = tmp_path / "second.csv"
    assert cli.main([*argv, "--out", str(csv)]) == 2
    err = capsys.readouterr().err
    assert f"--journal {journal} is in use by another armcal run (process {first.pid}" in err
    assert "Traceback" not in err and not csv.exists()
    _, first_err = first.communicate(timeout=60)
    assert first.returncode == 0, first_err
    assert len(read_journal(journal).poses) == 6
    assert sorted(p.name for p in tmp_path.iterdir()) == ["session.json"]
