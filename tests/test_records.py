"""The records database: history, comparison, a changed arm flagged, migrations, and writers
that are killed or race each other."""

from __future__ import annotations

import json
import signal
import sqlite3
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from armcal import api, cli
from armcal.base.errors import ConfigError
from armcal.calib.parameters import NAMES, UNITS, index_of
from armcal.calib.posefile import write_poses
from armcal.calib.profile import load_profile
from armcal.calib.residuals import LengthReference
from armcal.calib.volumetric import METHOD_VERSION
from armcal.change import compare as compare_records
from armcal.change import prediction_method
from armcal.records import MIGRATIONS, SCHEMA_VERSION, Record, Records
from armcal.sim_fixtures.arm import simulate_capture, true_parameters

BAR = (LengthReference("A", "B", 300.0),)


def _calibrate(profile, truth, seed, db):
    sim = simulate_capture(
        profile,
        seats=["A", "B"],
        n_per_seat=30,
        seed=seed,
        truth=truth,
        lengths_mm={("A", "B"): 300.0},
    )
    result = api.identify(sim.data, profile, lengths=BAR, settings=api.IdentifySettings("lm"))
    judged = api.CalibrationResult.judged(result, api.Tolerances.of(profile))
    return api.finish(
        judged, sim.data, profile, api.check_outputs(api.Outputs(None, db=db)), lengths=BAR
    )


@pytest.fixture(scope="module")
def history(tmp_path_factory, profile):
    """Arm 1 calibrated twice, then arm 2 (arm 1 with a3 0.2 mm longer) twice."""
    db = tmp_path_factory.mktemp("history") / "records.sqlite"
    arm1 = true_parameters(profile, 4)
    arm2 = arm1.copy()
    arm2[index_of("a3")] += 0.2
    done = [_calibrate(profile, truth, seed, db) for truth, seed in
            ((arm1, 1), (arm1, 2), (arm2, 3), (arm2, 4))]  # fmt: skip
    return db, done


def test_an_unchanged_arm_is_not_flagged(history):
    _, done = history
    assert done[0].change is None  # nothing to compare with
    for unchanged in (done[1], done[3]):
        assert unchanged.change is not None and not unchanged.change.changed
        assert unchanged.change.message().startswith("no change beyond the uncertainties")


def test_a_changed_arm_is_flagged_with_the_parameter_that_moved(history):
    _, done = history
    change = done[2].change
    assert change is not None and change.changed
    assert [m.name for m in change.moved] == ["a3"]
    assert change.moved[0].change == pytest.approx(0.2, abs=0.02)
    assert change.message().startswith(f"arm has changed since {change.since}: a3 +0.2")
    assert change.message() in done[2].headline


def test_history_lists_and_compares(history, capsys):
    db, _ = history
    assert cli.main(["history", "--db", str(db), "--arm", "table1"]) == 0
    listing = capsys.readouterr().out.splitlines()
    assert len(listing) == 5 and [line.split()[0] for line in listing[1:]] == ["1", "2", "3", "4"]
    assert cli.main(["history", "--db", str(db), "--arm", "another"]) == 0
    assert "no records of arm another" in capsys.readouterr().out
    assert cli.main(["history", "--db", str(db), "--compare", "2", "3"]) == 0
    compared = capsys.readouterr().out
    a3 = next(line for line in compared.splitlines() if line.split()[0] == "a3")
    assert a3.endswith("moved") and "+0.2" in a3
    assert sum(line.endswith("moved") for line in compared.splitlines()) == 1
    assert "F params A on poses B" in compared and "arm has changed since" in compared
    assert cli.main(["history", "--db", str(db), "--compare", "1", "99"]) == 2
    capsys.readouterr()
    assert cli.main(["history", "--db", str(db), "--compare", "2", "3", "--json"]) == 0
    compared_json = json.loads(capsys.readouterr().out)
    assert [m["name"] for m in compared_json["moved"]] == ["a3"] and compared_json["changed"]
    assert compared_json["limits"]["a0"] is None and compared_json["previous_record"] == 2
    f_mm = compared_json["f_mm"]
    assert f_mm["params_A_on_poses_B_mm"] > 2 * f_mm["params_B_on_poses_B_mm"]
    assert cli.main(["history", "--db", str(db), "--json"]) == 0
    assert [r["id"] for r in json.loads(capsys.readouterr().out)] == [1, 2, 3, 4]


