"""Every drive of fkcore.forward against a straightforward reference.

forward takes one of several drives by the number of frames and the kind of
pose (``fkcore.kinematics``): few frames (local matrices as monomials,
composed by pointer jumping), many frames (the walk on element-major chunks,
on threads; arbitrary axes turned onto Z), an animation with no angles on top,
and many frames of an animation with angles on top. Each is checked here on
random trees mixing every joint kind against the plain product of
``tests/reference.py``'s matrices, frame by frame, joint to root.
"""

import numpy as np
import pytest

import fkcore
from fkcore import kinematics
from fkcore.formats.json import parse
from tests import reference as ref

ROTATIONS = [None, "x", "y", "z", "ypr", "xyz", "zxz", "yx", [0.0, 0.0, -1.0], [0.0, 1.0, 0.0],
             [1.0, 2.0, -0.5], [-0.3, 0.1, 0.9]]
TRANSLATIONS = [None, None, None, "x", "xyz", "zy", [0.0, 1.0, 1.0]]


def mixed_tree(n_joints: int, seed: int) -> dict:
    """A hierarchy of every joint kind: rotations about principal and
    arbitrary axes, Euler orders, translations, rest rotations and scales,
    several roots."""
    rng = np.random.default_rng(seed)
    joints = []
    for i in range(n_joints):
        joint = {"name": f"j{i}", "offset": rng.uniform(-2, 2, 3).tolist()}
        if i and rng.integers(8):
            joint["parent"] = f"j{int(rng.integers(max(0, i - 5), i))}"
        rotate, translate = ROTATIONS[rng.integers(len(ROTATIONS))], TRANSLATIONS[rng.integers(len(TRANSLATIONS))]
        if rotate is not None:
            joint["rotate"] = rotate
        if translate is not None:
            joint["translate"] = translate
        if rng.integers(3) == 0:
            joint["rest_rotation"] = rng.uniform(-180, 180, 3).tolist()
        if rng.integers(4) == 0:
            joint["rest_scale"] = rng.uniform(0.5, 2, 3).tolist()
        joints.append(joint)
    return {"joints": joints}


def rest_of(joint: dict) -> np.ndarray:
    scale = np.diag(list(joint.get("rest_scale", (1.0, 1.0, 1.0))) + [1.0])
    return scale @ ref.rest(joint)


def reference_world(doc: dict, skeleton, values: np.ndarray, base: dict | None = None) -> np.ndarray:
    """(F, J, 4, 4) in the skeleton's joint order: each joint's motion (from
    its values, radians) times its rest transform, or times its animated
    matrix where ``base`` has one, multiplied up to the root frame by frame."""
    joints = {j["name"]: j for j in doc["joints"]}
    n_frames = values.shape[0]
    world = np.empty((n_frames, skeleton.n_joints, 4, 4))
    rests = {name: rest_of(joint) for name, joint in joints.items()}       # the same every frame
    for f in range(n_frames):
        for j, name in enumerate(skeleton.names):          # parents first
            start = skeleton.value_start[j]
            own = values[f, start:start + skeleton.channels[j].count]
            fixed = base[j][f] if base and j in base else rests[name]
            local = ref.motion(joints[name], list(own)) @ fixed
            p = skeleton.parents[j]
            world[f, j] = local if p < 0 else local @ world[f, p]
    return world


def random_values(skeleton, n_frames: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (n_frames, skeleton.n_values))


def random_base(skeleton, n_frames: int, seed: int) -> dict:
    """Animated local matrices (rotation, translation, scale) for about half the joints."""
    rng = np.random.default_rng(seed)
    base = {}
    for j in range(skeleton.n_joints):
        if rng.integers(2):
            q = rng.normal(size=(n_frames, 4))
            base[j] = fkcore.transforms.compose_trs(rng.normal(size=(n_frames, 3)), q,
                                                    rng.uniform(0.5, 2, (n_frames, 3)))
    return base


SIZES = [(1, 0), (5, 1), (23, 2), (64, 3)]
FRAMES = [1, 2, 64, 65, 300]       # few frames up to fkcore.stack.SMALL_BATCH, then chunked


