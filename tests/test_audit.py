"""Records an auditor can follow: each report a folder of its own, records that name their
files by absolute path and hash, a verification that names its figures and its calibration."""

from __future__ import annotations

import hashlib
import json
import re

import pytest

from armcal import cli
from armcal.calib.posefile import write_poses
from armcal.sim_fixtures.arm import simulate_capture

# the report (plots, PDF) is not this file's subject: conftest.light_report
pytestmark = pytest.mark.usefixtures("light_report")

LOOSE = ["--tol-point-mm", "1", "--tol-length-mm", "1"]  # small fits: judged loosely here


def _sha256(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def poses(tmp_path, profile):
    sim = simulate_capture(
        profile, seats=["A", "B"], n_per_seat=20, seed=5, lengths_mm={("A", "B"): 300.0}
    )
    path = tmp_path / "poses.csv"
    write_poses(path, sim.data)
    return path


def _history(capsys) -> list[dict]:
    capsys.readouterr()
    assert cli.main(["history", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_two_calibrations_to_one_file_keep_two_reports(tmp_path, poses, capsys):
    out = tmp_path / "p.toml"
    solve = ["solve", str(poses), "--algo", "lm", *LOOSE, "--length", "A-B=300", "--out", str(out)]
    assert cli.main([*solve, "--seed", "1", "--operator", "first"]) == 0
    first_sha = _sha256(out)
    assert cli.main([*solve, "--seed", "2", "--operator", "second"]) == 0
    records = _history(capsys)
    assert [r["kind"] for r in records] == ["calibration", "calibration"]
    assert [r["parameter_file_sha256"] for r in records] == [first_sha, _sha256(out)]
    assert _sha256(out.with_suffix(".toml.bak")) == first_sha  # the first file, kept
    folders = [r["files"]["report"] for r in records]
    assert len(set(folders)) == 2
    for record, folder in zip(records, folders, strict=True):
        assert folder.startswith("/") and re.search(r"/p\.reports/\d{8}T\d{6}Z-calibration", folder)
        assert record["files"]["parameter_file"] == str(out)
        assert record["data_sha256"] and record["software_version"]
        doc = json.loads((tmp_path / folder / "report.json").read_text())
        assert doc["header"]["certificate"] == record["certificate"]
        assert doc["header"]["verdict"] == record["verdict"]
        assert doc["header"]["operator"] == record["operator"]
        assert doc["files"]["parameter_file_sha256"] == record["parameter_file_sha256"]
        assert doc["header"]["data_sha256"] == record["data_sha256"]
    assert out.with_suffix(".report").is_symlink()
    assert str(out.with_suffix(".report").resolve()) == folders[1]  # the latest


def test_a_named_report_folder_holding_a_report_is_refused(tmp_path, poses, capsys):
    report = tmp_path / "mine"
    solve = ["solve", str(poses), "--algo", "lm", *LOOSE, "--report", str(report)]
    assert cli.main(solve) == 0
    before = (report / "report.json").read_bytes()
    assert cli.main([*solve, "--out", str(tmp_path / "p.toml")]) == 2
    assert "already holds a report" in capsys.readouterr().err
    assert (report / "report.json").read_bytes() == before
    assert not (tmp_path / "p.toml").exists()


def test_a_verification_record_names_its_figures_and_its_calibration(
    tmp_path, poses, capsys, profile
):
    out = tmp_path / "p.toml"
    solve = ["solve", str(poses), "--algo", "lm", *LOOSE, "--length", "A-B=300", "--out", str(out)]
    assert cli.main(solve) == 0
    capsys.readouterr()
    other = simulate_capture(profile, seats=["A", "B"], n_per_seat=20, seed=6,
                             lengths_mm={("A", "B"): 300.0})  # fmt: skip
    fresh = tmp_path / "fresh.csv"  # not the fit's own poses: those are not a verification
    write_poses(fresh, other.data)
    verify = ["verify", "--params", str(out), "--poses", str(fresh), "--length", "A-B=300"]
    status = cli.main(
        [*verify, "--tol-point-mm", "0.03", "--tol-length-mm", "0.02", "--events", "json"]
    )
    events, printed = capsys.readouterr()  # with --events json the summary goes to stderr
    (result,) = [e for e in map(json.loads, events.splitlines()) if e["event"] == "result"]
    calibration, verification = _history(capsys)
    for key in ("tol_point_mm", "tol_length_mm", "max_deviation_mm", "max_length_error_mm"):
        assert result[key] == verification[key]  # the event carries what verify prints
    assert result["seats"] == verification["figures"]["seats"]
    assert result["lengths"] == verification["figures"]["lengths"]
    assert result["parameter_file"] == str(out)
    assert result["verified_record"] == calibration["id"]
    assert verification["kind"] == "verification"
    assert verification["verified_record"] == calibration["id"]
    assert verification["parameter_file_sha256"] == calibration["parameter_file_sha256"]
    assert (verification["tol_point_mm"], verification["tol_length_mm"]) == (0.03, 0.02)
    assert verification["passed"] is (status == 0)
    assert verification["verdict"].startswith("verification")
    figures = verification["figures"]
    for seat in figures["seats"]:  # every figure verify printed
        line = f"seat {seat['seat']} ({seat['poses']} poses): largest deviation "
        assert f"{line}{seat['max_deviation_mm'] * 1000:.1f} um" in printed
        assert f"2 sigma {seat['two_sigma_mm'] * 1000:.1f} um" in printed
    (bar,) = figures["lengths"]
    assert f"length A-B: {bar['measured_mm']:.4f} mm, certified 300.0000 mm" in printed
    assert f"error {bar['error_mm'] * 1000:+.1f} um" in printed
    assert verification["max_length_error_mm"] == abs(bar["error_mm"])
    assert verification["max_deviation_mm"] == max(s["max_deviation_mm"] for s in figures["seats"])
    report = verification["files"]["report"]
    assert report.endswith("-verification") and (tmp_path / report / "report.html").exists()
    doc = json.loads((tmp_path / report / "report.json").read_text())
    assert doc["verification"]["calibration_record"] == calibration["id"]


def test_compare_refuses_two_kinds(tmp_path, poses, capsys, profile):
    out = tmp_path / "p.toml"
    assert cli.main(["solve", str(poses), "--algo", "lm", *LOOSE, "--out", str(out)]) == 0
    fresh = tmp_path / "fresh.csv"  # not the fit's own poses: those are not a verification
    write_poses(fresh, simulate_capture(profile, seats=["A", "B"], n_per_seat=20, seed=6).data)
    assert cli.main(["verify", "--params", str(out), "--poses", str(fresh)]) in (0, 1)
    capsys.readouterr()
    assert cli.main(["history", "--compare", "1", "2"]) == 2
    assert "record 1 is a calibration, record 2 a verification" in capsys.readouterr().err


def test_a_report_folder_of_armcal_0_1_is_kept_not_written_over(tmp_path, poses):
    old = tmp_path / "p.report"
    old.mkdir()
    (old / "report.json").write_text("{}")
    solve = ["solve", str(poses), "--algo", "lm", *LOOSE, "--out", str(tmp_path / "p.toml")]
    assert cli.main(solve) == 0
    assert old.is_symlink() and json.loads((old / "report.json").read_text())["kind"]
    (kept,) = (tmp_path / "p.reports").glob("*-earlier")
    assert (kept / "report.json").read_text() == "{}"
