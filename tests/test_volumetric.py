"""The accuracy prediction at workspace test points, against refits and the simulated truth."""

import json

import numpy as np
import pytest

from armcal.base.errors import IdentificationError
from armcal.calib.identify import IdentifySettings, identify
from armcal.calib.paramfile import read_parameter_file
from armcal.calib.posedata import PoseData
from armcal.calib.posefile import write_poses
from armcal.calib.residuals import LengthReference
from armcal.calib.volumetric import predict_from_data, workspace_poses
from armcal.cli import main
from armcal.sim_fixtures.arm import NO_NOISE, simulate_capture
from armcal.sim_fixtures.truth import judge_at_test_points

BAR = (LengthReference("A", "B", 300.0),)
ENCODER_NOISE_DEG = 0.001


@pytest.fixture(scope="module")
def geometry(profile):
    """Noise-free poses of one true arm in two seats with a bar: the geometry refitted below."""
    return simulate_capture(
        profile,
        seats=["A", "B"],
        n_per_seat=40,
        seed=31,
        lengths_mm={("A", "B"): 300.0},
        noise=NO_NOISE,
    )


def with_noise(geometry, seed: int) -> PoseData:
    """The geometry's poses with fresh encoder noise (seeded)."""
    rng = np.random.default_rng(seed)
    noisy = geometry.data.readings_deg + rng.normal(0.0, ENCODER_NOISE_DEG, (len(geometry.data), 6))
    return PoseData(noisy, geometry.data.seats)


def refit(profile, geometry, seed: int):
    """Identification of the geometry's poses with fresh encoder noise (seeded)."""
    data = with_noise(geometry, seed)
    settings = IdentifySettings(algorithm="lm", holdout_fraction=0.0)
    return identify(data, profile, lengths=BAR, settings=settings)


def test_predicted_spread_matches_a_monte_carlo_of_refits(profile, geometry):
    fits = [refit(profile, geometry, seed) for seed in range(20)]
    assert len({tuple(f.free) for f in fits}) == 1  # one free set: one estimator
    actual = np.array([judge_at_test_points(profile, geometry.truth, f.parameters) for f in fits])
    mc_sigma_um = np.sqrt(np.mean([a.rms_um**2 for a in actual], axis=0))
    mc_length_um = np.sqrt(np.mean([a.length_error_um**2 for a in actual], axis=0))
    predicted = np.median([f.accuracy.point_sigma_um for f in fits], axis=0)
    predicted_length = np.median([f.accuracy.length_sigma_um for f in fits], axis=0)
    assert np.all(predicted / mc_sigma_um < 1.6) and np.all(mc_sigma_um / predicted < 1.6)
    ratio = predicted_length / mc_length_um
    assert 1 / 1.6 < np.median(ratio) < 1.6
    # the worst regions are the same ones
    assert np.argmax(predicted) in np.argsort(mc_sigma_um)[-3:]


def test_without_a_length_reference_the_scale_is_held_and_lengths_get_no_figure(
    profile, noisy_capture
):
    result = identify(noisy_capture.data, profile, settings=IdentifySettings(algorithm="lm"))
    acc = result.accuracy
    assert acc.scale_held and result.scale_held_by == "a2"
    assert acc.worst_length_um is None and acc.median_length_um is None
    assert acc.length_sigma_um is None
    assert "lengths not calibrated" in acc.headline() and "scale is held" in acc.headline()
    assert "not calibrated" in acc.file_table()["lengths"]
    assert 0 < acc.median_point_um <= acc.worst_point_um < 100


def test_test_points_are_fixed_per_profile_and_spread_over_the_workspace(profile):
    tp = workspace_poses(profile)
    again = workspace_poses(profile)
    assert again is tp
    radius = np.hypot(tp.points_mm[:, 0], tp.points_mm[:, 1])
    assert len(tp.points_mm) == 12 and np.ptp(radius) > 100 and np.ptp(tp.points_mm[:, 2]) > 400
    assert np.bincount(tp.point_index).min() >= 6  # several wrist orientations at every point
    wrist_spread = [np.ptp(tp.readings_deg[tp.point_index == i, 3]) for i in range(12)]
    assert min(wrist_spread) > 90


def test_free_set_from_the_data_matches_the_identification(profile, geometry):
    fit = refit(profile, geometry, 99)
    found = predict_from_data(profile, fit.parameters, with_noise(geometry, 99), lengths=BAR)
    # free None holds only the exact equivalences, which contribute nothing at test points
    assert set(fit.free) <= set(found.free)
    assert found.worst_point_um == pytest.approx(fit.accuracy.worst_point_um, rel=0.2)


def test_before_any_fit_a_prediction_at_nominal_with_the_noise_given(profile, geometry):
    data = with_noise(geometry, 5)
    at_nominal = predict_from_data(profile, profile.nominal, data, lengths=BAR, noise_mm=0.004)
    assert at_nominal.noise_mm == 0.004 and not at_nominal.scale_held
    assert 0 < at_nominal.worst_point_um < 100 and 0 < at_nominal.worst_length_um < 200


def test_too_few_poses_to_predict_are_refused_with_a_message(profile, geometry):
    few = with_noise(geometry, 6).subset(np.array([0, 1, 2, 40, 41, 42]))
    with pytest.raises(IdentificationError, match="too few poses to predict"):
        predict_from_data(profile, profile.nominal, few, lengths=BAR, noise_mm=0.004)


def test_solve_reports_the_prediction_in_text_json_and_the_parameter_file(
    tmp_path, capsys, geometry
):
    poses, out = tmp_path / "poses.csv", tmp_path / "params.toml"
    write_poses(poses, with_noise(geometry, 7))
    argv = ["solve", str(poses), "--algo", "lm", "--length", "A-B=300", "--out", str(out)]
    argv += ["--tol-point-mm", "1", "--tol-length-mm", "1"]  # the verdict: tests/test_verdict.py
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "predicted at 12 workspace test points (2 sigma): point error worst" in text
    table = read_parameter_file(out).identification["predicted_accuracy"]
    assert table["worst_point_2sigma_um"] >= table["median_point_2sigma_um"] > 0
    assert table["worst_length_2sigma_um"] > 0 and table["scale_held"] is False
    assert main([*argv, "--json"]) == 0
    accuracy = json.loads(capsys.readouterr().out)["accuracy"]
    assert accuracy["worst_point_um"] == pytest.approx(table["worst_point_2sigma_um"])
    assert len(accuracy["point_sigma_um"]) == 12 and len(accuracy["length_sigma_um"]) == 66
