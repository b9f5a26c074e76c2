"""The ISO 10360-12 computations against closed-form and independently computed cases."""

import itertools

import numpy as np
import pytest
from scipy.optimize import least_squares

from armcal.base.errors import ConfigError
from armcal.calib import iso10360 as iso


def hemisphere(n, rng, centre, radius, noise_mm=0.0):
    """n points on the upper hemisphere (z >= 10 deg elevation), radial noise added."""
    az = rng.uniform(0, 2 * np.pi, n)
    el = np.radians(rng.uniform(10, 90, n))
    d = np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    r = radius + rng.normal(0.0, noise_mm, n)
    return centre + d * r[:, None], r


def test_sphere_fit_recovers_a_known_sphere_and_its_noise():
    rng = np.random.default_rng(3)
    centre = np.array([400.0, -120.0, 35.0])
    points, _ = hemisphere(25, rng, centre, 15.0, noise_mm=0.001)
    fit = iso.fit_sphere(points)
    # independently: scipy's least squares on the radial residuals
    ref = least_squares(
        lambda x: np.linalg.norm(points - x[:3], axis=1) - x[3],
        np.r_[centre + 1.0, 14.0],
        xtol=1e-15,
        ftol=1e-15,
    ).x
    assert fit.centre_mm == pytest.approx(ref[:3], abs=1e-7)
    assert fit.radius_mm == pytest.approx(ref[3], abs=1e-7)
    assert abs(fit.radius_mm - 15.0) < 0.001  # within the noise
    expected_form = np.ptp(np.linalg.norm(points - ref[:3], axis=1))
    assert fit.form_mm == pytest.approx(expected_form, abs=1e-7)
    exact = iso.fit_sphere(hemisphere(25, rng, centre, 15.0)[0])
    assert exact.radius_mm == pytest.approx(15.0, abs=1e-9) and exact.form_mm < 1e-9


def test_size_compensates_the_probe_ball():
    rng = np.random.default_rng(4)
    # a 25 mm sphere probed with a 3 mm ball: the ball centres lie on a 28 mm sphere
    points, _ = hemisphere(25, rng, np.array([0.0, 500.0, 100.0]), 14.0)
    sf = iso.size_and_form(points, sphere_diameter_mm=24.999, probe_diameter_mm=3.0)
    assert sf.diameter_mm == pytest.approx(25.0, abs=1e-9)
    assert sf.size_error_mm == pytest.approx(0.001, abs=1e-9)


def test_tetrahedron_plus_one_enclosing_sphere():
    a = 0.02  # mm edge: centres of an arm's articulations are um apart
    verts = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) * a / np.sqrt(8)
    offset = np.array([300.0, 20.0, -40.0])
    inside = verts.mean(axis=0) + np.array([0.001, -0.002, 0.0005])
    pts = np.vstack([verts, inside]) + offset
    centre, radius = iso.enclosing_sphere(pts)
    assert 2 * radius == pytest.approx(a * np.sqrt(6) / 2, rel=1e-9)  # circumdiameter
    assert centre == pytest.approx(offset, abs=1e-12)


def brute_enclosing(pts):
    best = None
    for k in (1, 2, 3, 4):
        for sub in itertools.combinations(pts, k):
            c, r = iso._circumsphere(list(sub))
            if np.all(np.linalg.norm(pts - c, axis=1) <= r + 1e-12):
                best = r if best is None else min(best, r)
    return best


def test_enclosing_sphere_matches_brute_force_over_support_sets():
    rng = np.random.default_rng(5)
    for _ in range(30):
        pts = rng.normal(0, 1, (rng.integers(2, 8), 3))
        assert iso.enclosing_sphere(pts)[1] == pytest.approx(brute_enclosing(pts), rel=1e-9)


def test_l_dia_of_centres_offset_per_articulation():
    rng = np.random.default_rng(6)
    offsets = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.004, 0], [0, 0, 0.003], [0.005, 0.002, 0]])
    sets = [hemisphere(5, rng, np.array([450.0, 0, 50]) + o, 14.0)[0] for o in offsets]
    art = iso.articulated_location(sets, ["a", "b", "c", "d", "e"])
    assert art.centres_mm - 0 == pytest.approx(np.array([450.0, 0, 50]) + offsets, abs=1e-9)
    assert art.l_dia_mm == pytest.approx(2 * brute_enclosing(art.centres_mm), rel=1e-9)


def test_length_errors_correct_for_temperature():
    std = iso.LengthStandard({"L1": 300.0}, 2.0, expansion_per_k=10e-6)
    m = iso.LengthMeasurement("1", 1, "L1", np.zeros(3), np.array([300.006, 0.0, 0.0]))
    (e,) = iso.length_errors([m], std, temperature_c=22.0)
    assert e.certified_mm == pytest.approx(300.0 * (1 + 20e-6))
    assert e.error_mm == pytest.approx(0.006 - 0.006, abs=1e-12)


def test_judge_rules_and_uncertainty():
    f = iso.Figure("p_size", 8.5, 10.0, 2.0, "simple")
    assert f.passed and not iso.Figure("p_size", 8.5, 10.0, 2.0, "guard-band").passed
    assert not iso.Figure("e_uni", -10.5, 10.0, 2.0, "simple").passed
    u = iso.Uncertainties(1.0, 0.5, 3.0, temperature_u_k=0.5)
    assert u.e_uni_um(300.0, 11.5e-6) == pytest.approx(np.hypot(3.0, 2 * 300 * 11.5e-6 * 0.5e3))


@pytest.mark.parametrize("diameter", [0.0, -1.0, float("nan")])
def test_bad_sphere_diameter_is_named(diameter):
    pts, _ = hemisphere(25, np.random.default_rng(1), np.zeros(3), 14.0)
    with pytest.raises(ConfigError, match="reference sphere's diameter"):
        iso.size_and_form(pts, diameter, 3.0)


def test_too_few_points():
    pts, _ = hemisphere(4, np.random.default_rng(1), np.zeros(3), 14.0)
    with pytest.raises(iso.IllConditionedSphereError, match="at least 5 points, got 4"):
        iso.fit_sphere(pts)


def test_points_all_on_one_side():
    rng = np.random.default_rng(2)
    d = rng.normal(0, 1, (25, 3)) * [0.15, 0.15, 0] + [0, 0, 1]  # a cap about +z, ~10 deg
    pts = 14.0 * d / np.linalg.norm(d, axis=1)[:, None]
    with pytest.raises(iso.IllConditionedSphereError, match="all on one side"):
        iso.fit_sphere(pts)
    ring = np.column_stack([np.cos(np.arange(8)), np.sin(np.arange(8)), np.zeros(8)]) * 14
    with pytest.raises(iso.IllConditionedSphereError, match="do not fix a sphere"):
        iso.fit_sphere(ring)


def test_gross_length_error():
    std = iso.LengthStandard({"L1": 300.0}, 2.0)
    m = iso.LengthMeasurement("3", 2, "L1", np.zeros(3), np.array([311.0, 0.0, 0.0]))
    with pytest.raises(iso.GrossLengthError, match=r"placement 3, repetition 2.*gross-error"):
        iso.length_errors([m], std)