def _record(i: int = 0) -> Record:
    return Record(
        kind="calibration",
        arm="table1",
        parameters=np.full(27, float(i)),
        std={"a1": 0.01},
        held=["a0"],
        objective_mm=0.01,
        data_sha256="0" * 64,
        verdict="calibrated",
        software_version="test",
    )


@pytest.fixture(params=["sqlite", "postgresql"])
def location(request, tmp_path) -> str:
    """An empty records database of each kind: a SQLite file, a PostgreSQL server's database."""
    if request.param == "sqlite":
        return str(tmp_path / "records.sqlite")
    return request.getfixturevalue("postgres_server")()


#: A record as versions 1 and 2 wrote it: the parameters a JSON list, std and held JSON.
OLD_ROW = (
    "INSERT INTO records (kind, recorded_utc, arm, software_version, data_sha256, parameters, "
    "std, held, objective_mm, figures, files, verdict) VALUES ('verification', "
    "'2026-11-02T10:00:00Z', 'table1', '0.0', 'x', ?, '{\"a1\": 0.5}', '[\"a0\"]', 0.02, "
    "'{\"passed\": true, \"worst_point_um\": 4.5}', '{}', 'verification passed')"
)
#: A calibration as versions 1 to 3 wrote it: no prediction method.
OLD_CALIBRATION = OLD_ROW.replace("'verification', ", "'calibration', ", 1).replace(
    "verification passed", "calibrated"
)


def _insert_old(db: Records, version: int, kind: str = "verification") -> None:
    """OLD_ROW (a ``kind``) as a database of ``version`` holds it: from version 3 on, the
    parameters are rows and the headline figures columns."""
    row = OLD_ROW if kind == "verification" else OLD_CALIBRATION
    if version < 3:
        db.execute(row, (json.dumps([float(i) for i in range(27)]),))
        return
    db.execute(
        row.replace("parameters, std, held, ", "").replace("?, '{\"a1\": 0.5}', '[\"a0\"]', ", "")
    )
    (record,) = db.execute("SELECT max(id) AS id FROM records").fetchall()
    db.execute(
        "UPDATE records SET passed = ?, worst_point_um = 4.5 WHERE id = ?",
        (kind == "verification", record["id"]),
    )
    for i, name in enumerate(NAMES):
        db.execute(
            "INSERT INTO parameters (record, name, unit, value, sigma, held) "
            "VALUES (?, ?, ?, ?, ?, ?)",
            (record["id"], name, UNITS[i], float(i), 0.5 if name == "a1" else None, name == "a0"),
        )


@pytest.mark.parametrize("version", range(SCHEMA_VERSION))
def test_a_database_of_every_earlier_version_is_migrated(location, version):
    with Records(location, upto=version) as old:
        assert old.schema_version == version
        if version >= 1:
            _insert_old(old, version)
    with Records(location) as records:
        assert records.schema_version == SCHEMA_VERSION
        found = records.list()
        if version >= 1:
            (migrated,) = found
            assert migrated.recorded_utc == "2026-11-02T10:00:00Z" and migrated.poses is None
            assert list(migrated.parameters) == [float(i) for i in range(27)]
            assert migrated.std == {"a1": 0.5} and migrated.held == ["a0"]
            assert migrated.passed is True and migrated.to_dict()["worst_point_um"] == 4.5
            row = records.execute(
                "SELECT unit, value, sigma, held FROM parameter_history "
                "WHERE record = ? AND name = 'a1'",
                (migrated.id,),
            ).fetchone()
            assert (row["unit"], row["value"], row["sigma"], bool(row["held"])) == (
                "mm",
                1.0,
                0.5,
                False,
            )
        new_id = records.add(_record(7))
        assert records.get(new_id).parameters[5] == 7.0


