"""End to end: ``armcal calibrate`` / ``armcal acquire --simulate`` with a fast simulated operator,
resumed journals and faults injected into the simulated encoders mid-run."""

from __future__ import annotations

import io

import numpy as np
import pytest
from encoder_helpers import no_leaks  # noqa: F401 - autouse

from armcal import cli
from armcal.acquisition.journal import read_journal
from armcal.base import exit_status
from armcal.calib.kinematics import tip_points
from armcal.calib.objective import objective
from armcal.calib.paramfile import read_parameter_file
from armcal.calib.posefile import read_poses
from armcal.sim_fixtures.arm import true_parameters

# the report (plots, PDF) is not this file's subject: conftest.light_report
pytestmark = pytest.mark.usefixtures("light_report")

#: A quick operator and capture: 0.3 s per pose.
FAST = ["--sim-move-s", "0.1", "--sim-hold-s", "0.2", "--sim-transit-s", "0.4", "--hold-s", "0.1"]


def acquire(tmp_path, *extra, journal="session.json"):
    argv = ["acquire", "--simulate", *FAST, "--journal", str(tmp_path / journal), *extra]
    return cli.main(argv)


def test_calibrate_writes_parameters_near_the_truth(tmp_path, profile, capsys):
    out = tmp_path / "params.toml"
    argv = ["calibrate", "--simulate", *FAST, "--seats", "A,B", "--poses-per-seat", "15"]
    argv += ["--length", "A-B=300", "--algo", "lm", "--holdout", "0", "--out", str(out)]
    # 30 poses predict a worse accuracy than the default tolerances: FAIL, exit 1, file written
    assert cli.main(argv) == exit_status.CALIBRATION_FAILED
    report = capsys.readouterr().out
    assert "simulation: F of the true parameters" in report and f"wrote {out}" in report
    assert "\nFAIL - predicted worst " in report
    identified = read_parameter_file(out)
    journal = read_journal(tmp_path / "params.journal.json")
    assert len(journal.poses) == 30
    assert identified.identification["pose_count"] == 30
    data = journal.pose_data()
    floor_mm = objective(true_parameters(profile, 0), data)[0]
    found_mm = objective(identified.parameters, data)[0]
    nominal_mm = objective(profile.nominal, data)[0]
    assert found_mm < 1.5 * floor_mm and nominal_mm / found_mm > 50
    a, b = (data.readings_deg[data.seats == seat] for seat in "AB")
    bar_mm = np.linalg.norm(
        tip_points(identified.parameters, a)[0].mean(0)
        - tip_points(identified.parameters, b)[0].mean(0)
    )
    assert bar_mm == pytest.approx(300.0, abs=0.01)


def test_a_resumed_acquisition_continues_from_its_journal(tmp_path, capsys):
    assert acquire(tmp_path, "--transport", "serial", "--poses-per-seat", "2") == 0
    first = read_journal(tmp_path / "session.json").poses
    csv = tmp_path / "poses.csv"
    assert (
        acquire(tmp_path, "--transport", "serial", "--poses-per-seat", "4", "--out", str(csv)) == 0
    )
    journal = read_journal(tmp_path / "session.json")
    assert journal.poses[:2] == first and len(journal.poses) == 4
    assert [run["poses_before"] for run in journal.runs] == [0, 2]
    assert len(read_poses(csv)) == 4
    err = capsys.readouterr().err
    assert "seat the probe in A (2/4 captured)" in err
    # the resumed operator shook the arm with fresh poses, not the first run's again
    new = np.array([p.readings_deg for p in journal.poses[2:]])
    old = np.array([p.readings_deg for p in first])
    assert np.abs(new[:, None] - old[None]).max(axis=2).min() > 5.0


@pytest.mark.parametrize(
    ("transport", "fault", "kind"),
    [
        ("can", 'action = "silence"\nnode = 4\nduration_s = 0.5', "silent"),
        ("serial", 'action = "port_lost"\nduration_s = 0.8', "lost"),
        ("can", 'action = "adapter_lost"\nduration_s = 1.5', "lost"),
    ],
    ids=["silenced-can-node", "unplugged-serial-port", "pulled-can-adapter"],
)
def test_a_fault_mid_run_is_reported_and_nothing_is_lost(tmp_path, capsys, transport, fault, kind):
    schedule = tmp_path / "faults.toml"
    schedule.write_text(f"format_version = 1\n[[fault]]\nat_s = 1.2\n{fault}\n")
    extra = ["--transport", transport, "--poses-per-seat", "5", "--sim-faults", str(schedule)]
    assert acquire(tmp_path, *extra) == 0
    err = capsys.readouterr().err
    assert "fault: " in err and "5 poses (A 5)" in err
    journal = read_journal(tmp_path / "session.json")
    assert len(journal.poses) == 5 and journal.fault_counts[kind] >= 1
    fault_s = min(f.timestamp_s for f in journal.faults if f.kind == kind)
    assert any(p.timestamp_s < fault_s for p in journal.poses), "poses before the fault kept"
    if kind == "lost":  # one incident, told when it begins and when the line is back
        assert journal.fault_counts[kind] == 1
        assert "fault: bus lost: " in err and "bus back after" in err
        (lost,) = [f for f in journal.faults if f.kind == kind]
        assert lost.end_s - lost.start_s >= 1.0
        for pose in journal.poses:  # no pose from samples on both sides, nor from the loss
            window_start_s = pose.timestamp_s - pose.stillness.window_s
            assert pose.timestamp_s <= lost.start_s or window_start_s >= lost.end_s - 0.05


def test_bad_options_are_one_line_errors(tmp_path, capsys):
    assert cli.main(["acquire", "--journal", str(tmp_path / "j.json")]) == 2
    assert "give --config FILE or --transport can|serial" in capsys.readouterr().err
    argv = ["acquire", "--transport", "can", "--length", "A-B=300", "--journal", "j.json"]
    assert cli.main(argv) == 2
    assert "give the bar length to armcal solve or armcal calibrate" in capsys.readouterr().err
    assert not (tmp_path / "j.json").exists()


def test_calibrate_takes_a_bar_length_for_real_encoders(profile):
    """On a real arm --length is the bar the identification uses, not a simulator setting."""
    from armcal.commands.acquire import capture_settings, encoder_source

    argv = ["calibrate", "--transport", "can", "--interface", "virtual", "--channel", "bar"]
    argv += ["--seats", "A,B", "--length", "A-B=300", "--out", "params.toml"]
    args = cli.build_parser(argv).parse_args(argv)
    settings = capture_settings(args)
    with encoder_source(args, settings, profile) as source:
        assert source.backend == "can" and source.kwargs["channel"] == "bar"
        assert source.truth is None


def test_manual_seat_change_waits_for_enter(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("sys.stdin", io.StringIO("\n"))
    assert acquire(tmp_path, "--seat-change", "manual", "--poses-per-seat", "2") == 0
    err = capsys.readouterr().err
    assert "seat the probe in A, then confirm" in err and "captured 2/2 in seat A" in err
