"""``armcal tui``: the options become a session; ``--simulate`` points it at simulated encoders."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from encoder_helpers import no_leaks  # noqa: F401 - autouse
from tui_helpers import until

import armcal.calib.profiles
from armcal import cli
from armcal.acquisition.capture import CaptureSettings
from armcal.acquisition.capture_events import CapturedPose, Stillness
from armcal.acquisition.journal import Journal
from armcal.calib.paramfile import ParameterFile, write_parameter_file
from armcal.commands import tui as tui_command
from armcal.tui.app import ArmcalApp
from armcal.tui.widgets import JointAngles


@pytest.fixture(autouse=True)
def in_a_folder_of_its_own(tmp_path, monkeypatch):
    """Each test's default outputs (params.toml, its lock) in a folder of its own, not in the
    checkout: a test beside it in another worker held that lock (exit 2, "in use by another
    armcal run")."""
    monkeypatch.chdir(tmp_path)


def launched(monkeypatch, drive=None):
    """Replace the app's launch: keep the session, and drive the app headless if asked."""
    seen = {}

    def launch(session):
        seen["session"] = session
        if drive is not None:
            asyncio.run(drive(session, seen))

    monkeypatch.setattr(tui_command, "launch", launch)
    return seen


async def show_angles(session, seen):
    app = ArmcalApp(session)
    async with app.run_test() as pilot:
        angles = app.screen.query_one(JointAngles)
        seen["angles"] = await until(pilot, lambda: angles.angles_deg, "angles shown")


def test_simulate_starts_encoders_the_app_reads(tmp_path, monkeypatch):
    seen = launched(monkeypatch, show_angles)
    argv = ["tui", "--simulate", "--seats", "A,B", "--length", "A-B=300"]
    assert cli.main([*argv, "--out", str(tmp_path / "p.toml")]) == 0
    session = seen["session"]
    assert len(seen["angles"]) == 6
    assert session.source_name.startswith("can /") and "armcal-sim-" in session.source_name
    assert session.journal_path == tmp_path / "p.journal.json"
    assert session.capture.seats == ("A", "B") and session.capture.auto_seat
    assert [(r.label(), r.length_mm) for r in session.lengths] == [("A-B", 300.0)]


def test_real_encoders_take_a_bar_length_for_the_identification(tmp_path, monkeypatch):
    seen = launched(monkeypatch)
    argv = ["tui", "--transport", "can", "--interface", "virtual", "--channel", "bench"]
    assert cli.main([*argv, "--length", "A-B=300", "--journal", str(tmp_path / "j.json")]) == 0
    session = seen["session"]
    assert session.source_name == "can bench" and not session.capture.auto_seat
    assert session.lengths[0].length_mm == 300.0


def test_display_parameters_of_another_arm_are_refused(tmp_path, monkeypatch, profile, capsys):
    seen = launched(monkeypatch)
    params = tmp_path / "other.toml"
    write_parameter_file(params, ParameterFile(profile.nominal, "another-arm"))
    assert cli.main(["tui", "--transport", "can", "--params", str(params)]) == 2
    assert "is for arm 'another-arm', not 'table1'" in capsys.readouterr().err
    assert not seen
    write_parameter_file(params, ParameterFile(profile.nominal + 0.01, profile.name))
    assert cli.main(["tui", "--transport", "can", "--params", str(params)]) == 0
    assert seen["session"].display_params[2] == profile.nominal[2] + 0.01


def test_the_point_tolerance_comes_from_the_option_else_the_profile(tmp_path, monkeypatch, capsys):
    seen = launched(monkeypatch)
    base = ["tui", "--transport", "can", "--journal", str(tmp_path / "j.json")]
    assert cli.main(base) == 0
    assert seen["session"].tolerances.point_mm == 0.025  # neither: armcal verify's default
    profile = tmp_path / "arm.toml"
    text = (Path(armcal.calib.profiles.__file__).parent / "table1.toml").read_text()
    profile.write_text(text.replace('name = "table1"', 'name = "table1"\ntol_point_mm = 0.03'))
    assert cli.main([*base, "--profile", str(profile)]) == 0
    assert seen["session"].tolerances.point_mm == 0.03
    assert cli.main([*base, "--profile", str(profile), "--tol-point-mm", "0.02"]) == 0
    assert seen["session"].tolerances.point_mm == 0.02
    for bad in ("-1", "inf"):  # inf passed every result
        with pytest.raises(SystemExit, match="2"):
            cli.main([*base, "--tol-point-mm", bad])
        assert f"--tol-point-mm: {bad} is not in (0, 100]" in capsys.readouterr().err


def test_a_finished_session_is_refused_before_the_screen_opens(tmp_path, monkeypatch, capsys):
    seen = launched(monkeypatch)
    journal = tmp_path / "j.json"
    finished = Journal.create(
        journal, CaptureSettings(seats=("A", "B"), poses_per_seat=15), "table1"
    )
    still = Stillness(0.3, 31, (0.001,) * 6, None)
    for k in range(30):
        finished.add_pose(CapturedPose("AB"[k % 2], float(k), (float(k),) * 6, still))
    finished.completed_utc = "2026-12-17T08:00:00Z"
    finished.save()
    argv = ["tui", "--transport", "can", "--interface", "virtual", "--channel", "bench"]
    argv += ["--seats", "A,B", "--poses-per-seat", "15", "--holdout", "0"]
    assert cli.main([*argv, "--journal", str(journal)]) == 2 and "session" not in seen
    err = capsys.readouterr().err
    assert "is finished (30 poses in A, B)" in err
    assert "--new-session" in err and "--reidentify" in err
    assert cli.main([*argv, "--journal", str(journal), "--reidentify", "--new-session"]) == 2
    assert "no new session" in capsys.readouterr().err and "session" not in seen
    assert cli.main([*argv, "--journal", str(journal), "--reidentify"]) == 0
    assert seen.pop("session").reidentify and journal.exists()  # the same poses, again
    assert cli.main([*argv, "--journal", str(journal), "--new-session"]) == 0
    assert not seen["session"].reidentify and not journal.exists()
    assert len(list(tmp_path.glob("j.*Z.json"))) == 1  # the finished session, archived
    capsys.readouterr()
    assert cli.main([*argv, "--journal", str(journal), "--reidentify"]) == 2  # none to identify
    assert str(journal) in capsys.readouterr().err


def test_the_records_database_is_checked_before_the_screen_opens(tmp_path, monkeypatch, capsys):
    seen = launched(monkeypatch)
    argv = ["tui", "--transport", "can", "--journal", str(tmp_path / "j.json")]
    typo = tmp_path / "typo" / "r.sqlite"
    assert cli.main([*argv, "--db", str(typo)]) == 2 and not seen
    assert f"records database {typo}: no folder" in capsys.readouterr().err
    blocked = tmp_path / "a-file"
    blocked.write_text("")  # no folder can be made below a file, even by root
    monkeypatch.setenv("ARMCAL_DB", "")
    monkeypatch.setenv("XDG_DATA_HOME", str(blocked))
    assert cli.main(argv) == 0 and not seen["session"].record
    (warning,) = capsys.readouterr().err.splitlines()
    assert warning.startswith(f"armcal: not recorded: records database {blocked}/armcal/")
    assert warning.endswith("; pass --db")


def test_the_cards_verify_command_is_complete(tmp_path, monkeypatch, capsys):
    seen = launched(monkeypatch)
    db = tmp_path / "r.sqlite"
    argv = ["tui", "--transport", "can", "--interface", "virtual", "--channel", "bench"]
    argv += ["--journal", str(tmp_path / "j.json"), "--db", str(db), "--tol-point-mm", "0.03"]
    assert cli.main([*argv, "--verify-seats", "V1,V2", "--verify-length", "V1-V2=300"]) == 0
    session = seen["session"]
    assert session.verify_argv == (
        "--transport", "can", "--interface", "virtual", "--channel", "bench",
        "--db", str(db), "--seats", "V1,V2", "--length", "V1-V2=300", "--tol-point-mm", "0.03",
    )  # fmt: skip
    assert session.verification.capture.seats == ("V1", "V2")
    assert [(r.label(), r.length_mm) for r in session.verification.lengths] == [("V1-V2", 300.0)]
    assert session.verification.capture.max_poses is None
    # a guided calibration's ceiling is not the verification's: it stops at 10 poses a seat
    assert cli.main([*argv, "--target-um", "8", "--max-poses", "200"]) == 0
    assert seen["session"].capture.max_poses == 200
    verification = seen["session"].verification.capture
    assert (verification.poses_per_seat, verification.max_poses) == (10, None)
    assert cli.main([*argv, "--verify-length", "V1-V3=300"]) == 2
    assert "--verify-length V1-V3 names seat V3" in capsys.readouterr().err
    assert cli.main([*argv, "--seats", "A,V1", "--verify-seats", "V1,V2"]) == 2
    assert "verify at seats the fit did not use" in capsys.readouterr().err


@pytest.mark.parametrize(("status", "said"), [(130, "interrupted"), (129, "hung up (SIGHUP)")])
def test_the_apps_status_is_the_commands(tmp_path, monkeypatch, capsys, status, said):
    monkeypatch.setattr(tui_command, "launch", lambda session: status)
    journal = tmp_path / "j.json"
    argv = ["tui", "--transport", "can", "--journal", str(journal)]
    assert cli.main(argv) == status
    err = capsys.readouterr().err
    assert f"armcal tui: {said}; the journal {journal} keeps the poses" in err
    monkeypatch.setattr(tui_command, "launch", lambda session: 1)  # a failed calibration
    assert cli.main(argv) == 1
