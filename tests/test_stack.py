"""MatrixStack: the tutorial's Fig.12, every operation's order, batching."""

import math

import numpy as np
import pytest

from fkcore import MatrixStack, StackUnderflowError
from tests import reference as ref
from tests.conftest import ATOL


def top(stack, frame=0):
    return stack.top()[frame]


def test_fig12_table_entry_by_entry():
    v0 = (0.5, -1.0, 2.0)
    ax, ay = math.radians(30), math.radians(-50)
    s = MatrixStack()
    s.load_identity()                                            # I
    np.testing.assert_allclose(top(s), np.eye(4), atol=ATOL)
    assert len(s) == 1
    s.translate(*v0)                                             # T(v0)
    np.testing.assert_allclose(top(s), ref.t(*v0), atol=ATOL)
    s.rotate_yaw_pitch_roll(0, ax, 0)                            # T(v0) Rx(ax)
    after_rotate = ref.t(*v0) @ ref.rx(ax)
    np.testing.assert_allclose(top(s), after_rotate, atol=ATOL)
    s.push()                                                     # T(v0)Rx(ax) | T(v0)Rx(ax)
    assert len(s) == 2
    np.testing.assert_allclose(top(s), after_rotate, atol=ATOL)
    s.rotate_yaw_pitch_roll_local(ay, 0, 0)                      # Ry(ay)T(v0)Rx(ax) | T(v0)Rx(ax)
    np.testing.assert_allclose(top(s), ref.ry(ay) @ ref.t(*v0) @ ref.rx(ax), atol=ATOL)
    s.pop()                                                      # T(v0)Rx(ax)
    assert len(s) == 1
    np.testing.assert_allclose(top(s), after_rotate, atol=ATOL)


def test_pop_of_last_entry_is_an_error():
    s = MatrixStack(3)
    with pytest.raises(StackUnderflowError):
        s.pop()
    s.push()
    s.pop()
    with pytest.raises(IndexError):
        s.pop()


RNG = np.random.default_rng(11)
START = ref.t(0.3, -0.2, 0.9) @ ref.axis_rotation([1, 2, 3], 0.8) @ ref.rz(0.4)
M = ref.axis_rotation([-1, 0.5, 2], 1.1) @ ref.t(1, 2, 3)
GENERAL = RNG.normal(size=(4, 4))   # not affine: the stack must not assume it


@pytest.mark.parametrize("name, args, matrix", [
    ("translate", (1.0, -2.0, 0.5), ref.t(1.0, -2.0, 0.5)),
    ("rotate_axis", ((0, 1, 0), 0.7), ref.ry(0.7)),
    ("rotate_axis", ((0, 0, -2), 0.7), ref.rz(-0.7)),
    ("rotate_axis", ((1, 1, 0), -0.4), ref.axis_rotation((1, 1, 0), -0.4)),
    ("rotate_yaw_pitch_roll", (0.3, 0.5, -0.8), ref.rz(-0.8) @ ref.rx(0.5) @ ref.ry(0.3)),
    ("scale", (2.0, 0.5, 3.0), np.diag([2.0, 0.5, 3.0, 1.0])),
    ("multiply", (M,), M),
    ("multiply", (GENERAL,), GENERAL),
])
@pytest.mark.parametrize("start", [START, GENERAL])
def test_op_multiplies_right_and_local_left(name, args, matrix, start):
    for n in (1, 200):  # the few-frames and the element-major paths
        right = MatrixStack(n)
        right.load_matrix(start)
        getattr(right, name)(*args)
        np.testing.assert_allclose(right.top(), np.broadcast_to(start @ matrix, (n, 4, 4)), atol=1e-12)
        left = MatrixStack(n)
        left.load_matrix(start)
        getattr(left, name + "_local")(*args)
        np.testing.assert_allclose(left.top(), np.broadcast_to(matrix @ start, (n, 4, 4)), atol=1e-12)


@pytest.mark.parametrize("n", [1, 5, 64, 65, 300])
def test_batched_parameters_equal_frame_by_frame(n):
    rng = np.random.default_rng(n)
    angles = rng.uniform(-3, 3, size=(n, 3))
    moves = rng.normal(size=(n, 3))
    per_frame = rng.normal(size=(n, 4, 4))
    s = MatrixStack(n)
    s.rotate_yaw_pitch_roll(*angles.T)
    s.translate_local(*moves.T)
    s.push()
    s.rotate_axis_local((0.2, 0.3, -1.0), angles[:, 0])
    s.scale(*(1 + np.abs(moves.T)))
    s.multiply_local(per_frame)
    s.multiply(per_frame)
    for f in range(n):
        y, p, r = angles[f]
        m = ref.t(*moves[f]) @ ref.rz(r) @ ref.rx(p) @ ref.ry(y)
        m = ref.axis_rotation((0.2, 0.3, -1.0), angles[f, 0]) @ m @ np.diag(np.append(1 + np.abs(moves[f]), 1))
        m = per_frame[f] @ m @ per_frame[f]
        np.testing.assert_allclose(s.top()[f], m, atol=1e-9)


