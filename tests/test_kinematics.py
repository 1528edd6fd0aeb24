"""forward() on random trees against the plain root-to-joint product."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fkcore
from fkcore import kinematics
from fkcore.formats.json import parse
from tests import reference as ref

ROTATE = st.sampled_from([None, "x", "y", "z", "ypr", "xyz", "zxy", "zxz", "xy",
                          [0.0, 0.0, -1.0], [1.0, 2.0, -0.5]])
TRANSLATE = st.sampled_from([None, None, "x", "xyz", "zy", [0.0, 1.0, 1.0]])
COORD = st.floats(-2, 2, allow_nan=False)


@st.composite
def hierarchies(draw, max_joints=9):
    n = draw(st.integers(1, max_joints))
    joints = []
    for i in range(n):
        parent = None if i == 0 or draw(st.integers(0, 9)) == 0 else f"j{draw(st.integers(0, i - 1))}"
        joint = {"name": f"j{i}", "parent": parent, "offset": draw(st.lists(COORD, min_size=3, max_size=3))}
        rot, move = draw(ROTATE), draw(TRANSLATE)
        if rot is not None:
            joint["rotate"] = rot
        if move is not None:
            joint["translate"] = move
        kind = draw(st.integers(0, 3))
        if kind == 1:
            joint["rest_rotation"] = draw(st.lists(st.floats(-180, 180), min_size=3, max_size=3))
        elif kind == 2:
            q = draw(st.lists(st.floats(-1, 1), min_size=4, max_size=4))
            if np.linalg.norm(q) > 0.1:
                joint["rest_rotation"] = q
        joints.append(joint)
    return {"joints": joints}


def random_frames(doc, n_frames, seed):
    rng = np.random.default_rng(seed)
    frames = []
    for _ in range(n_frames):
        frame = {}
        for joint in doc["joints"]:
            count = ref.value_count(joint)
            if count:
                frame[joint["name"]] = list(rng.uniform(-180, 180, count))
        frames.append(frame)
    return frames


def poses_of(skeleton, frames):
    values = np.zeros((len(frames), skeleton.n_values))
    for f, frame in enumerate(frames):
        for name, vals in frame.items():
            j = skeleton.index[name]
            ch = skeleton.channels[j]
            row = np.array(vals, dtype=float)
            row[: ch.rotation_count] = np.radians(row[: ch.rotation_count])
            start = skeleton.value_start[j]
            values[f, start:start + ch.count] = row
    return fkcore.Poses(values)


def check_against_reference(doc, frames, world, skeleton, atol=1e-9):
    expected = ref.world_positions(doc, frames)
    for name, mats in expected.items():
        np.testing.assert_allclose(world[:, skeleton.index[name]], mats, atol=atol, rtol=0)


SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(hierarchies(), st.integers(1, 4), st.integers(0, 2**31))
def test_batched_walk_equals_root_to_joint_product(doc, n_frames, seed):
    skeleton = parse(doc).skeleton
    frames = random_frames(doc, n_frames, seed)
    world = fkcore.forward(skeleton, poses_of(skeleton, frames))
    assert world.shape == (n_frames, skeleton.n_joints, 4, 4)
    check_against_reference(doc, frames, world, skeleton)


@SETTINGS
@given(hierarchies(max_joints=6), st.integers(0, 2**31))
def test_chunked_threaded_walk_equals_reference(doc, seed):
    skeleton = parse(doc).skeleton
    frames = random_frames(doc, 150, seed)        # > SMALL_BATCH: the element-major path
    poses = poses_of(skeleton, frames)
    world = fkcore.forward(skeleton, poses, threads=2, chunk_frames=40)   # several chunks, on two threads
    check_against_reference(doc, frames, world, skeleton)
    few = np.concatenate([fkcore.forward(skeleton, fkcore.Poses(poses.values[s:s + 50]))
                          for s in range(0, 150, 50)])
    np.testing.assert_allclose(world, few, atol=1e-12, rtol=0)


def test_chunk_frames_does_not_change_the_answer_and_must_be_positive():
    # rest rotations and an arbitrary axis: the walk's constant BLAS products
    skeleton = parse({"joints": [{"name": "a", "rotate": "ypr"},
                                 {"name": "b", "parent": "a", "offset": [0, 1, 0], "rotate": "x"},
                                 {"name": "c", "parent": "b", "offset": [0.5, 1, 0], "rest_rotation": [10, 20, 30],
                                  "rotate": [0.3, -0.5, 0.8]},
                                 {"name": "d", "parent": "c", "offset": [0, 0, 2], "rest_rotation": [-40, 5, 60],
                                  "rotate": "z"}]}).skeleton
    poses = fkcore.Poses(np.random.default_rng(3).normal(size=(1001, skeleton.n_values)))
    whole = fkcore.forward(skeleton, poses, threads=1)
    for chunk in (1, 2, 7, 999, 1000, 5000):       # (1: one frame a chunk, where the BLAS would take another path)
        np.testing.assert_array_equal(fkcore.forward(skeleton, poses, chunk_frames=chunk, threads=2), whole)
    # a frame comes out the same in any block of frames, as split runs need
    np.testing.assert_array_equal(fkcore.forward(skeleton, fkcore.Poses(poses.values[300:1001])), whole[300:])
    with pytest.raises(ValueError, match="chunk_frames"):
        fkcore.forward(skeleton, poses, chunk_frames=0)


@pytest.mark.parametrize("n_frames, chunk, sizes", [
    (20_000, 16384, [10000] * 2),          # two threads share it evenly (not 16,384 and 3,616)
    (100_000, 16384, [14286] * 6 + [14284]),
    (5000, 16384, [5000]),
    (150, 40, [38, 38, 38, 36]),
    (3, 1, [1, 1, 1])])
def test_chunks_are_equal_in_size(n_frames, chunk, sizes):
    from fkcore.kinematics import chunk_bounds

    bounds = chunk_bounds(n_frames, chunk)
    assert [stop - start for start, stop in bounds] == sizes
    assert bounds[0][0] == 0 and bounds[-1][1] == n_frames
    assert all(a[1] == b[0] for a, b in zip(bounds, bounds[1:]))


@SETTINGS
@given(hierarchies(), st.integers(1, 3), st.integers(0, 2**31))
def test_walk_plan_replayed_on_a_stack_gives_forward(doc, n_frames, seed):
    """The plan's operations, each value an index into the pose vector, are
    the walk: replayed with MatrixStack's general operations they give
    forward's matrices."""
    skeleton = parse(doc).skeleton
    poses = poses_of(skeleton, random_frames(doc, n_frames, seed))
    values = poses.values
    stack = fkcore.MatrixStack(n_frames)
    world = np.empty((n_frames, skeleton.n_joints, 4, 4))
    plan = kinematics.walk_plan(skeleton)
    assert [step.joint for step in plan] == [j for j, _ in skeleton.depth_first()]
    for step in plan:
        stack.push()
        stack.multiply_local(skeleton.rest_local[step.joint])
        for op in step.ops:
            if isinstance(op, kinematics.PrincipalRotation):
                assert step.angles.start <= op.value < step.angles.stop
                stack.rotate_axis_local(np.eye(3)[op.axis_index], values[:, op.value])
            elif isinstance(op, kinematics.AxisRotation):
                stack.rotate_axis_local(op.axis, values[:, op.value])
            else:
                assert isinstance(op, kinematics.Translation)
                stack.translate_local(*sum(np.multiply.outer(d, values[:, v]) for d, v in op.terms))
        world[:, step.joint] = stack.top()
        for _ in range(step.pops):
            stack.pop()
    assert len(stack) == 1
    np.testing.assert_allclose(world, fkcore.forward(skeleton, poses), atol=1e-12, rtol=0)


