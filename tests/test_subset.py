"""The swarm's representative subset: per seat, seeded, spread to the extremes of every joint."""

import numpy as np

from armcal.calib.identify import IdentifySettings, identify
from armcal.calib.objective import objective
from armcal.calib.posedata import PoseData
from armcal.calib.subset import representative
from armcal.calib.swarm import SwarmSettings
from armcal.sim_fixtures.arm import simulate_capture


def test_subset_keeps_every_seat_and_the_extremes_of_every_joint():
    rng = np.random.default_rng(0)
    readings = rng.normal(0.0, 40.0, (3000, 6))
    data = PoseData(readings, np.array(["A"] * 2500 + ["B"] * 500))
    idx = representative(data, 200, seed=1)
    assert np.array_equal(idx, np.unique(idx))
    assert np.bincount(data.seat_index[idx]).tolist() == [200, 200]
    assert np.array_equal(idx, representative(data, 200, seed=1))
    spread = np.ptp(readings[idx], axis=0) / np.ptp(readings, axis=0)
    drawn = rng.choice(3000, 400, replace=False)
    assert np.all(spread > np.ptp(readings[drawn], axis=0) / np.ptp(readings, axis=0))


def test_a_seat_with_fewer_poses_is_kept_whole():
    data = PoseData(np.zeros((30, 6)) + np.arange(30)[:, None], np.array(["A"] * 10 + ["B"] * 20))
    idx = representative(data, 15, seed=0)
    assert np.bincount(data.seat_index[idx]).tolist() == [10, 15]


def test_angles_wrap_so_minus_179_and_179_degrees_are_neighbours():
    readings = np.zeros((3, 6))
    readings[:, 0] = [179.0, -179.0, 90.0]
    idx = representative(PoseData(readings), 2, seed=1)  # seed 1 picks pose 1 (-179) first
    assert idx.tolist() == [1, 2]  # 90 degrees is farther from -179 than 179 is


def test_identify_runs_the_swarm_on_the_subset_and_least_squares_on_every_pose(profile):
    sim = simulate_capture(profile, seats=["A"], n_per_seat=300, seed=8)
    settings = IdentifySettings(seed=2, swarm=SwarmSettings(iterations=30))
    result = identify(sim.data, profile, settings=settings)
    assert any("swarm ran on 200 representative training poses" in n for n in result.notes)
    assert result.written["after"].seats[0].poses == 300
    assert result.written["after"].objective_mm < 1.2 * objective(sim.truth, sim.data)[0]
