"""``--events json``: every line parses, names only documented keys, and a simulated calibration
writes its events in the documented order."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from encoder_helpers import no_leaks  # noqa: F401 - autouse

from armcal import cli
from armcal.base.figures import figure

# the report (plots, PDF) is not this file's subject: conftest.light_report
pytestmark = pytest.mark.usefixtures("light_report")

EVENTS_MD = Path(__file__).parent.parent / "docs" / "events.md"
FAST = ["--sim-move-s", "0.1", "--sim-hold-s", "0.2", "--sim-transit-s", "0.4", "--hold-s", "0.1"]
#: Fields of the driver's fault event with the incident identity (docs/events.md).
FAULT_FIELDS = {"kind", "error", "fault_message", "joint", "node", "incident", "start_s",
                "end_s", "permanent"}  # fmt: skip


def documented() -> dict[str, set[str]]:
    """Each event's documented keys, from the table in docs/events.md."""
    out = {}
    for row in re.findall(r"^\| `(\w+)` \| [^|]+ \| (.+) \|$", EVENTS_MD.read_text(), re.M):
        name, keys = row
        out[name] = set(re.findall(r"`(\w+)`", keys)) | {"event", "t_s"}
    return out


def lines(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines()]


def test_a_simulated_calibration_writes_its_events_in_the_documented_order(simulated_calibration):
    run = simulated_calibration  # calibrate --simulate --events json, 15 poses in A and in B
    assert run.returncode == 0, run.stderr[-3000:]
    tmp_path, out, err = run.folder, run.stdout, run.stderr
    events = lines(out)
    keys = documented()
    for event in events:
        allowed = keys[event["event"]] | (FAULT_FIELDS if event["event"] == "fault" else set())
        assert set(event) <= allowed, event
    names = [e["event"] for e in events]
    times = [e["t_s"] for e in events]
    assert times == sorted(times)
    assert events[0] == {**events[0], "format": "armcal-events", "format_version": 1}
    assert names[1:3] == ["session", "prompt"] and names.count("captured") == 30
    assert events[1]["state"] == "new" and events[1]["poses"] == 0
    last_capture = len(names) - 1 - names[::-1].index("captured")
    # the guide may add its coverage advice on the last pose right after done (docs/events.md)
    tail = [n for n in names[last_capture + 1 :] if n not in ("state", "progress", "prompt")]
    assert tail[:3] == ["done", "acquisition_end", "identify"]
    assert "prompt" not in names[names.index("acquisition_end") :]
    assert set(tail[3:-2]) == {"stage"} and tail[-2:] == ["result", "end"]
    assert events[-1]["status"] == 0 and events[-1]["error"] is None
    result = events[-2]
    assert result["parameter_file"] == str(tmp_path / "p.toml") and result["record"] == 1
    summary = err  # the summary goes to stderr with --events json
    for seat in result["seats"]:  # every figure the summary prints is a field
        assert (
            f"seat {seat['seat']} ({seat['poses']} poses): mean E {seat['mean_e_before_mm']:.4f}"
            f" -> {seat['mean_e_after_mm']:.4f}, max E {seat['max_e_before_mm']:.4f} -> "
            f"{seat['max_e_after_mm']:.4f}, 2 sigma {seat['two_sigma_before_mm']:.4f} -> "
            f"{seat['two_sigma_after_mm']:.4f} mm"
        ) in summary
    after = result["length_errors_mm"]["after"]["A-B"] * 1000
    assert "length A-B: error " in summary and f"-> {figure(after, '+.2f')} um" in summary
    accuracy = result["predicted_accuracy"]
    assert f"point error worst {accuracy['worst_point_um']:.1f} um" in summary
    assert f"condition number {result['condition_number']:.0f}" in summary
    assert result["validation_objective_mm"] == result["objective_mm"]["after_train"]  # no hold-out
    counts = [e["count"] for e in events if e["event"] == "captured"]
    assert counts == [*range(1, 16), *range(1, 16)]
    assert "captured 15/15 in seat B" in err and "algorithm lm" in err  # human text on stderr
    report = json.loads((tmp_path / "p.report" / "report.json").read_text())
    serials = [0x4E430000 + node for node in range(1, 7)]  # the simulated nodes' 0x650B
    assert report["header"]["encoder_serials"] == serials


