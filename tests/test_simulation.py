"""The simulated arm: poses really seated in their cones, noise as specified, repeatable."""

import numpy as np
import pytest

from armcal.base.errors import ConfigError
from armcal.calib.kinematics import tip_points
from armcal.calib.objective import objective
from armcal.calib.paramfile import read_parameter_file
from armcal.calib.posefile import read_poses
from armcal.cli import main
from armcal.sim_fixtures.arm import NO_NOISE, Noise, simulate_capture, true_parameters
from armcal.sim_fixtures.motion import operator_motion


def test_true_arm_deviates_by_tenths_within_bounds(profile):
    x = true_parameters(profile, seed=4)
    dev = np.abs(x - profile.nominal)
    assert 0.05 < np.median(dev) < 0.6
    assert np.all(x >= profile.lower) and np.all(x <= profile.upper)
    assert not np.array_equal(x, true_parameters(profile, seed=5))


def test_noise_free_poses_put_the_true_tip_on_the_seat(clean_capture):
    tips = tip_points(clean_capture.truth, clean_capture.data.readings_deg)[0]
    for seat, point in clean_capture.seat_points_mm.items():
        sel = clean_capture.data.seats == seat
        assert sel.sum() == 40
        assert np.abs(tips[sel] - point).max() < 1e-8


def test_poses_spread_over_the_joint_space(clean_capture):
    spread = clean_capture.data.readings_deg.std(axis=0)
    assert np.all(spread[1:] > 15.0)  # joint 1 points at the seat; the others vary widely


def test_bar_length_is_exact(profile):
    sim = simulate_capture(
        profile,
        seats=["A", "B"],
        n_per_seat=5,
        seed=1,
        lengths_mm={("A", "B"): 300.0},
        noise=NO_NOISE,
    )
    assert sim.lengths_mm[("A", "B")] == pytest.approx(300.0, abs=1e-9)
    gap = np.linalg.norm(sim.seat_points_mm["B"] - sim.seat_points_mm["A"])
    assert gap == pytest.approx(300.0, abs=1e-9)


def test_readings_are_quantised_to_the_encoder_counts(profile):
    sim = simulate_capture(
        profile,
        seats=["A"],
        n_per_seat=10,
        seed=2,
        noise=Noise(encoder_deg=0.001, counts_per_rev=2**16, seating_mm=0.0),
    )
    counts = sim.data.readings_deg / (360.0 / 2**16)
    assert np.abs(counts - np.round(counts)).max() < 1e-6


def test_same_seed_same_data_other_seed_other_data(profile):
    a = simulate_capture(profile, seats=["A"], n_per_seat=6, seed=9)
    b = simulate_capture(profile, seats=["A"], n_per_seat=6, seed=9)
    c = simulate_capture(profile, seats=["A"], n_per_seat=6, seed=10)
    assert np.array_equal(a.data.readings_deg, b.data.readings_deg)
    assert not np.array_equal(a.data.readings_deg, c.data.readings_deg)


def test_unknown_seat_is_refused(profile):
    with pytest.raises(ConfigError, match="no simulated seat 'Q'"):
        simulate_capture(profile, seats=["Q"], n_per_seat=5, seed=0)


def test_simulate_poses_command_writes_poses_and_truth(tmp_path, capsys):
    out, truth = tmp_path / "p.csv", tmp_path / "t.toml"
    code = main(
        [
            "simulate-poses",
            "--cones",
            "A,B",
            "--n",
            "20",
            "--seed",
            "3",
            "--out",
            str(out),
            "--truth",
            str(truth),
            "--length",
            "A-B=250",
        ]
    )
    assert code == 0
    printed = capsys.readouterr()
    assert "bar A-B: 250.000000 mm" in printed.out
    data = read_poses(out)
    t = read_parameter_file(truth)
    assert len(data) == 40 and data.seat_names == ("A", "B")
    assert t.extra["simulation"]["lengths_mm"]["A-B"] == pytest.approx(250.0)
    assert objective(t.parameters, data)[0] < 0.05
    # the old spellings of --seats and --poses-per-seat still work, and say they are old
    assert "--cones is deprecated; use --seats" in printed.err
    assert "--n is deprecated; use --poses-per-seat" in printed.err


def test_operator_motion_keeps_the_tip_in_the_seat_and_holds_still():
    motion = operator_motion(seed=2)
    times = np.arange(0.0, 12.0, 0.01)
    readings = np.array([motion(t) for t in times])
    tips = tip_points(motion.params, readings)[0]
    assert np.linalg.norm(tips - motion.seat_mm, axis=1).max() < 0.005
    assert np.abs(np.diff(readings, axis=0)).max() < 2.0  # no jumps at 100 Hz
    still = [motion(t) for t in (3.05, 3.5, 3.95)]  # the second hold: 3.0 s to 4.0 s
    assert np.array_equal(still[0], still[2])
    assert not np.array_equal(motion(2.5), motion(2.6))


RECORDED = ["table1_A60", "table1_AB50_bar300", "table1_ABC40"]


@pytest.mark.parametrize("name", RECORDED)
def test_recorded_data_sets_load_with_their_truth(profile, name):
    from importlib import resources

    folder = resources.files("sim_fixtures") / "data"
    data = read_poses(folder / f"{name}.csv")
    truth = read_parameter_file(folder / f"{name}.truth.toml")
    floor = objective(truth.parameters, data)[0]
    assert 0.005 < floor < 0.04
    assert objective(profile.nominal, data)[0] > 50 * floor
    seats = truth.extra["simulation"]["cones_mm"]
    assert list(seats) == list(data.seat_names)
