"""The objective F = mean(E) + 3 std(E) and the invariances the notes predict."""

import numpy as np
import pytest

from armcal.calib.metrics import seat_statistics
from armcal.calib.objective import deviations, objective, seat_means
from armcal.calib.parameters import IS_ANGLE, index_of


def reference_objective(x, data):
    """Eqs 5 to 9 by hand, each seat about its own mean."""
    from armcal.calib.kinematics import tip_points

    tips = tip_points(x, data.readings_deg)[0]
    e = np.empty(len(data))
    for seat in data.seat_names:
        sel = data.seats == seat
        e[sel] = np.linalg.norm(tips[sel] - tips[sel].mean(axis=0), axis=1)
    return e.mean() + 3 * e.std(ddof=1)


def test_objective_matches_the_equations(profile, clean_capture):
    rng = np.random.default_rng(3)
    swarm = profile.nominal + rng.uniform(-1, 1, (7, 27)) * profile.half_width
    f = objective(swarm, clean_capture.data)
    assert f.shape == (7,)
    expected = [reference_objective(x, clean_capture.data) for x in swarm]
    assert np.allclose(f, expected, rtol=1e-12, atol=1e-12)


def test_truth_on_noise_free_data_is_below_a_nanometre(profile, clean_capture):
    assert objective(clean_capture.truth, clean_capture.data)[0] < 1e-6


def test_nominal_is_millimetres_off(profile, clean_capture):
    f = objective(profile.nominal, clean_capture.data)[0]
    assert 1.0 < f < 30.0


def test_noise_floor_is_tens_of_micrometres(noisy_capture, profile):
    floor = objective(noisy_capture.truth, noisy_capture.data)[0]
    assert 0.005 < floor < 0.04
    assert objective(profile.nominal, noisy_capture.data)[0] > 100 * floor


@pytest.mark.parametrize("name", ["a0", "alpha0", "d1", "theta0_1"])
def test_rigid_motion_of_the_base_leaves_the_spread_unchanged(profile, clean_capture, name):
    x = profile.nominal.copy()
    moved = x.copy()
    moved[index_of(name)] += 0.7
    data = clean_capture.data
    assert objective(moved, data)[0] == pytest.approx(objective(x, data)[0], rel=1e-9)
    # ... while the seat points really moved
    assert np.abs(seat_means(moved, data) - seat_means(x, data)).max() > 0.1


def test_uniform_scale_of_all_lengths_scales_the_spread(profile, clean_capture):
    x = clean_capture.truth + 0.05  # off the truth so that there is a spread to scale
    k = 1.07
    scaled = np.where(IS_ANGLE, x, x * k)
    data = clean_capture.data
    assert objective(scaled, data)[0] == pytest.approx(k * objective(x, data)[0], rel=1e-9)


def test_deviations_sum_to_zero_per_seat(profile, clean_capture):
    data = clean_capture.data
    dev = deviations(profile.nominal, data)[0]
    for i in range(len(data.seat_names)):
        assert np.abs(dev[data.seat_index == i].sum(axis=0)).max() < 1e-8


def test_seat_statistics(profile, clean_capture):
    data = clean_capture.data
    stats = seat_statistics(profile.nominal, data)
    assert [s.seat for s in stats] == ["A", "B"]
    dev = deviations(profile.nominal, data)[0]
    for i, s in enumerate(stats):
        d = dev[data.seat_index == i]
        e = np.linalg.norm(d, axis=1)
        assert s.poses == 40
        assert s.error.max == pytest.approx(e.max()) and s.spat_max_mm == s.error.max
        assert s.error.min == pytest.approx(e.min())
        assert s.objective_mm == pytest.approx(e.mean() + 3 * e.std(ddof=1))
        assert s.x.mean == pytest.approx(np.abs(d[:, 0]).mean())
        assert s.z.std == pytest.approx(np.abs(d[:, 2]).std(ddof=1))
        assert s.spat_2sigma_mm == pytest.approx(2 * np.sqrt((e**2).sum() / 39))
        assert s.half_range_mm[1] == pytest.approx((d[:, 1].max() - d[:, 1].min()) / 2)


def test_objective_needs_two_poses(profile, clean_capture):
    with pytest.raises(ValueError, match="two poses"):
        objective(profile.nominal, clean_capture.data.subset(np.array([0])))


def test_objective_kernel_seat_means_match(profile, clean_capture):
    from armcal.calib.objective import objective_and_means

    swarm = np.array([profile.nominal, clean_capture.truth])
    f, means = objective_and_means(swarm, clean_capture.data)
    assert np.allclose(means, seat_means(swarm, clean_capture.data), atol=1e-9)
    assert np.allclose(means[1], list(clean_capture.seat_points_mm.values()), atol=1e-8)
    assert np.array_equal(f, objective(swarm, clean_capture.data))
