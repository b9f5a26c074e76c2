"""``armcal verify``: pass and fail against the tolerances, bad input refused, seats of the fit
named, and a simulated verification capture recorded in its journal."""

from __future__ import annotations

import json

import numpy as np
import pytest
from encoder_helpers import no_leaks  # noqa: F401 - autouse

from armcal import cli
from armcal.acquisition.capture import CaptureSettings
from armcal.acquisition.capture_events import CapturedPose, Stillness
from armcal.acquisition.journal import Journal, read_journal
from armcal.base import exit_status
from armcal.calib.paramfile import ParameterFile, write_parameter_file
from armcal.calib.posedata import PoseData
from armcal.calib.posefile import write_poses
from armcal.sim_fixtures.arm import simulate_capture, true_parameters

# the report (plots, PDF) is not this file's subject: conftest.light_report
pytestmark = pytest.mark.usefixtures("light_report")

FAST = ["--sim-move-s", "0.1", "--sim-hold-s", "0.2", "--sim-transit-s", "0.4", "--hold-s", "0.1"]


@pytest.fixture(scope="module")
def verification_capture(profile):
    """The seed-0 simulated arm in verification seats V1 and V2, a 300 mm bar between them."""
    return simulate_capture(
        profile, seats=["V1", "V2"], n_per_seat=10, seed=0, lengths_mm={("V1", "V2"): 300.0}
    )


def params_file(path, x, arm="table1", **identification):
    write_parameter_file(path, ParameterFile(np.asarray(x), arm, identification))
    return str(path)


def poses_file(path, data):
    write_poses(path, data)
    return str(path)


def verify(*argv):
    return cli.main(["verify", *argv])


def test_the_true_parameters_pass_and_nominal_fails(
    tmp_path, profile, capsys, verification_capture
):
    poses = poses_file(tmp_path / "v.csv", verification_capture.data)
    truth = params_file(tmp_path / "truth.toml", verification_capture.truth)
    assert verify("--params", truth, "--poses", poses, "--length", "V1-V2=300") == exit_status.DONE
    out = capsys.readouterr().out
    assert "seat V1 (10 poses)" in out and "length V1-V2" in out and "verification PASSED" in out
    nominal = params_file(tmp_path / "nominal.toml", profile.nominal)
    status = verify("--params", nominal, "--poses", poses, "--length", "V1-V2=300")
    assert status == exit_status.VERIFICATION_FAILED
    assert "verification FAILED" in capsys.readouterr().out


def test_a_wrong_length_fails_on_the_length_alone(tmp_path, capsys, verification_capture):
    poses = poses_file(tmp_path / "v.csv", verification_capture.data)
    truth = params_file(tmp_path / "truth.toml", verification_capture.truth)
    argv = ["--params", truth, "--poses", poses, "--length", "V1-V2=300.1", "--json"]
    assert verify(*argv) == exit_status.VERIFICATION_FAILED
    doc = json.loads(capsys.readouterr().out)
    assert all(s["passed"] for s in doc["seats"])
    (bar,) = doc["lengths"]
    assert not bar["passed"] and bar["error_mm"] == pytest.approx(-0.1, abs=0.01)


def test_a_parameter_file_of_another_arm_is_refused(tmp_path, capsys, verification_capture):
    poses = poses_file(tmp_path / "v.csv", verification_capture.data)
    other = params_file(tmp_path / "other.toml", verification_capture.truth, arm="portable")
    assert verify("--params", other, "--poses", poses) == exit_status.BAD_INPUT
    err = capsys.readouterr().err
    assert "a parameter file of arm 'portable'" in err and "'table1'" in err


def test_a_pose_file_with_too_few_poses_in_a_seat_is_refused(
    tmp_path, capsys, verification_capture
):
    data = verification_capture.data
    keep = (data.seats == "V1") | (np.cumsum(data.seats == "V2") <= 3)
    poses = poses_file(tmp_path / "v.csv", data.subset(keep))
    truth = params_file(tmp_path / "truth.toml", verification_capture.truth)
    assert verify("--params", truth, "--poses", poses) == exit_status.BAD_INPUT
    assert "too few in V2 (3)" in capsys.readouterr().err


def fit_journal(path, profile, data: PoseData) -> str:
    journal = Journal.create(path, CaptureSettings(seats=data.seat_names), profile.name)
    still = Stillness(0.25, 50, (0.0,) * 6, None)
    for reading, seat in zip(data.readings_deg, data.seats, strict=True):
        journal.add_pose(CapturedPose(str(seat), 0.0, tuple(reading.tolist()), still))
    journal.save()
    return str(path)


def test_a_verification_seat_the_fit_used_is_named_in_a_warning(tmp_path, profile, capsys):
    fit = simulate_capture(profile, seats=["A", "B"], n_per_seat=10, seed=0)
    check = simulate_capture(profile, seats=["A", "V1"], n_per_seat=6, seed=0)
    truth = params_file(tmp_path / "params.toml", fit.truth, data_sha256=fit.data.digest())
    poses = poses_file(tmp_path / "v.csv", check.data)
    journal = fit_journal(tmp_path / "fit.json", profile, fit.data)
    assert verify("--params", truth, "--poses", poses, "--fit-journal", journal) == 0
    warnings = [line for line in capsys.readouterr().out.splitlines() if "warning" in line]
    assert len(warnings) == 1
    assert "verification seat A" in warnings[0] and "fit's seat A" in warnings[0]
    # the calibration journal next to the parameter file is found without being named
    fit_journal(tmp_path / "params.journal.json", profile, fit.data)
    assert verify("--params", truth, "--poses", poses) == 0
    assert "verification seat A " in capsys.readouterr().out


def test_a_simulated_verification_is_captured_and_recorded(tmp_path, profile, capsys):
    truth = params_file(tmp_path / "params.toml", true_parameters(profile, 0))
    journal = tmp_path / "verify.json"
    argv = ["--params", truth, "--simulate", *FAST, "--seats", "V1,V2", "--poses-per-seat", "5"]
    argv += ["--length", "V1-V2=300", "--journal", str(journal)]
    assert verify(*argv) == exit_status.DONE
    assert "verification PASSED" in capsys.readouterr().out
    (result,) = read_journal(journal).verifications
    assert result["passed"] and [s["seat"] for s in result["seats"]] == ["V1", "V2"]
    assert result["lengths"][0]["error_mm"] == pytest.approx(0.0, abs=0.01)
    finished = journal.read_bytes()
    db = tmp_path / "other.sqlite"
    assert verify(*argv, "--db", str(db)) == exit_status.BAD_INPUT  # a rerun reuses nothing
    err = capsys.readouterr().err
    assert "is finished (10 poses in V1, V2): pass --new-session" in err
    assert "--reidentify" not in err  # a verification captures its own poses
    assert journal.read_bytes() == finished and not db.exists()  # no empty database left


def test_an_impossible_plan_is_refused_before_any_capture(tmp_path, profile, capsys):
    truth = params_file(tmp_path / "params.toml", true_parameters(profile, 0))
    journal = tmp_path / "verify.json"
    argv = ["--params", truth, "--simulate", "--seats", "V1,V2", "--journal", str(journal)]
    assert verify(*argv, "--poses-per-seat", "3") == exit_status.BAD_INPUT
    assert "at least 5 poses per seat" in capsys.readouterr().err
    db = tmp_path / "records.sqlite"
    assert verify(*argv, "--length", "V1-V3=300", "--db", str(db)) == exit_status.BAD_INPUT
    assert "names seat V3" in capsys.readouterr().err
    assert not journal.exists() and not db.exists()  # refused: no empty database behind