@SETTINGS
@given(hierarchies(), st.integers(0, 2**31))
def test_zero_values_give_the_rest_pose(doc, seed):
    skeleton = parse(doc).skeleton
    world = fkcore.forward(skeleton, fkcore.Poses(np.zeros((2, skeleton.n_values))))
    rest_world = fkcore.forward(skeleton)            # poses=None is the rest pose
    np.testing.assert_allclose(world[:1], rest_world, atol=1e-12)
    check_against_reference(doc, [{}], rest_world, skeleton)


@SETTINGS
@given(hierarchies(), st.integers(0, 2**31))
def test_bone_lengths_are_kept_under_any_angles(doc, seed):
    skeleton = parse(doc).skeleton
    world = fkcore.forward(skeleton, poses_of(skeleton, random_frames(doc, 3, seed)))
    pos = world[..., 3, :3]
    for j, joint in enumerate(doc["joints"]):
        k = skeleton.index[joint["name"]]
        p = skeleton.parents[k]
        if p < 0 or "translate" in joint:
            continue
        length = np.linalg.norm(pos[:, k] - pos[:, p], axis=-1)
        np.testing.assert_allclose(length, np.linalg.norm(joint["offset"]), atol=1e-9)


@SETTINGS
@given(hierarchies(), st.randoms(use_true_random=False), st.integers(0, 2**31))
def test_joint_listing_order_does_not_change_the_answer(doc, shuffler, seed):
    frames = random_frames(doc, 2, seed)
    shuffled = {"joints": list(doc["joints"])}
    shuffler.shuffle(shuffled["joints"])
    a, b = parse(doc).skeleton, parse(shuffled).skeleton
    wa = fkcore.forward(a, poses_of(a, frames))
    wb = fkcore.forward(b, poses_of(b, frames))
    for name in a.names:
        np.testing.assert_allclose(wa[:, a.index[name]], wb[:, b.index[name]], atol=1e-12)
    # parents always come before their children
    assert all(p < j for j, p in enumerate(b.parents) if p >= 0)


