"""The batched kernel against the definition: the product of the four elementary transforms."""

import numpy as np
import pytest

from armcal.calib.kinematics import PoseSet, tip_points


def rot_x(deg):
    c, s = np.cos(np.deg2rad(deg)), np.sin(np.deg2rad(deg))
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(deg):
    c, s = np.cos(np.deg2rad(deg)), np.sin(np.deg2rad(deg))
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x=0.0, z=0.0):
    t = np.eye(4)
    t[0, 3], t[2, 3] = x, z
    return t


def reference_tip(x, reading):
    """Tip by explicit 4x4 products: T(i-1,i) = Rx(alpha) Dx(a) Rz(theta0 + reading) Dz(d)."""
    t = np.eye(4)
    for i in range(6):
        theta = x[18 + i] + reading[i]
        t = t @ rot_x(x[6 + i]) @ trans(x=x[i]) @ rot_z(theta) @ trans(z=x[12 + i])
    return (t @ np.append(x[24:27], 1.0))[:3]


def corrected_eq1(alpha, a, theta, d):
    """The matrix of the paper's eq 1 with its signs corrected (notes, section 1)."""
    ca, sa = np.cos(np.deg2rad(alpha)), np.sin(np.deg2rad(alpha))
    ct, st = np.cos(np.deg2rad(theta)), np.sin(np.deg2rad(theta))
    return np.array(
        [
            [ct, -st, 0, a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0, 0, 0, 1.0],
        ]
    )


@pytest.fixture
def swarm(profile):
    rng = np.random.default_rng(1)
    params = profile.nominal + rng.uniform(-1, 1, (5, 27)) * profile.half_width
    readings = rng.uniform(-180, 180, (30, 6))
    return params, readings


def test_batched_kernel_equals_product_of_elementary_transforms(swarm):
    params, readings = swarm
    tips = tip_points(params, readings)
    assert tips.shape == (5, 30, 3)
    expected = np.array([[reference_tip(x, r) for r in readings] for x in params])
    assert np.abs(tips - expected).max() < 1e-9


def test_corrected_eq1_is_the_product(swarm):
    alpha, a, theta, d = 23.0, 4.5, -71.0, 130.0
    product = rot_x(alpha) @ trans(x=a) @ rot_z(theta) @ trans(z=d)
    assert np.allclose(corrected_eq1(alpha, a, theta, d), product, atol=1e-12)


def test_single_vector_and_pose_set_give_the_same_tips(swarm):
    params, readings = swarm
    one = tip_points(params[2], readings)
    batch = tip_points(params, PoseSet(readings))
    assert one.shape == (1, 30, 3)
    assert np.array_equal(one[0], batch[2])


def test_table1_home_pose_tip(profile):
    """At zero readings the Table 1 arm's tip is where the chain puts it by hand.

    x = a2 + a3 (upper and lower arm); y = d2 + d3 + d4 + lz (the parallel joints' offsets and
    the probe, turned onto y by alpha1 = -90 and alpha5 = 90); z = d1 - d5.
    """
    tip = tip_points(profile.nominal, np.zeros((1, 6)))[0, 0]
    assert np.allclose(tip, [395 + 375, 156 + 112 + 127.5 + 47, 147.5 - 130], atol=1e-9)


@pytest.mark.parametrize("shape", [(26,), (2, 28), (2, 3, 27)])
def test_bad_parameter_shapes_are_refused(shape):
    with pytest.raises(ValueError, match="27"):
        tip_points(np.zeros(shape), np.zeros((3, 6)))


def test_bad_reading_shape_is_refused(profile):
    with pytest.raises(ValueError, match=r"\(N, 6\)"):
        tip_points(profile.nominal, np.zeros((3, 5)))
