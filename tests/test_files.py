"""Profiles, pose files and parameter files: formats, refusals with line numbers, crash safety."""

import os
from importlib import resources

import numpy as np
import pytest

from armcal.base import atomicfile
from armcal.base.errors import ConfigError, DataFileError
from armcal.calib.paramfile import ParameterFile, read_parameter_file, write_parameter_file
from armcal.calib.posedata import PoseData
from armcal.calib.posefile import read_poses, write_poses
from armcal.calib.profile import load_profile
from armcal.cli import main

HEADER = "theta1,theta2,theta3,theta4,theta5,theta6"


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


# --- profiles ---------------------------------------------------------------------------------


def test_default_profile_is_table1(profile):
    assert profile.name == "table1"
    assert profile.nominal[2] == 395.0 and profile.nominal[26] == 47.0
    assert profile.lower[2] == 385.0 and profile.upper[7] == -80.0
    assert np.all(profile.lower <= profile.nominal) and np.all(profile.nominal <= profile.upper)


def profile_text(nominal_a2=395.0):
    text = (resources.files("armcal.calib.profiles") / "table1.toml").read_text()
    return text.replace("a_mm = [0.0, 0.0, 395.0,", f"a_mm = [0.0, 0.0, {nominal_a2},", 1)


def test_profile_with_nominal_outside_its_bounds_is_refused(tmp_path):
    path = write(tmp_path, "arm.toml", profile_text(nominal_a2=420.0))
    with pytest.raises(ConfigError, match="nominal lies outside its own bounds for a2"):
        load_profile(path)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("probe_mm = [0.0, 0.0, 47.0]", "probe_mm = [0.0, 47.0]", "probe_mm must be a list of 3"),
        ("d_mm = [147.5,", "d_m = [147.5,", "unknown key"),
        ("[upper]", "[uper]", r"missing table \[upper\]"),
        (
            "theta0_deg = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
            'theta0_deg = [0.0, "x", 0, 0, 0, 0]',
            r"theta0_deg\[1\]",
        ),
    ],
)
def test_malformed_profile_is_refused(tmp_path, old, new, message):
    text = profile_text()
    assert old in text
    path = write(tmp_path, "arm.toml", text.replace(old, new, 1))
    with pytest.raises(ConfigError, match=message):
        load_profile(path)


def test_profile_toml_syntax_error_names_the_line(tmp_path):
    path = write(tmp_path, "arm.toml", "[arm]\nname = 'x'\n[nominal\n")
    with pytest.raises(DataFileError, match=r"arm.toml: not valid TOML.*line 3"):
        load_profile(path)


# --- pose files -------------------------------------------------------------------------------


def test_pose_file_round_trip(tmp_path, clean_capture):
    path = tmp_path / "poses.csv"
    write_poses(path, clean_capture.data)
    back = read_poses(path)
    assert np.abs(back.readings_deg - clean_capture.data.readings_deg).max() < 1e-8
    assert back.seat_names == ("A", "B") and back.digest() != ""


def test_a_pose_file_of_armcal_0_1_with_a_cone_column_reads_as_seats(tmp_path):
    path = write(tmp_path, "p.csv", f"{HEADER},cone\n1,2,3,4,5,6,B\n1,2,3,4,5,7,C\n")
    assert read_poses(path).seat_names == ("B", "C")
    written = tmp_path / "new.csv"
    write_poses(written, read_poses(path))
    assert written.read_text().splitlines()[0] == f"{HEADER},seat"


def test_pose_file_without_seat_column_is_one_seat_and_extra_columns_are_ignored(tmp_path):
    path = write(tmp_path, "p.csv", f"time,{HEADER},note\n0,1,2,3,4,5,6,x\n1,1,2,3,4,5,7,y\n")
    data = read_poses(path)
    assert data.seat_names == ("A",)
    assert data.readings_deg[1].tolist() == [1, 2, 3, 4, 5, 7]


@pytest.mark.parametrize(
    ("text", "line", "column", "why"),
    [
        ("", 1, None, "empty file"),
        ("theta1,theta2,theta3,theta4,theta5\n1,2,3,4,5\n", 1, None, "missing required.*theta6"),
        (f"{HEADER},theta3\n1,2,3,4,5,6,7\n", 1, "theta3", "duplicate column"),
        (f"{HEADER}\n1,2,3,4,5,6\n1,2,x3,4,5,6\n", 3, "theta3", "'x3' is not a number"),
        (f"{HEADER}\n1,2,3,4,5,6\n\n1,2,3,4,nan,6\n", 4, "theta5", "not a finite number"),
        (f"{HEADER}\n1,2,3,4,5,inf\n", 2, "theta6", "not a finite number"),
        (f"{HEADER}\n1,2,3,4,5\n", 2, "theta6", "missing value"),
        (f"{HEADER},seat\n1,2,3,4,5,6,\n", 2, "seat", "missing value"),
        (f"{HEADER}\n", 1, None, "no poses"),
    ],
)
def test_malformed_pose_file_is_refused_with_its_line(tmp_path, text, line, column, why):
    path = write(tmp_path, "bad.csv", text)
    with pytest.raises(DataFileError, match=why) as info:
        read_poses(path)
    assert info.value.line == line and info.value.column == column
    assert f"bad.csv, line {line}" in str(info.value)


