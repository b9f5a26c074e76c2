"""Gross errors never reach the parameter file: outlying poses, wrong seat labels, impossible
readings, references and parameters. Judged on simulated arms whose truth is known."""

from __future__ import annotations

import json

import numpy as np
import pytest

from armcal.base.errors import DataFileError, IdentificationError
from armcal.calib.identify import MIN_HOLDOUT_PER_SEAT, IdentifySettings, identify
from armcal.calib.objective import objective
from armcal.calib.outliers import OUTLIER_SIGMAS, seat_label_check
from armcal.calib.paramfile import read_parameter_file
from armcal.calib.plausibility import BOUND_MARGIN, check_parameter_bounds
from armcal.calib.posedata import PoseData
from armcal.calib.posefile import read_poses, write_poses
from armcal.calib.residuals import LengthReference
from armcal.cli import main
from armcal.sim_fixtures.arm import NO_NOISE, simulate_capture

# the report (plots, PDF) is not this file's subject: conftest.light_report
pytestmark = pytest.mark.usefixtures("light_report")

LM = IdentifySettings(algorithm="lm")
BAD_ROW = 38  # 1-based: the pose whose joint 4 reading is off by 1 degree
WRONG_ROW = 201  # a seat B pose labelled A


def workspace_error_mm(profile, truth, x) -> float:
    """F of parameters x on noise-free poses of the true arm at seats C and D, which the fit
    never saw: 0 for the truth, the parameters' own error elsewhere in the workspace."""
    fresh = simulate_capture(
        profile, seats=["C", "D"], n_per_seat=60, seed=77, noise=NO_NOISE, truth=truth
    )
    return float(objective(x, fresh.data)[0])


@pytest.fixture(scope="module")
def bar(profile):
    """320 poses in seats A and B joined by a 300 mm bar, and the clean fit's workspace error."""
    sim = simulate_capture(
        profile, seats=["A", "B"], n_per_seat=160, seed=0, lengths_mm={("A", "B"): 300.0}
    )
    refs = (LengthReference("A", "B", 300.0),)
    clean = identify(sim.data, profile, lengths=refs, settings=LM)
    assert clean.screening.excluded == []  # clean data loses no pose
    return sim, refs, workspace_error_mm(profile, sim.truth, clean.parameters)


def with_bad_reading(data: PoseData) -> PoseData:
    readings = data.readings_deg.copy()
    readings[BAD_ROW - 1, 3] += 1.0
    return PoseData(readings, data.seats)


def with_wrong_label(data: PoseData) -> PoseData:
    seats = data.seats.copy()
    seats[WRONG_ROW - 1] = "A"
    return PoseData(data.readings_deg, seats)


def test_one_bad_reading_is_excluded_named_and_does_not_spoil_the_result(profile, bar):
    sim, refs, clean_error = bar
    result = identify(with_bad_reading(sim.data), profile, lengths=refs, settings=LM)
    (excluded,) = result.screening.excluded
    assert (excluded.row, excluded.seat, excluded.reason) == (BAD_ROW, "A", "outlier")
    assert excluded.residual_mm > OUTLIER_SIGMAS * result.screening.noise_mm > 0.01
    assert workspace_error_mm(profile, sim.truth, result.parameters) < 2 * clean_error
    assert any(n.startswith(f"excluded pose {BAD_ROW} (seat A): outlier") for n in result.notes)
    assert any(n.startswith("1 of 320 poses excluded from the fit") for n in result.notes)
    assert result.train_poses + result.holdout_poses == 319
    report = result.to_dict()
    assert report["excluded_poses"][0]["row"] == BAD_ROW
    assert report["outlier_threshold_mm"] == result.screening.threshold_mm


def test_a_pose_labelled_with_the_wrong_seat_is_named_and_does_not_spoil_the_result(profile, bar):
    sim, refs, clean_error = bar
    result = identify(with_wrong_label(sim.data), profile, lengths=refs, settings=LM)
    (excluded,) = result.screening.excluded
    assert (excluded.row, excluded.seat, excluded.lies_in) == (WRONG_ROW, "A", "B")
    assert "labelled A but its tip lies in seat B" in excluded.describe()
    assert workspace_error_mm(profile, sim.truth, result.parameters) < 2 * clean_error


def test_a_seat_with_too_many_outliers_is_refused_for_recapture(profile):
    sim = simulate_capture(profile, seats=["A", "B"], n_per_seat=40, seed=4)
    readings = sim.data.readings_deg.copy()
    readings[[41, 45, 50], 4] -= 0.5  # 3 of seat B's 40 poses: 7.5 %
    with pytest.raises(IdentificationError, match=r"seat B: 3 of its 40 poses .*recapture seat B"):
        identify(PoseData(readings, sim.data.seats), profile, settings=LM)


@pytest.fixture(scope="module")
def bar_files(tmp_path_factory, bar):
    folder = tmp_path_factory.mktemp("robust")
    write_poses(folder / "bad.csv", with_bad_reading(bar[0].data))
    write_poses(folder / "poses.csv", bar[0].data)
    return folder


