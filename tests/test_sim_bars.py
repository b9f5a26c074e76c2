"""The simulator's seats for several bars, and the judge of parameters at points no seat used."""

import numpy as np
import pytest

from armcal.base.errors import ConfigError
from armcal.calib.paramfile import read_parameter_file
from armcal.cli import main
from armcal.sim_fixtures.arm import NO_NOISE, SEAT_POINTS_MM, seat_points, simulate_capture
from armcal.sim_fixtures.truth import JUDGE_POINTS_MM, judge


def test_a_seat_shared_by_two_bars_is_at_both_lengths():
    points = seat_points(["A", "B", "C"], {("A", "B"): 300.0, ("C", "B"): 300.0})
    assert np.linalg.norm(points["B"] - points["A"]) == pytest.approx(300.0, abs=1e-9)
    assert np.linalg.norm(points["B"] - points["C"]) == pytest.approx(300.0, abs=1e-9)
    assert np.array_equal(points["A"], SEAT_POINTS_MM["A"])  # anchors stay where they are


def test_a_chain_of_bars_places_each_seat_from_the_last():
    points = seat_points(["A", "B", "C"], {("B", "C"): 250.0, ("A", "B"): 300.0})
    assert np.linalg.norm(points["B"] - points["A"]) == pytest.approx(300.0, abs=1e-9)
    assert np.linalg.norm(points["C"] - points["B"]) == pytest.approx(250.0, abs=1e-9)


@pytest.mark.parametrize(
    ("lengths", "message"),
    [
        ({("A", "B"): 300.0, ("B", "A"): 300.0}, "loop"),
        ({("A", "B"): 300.0, ("C", "B"): 1000.0}, "cannot place seat B"),
    ],
)
def test_impossible_bars_are_refused(lengths, message):
    with pytest.raises(ConfigError, match=message):
        seat_points(["A", "B", "C"], lengths)


def test_simulate_poses_places_the_bar_twice(tmp_path, capsys):
    out, truth = tmp_path / "p.csv", tmp_path / "t.toml"
    argv = ["simulate-poses", "--seats", "A,B,C,D", "--poses-per-seat", "15", "--out", str(out)]
    assert main([*argv, "--truth", str(truth), "--length", "A-B=300", "--length", "C-B=300"]) == 0
    assert "bar C-B: 300.000000 mm" in capsys.readouterr().out
    seats = read_parameter_file(truth).extra["simulation"]["cones_mm"]
    b = np.array(seats["B"])
    assert np.linalg.norm(b - seats["A"]) == pytest.approx(300.0, abs=1e-6)
    assert np.linalg.norm(b - seats["C"]) == pytest.approx(300.0, abs=1e-6)


def test_judge_sees_the_error_of_wrong_parameters_and_none_of_the_truth(profile):
    sim = simulate_capture(profile, seats=["A"], n_per_seat=2, seed=3, noise=NO_NOISE)
    exact = judge(sim.truth, sim.truth)
    assert exact.median_f_um < 1e-3 and exact.worst_length_um < 1e-3
    assert len(exact.f_um) == len(JUDGE_POINTS_MM) and len(exact.length_error_um) == 28
    nominal = judge(sim.truth, profile.nominal)
    assert nominal.median_f_um > 1000.0  # the nominal arm is millimetres off
    longer = sim.truth.copy()
    longer[2] += 0.01  # a2 10 um long: lengths across the workspace are wrong by microns
    assert 1.0 < judge(sim.truth, longer).worst_length_um < 20.0


def test_judge_points_are_far_from_every_simulated_seat():
    seats = np.array(list(SEAT_POINTS_MM.values()))
    gaps = np.linalg.norm(JUDGE_POINTS_MM[:, None] - seats[None], axis=2)
    assert gaps.min() > 100.0
