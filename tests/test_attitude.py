"""The attitude helpers of movingmass.state against an independent construction (scipy's Euler
angles): Gamma = R^T k and the pitch read from it."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from movingmass.state import gravity_direction, pitch_from_gravity, tilt_deg

EPS = np.finfo(float).eps


def _quaternion(yaw, pitch_y, roll):
    """(w, x, y, z) of R = Rz(yaw) Ry(pitch_y) Rx(roll) (scipy's intrinsic ZYX), body to world."""
    x, y, z, w = Rotation.from_euler("ZYX", [yaw, pitch_y, roll]).as_quat()
    return np.array([w, x, y, z])


@settings(max_examples=200, deadline=None)
@given(st.floats(-np.pi, np.pi), st.floats(-1.5, 1.5), st.floats(-np.pi, np.pi))
def test_pitch_is_the_elevation_of_the_body_axis(yaw, theta, roll):
    # R e1 = Rz(yaw) Ry(pitch_y) e1 = Rz(yaw) (cos pitch_y, 0, -sin pitch_y): the body 1-axis
    # rises by -pitch_y, so the nose-up pitch theta is built with pitch_y = -theta. Round-off:
    # Gamma_1 comes out of scipy's quaternion and our rotation matrix within a few eps of
    # -sin(theta) (sums of three or four products of unit numbers); asin multiplies an error in
    # its argument by 1 / cos(theta), so 16 eps / cos(theta) bounds it with room.
    got = float(pitch_from_gravity(gravity_direction(_quaternion(yaw, -theta, roll))))
    assert abs(got - theta) <= 16 * EPS / np.cos(theta)


def test_pitch_signs_batch_shape_and_the_clip():
    dive = _quaternion(0.3, np.radians(30.0), -0.2)    # pitch_y = +30 deg puts the nose down
    level = np.array([1.0, 0.0, 0.0, 0.0])
    batch = gravity_direction(np.stack([dive, level, dive]))            # (3, 3)
    out = pitch_from_gravity(batch)
    assert out.shape == (3,)
    np.testing.assert_allclose(out, np.radians([-30.0, 0.0, -30.0]), rtol=0, atol=16 * EPS)
    assert pitch_from_gravity(np.zeros((2, 0, 3))).shape == (2, 0)
    # A unit Gamma at +-90 deg may carry |Gamma_1| = 1 + a few eps: the clip gives +-pi/2, not NaN.
    over = 1.0 + 4 * EPS
    assert float(pitch_from_gravity([-over, 0.0, 0.0])) == np.pi / 2
    assert float(pitch_from_gravity(np.array([over, 0.0, 0.0]))) == -np.pi / 2


def test_tilt_is_the_angle_of_the_body_3_axis_from_the_downward_vertical():
    # scipy's rotation matrix: the body 3-axis in the world is its third column; the downward
    # vertical is (0, 0, -1) in MuJoCo's z-up world. Round-off: the two cosines differ by a few
    # eps, which arccos multiplies by 1 / sin(tilt) <= 2.9 for the tilts drawn (20-160 deg):
    # ~2e-15 rad, 1.5e-13 deg; 1e-12 deg bounds it.
    rng = np.random.default_rng(7)
    rot = Rotation.from_euler("ZYX", np.c_[rng.uniform(-np.pi, np.pi, 50), rng.uniform(-1.2, 1.2, 50),
                                           rng.uniform(0.4, 2.7, 50)])
    x, y, z, w = rot.as_quat().T
    want = np.degrees(np.arccos(-rot.as_matrix()[:, 2, 2]))
    assert want.min() > 20 and want.max() < 160
    np.testing.assert_allclose(tilt_deg(np.c_[w, x, y, z]), want, rtol=0, atol=1e-12)
