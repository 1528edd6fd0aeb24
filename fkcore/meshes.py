"""Meshes attached to a skeleton, and posing them: rigid or skinned.

A ``MeshPart`` is one primitive as a reader found it: vertices in its own
space, triangles, optional normals, UVs and colour, and either

* rigid: it follows one joint (``joint``): ``v' = v @ World_joint``; or
* skinned (linear blend skinning, glTF 2.0 "Skins"): ``skin_joints`` index
  the skeleton, ``inverse_bind`` holds each skin joint's inverse bind matrix,
  and every vertex blends its joints' matrices
  ``J_i = inverse_bind_i @ World_{skin_joints[i]}`` (row vectors) with its
  weights: ``v' = v @ sum_k w_k J_{idx_k}``. The skinned node's own transform
  plays no part.

Morph targets are applied before skinning: ``v = base + sum_t w_t delta_t``.
Normals move by the inverse transpose of each vertex's blended matrix (as
the cofactor matrix, which differs only by a positive or negative scale) and
are renormalised. Everything is vectorised over vertices and frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class MeshPart:
    name: str
    positions: np.ndarray                  # (V, 3)
    faces: np.ndarray                      # (T, 3) int
    normals: np.ndarray | None = None      # (V, 3)
    uvs: np.ndarray | None = None          # (V, 2)
    color: tuple | None = None             # base colour RGBA, 0..1
    texture: bytes | None = None           # encoded base-colour image, if any
    joint: int | None = None               # rigid: the joint it follows (None and no skin: static)
    skin_joints: np.ndarray | None = None  # (S,) skeleton indices
    inverse_bind: np.ndarray | None = None # (S, 4, 4)
    influences: np.ndarray | None = None   # (V, K) indices into skin_joints
    weights: np.ndarray | None = None      # (V, K)
    morph_positions: np.ndarray | None = None   # (M, V, 3)
    morph_normals: np.ndarray | None = None     # (M, V, 3)
    morph_weights: np.ndarray | None = None     # (M,) default weights
    extras: dict = field(default_factory=dict)

    @property
    def skinned(self) -> bool:
        return self.skin_joints is not None


# Frames skinned per batch: the blended matrices take F x V x 128 bytes.
FRAMES_PER_BATCH = 16


def pose_part(part: MeshPart, world: np.ndarray, morph_weights: np.ndarray | None = None):
    """Posed positions and normals of one part for every frame.

    world : (F, J, 4, 4) joint world matrices; morph_weights : (F, M) or None
    (the part's default weights). Returns (positions (F, V, 3), normals
    (F, V, 3) or None). Vectorised over vertices and frames, in batches of
    frames that bound the memory the blended matrices take.
    """
    n_frames = world.shape[0]
    if n_frames > FRAMES_PER_BATCH:
        batches = [_pose_batch(part, world[s:s + FRAMES_PER_BATCH],
                               None if morph_weights is None else morph_weights[s:s + FRAMES_PER_BATCH])
                   for s in range(0, n_frames, FRAMES_PER_BATCH)]
        positions = np.concatenate([b[0] for b in batches])
        normals = None if batches[0][1] is None else np.concatenate([b[1] for b in batches])
        return positions, normals
    return _pose_batch(part, world, morph_weights)


def _pose_batch(part: MeshPart, world: np.ndarray, morph_weights: np.ndarray | None):
    n_frames = world.shape[0]
    positions = np.broadcast_to(part.positions, (n_frames,) + part.positions.shape)
    normals = None if part.normals is None else np.broadcast_to(part.normals, (n_frames,) + part.normals.shape)
    if part.morph_positions is not None and len(part.morph_positions):
        w = morph_weights if morph_weights is not None else np.broadcast_to(
            part.morph_weights, (n_frames, len(part.morph_positions)))
        positions = positions + np.einsum("fm,mvc->fvc", w, part.morph_positions)
        if normals is not None and part.morph_normals is not None:
            normals = normals + np.einsum("fm,mvc->fvc", w, part.morph_normals)
    if part.skinned:
        joint_matrices = part.inverse_bind[None] @ world[:, part.skin_joints]        # (F, S, 4, 4)
        # Blend per vertex: sum_k w_k J_{idx_k}, shape (F, V, 4, 4)
        blended = np.einsum("vk,fvkij->fvij", part.weights, joint_matrices[:, part.influences])
    elif part.joint is not None:
        blended = np.broadcast_to(world[:, part.joint][:, None], (n_frames, len(part.positions), 4, 4))
    else:   # static: already where it belongs
        blended = np.broadcast_to(np.eye(4), (n_frames, len(part.positions), 4, 4))
    out = np.einsum("fvi,fvij->fvj", positions, blended[..., :3, :3]) + blended[..., 3, :3]
    out_normals = None
    if normals is not None:
        a = blended[..., :3, :3]
        cof = np.stack([np.cross(a[..., 1, :], a[..., 2, :]), np.cross(a[..., 2, :], a[..., 0, :]),
                        np.cross(a[..., 0, :], a[..., 1, :])], axis=-2)
        det = np.einsum("...i,...i->...", a[..., 0, :], cof[..., 0, :])
        moved = np.einsum("fvi,fvij->fvj", normals, cof) * np.sign(det)[..., None]
        length = np.linalg.norm(moved, axis=-1, keepdims=True)
        out_normals = moved / np.where(length > 0, length, 1.0)
    return out, out_normals
