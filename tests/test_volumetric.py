"""The accuracy prediction at workspace test points, against refits and the simulated truth."""

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from armcal.base.errors import ConfigError, IdentificationError
from armcal.calib.identify import IdentifySettings, identify
from armcal.calib.kinematics import tip_points_by_axis
from armcal.calib.paramfile import read_parameter_file
from armcal.calib.posedata import PoseData
from armcal.calib.posefile import write_poses
from armcal.calib.profile import profile_from_dict
from armcal.calib.residuals import LengthReference
from armcal.calib.volume import parse_volume
from armcal.calib.volumetric import (
    CLOUD_SPAN_DEG,
    METHOD_VERSION,
    predict_from_data,
    workspace_poses,
)
from armcal.cli import main
from armcal.sim_fixtures.arm import NO_NOISE, simulate_capture
from armcal.sim_fixtures.truth import judge_at_test_points

BAR = (LengthReference("A", "B", 300.0),)
PROFILES = Path(__file__).resolve().parents[1] / "calib" / "profiles"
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


def test_the_bounds_cover_the_truth_over_refits_without_inflating_it(profile, geometry):
    fits = [refit(profile, geometry, seed) for seed in range(20)]
    assert len({tuple(f.free) for f in fits}) == 1  # one free set: one estimator
    actual = [judge_at_test_points(profile, geometry.truth, f.parameters) for f in fits]
    point = np.concatenate(
        [2 * a.rms_um / f.accuracy.point.total for a, f in zip(actual, fits, strict=True)]
    )
    f_ratio = np.concatenate(
        [a.f_um / f.accuracy.point_f.total for a, f in zip(actual, fits, strict=True)]
    )
    bar = np.concatenate(
        [
            np.abs(a.length_error_um) / f.accuracy.length.total
            for a, f in zip(actual, fits, strict=True)
        ]
    )
    # one geometry's points rise and fall together: 20 refits are about 20 draws of a 95 %
    # bound (95 +- 5 %); the old F figure, a median, was exceeded at about half the points
    for ratio in (point, f_ratio):
        assert np.mean(ratio <= 1) >= 0.85 and 0.25 <= np.median(ratio) <= 1.0
    assert np.mean(bar <= 1) >= 0.93 and 0.2 <= np.median(bar) <= 0.6


def test_a_held_parameter_absorbed_by_the_others_adds_nothing_and_one_seen_adds_a_bias(
    profile, geometry
):
    fit = refit(profile, geometry, 3)
    acc = fit.accuracy
    # d6 (d6 + lz), theta0_6 (lx, ly) and the base's rigid motion are absorbed whole
    assert not {"d6", "theta0_6", "a0", "d1", "d3", "d4"} & set(acc.biased_by)
    assert acc.point.bias.max() < 0.02 * acc.point.noise.max()
    data = with_noise(geometry, 3)
    free = [f for f in fit.free if f != "alpha4"]  # held although the data see it
    held = predict_from_data(profile, fit.parameters, data, lengths=BAR, free=free)
    assert "alpha4" in held.biased_by and held.point.bias.max() > 5 * acc.point.bias.max()
    assert held.worst_point_um >= held.point.noise.max() - 1e-9


def test_copied_poses_count_once(profile, geometry):
    data = with_noise(geometry, 4)
    fit = refit(profile, geometry, 4)
    once = predict_from_data(profile, fit.parameters, data, lengths=BAR, free=fit.free)
    tenfold = PoseData(np.tile(data.readings_deg, (10, 1)), np.tile(data.seats, 10))
    copies = predict_from_data(profile, fit.parameters, tenfold, lengths=BAR, free=fit.free)
    assert copies.effective_poses == once.effective_poses == len(data)
    # counted as independent, ten copies would shrink every figure by sqrt(10)
    assert copies.worst_point_um == pytest.approx(once.worst_point_um, rel=0.05)
    assert copies.worst_length_um == pytest.approx(once.worst_length_um, rel=0.05)


