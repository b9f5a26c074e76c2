"""The report folder: report.json against its documented schema, the PNGs and the HTML."""

from __future__ import annotations

import copy
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from armcal import api, cli
from armcal.calib.posedata import PoseData
from armcal.calib.posefile import write_poses
from armcal.calib.residuals import LengthReference
from armcal.records import Records
from armcal.report.schema import SCHEMA, problems
from armcal.sim_fixtures.arm import simulate_capture

DOCS = Path(__file__).parent.parent / "docs"
BAR = (LengthReference("A", "B", 300.0),)
PER_SEAT = 30


@pytest.fixture(scope="module")
def calibration(profile):
    sim = simulate_capture(
        profile, seats=["A", "B"], n_per_seat=PER_SEAT, seed=8, lengths_mm={("A", "B"): 300.0}
    )
    settings = api.IdentifySettings(algorithm="lm")
    return sim.data, api.identify(sim.data, profile, lengths=BAR, settings=settings)


@pytest.fixture(scope="module")
def report(tmp_path_factory, profile, calibration):
    data, result = calibration
    tmp_path = tmp_path_factory.mktemp("report")
    outputs = api.Outputs(  # a database of its own: module fixtures come before ARMCAL_DB's
        tmp_path / "params.toml", db=tmp_path / "records.sqlite", operator="Q. A. Engineer"
    )
    checked = api.check_outputs(outputs)
    judged = api.CalibrationResult.judged(result, api.Tolerances.of(profile))
    done = api.finish(judged, data, profile, checked, lengths=BAR, encoder_serials=(7,) * 6)
    folder = tmp_path / "params.report"
    return folder, json.loads((folder / "report.json").read_text()), done


def test_report_json_matches_its_schema(report):
    _, doc, done = report
    assert problems(doc) == []
    assert doc["header"]["operator"] == "Q. A. Engineer"
    assert doc["header"]["encoder_serials"] == [7] * 6
    assert doc["header"]["verdict"] == done.headline and doc["header"]["verdict"].startswith(
        f"{done.verdict.line()}; calibrated"
    )
    assert len(doc["poses"]["error_after_mm"]) == 2 * PER_SEAT
    held = {p["name"] for p in doc["parameters"] if p["held"]}
    assert held and all(p["std"] is None for p in doc["parameters"] if p["held"])


def test_the_schema_check_finds_what_is_wrong(report):
    doc = copy.deepcopy(report[1])
    doc["header"]["data_sha256"] = 5
    del doc["parameters"][0]["held"]
    doc["surprise"] = 1
    found = problems(doc)
    assert "report.header.data_sha256: int, expected string" in found
    assert "report.parameters[0]: no 'held'" in found
    assert "report: unexpected 'surprise'" in found


def _keys(schema: dict) -> set[str]:
    """Every property name at any depth of a schema."""
    properties = schema.get("properties", {})
    keys = set(properties)
    for sub in [*properties.values(), schema.get("items")]:
        if sub:
            keys |= _keys(sub)
    return keys


def test_every_report_key_is_documented():
    text = (DOCS / "formats.md").read_text()
    missing = sorted(k for k in _keys(SCHEMA) if f"`{k}`" not in text)
    assert missing == []


def test_the_plots_exist_and_show_every_pose(report, calibration):
    folder, doc, _ = report
    n = 2 * PER_SEAT
    expected = {
        "error_per_pose.png": 2 * n,  # before and after, every pose
        "error_distribution.png": 2 * n,
        "axis_deviations.png": 6 * n,  # x, y, z before and after
        "parameter_changes.png": 27,
        "predicted_accuracy.png": len(calibration[1].accuracy.points_mm),  # every test point
    }
    assert {p["file"]: p["points"] for p in doc["plots"]} == expected
    for name in expected:
        image = matplotlib.image.imread(folder / name)
        assert image.shape[0] > 200 and image.shape[1] > 400
        assert np.ptp(image[..., :3]) > 0.5  # drawn, not blank