def test_calibrations_recorded_before_the_prediction_method_are_method_1(location):
    # the database before this migration (later ones may follow it)
    version = next(
        i for i, steps in enumerate(MIGRATIONS) if any("prediction_method" in str(s) for s in steps)
    )
    with Records(location, upto=version) as old:
        _insert_old(old, version, "calibration")
        _insert_old(old, version)
    with Records(location) as records:
        rows = records.execute("SELECT kind, prediction_method FROM records ORDER BY id").fetchall()
        assert [(r["kind"], r["prediction_method"]) for r in rows] == [
            ("calibration", 1),
            ("verification", None),
        ]
        calibration, verification = records.list()
        assert prediction_method(calibration) == 1 and prediction_method(verification) is None
        newer = type(calibration)(
            **{**_record(3).__dict__, "figures": {"prediction_method": METHOD_VERSION}}
        )
        new_id = records.add(newer)
        value = records.execute(
            "SELECT prediction_method FROM records WHERE id = ?", (new_id,)
        ).fetchone()["prediction_method"]
        assert value == METHOD_VERSION
        said = compare_records(calibration, records.get(new_id)).predicted_differently
        assert said is not None and "method 1" in said and f"method {METHOD_VERSION}" in said
        assert (
            compare_records(records.get(new_id), records.get(new_id)).predicted_differently is None
        )


def test_parameters_verdict_and_figures_are_columns(location):
    record = _record(2)
    record = type(record)(
        **{
            **record.__dict__,
            "figures": {"worst_point_um": 3.25},
            "passed": False,
            "tol_point_mm": 0.02,
            "parameter_file_sha256": "f" * 64,
        }
    )
    with Records(location) as records:
        record_id = records.add(record)
        rows = records.execute(
            "SELECT name, unit, value, sigma, held FROM parameters WHERE record = ? ORDER BY name",
            (record_id,),
        ).fetchall()
        assert len(rows) == 27
        a1 = next(r for r in rows if r["name"] == "a1")
        assert (a1["unit"], a1["value"], a1["sigma"], bool(a1["held"])) == ("mm", 2.0, 0.01, False)
        assert bool(next(r for r in rows if r["name"] == "a0")["held"])
        columns = records.execute(
            "SELECT verdict, passed, tol_point_mm, worst_point_um FROM records WHERE id = ?",
            (record_id,),
        ).fetchone()
        assert (columns["verdict"], bool(columns["passed"])) == ("calibrated", False)
        assert (columns["tol_point_mm"], columns["worst_point_um"]) == (0.02, 3.25)
        assert records.calibration_of("f" * 64).id == record_id


def test_a_newer_database_is_refused(tmp_path):
    path = tmp_path / "new.sqlite"
    Records(path).close()
    with sqlite3.connect(path) as db:
        db.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    with pytest.raises(ConfigError, match="upgrade armcal"):
        Records(path)


def test_an_unknown_scheme_or_a_missing_folder_is_refused_not_created(tmp_path, capsys):
    for db in ("mysql://me@host/db", str(tmp_path / "typo" / "r.sqlite"), str(tmp_path)):
        assert cli.main(["history", "--db", db]) == 2
        assert "records database" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # no folder, no file, no "mysql:" file
    assert cli.main(["history", "--db", str(tmp_path / "none.sqlite")]) == 0
    assert "no records in" in capsys.readouterr().out and list(tmp_path.iterdir()) == []


def _solve(tmp_path, *extra: str) -> list[str]:
    sim = simulate_capture(load_profile(), seats=["A", "B"], n_per_seat=20, seed=3,
                           lengths_mm={("A", "B"): 300.0})  # fmt: skip
    poses = tmp_path / "poses.csv"
    write_poses(poses, sim.data)
    out = tmp_path / "p.toml"
    loose = ["--tol-point-mm", "1", "--tol-length-mm", "1"]  # a small fit: judged loosely here
    return ["solve", str(poses), "--algo", "lm", "--length", "A-B=300", "--out", str(out), *loose,
            *extra]  # fmt: skip


