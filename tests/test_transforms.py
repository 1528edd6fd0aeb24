"""The conventions, pinned: the tutorial's Fig.2-6 vectors and matrices."""

import math

import numpy as np
import pytest

from fkcore import transforms as tf
from tests import reference as ref
from tests.conftest import ATOL

V = np.array([1.0, 1.0, 1.0, 1.0])  # Fig.2: the vector (1, 1, 1), w = 1
DEG90 = math.pi / 2


def apply(v, m):
    return (v @ m)[:3]


@pytest.mark.parametrize("matrix, expected", [
    (tf.rotation_x(DEG90), (1, -1, 1)),         # Fig.3a
    (tf.rotation_y(DEG90), (1, 1, -1)),         # Fig.3b
    (tf.rotation_z(DEG90), (-1, 1, 1)),         # Fig.3c
    (tf.translation([0, 0, 1]), (1, 1, 2)),     # Fig.4
    (tf.scaling([1, 1, 2]), (1, 1, 2)),         # Fig.5
    (tf.rotation_x(DEG90) @ tf.translation([0, 0, 1]), (1, -1, 2)),   # Fig.6a: R_x then T
    (tf.translation([0, 0, 1]) @ tf.rotation_x(DEG90), (1, -2, 1)),   # Fig.6b: T then R_x
])
def test_tutorial_vectors(matrix, expected):
    np.testing.assert_allclose(apply(V, matrix), expected, atol=ATOL)


@pytest.mark.parametrize("fn, axis", [(tf.rotation_x, "x"), (tf.rotation_y, "y"), (tf.rotation_z, "z")])
def test_rotation_matrices_are_the_tutorials(fn, axis):
    for angle in (-2.5, -0.3, 0.0, 0.7, 3.0):
        np.testing.assert_allclose(fn(angle), ref.AXES[axis](angle), atol=ATOL)


def test_matrix_layout_row_vector_translation_in_fourth_row():
    m = tf.translation([3, 4, 5])
    assert m[3, :3].tolist() == [3, 4, 5]
    assert m[:3, 3].tolist() == [0, 0, 0]


def test_yaw_pitch_roll_is_d3dx_order_and_equals_zxy():
    y, p, r = 0.3, -0.7, 1.1
    expected = ref.rz(r) @ ref.rx(p) @ ref.ry(y)
    np.testing.assert_allclose(tf.rotation_yaw_pitch_roll(y, p, r), expected, atol=ATOL)
    np.testing.assert_allclose(tf.rotation_euler("zxy", [r, p, y]), expected, atol=ATOL)


def test_euler_order_first_letter_applied_first():
    a, b, c = 0.2, 0.5, -0.9
    np.testing.assert_allclose(tf.rotation_euler("xyz", [a, b, c]), ref.rx(a) @ ref.ry(b) @ ref.rz(c), atol=ATOL)


def test_axis_rotation_matches_principal_and_reference():
    np.testing.assert_allclose(tf.rotation_axis([2, 0, 0], 0.4), tf.rotation_x(0.4), atol=ATOL)
    axis = [0.3, -0.5, 0.8]
    np.testing.assert_allclose(tf.rotation_axis(axis, 1.3), ref.axis_rotation(axis, 1.3), atol=ATOL)


def test_quaternion_order_is_wxyz_scalar_first():
    q = tf.quat_wxyz_from_matrix(tf.rotation_x(0.5))
    np.testing.assert_allclose(q, [math.cos(0.25), math.sin(0.25), 0, 0], atol=ATOL)
    np.testing.assert_allclose(tf.matrix_from_quat_wxyz([math.cos(0.25), 0, 0, math.sin(0.25)]),
                               tf.rotation_z(0.5), atol=ATOL)