class _Links(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.links += [v for k, v in attrs if k in ("src", "href") and v]


def test_the_html_is_self_contained(report):
    folder, doc, _ = report
    html = (folder / "report.html").read_text()
    parser = _Links()
    parser.feed(html)
    assert len(parser.links) == len(doc["plots"])
    for link in parser.links:
        assert link.startswith("data:image/png;base64,") or (folder / link).is_file()
    assert not re.search(r"https?://", html)
    assert "Q. A. Engineer" in html and doc["header"]["data_sha256"] in html


def test_the_predicted_accuracy_is_plotted_and_recorded(report, calibration):
    folder, doc, done = report
    accuracy = calibration[1].accuracy
    assert doc["accuracy"]["worst_point_um"] == accuracy.worst_point_um
    with Records(folder.parent / "records.sqlite") as records:
        figures = records.get(done.record_id).figures
    assert figures["median_point_um"] == accuracy.median_point_um


def test_a_verification_is_reported_and_recorded(tmp_path, profile, calibration, records_db):
    data, result = calibration
    verification = {  # armcal.calib.verification.Verification.to_dict()
        "passed": False,
        "tol_point_mm": 0.025,
        "tol_length_mm": 0.025,
        "seats": [
            {"seat": "A", "poses": 30, "max_deviation_mm": 0.012, "two_sigma_mm": 0.01,
             "passed": True},
            {"seat": "B", "poses": 30, "max_deviation_mm": 0.031, "two_sigma_mm": 0.02,
             "passed": False},
        ],
        "lengths": [{"placement": "A-B", "certified_mm": 300.0, "measured_mm": 300.004,
                     "error_mm": 0.004, "passed": True}],
    }  # fmt: skip
    outputs = api.Outputs(tmp_path / "p.toml", operator="V")
    checked = api.check_outputs(outputs)
    done = api.finish_verification(verification, result.parameters, data, profile, checked)
    doc = json.loads((tmp_path / "p.verify-report" / "report.json").read_text())
    assert problems(doc) == []
    assert doc["kind"] == "verification"
    assert doc["header"]["verdict"] == "verification FAILED: seat B largest deviation"
    assert {p["file"]: p["points"] for p in doc["plots"]}["verification.png"] == 3
    assert done.record_id is not None
    assert cli.main(["history", "--json"]) == 0


def test_solve_writes_the_report_next_to_the_parameter_file(tmp_path, calibration, capsys):
    data, _ = calibration
    poses = tmp_path / "poses.csv"
    write_poses(poses, data)
    out = tmp_path / "cal" / "arm.toml"
    out.parent.mkdir()
    argv = ["solve", str(poses), "--algo", "lm", "--length", "A-B=300", "--out", str(out)]
    argv += ["--tol-point-mm", "1", "--tol-length-mm", "1"]  # judged elsewhere: test_verdict
    assert cli.main([*argv, "--operator", "jo"]) == 0
    printed = capsys.readouterr().out
    assert f"report {out.with_suffix('.report').resolve() / 'report.html'}" in printed
    assert "recorded as calibration 1" in printed
    doc = json.loads((out.with_suffix(".report") / "report.json").read_text())
    assert doc["files"]["parameter_file"] == str(out) and doc["header"]["operator"] == "jo"


def test_a_pose_the_fit_excluded_is_named_and_not_plotted(tmp_path, profile, calibration):
    data, _ = calibration
    readings = data.readings_deg.copy()
    readings[3, 1] += 0.5  # one bad reading: its tip lands a few mm off the seat
    bad = PoseData(readings, data.seats)
    result = api.identify(bad, profile, lengths=BAR, settings=api.IdentifySettings("lm"))
    api.finish(
        api.CalibrationResult.judged(result, api.Tolerances.of(profile)),
        bad,
        profile,
        api.check_outputs(api.Outputs(tmp_path / "p.toml", record=False)),
        lengths=BAR,
    )
    doc = json.loads((tmp_path / "p.report" / "report.json").read_text())
    assert [p["row"] for p in doc["identification"]["screening"]["excluded_poses"]] == [4]
    assert len(doc["poses"]["error_after_mm"]) == 2 * PER_SEAT - 1
    assert {p["file"]: p["points"] for p in doc["plots"]}["error_per_pose.png"] == 2 * (
        2 * PER_SEAT - 1
    )
    assert doc["header"]["data_sha256"] == bad.digest()  # names the data given, all of it


def test_a_database_or_report_folder_that_cannot_be_made_stops_before_any_file(
    tmp_path, calibration
):
    data, _ = calibration
    poses = tmp_path / "poses.csv"
    write_poses(poses, data)
    out = tmp_path / "p.toml"
    argv = ["solve", str(poses), "--algo", "lm", "--length", "A-B=300", "--out", str(out)]
    assert cli.main([*argv, "--db", str(tmp_path)]) == 2  # a folder, not a database
    assert not out.exists() and not out.with_suffix(".report").exists()
    (tmp_path / "taken").write_text("a file where the report folder would go")
    assert cli.main([*argv, "--report", str(tmp_path / "taken")]) == 2
    assert not out.exists()


def test_verify_writes_its_report_and_records_it(tmp_path, profile, calibration, capsys):
    data, result = calibration
    params = tmp_path / "p.toml"
    judged = api.CalibrationResult.judged(result, api.Tolerances.of(profile))
    api.finish(judged, data, profile, api.check_outputs(api.Outputs(params)), lengths=BAR)
    poses = tmp_path / "poses.csv"
    # the fit's own seats, less one pose: enough to exercise the files (the very poses would be
    # refused as not independent: a pose file now keeps their data_sha256)
    write_poses(poses, data.subset(np.arange(1, len(data))))
    argv = ["verify", "--params", str(params), "--poses", str(poses), "--operator", "V"]
    assert cli.main(argv) in (0, 1)
    printed = capsys.readouterr().out
    folder = tmp_path / "p.verify-report"
    doc = json.loads((folder / "report.json").read_text())
    assert problems(doc) == [] and doc["kind"] == "verification"
    assert doc["header"]["operator"] == "V" and doc["files"]["parameter_file"] == str(params)
    assert f"report {folder.resolve() / 'report.html'}" in printed
    assert "recorded as verification 2" in printed
    assert cli.main(["history", "--json"]) == 0
    kinds = [r["kind"] for r in json.loads(capsys.readouterr().out)]
    assert kinds == ["calibration", "verification"]


def test_the_record_is_the_one_record_from_builds_of_the_result(report, calibration, profile):
    """The record ``finish`` keeps is :func:`api.record_from` of the judged result, with what
    only the commit knows (the parameter file's hash, the report, the certificate)."""
    folder, _, done = report
    data, result = calibration
    (stored,) = api.history(db=folder.parent / "records.sqlite")
    judged = api.CalibrationResult.judged(result, api.Tolerances.of(profile))
    built = api.record_from(
        judged,
        data.subset(result.screening.kept),
        profile,
        api.Outputs(done.parameter_file, operator="Q. A. Engineer"),
        parameter_file=done.parameter_file,
        encoder_serials=(7,) * 6,
        recorded_utc=stored.recorded_utc,
    )
    assert json.loads(json.dumps(built.figures)) == stored.figures
    assert built.figures["parameter_file_written"] is True
    assert built.figures["passed"] == done.verdict.passed == stored.passed
    assert built.std == stored.std and built.objective_mm == stored.objective_mm
    assert sorted(built.held) == sorted(stored.held)  # the database keeps them sorted
    assert built.files["parameter_file"] == stored.files["parameter_file"]
    assert (built.operator, built.encoder_serials) == (stored.operator, stored.encoder_serials)
    assert np.array_equal(built.parameters, stored.parameters)
