"""Linear blend skinning as dense matrix products, one BLAS call per block.

A skinned vertex moves by ``v' = [v, 1] @ sum_k w_k M_{j_k}`` (row vectors;
``M_s = inverse_bind_s @ World_{skin_joints[s]}``). Spread each vertex's
weights over the joints as a dense row ``D[v, s]`` (zero where it has no
influence) and that is ``v'[f] = sum_s sum_i D[v, s] [v, 1]_i M[f, s, i, :3]``:
the product of a (vertices x 4 joints) matrix that does not change over the
frames with a (4 joints x 3 frames) matrix that holds every frame's joint
matrices. One such product poses a block of vertices for a block of frames
at BLAS speed, where blending each vertex's matrices with gathers and
``einsum`` moved every (frame, vertex, influence) 4x4 matrix through memory.

Normals take the same product with each joint's normal matrix (the inverse
transpose of its 3x3 part, as UsdSkel blends them), or, for glTF's rule (the
inverse transpose of the blended matrix), the blended 3x3 matrices come from
the product ``D @ M3`` and are inverted per vertex.

Zero weights add exact zeros, so only the columns of joints the block uses
are kept: a block of neighbouring vertices of a large skeleton touches a
few of its joints.
"""

from __future__ import annotations

import numpy as np

from . import threads

# Entries of one block's left matrix (vertices x 4 used joints; 8 MB) and
# of its product (vertices x 3 frames; 64 MB, written in place when the
# block spans every frame): large meshes or skeletons never build a whole
# dense weight matrix, and blocks keep enough rows for BLAS to run at full
# speed (a product of a few hundred rows runs at a third of it).
BLOCK_ENTRIES = 1 << 21
PRODUCT_ENTRIES = 1 << 24
# Frames per product: enough columns for BLAS to run at full speed, and
# most animations whole (a block of rows is then written in place).
FRAMES_PER_PRODUCT = 4096
# Vertices per block at least (a skeleton of thousands of joints).
MIN_ROWS = 64
# Blocks run on fk's threads (``fkcore.threads``): at least this many where
# each still has enough rows for BLAS to run at full speed.
MIN_BLOCKS, PARALLEL_ROWS = 8, 1024
# The inverted blend (glTF normals): rows a product, and frames inverted at
# once (elementwise on nine numbers a frame and row: runs that stay in cache).
INVERTED_FRAMES, INVERTED_ROWS, INVERTED_PRODUCT_FRAMES = 16, 1024, 256
# The products run in single precision: every mesh file fk writes holds
# float32 points and normals, glTF and USD read them as float32, and
# UsdSkel skins in float. A product sums at most 4 terms per influence, so
# its error stays within a few float32 units of the largest term.
PRODUCT_DTYPE = np.float32


def linear_blend(part, world: np.ndarray):
    """Posed positions (F, V, 3) and normals (F, V, 3), per face corner
    (F, C, 3) for a part with ``corner_normals``, or None, of a skinned
    ``part`` (``fkcore.meshes.Mesh``, no morph targets) under ``world``
    (F, J, 4, 4): linear blend skinning, normals renormalised. Both are
    views of vertex-major arrays (V, F, 3): a frame's rows are strided."""
    joint_matrices = part.inverse_bind[None] @ world[:, part.skin_joints]          # (F, S, 4, 4)
    n_frames = len(joint_matrices)
    influences, weights = np.asarray(part.influences), np.asarray(part.weights, dtype=np.float64)
    ones = np.ones((len(part.positions), 1))
    positions = np.empty((len(part.positions), n_frames, 3), PRODUCT_DTYPE)
    _blend_rows(positions, np.hstack([part.positions, ones]), influences, weights, joint_matrices[..., :3])
    if part.normals is not None:
        rows, vectors = slice(None), part.normals
    elif part.corner_normals is not None:
        rows, vectors = part.corner_points, part.corner_normals
    else:
        return positions.swapaxes(0, 1), None
    normals = np.empty((len(vectors), n_frames, 3), PRODUCT_DTYPE)
    if part.normals_blend == "per_joint":
        # UsdSkel (UsdSkelSkinNormalsLBS) blends each joint's normal matrix.
        per_joint = inverse_transposes(joint_matrices[..., :3, :3])
        _blend_rows(normals, vectors, influences[rows], weights[rows], per_joint, unit=True)
    else:
        # glTF 2.0: the inverse transpose of the blended skinning matrix.
        _blend_rows(normals, vectors, influences[rows], weights[rows], joint_matrices[..., :3, :3],
                    unit=True, invert_blend=True)
    return positions.swapaxes(0, 1), normals.swapaxes(0, 1)