def test_quaternion_round_trip_and_sign():
    rng = np.random.default_rng(7)
    q = rng.normal(size=(500, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1
    back = tf.quat_wxyz_from_matrix(tf.matrix_from_quat_wxyz(q))
    np.testing.assert_allclose(back, q, atol=1e-12)
    assert np.all(back[:, 0] >= 0)


def test_rotations_equal_usd_gf_rotation():
    """DESIGN: R_x etc. equal Gf.Matrix4d().SetRotate(Gf.Rotation(axis, degrees))."""
    from pxr import Gf  # usd-core: a declared dependency, the oracle here

    for axis, fn in (((1, 0, 0), tf.rotation_x), ((0, 1, 0), tf.rotation_y), ((0, 0, 1), tf.rotation_z)):
        gf = np.array(Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(*axis), 37.0)))
        np.testing.assert_allclose(fn(math.radians(37.0)), gf, atol=1e-12)
    # and a quaternion (w, x, y, z) means what GfQuatd(real, imaginary) means
    q = np.array([0.8, 0.2, -0.4, 0.4])
    q /= np.linalg.norm(q)
    gf = np.array(Gf.Matrix4d().SetRotate(Gf.Quatd(q[0], Gf.Vec3d(*q[1:]))))
    np.testing.assert_allclose(tf.matrix_from_quat_wxyz(q), gf, atol=1e-12)


def test_sincos_agrees_with_numpy():
    rng = np.random.default_rng(3)
    angles = np.concatenate([rng.uniform(-50, 50, 200_000), np.arange(-8, 9) * (math.pi / 4)])
    c, s = tf.sincos(angles)
    assert np.max(np.abs(c - np.cos(angles))) < 1e-15
    assert np.max(np.abs(s - np.sin(angles))) < 1e-15
    c0, s0 = tf.sincos(np.array([0.0]))
    assert c0[0] == 1.0 and s0[0] == 0.0


def test_sincos_into_a_work_buffer_gives_the_same_bits():
    rng = np.random.default_rng(4)
    values = rng.uniform(-7, 7, (500, 6))
    angles = values.T[1:4]                     # rows of a transposed block, as the walk passes them
    work = np.full(3 * angles.size + 5, np.nan)
    c, s = tf.sincos(angles, work=work)
    c_alone, s_alone = tf.sincos(angles)
    assert c.shape == s.shape == angles.shape
    np.testing.assert_array_equal(c, c_alone)
    np.testing.assert_array_equal(s, s_alone)
    assert np.shares_memory(c, work) and np.shares_memory(s, work)
    np.testing.assert_array_equal(values.T[1:4], angles)      # the angles themselves are left alone


def test_sorted_unique_is_numpys_unique_of_plain_arrays():
    from fkcore.arrays import sorted_unique

    rng = np.random.default_rng(5)
    for values in (rng.integers(-3, 4, 50), rng.integers(0, 2, (4, 5)), np.round(rng.normal(size=40), 1),
                   np.array([2.0, -0.0, 0.0, 2.0]), np.array([], dtype=np.int64), np.array([7])):
        got, expected = sorted_unique(values), np.unique(values)
        assert got.dtype == expected.dtype
        np.testing.assert_array_equal(got, expected)


def test_median_is_numpys_median():
    from fkcore.arrays import median

    rng = np.random.default_rng(6)
    for values in (rng.normal(size=7), rng.normal(size=(3, 4)), np.array([1.0, np.nan, 2.0]), np.array([5.0]),
                   np.array([1e308, 1e308]), rng.integers(0, 9, 10)):
        with np.errstate(over="ignore"):
            expected = np.median(values)
        assert median(values) == expected or (np.isnan(median(values)) and np.isnan(expected))


def test_affine_is_judged_by_the_last_column_and_made_exact():
    m = np.tile(np.eye(4), (3, 1, 1))
    m[1, 2, 3] = 5e-7                      # float32 drift: affine
    m[2, 0, 3] = 1e-3                      # projective
    assert tf.not_affine(m).tolist() == [False, False, True]
    exact = tf.exactly_affine(m)
    assert np.array_equal(exact[..., :, 3], np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))) and m[1, 2, 3] == 5e-7