def test_a_named_database_that_cannot_be_written_is_refused_before_the_work(tmp_path, capsys):
    argv = _solve(tmp_path, "--db", str(tmp_path / "typo" / "r.sqlite"))
    assert cli.main(argv) == 2
    assert "no folder" in capsys.readouterr().err
    assert not (tmp_path / "p.toml").exists() and not (tmp_path / "typo").exists()
    assert cli.main(_solve(tmp_path, "--db", "sqlite://r")) == 2
    assert "unknown scheme 'sqlite'" in capsys.readouterr().err


@pytest.mark.usefixtures("light_report")  # the subject: the warning, not the report
def test_the_default_database_unwritable_is_a_warning(tmp_path, monkeypatch, capsys):
    blocked = tmp_path / "a-file"
    blocked.write_text("")  # no folder can be made below a file, even by root
    monkeypatch.delenv("ARMCAL_DB")
    monkeypatch.setenv("XDG_DATA_HOME", str(blocked / "data"))
    assert cli.main(_solve(tmp_path)) == 0
    captured = capsys.readouterr()
    (warning,) = [line for line in captured.err.splitlines() if "not recorded" in line]
    assert str(blocked / "data") in warning and warning.endswith("pass --db")
    assert (tmp_path / "p.toml").exists() and "recorded as" not in captured.out


WRITER = textwrap.dedent(
    """
    import os, sys, time
    import numpy as np
    from armcal.records import Record, Records
    with Records(sys.argv[1]) as records:
        print("ready", flush=True)
        while len(sys.argv) > 4 and not os.path.exists(sys.argv[4]):  # wait for the start
            time.sleep(0.001)
        for i in range(int(sys.argv[2])):
            records.add(Record("calibration", sys.argv[3], np.full(27, float(i)), {"a1": 0.01},
                               ["a0"], 0.01, "0" * 64, "calibrated", "test",
                               figures={"pad": "x" * 20000}))
            print(i, flush=True)
    """
)


def _writer(path, count: int, arm: str, *start: str) -> subprocess.Popen:
    """A process recording ``count`` records of ``arm``, once the file ``start`` exists."""
    writer = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(path), str(count), arm, *start],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert writer.stdout is not None and writer.stdout.readline() == "ready\n"
    return writer


def test_a_writer_killed_mid_write_leaves_every_finished_record(tmp_path):
    path = tmp_path / "records.sqlite"
    writer = _writer(path, 100000, "killed")
    assert writer.stdout is not None
    done = [writer.stdout.readline() for _ in range(20)]  # 20 records committed, more under way
    writer.send_signal(signal.SIGKILL)
    writer.wait()
    assert all(done)
    with Records(path) as records:
        found = records.list("killed")
        assert len(found) >= 20
        assert [r.parameters[0] for r in found] == [float(i) for i in range(len(found))]
        records.add(_record())
    with sqlite3.connect(path) as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def test_two_processes_recording_at_once_both_land(tmp_path):
    path = tmp_path / "records.sqlite"
    Records(path).close()
    go = tmp_path / "go"
    writers = [_writer(path, 200, arm, str(go)) for arm in ("left", "right")]
    go.touch()  # both are connected and waiting: they now contend for every transaction
    start = time.monotonic()
    for writer in writers:
        assert writer.wait(timeout=120) == 0, f"a writer failed after {time.monotonic() - start} s"
    with Records(path) as records:
        for arm in ("left", "right"):
            assert [r.parameters[0] for r in records.list(arm)] == [float(i) for i in range(200)]
        assert len({r.id for r in records.list()}) == 400


def test_two_processes_record_into_one_postgresql_server_at_once(postgres_server, capsys):
    url = postgres_server()
    Records(url).close()
    go = Path(tempfile.mkdtemp()) / "go"
    writers = [_writer(url, 50, arm, str(go)) for arm in ("left", "right")]
    go.touch()
    for writer in writers:
        assert writer.wait(timeout=120) == 0
    assert cli.main(["history", "--db", url]) == 0
    listing = capsys.readouterr().out.splitlines()[1:]
    assert sorted(line.split()[3] for line in listing) == ["left"] * 50 + ["right"] * 50
    assert cli.main(["history", "--db", url, "--arm", "left", "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert [r["parameters"][0]["value"] for r in shown] == [float(i) for i in range(50)]