def test_a_refused_option_still_ends_its_events(tmp_path, capsys):
    argv = ["calibrate", "--simulate", "--poses-per-seat", "many", "--events", "json"]
    with pytest.raises(SystemExit, match="2"):
        cli.main([*argv, "--out", str(tmp_path / "p.toml")])
    events = lines(capsys.readouterr().out)
    assert [e["event"] for e in events] == ["start", "end"]
    assert events[-1]["status"] == 2 and "--poses-per-seat" in events[-1]["error"]
    missing = str(tmp_path / "missing.toml")
    argv = ["calibrate", "--simulate", "--profile", missing, "--events", "json"]
    assert cli.main([*argv, "--out", str(tmp_path / "p.toml")]) == 2  # before the job's events
    events = lines(capsys.readouterr().out)
    assert [e["event"] for e in events] == ["start", "end"] and missing in events[-1]["error"]


def test_a_refused_job_ends_its_events_with_the_error(tmp_path, capsys):
    argv = ["calibrate", "--simulate", "--seats", "A,A", "--out", str(tmp_path / "p.toml")]
    assert cli.main([*argv, "--events", "json"]) == 2
    events = lines(capsys.readouterr().out)
    assert [e["event"] for e in events] == ["start", "end"]
    assert events[-1]["status"] == 2 and "seats must be distinct" in events[-1]["error"]


def test_every_rejection_and_fault_becomes_a_documented_event():
    from armcal.acquisition.capture import CaptureState, Progress
    from armcal.acquisition.capture_events import CaptureEvent, EventKind, Rejection
    from armcal.drivers.base import FaultEvent
    from armcal.events import CaptureEvents, Emitter

    events: list[dict] = []
    translate = CaptureEvents(Emitter(events.append, "test"))
    progress = Progress(CaptureState.MOVE_AWAY, "A", {"A": 3}, 10, 1, 1, None, None, None)
    duplicate = Rejection("A", 1.0, (1.0,) * 6, 2.5, 0)
    outlier = Rejection("A", 2.0, (2.0,) * 6, None, None, "outlier", "tip 0.3 mm out")
    fault = FaultEvent(
        3.0, "silent", "no answer from joint 4", joint=4, node=4, incident=7,
        error="EncoderTimeoutError",
    )  # fmt: skip
    translate(
        progress,
        [
            CaptureEvent(EventKind.DUPLICATE, "duplicate", 1.0, "A", rejection=duplicate),
            CaptureEvent(EventKind.OUTLIER, "outlier", 2.0, "A", rejection=outlier),
            CaptureEvent(EventKind.OFF_SEAT, "off seat", 2.5, "A"),
            CaptureEvent(EventKind.SEAT_FULL, "full", 2.6, "A"),
            CaptureEvent(EventKind.FAULT, "fault: no answer", 3.0, "A", fault=fault),
        ],
    )
    keys = documented()
    rejected = [e for e in events if e["event"] == "rejected"]
    assert [e["reason"] for e in rejected] == ["duplicate", "outlier", "off_seat", "seat_full"]
    assert rejected[0]["distance_deg"] == 2.5 and rejected[1]["detail"] == "tip 0.3 mm out"
    (shown,) = [e for e in events if e["event"] == "fault"]
    assert (shown["kind"], shown["error"], shown["joint"], shown["incident"]) == (
        "silent", "EncoderTimeoutError", 4, 7
    )  # fmt: skip
    assert shown["fault_message"] == "no answer from joint 4"
    for event in events:
        allowed = keys[event["event"]] | (FAULT_FIELDS if event["event"] == "fault" else set())
        assert set(event) <= allowed, event
    assert [e["event"] for e in events][-2:] == ["state", "progress"]