def _blend_rows(out, vectors, influences, weights, matrices, unit=False, invert_blend=False):
    """out[r, f] = vectors[r] @ sum_k weights[r, k] matrices[f, influences[r, k]]
    (or, with ``invert_blend``, times the inverse transpose of that blend),
    scaled to unit length with ``unit``. matrices: (F, S, d, 3) for
    vectors (R, d); out (R, F, 3).

    A product (rows, used joints x d) @ (used joints x d, frames x 3) comes
    out in ``out``'s own order, a block of rows with all their frames, so it
    is stored without reordering (written in place when a block spans every
    frame)."""
    n_frames, n_joints, d, _ = matrices.shape
    n_rows = len(vectors)
    if invert_blend:        # nine numbers a (frame, row), inverted elementwise in runs of INVERTED_FRAMES
        frames, step = min(n_frames, INVERTED_PRODUCT_FRAMES), INVERTED_ROWS
    else:
        frames = min(n_frames, FRAMES_PER_PRODUCT)
        step = max(MIN_ROWS, min(BLOCK_ENTRIES // (d * n_joints), PRODUCT_ENTRIES // (3 * frames)))
    # Enough blocks for each thread to take several (a busy core delays one
    # block, not a share fixed in advance), none too small for BLAS; the
    # same blocks on any machine, so the same sums.
    step = min(step, max(PARALLEL_ROWS, -(-n_rows // MIN_BLOCKS)))

    def blend(rows):
        used, dense = _dense_weights(influences[rows], weights[rows])
        if invert_blend:
            right = dense.T.astype(PRODUCT_DTYPE)                               # (U, R)
            vectors_here = vectors[rows].astype(PRODUCT_DTYPE)
        else:
            left = (dense[:, :, None] * vectors[rows, None, :]).reshape(len(dense), -1).astype(PRODUCT_DTYPE)
        for f0 in range(0, n_frames, frames):
            chunk = matrices[f0:f0 + frames, used].astype(PRODUCT_DTYPE)        # (Fc, U, d, 3)
            fc = len(chunk)
            if invert_blend:
                blended = (chunk.transpose(0, 2, 3, 1).reshape(fc * 9, len(used)) @ right).reshape(fc, 3, 3, -1)
                for s0 in range(0, fc, INVERTED_FRAMES):
                    moved = _moved_by_inverse_transposes(vectors_here, blended[s0:s0 + INVERTED_FRAMES])
                    out[rows, f0 + s0:f0 + s0 + len(moved)] = moved.transpose(2, 0, 1)
                continue
            right = chunk.transpose(1, 2, 0, 3).reshape(len(used) * d, fc * 3)   # (U d, Fc 3)
            if fc == n_frames:
                moved = np.matmul(left, right, out=out[rows].reshape(len(left), -1)).reshape(len(left), fc, 3)
            else:
                moved = (left @ right).reshape(len(left), fc, 3)                  # (R, Fc, 3)
            if unit:
                _normalise(moved.reshape(-1, 3))
            if fc != n_frames:
                out[rows, f0:f0 + fc] = moved

    # Blocks write disjoint rows of ``out``: they run on fk's threads.
    threads.run_blocks(blend, [slice(r0, min(r0 + step, n_rows)) for r0 in range(0, n_rows, step)])


# 3-vectors renormalised at once: runs that stay in cache.
NORMALISE_RUN = 1 << 14


def _normalise(vectors) -> None:
    """Scale (N, 3) vectors to unit length in place (a zero one stays zero, not NaN)."""
    for start in range(0, len(vectors), NORMALISE_RUN):
        run = vectors[start:start + NORMALISE_RUN]
        square = np.square(run)
        length = np.sqrt(square[:, 0] + square[:, 1] + square[:, 2])
        run /= np.where(length > 0, length, 1)[:, None]


def _safe_lengths(vectors):
    """Lengths of (Fc, 3, R) vectors along axis 1, 1 where 0 (a zero normal stays zero, not NaN)."""
    length = np.sqrt(vectors[:, 0] ** 2 + vectors[:, 1] ** 2 + vectors[:, 2] ** 2)
    return np.where(length > 0, length, 1.0)


def _moved_by_inverse_transposes(vectors, blended):
    """Unit ``vectors[r] @ inv(B).T`` for the blended matrices B =
    blended[f, :, :, r] (Fc, 3, 3, R): (Fc, 3, R). inv(B).T is B's cofactor
    matrix (rows b1 x b2, b2 x b0, b0 x b1 of B's rows b) over its
    determinant; only the determinant's sign survives the renormalising (a
    singular B gives a zero vector). n @ cof(B) is taken as
    (n0 b1 - n1 b0) x b2 + n2 (b0 x b1): two cross products, not three."""
    b0, b1, b2 = blended[:, 0], blended[:, 1], blended[:, 2]          # (Fc, 3, R) each: B's rows
    n0, n1, n2 = vectors[:, 0], vectors[:, 1], vectors[:, 2]          # (R,)
    c2 = _cross(b0, b1)
    mixed = n0 * b1
    mixed -= n1 * b0
    moved = _cross(mixed, b2)
    moved += n2 * c2
    det = b2[:, 0] * c2[:, 0] + b2[:, 1] * c2[:, 1] + b2[:, 2] * c2[:, 2]
    moved *= (np.sign(det) / _safe_lengths(moved))[:, None]
    return moved


def _cross(a, b):
    """Cross products of 3-vectors along axis 1 of (Fc, 3, R) arrays."""
    out = np.empty_like(a)
    np.multiply(a[:, 1], b[:, 2], out=out[:, 0])
    out[:, 0] -= a[:, 2] * b[:, 1]
    np.multiply(a[:, 2], b[:, 0], out=out[:, 1])
    out[:, 1] -= a[:, 0] * b[:, 2]
    np.multiply(a[:, 0], b[:, 1], out=out[:, 2])
    out[:, 2] -= a[:, 1] * b[:, 0]
    return out


def _dense_weights(influences, weights):
    """(the joints these rows use, (R, U) weights spread over them)."""
    used, where = np.unique(influences, return_inverse=True)
    where = where.reshape(influences.shape)
    dense = np.zeros((len(influences), len(used)))
    rows = np.arange(len(influences))
    for k in range(influences.shape[1]):            # one influence column at a time: a joint named twice adds up
        dense[rows, where[:, k]] += weights[:, k]
    return used, dense


def inverse_transposes(a: np.ndarray) -> np.ndarray:
    """inv(a).T of 3x3 matrices (..., 3, 3), from cofactors (rows of a are
    vectors, so normals n move as n @ inv(a).T); singular ones give zeros."""
    cof = np.stack([np.cross(a[..., 1, :], a[..., 2, :]), np.cross(a[..., 2, :], a[..., 0, :]),
                    np.cross(a[..., 0, :], a[..., 1, :])], axis=-2)
    det = np.einsum("...i,...i->...", a[..., 0, :], cof[..., 0, :])
    return cof / np.where(det != 0, det, np.inf)[..., None, None]
