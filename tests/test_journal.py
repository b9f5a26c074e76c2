"""The session journal: round trip, atomic replacement, resume rules, validation, pose export."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from armcal.acquisition import journal as journal_module
from armcal.acquisition.capture import CaptureSettings
from armcal.acquisition.capture_events import CapturedPose, Rejection, Stillness
from armcal.acquisition.journal import Journal, plan_session, read_journal
from armcal.base.errors import ConfigError, DataFileError
from armcal.calib.posefile import read_poses
from armcal.drivers.base import FaultEvent

SETTINGS = CaptureSettings(seats=("A", "B"), poses_per_seat=2)


def pose(seat, k):
    still = Stillness(0.3, 31, (0.001,) * 6, None)
    return CapturedPose(seat, 100.0 + k, tuple(float(k + j) for j in range(6)), still)


def filled(path):
    journal = Journal.open(path, SETTINGS, "table1", "can virtual")
    journal.add_pose(pose("A", 1))
    journal.add_pose(pose("B", 2))
    journal.add_rejection(Rejection("A", 103.0, (1.0,) * 6, 2.5, 0))
    journal.add_fault(FaultEvent(104.0, "EncoderTimeoutError", "joint 4 silent", 4, 4))
    journal.save()
    return journal


def test_round_trip(tmp_path):
    path = tmp_path / "session.json"
    written = filled(path)
    back = read_journal(path)
    assert back.poses == written.poses and back.duplicates == written.duplicates
    assert back.faults == written.faults and back.fault_counts == {"EncoderTimeoutError": 1}
    assert back.settings == SETTINGS and back.profile_name == "table1"
    assert back.started_utc == written.started_utc and len(back.runs) == 1
    assert [p.name for p in tmp_path.iterdir()] == ["session.json"]  # no temporary left


def as_before_outliers(doc):
    """The journal as armcal wrote it before outliers: duplicates only, no kind or reason."""
    old = doc.pop("rejections")[:1]
    doc["duplicates"] = [{k: v for k, v in r.items() if k not in ("kind", "reason")} for r in old]


def test_outliers_are_journaled_with_their_reason_and_old_journals_still_read(tmp_path):
    path = tmp_path / "session.json"
    journal = filled(path)
    why = "tip 0.90 mm from the seat's mean where the others lie within 0.05 mm"
    journal.add_rejection(Rejection("B", 105.0, (2.0,) * 6, None, None, "outlier", why))
    journal.save()
    back = read_journal(path)
    assert back.rejections == journal.rejections and len(back.duplicates) == 1
    assert json.loads(path.read_text())["rejections"][1]["reason"] == why
    corrupt(path, as_before_outliers)
    assert read_journal(path).rejections == journal.rejections[:1]


def test_resume_continues_and_records_the_run(tmp_path):
    path = tmp_path / "session.json"
    filled(path)
    more = CaptureSettings(seats=("A", "B", "C"), poses_per_seat=5)
    resumed = Journal.open(path, more, "table1", "serial armsim://x")
    assert len(resumed.poses) == 2 and resumed.settings == more
    assert [r["poses_before"] for r in resumed.runs] == [0, 2]
    with pytest.raises(ConfigError, match="journal of arm 'table1'"):
        Journal.open(path, more, "portable", "x")
    with pytest.raises(ConfigError, match=r"seat\(s\) B, which --seats A does not name"):
        Journal.open(path, CaptureSettings(seats=("A",)), "table1", "x")


def test_a_crash_while_saving_leaves_the_previous_journal(tmp_path, monkeypatch):
    path = tmp_path / "session.json"
    journal = filled(path)
    before = path.read_bytes()
    journal.add_pose(pose("A", 3))

    def crash(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(KeyboardInterrupt):
        journal.save()
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["session.json"]


def test_export_to_the_pose_file(tmp_path):
    journal = filled(tmp_path / "session.json")
    journal.export_poses(tmp_path / "poses.csv")
    data = read_poses(tmp_path / "poses.csv")
    np.testing.assert_allclose(data.readings_deg, [p.readings_deg for p in journal.poses])
    assert list(data.seats) == ["A", "B"]
    with pytest.raises(ConfigError, match="no poses captured yet"):
        Journal.create(tmp_path / "empty.json", SETTINGS, "table1").pose_data()


def corrupt(path, change):
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.update(format="other"), "not an acquisition journal"),
        (lambda d: d.update(format_version=9), "format_version 9"),
        (lambda d: d["poses"][0].update(readings_deg=[1, 2]), "pose 1: readings_deg must be 6"),
        (lambda d: d["poses"][1].update(seat="Q"), "pose 2: seat 'Q' is not one of"),
        (lambda d: d["poses"][0].update(timestamp_s="x"), "pose 1: timestamp_s must be a finite"),
        (lambda d: d["poses"][0].pop("stillness"), "pose 1: missing its stillness"),
        (lambda d: d["settings"].update(hold_s=-1), r"hold_s must be a number in \(0, 30\]"),
        (lambda d: d.pop("profile"), "missing or malformed 'profile'"),
        (lambda d: d["poses"][1]["readings_deg"].__setitem__(3, 1e12), "pose 2: readings_deg "),
        (lambda d: d["rejections"][0].update(kind="odd"), "rejection 1: kind 'odd' is not"),
    ],
)
def test_a_malformed_journal_is_refused_naming_the_file(tmp_path, change, message):
    path = tmp_path / "session.json"
    filled(path)
    corrupt(path, change)
    with pytest.raises(DataFileError, match=message) as err:
        read_journal(path)
    assert str(err.value).startswith(str(path))


def test_not_json_and_missing(tmp_path):
    path = tmp_path / "session.json"
    path.write_text("{\n  nope")
    with pytest.raises(DataFileError, match="line 2: not valid JSON"):
        read_journal(path)
    with pytest.raises(DataFileError, match="no such file"):
        read_journal(tmp_path / "absent.json")


def test_fault_list_is_bounded_but_counted(tmp_path, monkeypatch):
    monkeypatch.setattr(journal_module, "MAX_FAULTS", 3)
    journal = Journal.create(tmp_path / "j.json", SETTINGS, "table1")
    for i in range(5):
        journal.add_fault(FaultEvent(float(i), "FrameError", f"crc {i}"))
    assert [f.message for f in journal.faults] == ["crc 2", "crc 3", "crc 4"]
    assert journal.fault_counts["FrameError"] == 5


def finished(path):
    """A journal whose capture completed: two poses in each of A and B."""
    journal = Journal.open(path, SETTINGS, "table1", "can virtual")
    for k, seat in enumerate("AABB"):
        journal.add_pose(pose(seat, k))
    journal.completed_utc = "2026-12-17T08:00:00Z"
    journal.save()
    return journal


def test_an_unfinished_journal_resumes_and_says_so(tmp_path):
    path = tmp_path / "session.json"
    first = Journal.open(path, SETTINGS, "table1", "can virtual")
    assert first.session_message().startswith("new session ")
    first.add_pose(pose("A", 1))
    first.save()
    again = Journal.open(path, SETTINGS, "table1", "can virtual")
    assert again.session_message() == f"resuming session of {first.started_utc}: 1 poses in A"


def test_a_finished_journal_is_refused_naming_both_choices(tmp_path):
    path = tmp_path / "session.json"
    finished(path)
    before = path.read_bytes()
    with pytest.raises(ConfigError, match="is finished") as refused:
        Journal.open(path, SETTINGS, "table1", "can virtual")
    assert "--new-session" in str(refused.value) and "--reidentify" in str(refused.value)
    assert "4 poses in A, B" in str(refused.value) and path.read_bytes() == before
    more = CaptureSettings(seats=("A", "B"), poses_per_seat=3)  # asks for more: a resume
    assert len(Journal.open(path, more, "table1", "can virtual").poses) == 4


def test_a_new_session_archives_the_old_journal_beside_it(tmp_path):
    path = tmp_path / "session.json"
    old = finished(path)
    before = path.read_bytes()
    for _ in range(2):  # twice in one second: two archives, neither written over
        plan = plan_session(path, SETTINGS, "table1", new_session=True)
        fresh = plan.open(SETTINGS, "table1", "can virtual")
        assert fresh.poses == [] and not fresh.resumed
        fresh.save()
    stamp = old.started_utc.replace("-", "").replace(":", "")
    archived = {p.name for p in tmp_path.iterdir() if p.name != "session.json"}
    assert archived == {f"session.{stamp}.json", f"session.{stamp}-2.json"}
    assert (tmp_path / f"session.{stamp}.json").read_bytes() == before


def test_a_new_session_is_only_decided_until_it_is_carried_out(tmp_path):
    """Deciding moves nothing; carrying out archives the old journal; carried out again (the
    TUI's capture screen, left and entered again) the plan continues the session it began."""
    path = tmp_path / "session.json"
    finished(path)
    before = path.read_bytes()
    plan = plan_session(path, SETTINGS, "table1", new_session=True)
    assert plan.action == "new" and path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["session.json"]

    fresh = plan.open(SETTINGS, "table1", "can virtual")
    fresh.add_pose(pose("A", 0))
    fresh.save()
    (archived,) = (p for p in tmp_path.iterdir() if p.name != "session.json")
    assert archived.read_bytes() == before

    again = plan.open(SETTINGS, "table1", "can virtual")
    assert len(again.poses) == 1 and again.resumed  # the new session, not archived in turn
    assert len(list(tmp_path.iterdir())) == 2


def test_reidentify_reads_a_finished_session_only(tmp_path):
    path = tmp_path / "session.json"
    old = finished(path)
    plan = plan_session(path, SETTINGS, "table1", reidentify=True)
    assert plan.action == "reidentify" and plan.found is not None
    again = plan.found
    assert again.poses == old.poses and again.pose_data().digest() == old.pose_data().digest()
    with pytest.raises(ConfigError, match="a journal of arm 'table1'"):
        plan_session(path, SETTINGS, "table2", reidentify=True)
    filled(tmp_path / "part.json")
    with pytest.raises(ConfigError, match="not finished"):
        plan_session(tmp_path / "part.json", SETTINGS, "table1", reidentify=True)
    with pytest.raises(ConfigError, match="no capture"):
        plan.open(SETTINGS, "table1", "can virtual")


def test_a_resume_with_other_encoder_serials_is_refused(tmp_path):
    path = tmp_path / "session.json"
    journal = Journal.open(path, SETTINGS, "table1", "can virtual")
    journal.check_encoders((11, 12, 13, 14, 15, 16))  # the first run: nothing to differ from
    journal.runs[-1]["encoder_serials"] = [11, 12, 13, 14, 15, 16]  # as the capture keeps them
    journal.save()
    again = Journal.open(path, SETTINGS, "table1", "can virtual")
    again.check_encoders((11, 12, 13, 14, 15, None))  # a node that did not say: not another arm
    with pytest.raises(ConfigError, match="another arm"):
        again.check_encoders((11, 12, 13, 99, 15, 16))