def test_cli_refuses_a_malformed_pose_file_with_non_zero_exit(tmp_path, capsys):
    path = write(tmp_path, "bad.csv", f"{HEADER}\n1,2,3,4,5,6\n1,2,3,four,5,6\n")
    assert main(["fk", "--poses", str(path)]) == 2
    err = capsys.readouterr().err
    assert "bad.csv, line 3, column 'theta4'" in err


# --- parameter files --------------------------------------------------------------------------


def content(x, note="first"):
    return ParameterFile(x, "table1", {"algorithm": note, "pose_count": 3})


def test_parameter_file_round_trip_keeps_metadata_and_backup(tmp_path, profile):
    path = tmp_path / "params.toml"
    assert write_parameter_file(path, content(profile.nominal)) is None
    x2 = profile.nominal + 0.01
    backup = write_parameter_file(path, content(x2, "second"))
    now = read_parameter_file(path)
    assert np.array_equal(now.parameters, x2)
    assert now.identification["algorithm"] == "second" and "date" in now.identification
    assert backup == tmp_path / "params.toml.bak"
    assert np.array_equal(read_parameter_file(backup).parameters, profile.nominal)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("[parameters]", "[params]", r"missing table \[parameters\]"),
        ("alpha_deg = [", "alpha_rad = [", "unknown key.*alpha_rad"),
        ('name = "table1"', "name = 3", "name"),
    ],
)
def test_malformed_parameter_file_is_refused(tmp_path, profile, old, new, message):
    text = content(profile.nominal).to_toml()
    assert old in text
    path = write(tmp_path, "p.toml", text.replace(old, new, 1))
    with pytest.raises(DataFileError, match=message):
        read_parameter_file(path)


def test_non_finite_parameter_is_refused(tmp_path, profile):
    text = content(profile.nominal).to_toml().replace("395.0", "nan", 1)
    path = write(tmp_path, "p.toml", text)
    with pytest.raises(DataFileError, match=r"a_mm\[2\] = nan is not a finite number"):
        read_parameter_file(path)


class Crash(Exception):
    pass


STEPS = ["write", "fsync", "replace", "fsync_dir"]


@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("occurrence", [1, 2, 3])
def test_parameter_file_survives_a_crash_at_any_step(
    tmp_path, profile, monkeypatch, step, occurrence
):
    path = tmp_path / "params.toml"
    write_parameter_file(path, content(profile.nominal, "old"))
    calls = {"n": 0}

    def failing(real, torn=None):
        def wrapper(*args, **kwargs):
            calls["n"] += 1
            if calls["n"] == occurrence:
                if torn:
                    torn(*args)  # half the bytes reach the disk, then the crash
                raise Crash(step)
            return real(*args, **kwargs)

        return wrapper

    if step == "write":
        torn = lambda fd, data: os.write(fd, data[: len(data) // 2])  # noqa: E731
        monkeypatch.setattr(atomicfile.os, "write", failing(os.write, torn=torn))
    elif step == "fsync":
        monkeypatch.setattr(atomicfile.os, "fsync", failing(os.fsync))
    elif step == "replace":
        monkeypatch.setattr(atomicfile.os, "replace", failing(os.replace))
    else:
        monkeypatch.setattr(atomicfile, "_fsync_dir", failing(atomicfile._fsync_dir))
    new = profile.nominal + 0.5
    crashed = False
    try:
        write_parameter_file(path, content(new, "new"))
    except Crash:
        crashed = True
    monkeypatch.undo()
    now = read_parameter_file(path)  # never torn: always parses
    assert now.identification["algorithm"] in ("old", "new")
    if crashed and (step == "write" or (step == "fsync" and occurrence <= 2)):
        assert now.identification["algorithm"] == "old"  # temp files only: nothing renamed yet
    expected = profile.nominal if now.identification["algorithm"] == "old" else new
    assert np.array_equal(now.parameters, expected)
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert leftovers == []


# --- fk command -------------------------------------------------------------------------------


def test_fk_command_writes_the_tips(tmp_path, clean_capture):
    poses = tmp_path / "poses.csv"
    write_poses(poses, clean_capture.data)
    truth = tmp_path / "truth.toml"
    write_parameter_file(truth, content(clean_capture.truth))
    out = tmp_path / "tips.csv"
    assert main(["fk", "--poses", str(poses), "--params", str(truth), "--out", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "x_mm,y_mm,z_mm" and len(lines) == 81
    tips = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    for seat, point in clean_capture.seat_points_mm.items():
        sel = clean_capture.data.seats == seat
        assert np.abs(tips[sel] - point).max() < 1e-5


def test_pose_data_rejects_wrong_shapes():
    with pytest.raises(ValueError):
        PoseData(np.zeros((3, 5)))


def test_new_files_get_the_usual_permissions_and_keep_existing_ones(tmp_path, profile):
    path = tmp_path / "params.toml"
    write_parameter_file(path, content(profile.nominal))
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
    path.chmod(0o640)
    write_parameter_file(path, content(profile.nominal, "second"))
    assert path.stat().st_mode & 0o777 == 0o640