def test_local_transforms_compose_to_world():
    doc = {"joints": [{"name": "a", "rotate": "ypr", "translate": "xyz"},
                      {"name": "b", "parent": "a", "offset": [0, 1, 0], "rotate": [1, 1, 0]},
                      {"name": "c", "parent": "b", "offset": [1, 0, 0], "rest_rotation": [0, 90, 0]}]}
    skeleton = parse(doc).skeleton
    poses = fkcore.Poses(np.random.default_rng(0).normal(size=(5, skeleton.n_values)))
    local = fkcore.local_transforms(skeleton, poses)
    world = fkcore.forward(skeleton, poses)
    np.testing.assert_allclose(world[:, 0], local[:, 0], atol=1e-12)
    np.testing.assert_allclose(world[:, 2], local[:, 2] @ local[:, 1] @ local[:, 0], atol=1e-12)


def test_deep_chain_does_not_hit_recursion_limits():
    n = 3000
    doc = {"joints": [{"name": "j0", "rotate": "x"}] +
           [{"name": f"j{i}", "parent": f"j{i - 1}", "offset": [0, 0, 1], "rotate": "x"} for i in range(1, n)]}
    skeleton = parse(doc).skeleton
    world = fkcore.forward(skeleton, fkcore.Poses(np.full((2, n), math.radians(360 / n))))
    assert np.isfinite(world).all()
    # a closed polygon of n unit sides after a full turn: the last joint lies near the first
    assert np.linalg.norm(world[0, -1, 3, :3] + (0, -math.sin(2 * math.pi), 0)) < n / 2


def test_poses_of_the_wrong_width_are_refused():
    skeleton = parse({"joints": [{"name": "a", "rotate": "x"}]}).skeleton
    with pytest.raises(ValueError):
        fkcore.forward(skeleton, fkcore.Poses(np.zeros((3, 2))))