def test_solve_names_the_excluded_pose_in_json_summary_and_parameter_file(
    tmp_path, bar_files, capsys
):
    out = tmp_path / "params.toml"
    args = ["solve", str(bar_files / "bad.csv"), "--algo", "lm", "--length", "A-B=300"]
    # 320 poses predict a worst length of about 26 um as a 95 % bound (issue 26), just over the
    # 25 um default; this test is about naming the excluded pose, not the verdict: allow 40 um.
    args += ["--tol-point-mm", "0.04", "--tol-length-mm", "0.04"]
    assert main([*args, "--json", "--out", str(out)]) == 0
    (excluded,) = json.loads(capsys.readouterr().out)["excluded_poses"]
    assert excluded["row"] == BAD_ROW and excluded["seat"] == "A" and excluded["residual_mm"] > 1
    assert read_parameter_file(out).identification["excluded_poses"] == [BAD_ROW]
    assert main(args) == 0
    assert f"note: excluded pose {BAD_ROW} (seat A): outlier, its tip" in capsys.readouterr().out


@pytest.mark.parametrize("length", ["30", "1e-9", "3000000"])
def test_an_impossible_length_reference_is_refused_before_the_fit(
    tmp_path, bar_files, capsys, length
):
    out = tmp_path / "params.toml"
    args = ["solve", str(bar_files / "poses.csv"), "--length", f"A-B={length}", "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"length reference A-B = {float(length):g} mm is impossible" in err
    assert "the seats' mean tips are 300." in err and not out.exists()


def test_a_parameter_far_outside_its_bounds_fails_and_a_little_outside_is_a_note(profile):
    free = np.arange(27)
    x = profile.nominal.copy()
    x[4] = -0.3  # a4: bounds 0 to 10, outside by 3 % of the width
    assert "outside the profile bounds: a4" in check_parameter_bounds(x, profile, free)
    x[2] = 39.5  # a2: bounds 385 to 405
    with pytest.raises(IdentificationError, match=r"a2 = 39.5 mm \(bounds 385 to 405\)"):
        check_parameter_bounds(x, profile, free)
    x[2] = profile.upper[2] + 0.99 * BOUND_MARGIN * (profile.upper[2] - profile.lower[2])
    assert check_parameter_bounds(x, profile, free) is not None


def test_a_held_out_set_too_small_to_validate_is_refused(profile, bar):
    settings = IdentifySettings(algorithm="lm", holdout_fraction=0.01)
    with pytest.raises(IdentificationError, match=f"at least {MIN_HOLDOUT_PER_SEAT} per seat"):
        identify(bar[0].data, profile, lengths=bar[1], settings=settings)


def test_a_reading_no_encoder_reports_is_refused_naming_file_line_and_column(tmp_path):
    path = tmp_path / "poses.csv"
    path.write_text("theta1,theta2,theta3,theta4,theta5,theta6\n1,2,3,4,5,6\n1,2,3,1e12,5,6\n")
    with pytest.raises(DataFileError, match=r"line 3, column 'theta4': 1e\+12 degrees is not a"):
        read_poses(path)


def test_solve_fails_and_writes_nothing_when_a_parameter_leaves_its_bounds_far(
    tmp_path, bar_files, capsys
):
    """The simulated arm's a2 is 0.19 mm longer than nominal; a profile that allows it only
    0.01 mm either side cannot be this arm, and the fit says so instead of writing it."""
    from importlib import resources

    text = (resources.files("armcal.calib.profiles") / "table1.toml").read_text()
    narrow = text.replace("a_mm = [0.0, 0.0, 385.0,", "a_mm = [0.0, 0.0, 394.99,", 1)
    narrow = narrow.replace("a_mm = [10.0, 10.0, 405.0,", "a_mm = [10.0, 10.0, 395.01,", 1)
    # a2's manufacturing tolerance (issue 26) must fit in the narrowed bounds, or the profile
    # itself is refused before the fit
    narrow = narrow.replace("a_mm = [0.6, 0.6, 0.6,", "a_mm = [0.6, 0.6, 0.01,", 1)
    assert narrow.count("394.99") == narrow.count("395.01") == 1 and "0.6, 0.01," in narrow
    profile_path = tmp_path / "narrow.toml"
    profile_path.write_text(narrow)
    out = tmp_path / "params.toml"
    args = ["solve", str(bar_files / "poses.csv"), "--profile", str(profile_path), "--algo", "lm"]
    assert main([*args, "--length", "A-B=300", "--out", str(out)]) == 2
    assert "the fit put a2 = 395.2 mm (bounds 394.99 to 395.01)" in capsys.readouterr().err
    assert not out.exists()


def test_a_bar_three_percent_too_long_fails_instead_of_scaling_the_arm(tmp_path, bar_files, capsys):
    """Inside the references' plausible range (the profile's whole bounds box), but absorbed as
    a 3 % scale: every length beyond its bounds, 24 mm of error at the arm's reach."""
    out = tmp_path / "params.toml"
    args = ["solve", str(bar_files / "poses.csv"), "--algo", "lm", "--length", "A-B=310"]
    assert main([*args, "--out", str(out)]) == 2
    assert "the fit put a2 = 408" in capsys.readouterr().err and not out.exists()


def test_a_pose_far_from_every_seat_is_excluded_as_off_seat(profile, bar):
    readings = bar[0].data.readings_deg.copy()
    readings[5, 0] += 30.0  # joint 1 swung away: the tip is far from both seats
    kept, excluded = seat_label_check(PoseData(readings, bar[0].data.seats), profile.nominal)
    assert [(p.row, p.reason, p.lies_in) for p in excluded] == [(6, "off seat", None)]
    assert not kept[5] and kept.sum() == 319