def test_the_noise_is_estimated_per_seat(profile, geometry):
    data = with_noise(geometry, 8)
    rng = np.random.default_rng(8)
    louder = data.readings_deg.copy()
    in_b = data.seats == "B"
    louder[in_b] += rng.normal(0.0, 3 * ENCODER_NOISE_DEG, (int(in_b.sum()), 6))
    fit = identify(
        PoseData(louder, data.seats),
        profile,
        lengths=BAR,
        settings=IdentifySettings(algorithm="lm", holdout_fraction=0.0),
    )
    noise = fit.accuracy.noise_by_seat_mm
    assert noise["B"] > 2 * noise["A"]  # B has 3.2 times the encoder noise of A


def test_without_a_length_reference_the_scale_is_held_and_lengths_get_no_figure(
    profile, noisy_capture
):
    result = identify(noisy_capture.data, profile, settings=IdentifySettings(algorithm="lm"))
    acc = result.accuracy
    assert acc.scale_held and result.scale_held_by == "a2"
    assert acc.worst_length_um is None and acc.median_length_um is None
    assert acc.length is None
    assert "lengths not calibrated" in acc.headline() and "scale is held" in acc.headline()
    assert "not calibrated" in acc.file_table()["lengths"]
    assert 0 < acc.median_point_um <= acc.worst_point_um < 100


def test_test_points_are_fixed_per_profile_and_spread_over_the_whole_reach(profile):
    tp = workspace_poses(profile)
    assert workspace_poses(profile) is tp
    rng = np.random.default_rng(0)
    cloud = tip_points_by_axis(profile.nominal, rng.uniform(-1, 1, (4096, 6)) * CLOUD_SPAN_DEG)
    reach = np.linalg.norm(cloud[0].T - cloud[0].T.mean(axis=0), axis=1).max()
    distance = np.linalg.norm(tp.points_mm - cloud[0].T.mean(axis=0), axis=1)
    assert len(tp.points_mm) == 20 and distance.max() > 0.85 * reach  # the old: 0.65 quantile
    assert np.ptp(distance) > 0.4 * reach and np.ptp(tp.points_mm[:, 2]) > 800
    assert np.bincount(tp.point_index).min() >= 4  # several wrist orientations at every point
    assert tp.volume.describe() == "the arm's whole reach"


def test_a_named_volume_holds_the_test_points_and_a_volume_out_of_reach_is_refused(profile):
    box = parse_volume("box:0,-400,0,500,400,400")
    tp = workspace_poses(profile, box)
    assert box.contains(tp.points_mm).all() and len(tp.points_mm) >= 10
    with pytest.raises(ConfigError, match="too little of the box"):
        workspace_poses(profile, parse_volume("box:3000,3000,3000,3100,3100,3100"))
    with pytest.raises(ConfigError, match="shell needs radii"):
        parse_volume("shell:0,0,0,500,100")


def test_free_set_from_the_data_matches_the_identification(profile, geometry):
    fit = refit(profile, geometry, 99)
    found = predict_from_data(profile, fit.parameters, with_noise(geometry, 99), lengths=BAR)
    # free None holds only the exact equivalences at a generic arm; the identification also
    # holds what this arm's data see too weakly (theta0_6 with the probe near its axis), which
    # out at the reach would weigh heavily: given its free set, the prediction is its own
    assert set(fit.free) <= set(found.free)
    data = with_noise(geometry, 99)
    same = predict_from_data(profile, fit.parameters, data, lengths=BAR, free=fit.free)
    assert same.worst_point_um == pytest.approx(fit.accuracy.worst_point_um, rel=1e-9)


def test_before_any_fit_a_prediction_at_nominal_with_the_noise_given(profile, geometry):
    data = with_noise(geometry, 5)
    at_nominal = predict_from_data(profile, profile.nominal, data, lengths=BAR, noise_mm=0.004)
    assert at_nominal.noise_mm == 0.004 and not at_nominal.scale_held
    assert set(at_nominal.noise_by_seat_mm.values()) == {0.004}
    assert 0 < at_nominal.worst_point_um < 1000 and 0 < at_nominal.worst_length_um < 1000


