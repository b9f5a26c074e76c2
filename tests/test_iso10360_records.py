"""Reverification records: the migration that allows the kind (SQLite and PostgreSQL, from a
database made by the version before it), the record linked to its calibration, and due dates."""

import hashlib
import json

import numpy as np
import pytest

from armcal import cli
from armcal.api.recorded import due_list
from armcal.api.reverification import due_after
from armcal.base.errors import ConfigError
from armcal.records import SCHEMA_VERSION, Record, Records

# the report (plots, PDF) is not this file's subject: conftest.light_report
pytestmark = pytest.mark.usefixtures("light_report")


@pytest.fixture(params=["sqlite", "postgresql"])
def location(request, tmp_path) -> str:
    if request.param == "sqlite":
        return str(tmp_path / "records.sqlite")
    return request.getfixturevalue("postgres_server")()


def record(kind="calibration", i=0, **changes) -> Record:
    values = {
        "kind": kind,
        "arm": "table1",
        "parameters": np.full(27, float(i)),
        "std": {"a1": 0.01},
        "held": ["a0"],
        "objective_mm": 0.01,
        "data_sha256": "0" * 64,
        "verdict": kind,
        "software_version": "test",
        "parameter_file_sha256": f"{i:064d}",
    }
    return Record(**(values | changes))


def test_the_previous_version_is_migrated_to_allow_reverification(location):
    with Records(location, upto=SCHEMA_VERSION - 1) as old:
        first = old.add(record("calibration", 1))
        old.add(record("verification", 2))
        with pytest.raises(ConfigError):
            old.add(record("reverification", 3))  # the old CHECK refuses it
    with Records(location) as records:
        assert records.schema_version == SCHEMA_VERSION
        kept = records.list()
        assert [(r.id, r.kind) for r in kept] == [
            (first, "calibration"),
            (first + 1, "verification"),
        ]
        assert kept[0].parameters == pytest.approx(np.full(27, 1.0))
        new = records.add(record("reverification", 3, verified_record=first))
        assert new > first + 1  # the id counter survived the rebuild (PostgreSQL: gaps)
        got = records.get(new)
        assert got.kind == "reverification" and got.verified_record == first
        assert len(records.execute("SELECT * FROM parameter_history").fetchall()) == 3 * 27
        with pytest.raises(ConfigError):
            records.add(record("bogus", 4))  # the new CHECK still checks


def test_due_list_names_an_overdue_arm():
    recs = [
        record("calibration", 1, id=1, recorded_utc="2025-01-01T00:00:00Z"),
        record(
            "reverification",
            2,
            id=2,
            recorded_utc="2025-01-02T00:00:00Z",
            passed=True,
            figures={"due_utc": due_after("2025-01-02T00:00:00Z", 365)},
        ),
        record(
            "calibration",
            3,
            id=3,
            arm="other",
            encoder_serials=(1, 2, 3, 4, 5, 6),
            recorded_utc="2026-12-01T00:00:00Z",
            figures={"due_utc": "2027-06-01T00:00:00Z"},
        ),
    ]
    due = due_list(recs, now="2026-12-22T00:00:00Z")
    assert [(d["arm"], d["status"]) for d in due] == [("table1", "overdue"), ("other", "not due")]
    assert due[0]["last_reverification"]["id"] == 2 and due[0]["due_utc"] == "2026-01-02T00:00:00Z"
    assert due[1]["encoder_serials"] == [1, 2, 3, 4, 5, 6]
    assert due_list(recs[:1], now="2026-12-22T00:00:00Z")[0]["status"] == "no due date"
    with pytest.raises(ConfigError, match=r"1\.\.3660 days"):
        due_after("2025-01-02T00:00:00Z", 0)


def test_history_due_json_lists_the_overdue_arm(tmp_path, capsys):
    db = str(tmp_path / "r.sqlite")
    with Records(db) as records:
        records.add(record("reverification", 1, figures={"due_utc": "2020-01-01T00:00:00Z"}))
    assert cli.main(["history", "--db", db, "--due", "--json"]) == 0
    (arm,) = json.loads(capsys.readouterr().out)
    assert arm["arm"] == "table1" and arm["status"] == "overdue"
    assert cli.main(["history", "--db", db, "--due"]) == 0
    assert "overdue" in capsys.readouterr().out


def test_reverify_records_linked_to_the_calibration_and_due(tmp_path, capsys):
    db = str(tmp_path / "r.sqlite")
    truth = tmp_path / "truth.toml"
    assert (
        cli.main(
            [
                "simulate-poses",
                "--seats",
                "A",
                "--poses-per-seat",
                "3",
                "--out",
                str(tmp_path / "p.csv"),
                "--truth",
                str(truth),
            ]
        )
        == 0
    )
    sha = hashlib.sha256(truth.read_bytes()).hexdigest()
    with Records(db) as records:
        calibration = records.add(record("calibration", 0, parameter_file_sha256=sha))
    argv = [
        "reverify",
        "--simulate",
        "--params",
        str(truth),
        "--db",
        db,
        "--mpe-p-size-um",
        "10",
        "--mpe-p-form-um",
        "10",
        "--mpe-l-dia-um",
        "20",
        "--mpe-e-uni-um",
        "25",
        "--sphere-points",
        "8",
        "--articulations",
        "2",
        "--length-placements",
        "2",
        "--length-repetitions",
        "1",
        "--interval-days",
        "365",
    ]
    assert cli.main(argv) == 0
    assert "recorded as reverification" in capsys.readouterr().out
    with Records(db) as records:
        (rev,) = records.list(kind="reverification")
    assert rev.verified_record == calibration and rev.passed
    assert set(rev.figures) >= {"p_size_um", "p_form_um", "l_dia_um", "e_uni_um", "due_utc"}
    assert cli.main(["history", "--db", db, "--due", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)[0]["status"] == "not due"


def test_solve_records_when_the_next_reverification_is_due(tmp_path, capsys):
    db = str(tmp_path / "r.sqlite")
    poses = tmp_path / "poses.csv"
    assert cli.main(["simulate-poses", "--seats", "A,B", "--poses-per-seat", "30",
                     "--length", "A-B=300", "--out", str(poses)]) == 0  # fmt: skip
    solve = ["solve", str(poses), "--length", "A-B=300", "--algo", "lm", "--holdout", "0",
             "--tol-point-mm", "1", "--tol-length-mm", "1", "--db", db]  # fmt: skip
    with pytest.raises(SystemExit) as refused:
        cli.main([*solve, "--out", str(tmp_path / "p.toml"), "--interval-days", "0"])
    assert refused.value.code == 2
    assert "--interval-days" in capsys.readouterr().err
    assert cli.main([*solve, "--out", str(tmp_path / "p.toml"), "--interval-days", "30"]) == 0
    with Records(db) as records:
        (calibration,) = records.list(kind="calibration")
    assert calibration.figures["due_utc"] == due_after(calibration.recorded_utc, 30)
    capsys.readouterr()
    assert cli.main(["history", "--db", db, "--due", "--json"]) == 0
    (arm,) = json.loads(capsys.readouterr().out)
    assert arm["status"] == "due" and arm["last_calibration"]["id"] == calibration.id
