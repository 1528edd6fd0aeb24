"""fkcore.skinning's dense products against linear blend skinning written out
vertex by vertex, in every blocking of vertices and frames."""

import numpy as np
import pytest

from fkcore import meshes, skinning
from fkcore.meshes import Mesh, pose_part


def random_part(rng, n_vertices=300, n_skin=9, n_joints=12, k=4, normals="vertex", blend="blended"):
    positions = rng.normal(size=(n_vertices, 3)) * 3
    influences = rng.integers(0, n_skin, size=(n_vertices, k))
    influences[0, :2] = influences[0, 0]                   # a joint named twice
    weights = rng.uniform(0, 1, size=(n_vertices, k))
    weights[1, 1:] = 0                                     # one influence only
    weights /= weights.sum(axis=1, keepdims=True)
    faces = rng.integers(0, n_vertices, size=(n_vertices // 2, 3))
    part = Mesh(name="p", positions=positions, faces=faces, skin_joints=rng.permutation(n_joints)[:n_skin],
                inverse_bind=random_matrices(rng, (n_skin,)), influences=influences, weights=weights,
                normals_blend=blend)
    unit = rng.normal(size=(n_vertices if normals == "vertex" else 3 * len(faces), 3))
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)
    if normals == "vertex":
        part.normals = unit
    elif normals == "corner":
        part.corner_normals, part.corner_points = unit, faces.reshape(-1)
    return part


def random_matrices(rng, shape):
    m = np.zeros(shape + (4, 4))
    m[..., :3, :3] = rng.normal(size=shape + (3, 3))
    m[..., 3, :3] = rng.normal(size=shape + (3,))
    m[..., 3, 3] = 1
    return m


def reference(part, world):
    """v' = [v, 1] @ sum_k w_k M_k, vertex by vertex; normals by the inverse
    transpose of the blend (glTF) or the blend of inverse transposes (UsdSkel)."""
    m = part.inverse_bind[None] @ world[:, part.skin_joints]
    n_frames = len(world)
    points = np.empty((n_frames, len(part.positions), 3))
    blends = np.empty((n_frames, len(part.positions), 3, 3))
    joint_normals = np.empty_like(blends)
    # each joint's inverse once (in one call), not once for every vertex it moves: the same numbers
    inverse_t = np.swapaxes(np.linalg.inv(m[..., :3, :3]), -1, -2)
    for f in range(n_frames):
        for v, (idx, w) in enumerate(zip(part.influences, part.weights)):
            blend = sum(wk * m[f, j] for j, wk in zip(idx, w))
            points[f, v] = (np.append(part.positions[v], 1) @ blend)[:3]
            blends[f, v] = np.linalg.inv(blend[:3, :3]).T
            joint_normals[f, v] = sum(wk * inverse_t[f, j] for j, wk in zip(idx, w))
    matrices = joint_normals if part.normals_blend == "per_joint" else blends
    if part.normals is not None:
        moved = np.einsum("vi,fvij->fvj", part.normals, matrices)
    elif part.corner_normals is not None:
        moved = np.einsum("ci,fcij->fcj", part.corner_normals, matrices[:, part.corner_points])
    else:
        return points, None
    return points, moved / np.linalg.norm(moved, axis=-1, keepdims=True)


@pytest.mark.parametrize("normals", ["vertex", "corner", None])
@pytest.mark.parametrize("blend", ["blended", "per_joint"])
@pytest.mark.parametrize("blocks", ["whole", "small"])
def test_dense_products_skin_as_the_formula_does(monkeypatch, normals, blend, blocks):
    rng = np.random.default_rng(len(str(normals)) + len(blend) + len(blocks))
    part = random_part(rng, normals=normals, blend=blend)
    world = random_matrices(rng, (7, 12))
    if blocks == "small":      # many blocks of rows and of frames, each with its own joints
        monkeypatch.setattr(skinning, "BLOCK_ENTRIES", 300)
        monkeypatch.setattr(skinning, "PRODUCT_ENTRIES", 300)
        monkeypatch.setattr(skinning, "MIN_ROWS", 7)
        monkeypatch.setattr(skinning, "FRAMES_PER_PRODUCT", 3)
        monkeypatch.setattr(skinning, "INVERTED_FRAMES", 2)
        monkeypatch.setattr(skinning, "INVERTED_ROWS", 11)
    points, moved = pose_part(part, world)
    expected_points, expected_normals = reference(part, world)
    scale = np.abs(expected_points).max()
    np.testing.assert_allclose(points, expected_points, rtol=0, atol=1e-5 * scale)   # float32 products
    if normals is None:
        assert moved is None
    else:
        assert moved.shape == expected_normals.shape
        np.testing.assert_allclose(moved, expected_normals, rtol=0, atol=2e-5)


def test_blocks_and_whole_agree_on_a_large_skeleton(monkeypatch):
    # 200 skin joints; neighbouring vertices share a few, as meshes do
    rng = np.random.default_rng(5)
    part = random_part(rng, n_vertices=2000, n_skin=200, n_joints=200, k=4)
    part.influences = np.sort(part.influences + (np.arange(2000) // 10)[:, None], axis=0) % 200
    world = random_matrices(rng, (40, 200))
    whole = pose_part(part, world)
    monkeypatch.setattr(skinning, "BLOCK_ENTRIES", 5000)
    monkeypatch.setattr(skinning, "PRODUCT_ENTRIES", 5000)
    monkeypatch.setattr(skinning, "INVERTED_ROWS", 100)
    blocked = pose_part(part, world)
    for a, b in zip(whole, blocked):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-5 * np.abs(a).max())


def test_a_singular_blend_gives_zero_normals_and_a_zero_normal_stays_zero():
    rng = np.random.default_rng(2)
    part = random_part(rng, n_vertices=20, n_skin=2, n_joints=2, k=1)
    part.influences[:] = 0
    part.normals[3] = 0
    world = random_matrices(rng, (2, 2))
    part.inverse_bind[0, 2, :3] = 0                        # joint 0 flattens space: no inverse
    _, moved = pose_part(part, world)
    assert np.isfinite(moved).all()
    np.testing.assert_array_equal(moved, 0)


def test_morph_targets_still_take_the_per_frame_path():
    rng = np.random.default_rng(3)
    part = random_part(rng, n_vertices=40, normals=None)
    part.morph_positions = rng.normal(size=(2, 40, 3))
    part.morph_weights = np.array([0.5, -0.25])
    world = random_matrices(rng, (3, 12))
    points, _ = pose_part(part, world)
    shifted = meshes.replace(part, positions=part.positions + np.tensordot(part.morph_weights, part.morph_positions, 1),
                             morph_positions=None)
    np.testing.assert_allclose(points, reference(shifted, world)[0], atol=1e-9 * np.abs(points).max())