def test_too_few_poses_to_predict_are_refused_with_a_message(profile, geometry):
    few = with_noise(geometry, 6).subset(np.array([0, 1, 2, 40, 41, 42]))
    with pytest.raises(IdentificationError, match="too few poses to predict"):
        predict_from_data(profile, profile.nominal, few, lengths=BAR, noise_mm=0.004)


@pytest.mark.usefixtures("light_report")  # the subject: text, --json, file, not the report
def test_solve_reports_the_prediction_in_text_json_and_the_parameter_file(
    tmp_path, capsys, geometry
):
    poses, out = tmp_path / "poses.csv", tmp_path / "params.toml"
    write_poses(poses, with_noise(geometry, 7))
    argv = ["solve", str(poses), "--algo", "lm", "--length", "A-B=300", "--out", str(out)]
    argv += ["--tol-point-mm", "1", "--tol-length-mm", "1"]  # the verdict: tests/test_verdict.py
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "predicted upper bounds (95 % coverage) at 20 test points over the arm's whole" in text
    table = read_parameter_file(out).identification["predicted_accuracy"]
    assert table["worst_point_bound_um"] >= table["median_point_bound_um"] > 0
    assert table["worst_length_bound_um"] > 0 and table["scale_held"] is False
    assert table["method_version"] == METHOD_VERSION and table["coverage"] == 0.95
    assert main([*argv, "--json"]) == 0
    accuracy = json.loads(capsys.readouterr().out)["accuracy"]
    assert accuracy["worst_point_um"] == pytest.approx(table["worst_point_bound_um"])
    assert len(accuracy["point_bound_um"]["total"]) == 20
    assert len(accuracy["length_bound_um"]["bias"]) == 190
    parts = accuracy["parts"]["length"]
    assert parts["worst_um"] >= max(parts["worst_noise_um"], parts["worst_bias_um"])


@pytest.mark.usefixtures("light_report")  # the subject: --json's claim, not the report
def test_solve_claims_the_figures_over_the_volume_and_coverage_asked_for(
    tmp_path, capsys, geometry
):
    poses = tmp_path / "poses.csv"
    write_poses(poses, with_noise(geometry, 9))
    argv = ["solve", str(poses), "--algo", "lm", "--length", "A-B=300", "--json"]
    argv += ["--tol-point-mm", "1", "--tol-length-mm", "1"]
    assert main([*argv, "--volume", "shell:0,0,150,0,700", "--coverage", "0.9"]) == 0
    accuracy = json.loads(capsys.readouterr().out)["accuracy"]
    assert accuracy["coverage"] == 0.9 and accuracy["volume"] == "shell:0,0,150,0,700"
    assert accuracy["volume_text"] == "the sphere of radius 700 mm of (0, 0, 150) mm"
    centre = np.array([0.0, 0.0, 150.0])
    assert np.all(np.linalg.norm(np.array(accuracy["points_mm"]) - centre, axis=1) <= 700)
    with pytest.raises(SystemExit) as bad:
        main([*argv, "--volume", "cube:1,2"])
    assert bad.value.code != 0 and "--volume 'cube:1,2': use 'reach'" in capsys.readouterr().err


def test_the_shipped_profiles_carry_manufacturing_tolerances_and_bad_ones_are_refused(profile):
    assert profile.tolerance is not None
    assert np.all(profile.deviation_sigma == profile.tolerance / 2)
    machined = np.r_[0:18, 24:27]  # every parameter but the encoder zeros: not search bounds
    assert np.all(profile.deviation_sigma[machined] < 0.1 * profile.half_width[machined])
    assert np.all(profile.tolerance[18:24] == profile.half_width[18:24])  # zeros: mounted at will
    doc = tomllib.loads((PROFILES / "table1.toml").read_text())
    doc["tolerance"]["d_mm"][2] = -0.5
    with pytest.raises(ConfigError, match=r"\[tolerance\] must be positive.*d3"):
        profile_from_dict(doc, "bad.toml")
    del doc["tolerance"]
    assert profile_from_dict(doc, "none.toml").tolerance is None
