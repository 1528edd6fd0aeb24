"""Meshes attached to a skeleton, and posing them: rigid or skinned.

A ``Mesh`` is one primitive as a reader found it: vertices in its own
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
are renormalised. Everything is vectorised over vertices and frames;
linear blend skinning without morph targets runs as dense BLAS products in
float32 (``fkcore.skinning``), the rest in float64 batches of frames.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .errors import InputError
from .skinning import inverse_transposes, linear_blend


@dataclass
class Mesh:
    """One mesh, as a reader found it or as posed: the one mesh type readers
    return, posing moves and writers take."""

    name: str
    positions: np.ndarray                  # (V, 3)
    faces: np.ndarray                      # (T, 3) int: triangles
    normals: np.ndarray | None = None      # (V, 3)
    uvs: np.ndarray | None = None          # (V, 2)
    color: tuple | None = None             # base colour RGBA, 0..1
    joint: int | None = None               # rigid: the joint it follows (None and no skin: static)
    skin_joints: np.ndarray | None = None  # (S,) skeleton indices
    inverse_bind: np.ndarray | None = None # (S, 4, 4)
    influences: np.ndarray | None = None   # (V, K) indices into skin_joints
    weights: np.ndarray | None = None      # (V, K)
    skinning_method: str = "classicLinear" # or "dualQuaternion" (UsdSkel)
    # how skinned normals move: "blended" (the inverse transpose of the
    # blended matrix, glTF) or "per_joint" (each joint's normal matrix
    # blended, as UsdSkel does)
    normals_blend: str = "blended"
    morph_positions: np.ndarray | None = None   # (M, V, 3)
    morph_normals: np.ndarray | None = None     # (M, V, 3)
    morph_weights: np.ndarray | None = None     # (M,) default weights
    # Normals given per face corner instead of per vertex (USD faceVarying,
    # and uniform ones spread over their faces' corners): corner c is at
    # point corner_points[c], corners in face order.
    corner_normals: np.ndarray | None = None    # (C, 3)
    corner_points: np.ndarray | None = None     # (C,) int
    # the faces as authored, when they are polygons: (counts (P,), indices (C,))
    polygons: tuple | None = None
    path: str | None = None                # its place in the source's hierarchy, as a USD-style path
    origin: object = None                  # the reader's own typed record of where it came from

    @property
    def skinned(self) -> bool:
        return self.skin_joints is not None

    def face_lists(self) -> tuple[np.ndarray, np.ndarray]:
        """(counts, indices) of its faces: the polygons as authored, else the triangles."""
        if self.polygons is not None:
            return self.polygons
        return np.full(len(self.faces), 3), np.asarray(self.faces).reshape(-1)

    def posed(self, positions: np.ndarray, normals: np.ndarray | None) -> "Mesh":
        """This mesh's faces, colours and UVs at posed ``positions`` (V, 3)
        and ``normals`` (per vertex, or per corner for a mesh with corner
        normals): a static mesh in world space."""
        per_corner = self.corner_normals is not None
        # one frame of posed arrays may be a strided view (skinning stores vertex-major)
        positions = np.ascontiguousarray(positions)
        normals = None if normals is None else np.ascontiguousarray(normals)
        return Mesh(name=self.name, positions=positions, faces=self.faces, uvs=self.uvs, color=self.color,
                    normals=None if per_corner else normals, corner_normals=normals if per_corner else None,
                    corner_points=self.corner_points if per_corner else None, polygons=self.polygons,
                    path=self.path)


def merge(meshes: list[Mesh], name: str) -> Mesh:
    """One static mesh holding the meshes' vertices one after another (in
    order), faces renumbered; normals and UVs kept when every mesh has them
    (normals: of one kind, all per vertex or all per face corner)."""
    offsets = np.cumsum([0] + [len(m.positions) for m in meshes[:-1]])
    lists = [m.face_lists() for m in meshes]

    def joined(attr):
        values = [getattr(m, attr) for m in meshes]
        return None if any(v is None for v in values) else np.concatenate(values)

    per_corner = {m.corner_normals is not None for m in meshes}
    corners = per_corner == {True}
    return Mesh(name=name, positions=np.concatenate([m.positions for m in meshes]),
                faces=np.concatenate([np.asarray(m.faces) + o for m, o in zip(meshes, offsets)]),
                normals=joined("normals") if per_corner == {False} else None,
                corner_normals=joined("corner_normals") if corners else None,
                corner_points=np.concatenate([m.corner_points + o for m, o in zip(meshes, offsets)]) if corners else None,
                uvs=joined("uvs"),
                color=meshes[0].color if all(m.color == meshes[0].color for m in meshes) else None,
                polygons=(np.concatenate([c for c, _ in lists]),
                          np.concatenate([i + o for (_, i), o in zip(lists, offsets)])))


# Frames skinned per batch: the blended matrices take F x V x 128 bytes.
FRAMES_PER_BATCH = 16
# Vertex-frames (times their influences) blended at once: a batch's blended
# matrices stay near 64 MB however large the mesh, so posing costs about
# what its output does.
BLEND_BUDGET = 1 << 19


def pose_part(part: Mesh, world: np.ndarray, morph_weights: np.ndarray | None = None,
              skel_to_world: np.ndarray | None = None):
    """Posed positions and normals of one part for every frame.

    world : (F, J, 4, 4) joint world matrices; morph_weights : (F, M) or None
    (the part's default weights). Returns (positions (F, V, 3), normals
    (F, V, 3), or (F, C, 3) for a part with ``corner_normals``, or None).
    Vectorised over vertices and frames, in batches of frames (and of
    vertices, for large meshes) that bound the memory the blended matrices
    take. Corner normals move with their point's skinning; morph targets do
    not offset them.

    A part with ``skinning_method == "dualQuaternion"`` is skinned
    by ``dual_quaternion_skin`` in the skeleton's own space, given
    ``skel_to_world`` (F, 4, 4).
    """
    n_frames = world.shape[0]
    with np.errstate(over="ignore", invalid="ignore"):      # an overflow is reported below, once
        if _blends_by_products(part):
            positions, normals = linear_blend(part, world)
        elif n_frames > FRAMES_PER_BATCH:
            def cut(a, s):
                return None if a is None else a[s:s + FRAMES_PER_BATCH]

            batches = [_pose_vertex_batches(part, cut(world, s), cut(morph_weights, s), cut(skel_to_world, s))
                       for s in range(0, n_frames, FRAMES_PER_BATCH)]
            positions = np.concatenate([b[0] for b in batches])
            normals = None if batches[0][1] is None else np.concatenate([b[1] for b in batches])
        else:
            positions, normals = _pose_vertex_batches(part, world, morph_weights, skel_to_world)
    require_finite(positions, f"mesh {part.name!r}: its posed vertices")
    return positions, normals


def _blends_by_products(part: Mesh) -> bool:
    """Linear blend skinning of fixed rest points: ``fkcore.skinning``'s
    dense products (morph targets change the points every frame)."""
    return (part.skinned and part.skinning_method != "dualQuaternion"
            and (part.morph_positions is None or not len(part.morph_positions)))


def _pose_vertex_batches(part: Mesh, world, morph_weights, skel_to_world):
    """``_pose_batch`` over runs of vertices, each small enough for BLEND_BUDGET
    (a part with per-corner normals goes whole: its corners index any vertex)."""
    n_vertices = len(part.positions)
    per_vertex = world.shape[0] * (1 if part.influences is None else max(1, part.influences.shape[1]))
    step = max(1, BLEND_BUDGET // max(1, per_vertex))
    if n_vertices <= step or part.corner_normals is not None:
        return _pose_batch(part, world, morph_weights, skel_to_world)
    runs = [_pose_batch(_vertex_run(part, slice(s, s + step)), world, morph_weights, skel_to_world)
            for s in range(0, n_vertices, step)]
    positions = np.concatenate([r[0] for r in runs], axis=1)
    normals = None if runs[0][1] is None else np.concatenate([r[1] for r in runs], axis=1)
    return positions, normals


def _vertex_run(part: Mesh, run: slice) -> Mesh:
    """The part restricted to a run of its vertices (faces are not posed)."""
    def cut(a, axis=0):
        if a is None:
            return None
        return a[run] if axis == 0 else a[:, run]

    return replace(part, positions=part.positions[run], normals=cut(part.normals), uvs=cut(part.uvs),
                   influences=cut(part.influences), weights=cut(part.weights),
                   morph_positions=cut(part.morph_positions, 1), morph_normals=cut(part.morph_normals, 1))


def require_finite(values: np.ndarray, what: str, frames: bool = True) -> np.ndarray:
    """``values`` (frames first, unless not ``frames``), or InputError naming
    the first frame where they are not finite: finite inputs can overflow
    once composed or skinned, and no writer can store what comes out."""
    values = np.asarray(values)
    if np.isfinite(values.sum(dtype=np.float64)):     # NaN and inf carry into the sum: all finite
        return values
    if not np.isfinite(values).all():
        where = ""
        if frames:
            frame = int(np.argwhere(~np.isfinite(values.reshape(len(values), -1)).all(axis=1))[0, 0])
            where = f" in frame {frame}"
        raise InputError(f"{what} are not finite{where} (the offsets, scales or values overflow)")
    return values


def _pose_batch(part: Mesh, world: np.ndarray, morph_weights: np.ndarray | None, skel_to_world=None):
    n_frames = world.shape[0]
    positions = np.broadcast_to(part.positions, (n_frames,) + part.positions.shape)
    normals = None if part.normals is None else np.broadcast_to(part.normals, (n_frames,) + part.normals.shape)
    if part.morph_positions is not None and len(part.morph_positions):
        w = morph_weights if morph_weights is not None else np.broadcast_to(
            part.morph_weights, (n_frames, len(part.morph_positions)))
        positions = positions + np.einsum("fm,mvc->fvc", w, part.morph_positions)
        if normals is not None and part.morph_normals is not None:
            normals = normals + np.einsum("fm,mvc->fvc", w, part.morph_normals)
    if part.skinned and part.skinning_method == "dualQuaternion":
        return dual_quaternion_skin(part, positions, normals, world, skel_to_world)
    if part.skinned:
        joint_matrices = part.inverse_bind[None] @ world[:, part.skin_joints]        # (F, S, 4, 4)
        # Blend per vertex: sum_k w_k J_{idx_k}, shape (F, V, 4, 4)
        blended = np.einsum("vk,fvkij->fvij", part.weights, joint_matrices[:, part.influences])
    elif part.joint is not None:
        blended = np.broadcast_to(world[:, part.joint][:, None], (n_frames, len(part.positions), 4, 4))
    else:   # static: already where it belongs
        blended = np.broadcast_to(np.eye(4), (n_frames, len(part.positions), 4, 4))
    out = np.einsum("fvi,fvij->fvj", positions, blended[..., :3, :3]) + blended[..., 3, :3]
    if normals is None and part.corner_normals is None:
        return out, None
    if part.skinned and part.normals_blend == "per_joint":
        # UsdSkel (UsdSkelSkinNormalsLBS) blends each joint's normal matrix,
        # the inverse transpose of its skinning matrix, by the weights.
        per_joint = inverse_transposes(joint_matrices[..., :3, :3])               # (F, S, 3, 3)
        normal_matrices = np.einsum("vk,fvkij->fvij", part.weights, per_joint[:, part.influences])
    else:
        # glTF 2.0: the inverse transpose of the blended skinning matrix.
        normal_matrices = inverse_transposes(blended[..., :3, :3])
    if normals is None:      # one normal per face corner, moved as its point is
        normals = np.broadcast_to(part.corner_normals, (n_frames,) + part.corner_normals.shape)
        normal_matrices = normal_matrices[:, part.corner_points]
    moved = np.einsum("fvi,fvij->fvj", normals, normal_matrices)
    length = np.linalg.norm(moved, axis=-1, keepdims=True)
    return out, moved / np.where(length > 0, length, 1.0)


def dual_quaternion_skin(part: Mesh, positions, normals, world, skel_to_world):
    """Dual-quaternion skinning as UsdSkel defines it (skel:skinningMethod
    "dualQuaternion"), in the skeleton's space, then moved to world space.

    Each joint's skinning matrix M = P U + t is split by polar decomposition
    into a rotation U (and its quaternion), a translation t, and a symmetric
    scale/shear P. Per point: the scale part blends linearly (only when some
    joint has one), the rigid part as a weighted sum of dual quaternions
    flipped onto the hemisphere of the point's heaviest joint, normalised.
    """
    from . import transforms

    to_skel = np.linalg.inv(skel_to_world)                                   # (F, 4, 4)
    m = part.inverse_bind[None] @ world[:, part.skin_joints] @ to_skel[:, None]   # (F, S, 4, 4)
    a = m[..., :3, :3]
    w_, sigma, vt = np.linalg.svd(a)
    flip = np.linalg.det(w_ @ vt) < 0
    d = np.ones(sigma.shape)
    d[..., 2] = np.where(flip, -1.0, 1.0)
    u = (w_ * d[..., None, :]) @ vt                                          # rotation
    p_scale = (w_ * (sigma * d)[..., None, :]) @ np.swapaxes(w_, -1, -2)     # symmetric part
    rot = transforms.quat_wxyz_from_matrix(u)                                # (F, S, 4)
    trans = m[..., 3, :3]
    dual = 0.5 * _quat_mul(np.concatenate([np.zeros(trans.shape[:-1] + (1,)), trans], -1), rot)
    has_scale = not np.allclose(p_scale, np.eye(3), atol=1e-6)

    weights = part.weights                                                   # (V, K)
    idx = part.influences
    pivot = idx[np.arange(len(idx)), np.argmax(weights, axis=1)]             # heaviest joint per point
    qj, dj = rot[:, idx], dual[:, idx]                                       # (F, V, K, 4)
    sign = np.where(np.einsum("fvki,fvi->fvk", qj, rot[:, pivot]) < 0, -1.0, 1.0)
    wk = weights[None] * sign
    real = np.einsum("fvk,fvki->fvi", wk, qj)
    dsum = np.einsum("fvk,fvki->fvi", wk, dj)
    length = np.linalg.norm(real, axis=-1, keepdims=True)
    real, dsum = real / length, dsum / length
    if has_scale:
        scaled = np.einsum("vk,fvi,fvkij->fvj", weights, positions, p_scale[:, idx])
    else:
        scaled = np.asarray(positions)
    conj = real * np.array([1.0, -1.0, -1.0, -1.0])
    translation = 2.0 * _quat_mul(dsum, conj)[..., 1:]
    r = transforms.matrix_from_quat_wxyz(real)[..., :3, :3]                 # (F, V, 3, 3)
    skel = np.einsum("fvi,fvij->fvj", scaled, r) + translation
    out = np.einsum("fvi,fij->fvj", skel, skel_to_world[:, :3, :3]) + skel_to_world[:, None, 3, :3]
    if normals is None and part.corner_normals is not None:
        normals = np.broadcast_to(part.corner_normals, (len(r),) + part.corner_normals.shape)
        r = r[:, part.corner_points]
    if normals is None:
        return out, None
    moved = np.einsum("fvi,fvij->fvj", normals, r)
    moved = np.einsum("fvi,fij->fvj", moved, np.linalg.inv(skel_to_world[:, :3, :3]).swapaxes(-1, -2))
    return out, moved / np.linalg.norm(moved, axis=-1, keepdims=True)


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions (w, x, y, z), broadcast."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)