@pytest.mark.parametrize("n_joints,seed", SIZES)
@pytest.mark.parametrize("n_frames", FRAMES)
def test_every_drive_equals_the_reference(n_joints, seed, n_frames):
    doc = mixed_tree(n_joints, seed)
    skeleton = parse(doc).skeleton
    values = random_values(skeleton, n_frames, seed)
    expected = reference_world(doc, skeleton, values)
    world = fkcore.forward(skeleton, fkcore.Poses(values))
    np.testing.assert_allclose(world, expected, atol=1e-9, rtol=0)
    if n_frames > 64:
        threaded = fkcore.forward(skeleton, fkcore.Poses(values), threads=2, chunk_frames=50)
        np.testing.assert_allclose(threaded, expected, atol=1e-9, rtol=0)
    local = fkcore.local_transforms(skeleton, fkcore.Poses(values))
    np.testing.assert_allclose(local[:, 0], expected[:, 0], atol=1e-9, rtol=0)


@pytest.mark.parametrize("n_frames", [1, 3, 64, 65, 200])
@pytest.mark.parametrize("angles", [False, True])
def test_animated_drives_equal_the_reference(n_frames, angles):
    doc = mixed_tree(23, 7)
    skeleton = parse(doc).skeleton
    values = random_values(skeleton, n_frames, 8) if angles else np.zeros((n_frames, skeleton.n_values))
    base = random_base(skeleton, n_frames, 9)
    expected = reference_world(doc, skeleton, values, base)
    world = fkcore.forward(skeleton, fkcore.Poses(values, base_local=base), chunk_frames=70)
    np.testing.assert_allclose(world, expected, atol=1e-9, rtol=0)


def test_drives_agree_to_the_last_few_places():
    """The same frames through each drive: few frames one at a time, and all
    at once in chunks on threads."""
    doc = mixed_tree(64, 11)
    skeleton = parse(doc).skeleton
    values = random_values(skeleton, 130, 12)
    poses = fkcore.Poses(values)
    chunked = fkcore.forward(skeleton, poses, threads=2, chunk_frames=40)
    one_by_one = np.concatenate([fkcore.forward(skeleton, fkcore.Poses(values[f:f + 1])) for f in range(130)])
    in_twos = np.concatenate([fkcore.forward(skeleton, fkcore.Poses(values[f:f + 2])) for f in range(0, 130, 2)])
    scale = np.abs(chunked).max()
    np.testing.assert_allclose(one_by_one, chunked, atol=1e-13 * scale, rtol=0)
    np.testing.assert_array_equal(in_twos, one_by_one)     # few frames: each frame on its own


def test_drives_are_deterministic():
    doc = mixed_tree(23, 13)
    skeleton = parse(doc).skeleton
    for n_frames in (1, 64, 300):
        poses = fkcore.Poses(random_values(skeleton, n_frames, 14))
        first = fkcore.forward(skeleton, poses)
        again = parse(doc).skeleton              # a fresh skeleton derives its programs anew
        np.testing.assert_array_equal(fkcore.forward(skeleton, poses), first)
        np.testing.assert_array_equal(fkcore.forward(again, poses), first)


def test_arbitrary_axes_turn_onto_z_and_back():
    """The many-frames walk's frame for an axis: a right-handed rotation
    taking the axis to Z, whose conjugate of R_z is the axis rotation."""
    rng = np.random.default_rng(15)
    for _ in range(20):
        u = fkcore.transforms.unit_vectors(rng.normal(size=3))
        q = kinematics._onto_z(u)
        np.testing.assert_allclose(q[:3, :3] @ q[:3, :3].T, np.eye(3), atol=1e-15)
        assert np.linalg.det(q[:3, :3]) == pytest.approx(1.0)
        np.testing.assert_allclose(u @ q[:3, :3].T, [0, 0, 1], atol=1e-15)
        t = rng.uniform(-np.pi, np.pi)
        np.testing.assert_allclose(q.T @ fkcore.transforms.rotation_z(t) @ q, ref.axis_rotation(u, t), atol=1e-14)


def test_deep_chain_composes_in_few_steps():
    """Pointer jumping: a chain of 1,000 joints is composed in ten batched
    steps, and equals the reference."""
    n = 1000
    doc = {"joints": [{"name": "j0", "rotate": [1, 1, 0]}] +
           [{"name": f"j{i}", "parent": f"j{i - 1}", "offset": [0, 0, 0.01], "rotate": [1, 1, 0] if i % 2 else "y"}
            for i in range(1, n)]}
    skeleton = parse(doc).skeleton
    program = kinematics._few_frames(skeleton, kinematics._derived(skeleton))
    assert len(program.steps) == 10
    values = random_values(skeleton, 2, 16) * 0.01
    world = fkcore.forward(skeleton, fkcore.Poses(values))
    np.testing.assert_allclose(world[:, -1], reference_world(doc, skeleton, values)[:, -1], atol=1e-9)