def test_scale_local_scales_rows_and_scale_columns_per_frame():
    """Fig.12's text: Scale multiplies on the right, ScaleLocal on the left
    (row k of the top scales by factor k); here one factor set per frame."""
    n = 70
    factors = np.random.default_rng(4).uniform(-2, 2, size=(n, 3))
    for name, order in (("scale", lambda s, m: m @ s), ("scale_local", lambda s, m: s @ m)):
        stack = MatrixStack(n)
        stack.load_matrix(GENERAL)
        getattr(stack, name)(*factors.T)
        for f in range(n):
            expected = order(np.diag(np.append(factors[f], 1.0)), GENERAL)
            np.testing.assert_allclose(stack.top()[f], expected, atol=1e-12)


@pytest.mark.parametrize("n", [3, 100])
def test_the_top_kept_in_the_callers_array(n):
    rng = np.random.default_rng(n)
    below = ref.t(1, 2, 3) @ ref.rx(0.3)
    s = MatrixStack(n)
    s.load_matrix(below)
    s.push()
    out = np.empty((4, 4, n)).transpose(2, 0, 1)          # element-major, as the walk passes it
    s.keep_top_in(out)
    np.testing.assert_array_equal(out, np.broadcast_to(below, (n, 4, 4)))
    s.rotate_yaw_pitch_roll_local(0.5, 0.1, 0.2)           # changes out in place
    expected = ref.rz(0.2) @ ref.rx(0.1) @ ref.ry(0.5) @ below
    np.testing.assert_allclose(out, np.broadcast_to(expected, (n, 4, 4)), atol=1e-12)
    s.keep_top_in(out)                                      # already there: nothing to do
    np.testing.assert_array_equal(s.top(), out)
    local = np.stack([ref.axis_rotation(rng.normal(size=3), a) @ ref.t(*rng.normal(size=3))
                      for a in rng.uniform(-3, 3, n)])       # affine, one per frame
    s.push()
    into = np.empty((n, 4, 4))
    s.multiply_local_into(local, into)
    np.testing.assert_allclose(into, local @ expected, atol=1e-12)
    s.translate_local(0, 0, 1)                               # later operations change it in place
    np.testing.assert_allclose(into, ref.t(0, 0, 1) @ local @ expected, atol=1e-12)
    np.testing.assert_array_equal(s.top(), into)
    s.translate_local(0, 0, 1)                               # top() shared it: this copies
    np.testing.assert_allclose(into, ref.t(0, 0, 1) @ local @ expected, atol=1e-12)
    s.pop()
    np.testing.assert_allclose(out, np.broadcast_to(expected, (n, 4, 4)), atol=1e-12)
    s.pop()
    np.testing.assert_array_equal(s.top(), np.broadcast_to(below, (n, 4, 4)))


def test_a_constant_product_into_place_is_the_full_product_affine_or_not():
    rng = np.random.default_rng(8)
    n = 50
    tops = np.stack([ref.axis_rotation(rng.normal(size=3), a) @ ref.t(*rng.normal(size=3))
                     for a in rng.uniform(-3, 3, n)])            # affine
    affine = ref.rx(0.4) @ ref.t(1, -2, 0.5)
    projective = affine.copy()
    projective[:, 3] = [0.1, 0.0, -0.2, 1.5]                     # last column not (0, 0, 0, 1)
    s = MatrixStack(n)
    s.load_matrix(tops)
    first, second, third = (np.full((4, 4, n), np.nan).transpose(2, 0, 1) for _ in range(3))
    s.multiply_local_constant_into(affine, first)                # affine by affine: three products
    np.testing.assert_array_equal(first, affine @ tops)
    s.multiply_local_constant_into(projective, second)           # the last column computed too
    np.testing.assert_allclose(second, projective @ affine @ tops, atol=1e-12)
    s.multiply_local_constant_into(affine, third)                # the top is no longer affine
    np.testing.assert_allclose(third, affine @ projective @ affine @ tops, atol=1e-12)


def test_push_keeps_the_entry_below_and_top_is_a_snapshot():
    s = MatrixStack(100)
    s.translate(1, 2, 3)
    before = s.top()
    s.push()
    s.rotate_yaw_pitch_roll_local(0.5, 0.1, 0.2)
    s.translate_local(0, 0, 1)
    np.testing.assert_allclose(before, np.broadcast_to(ref.t(1, 2, 3), (100, 4, 4)))
    assert not before.flags.writeable
    s.pop()
    np.testing.assert_allclose(s.top(), np.broadcast_to(ref.t(1, 2, 3), (100, 4, 4)))


def test_bad_parameters_are_refused():
    s = MatrixStack(4)
    with pytest.raises(ValueError):
        s.translate(np.zeros(3), 0, 0)          # 3 values for 4 frames
    with pytest.raises(ValueError):
        s.multiply(np.eye(3))
    with pytest.raises(ValueError):
        s.rotate_axis((0, 0, 0), 1.0)
    with pytest.raises(ValueError):
        MatrixStack(0)
