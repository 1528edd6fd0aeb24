"""Affine transform matrices, batched, in fk's one convention.

The convention (stated once here and in the README, pinned by
``tests/test_transforms.py``):

* Row vectors, as in DirectX and USD's GfMatrix4d: ``v' = v @ M``; the
  translation sits in the fourth row; ``v @ M1 @ M2`` applies ``M1`` first.
* ``rotation_x/y/z`` are the tutorial's R_x, R_y, R_z: positive angles turn
  clockwise seen from the axis tip in DirectX's left-handed frame, which is the
  ordinary counter-clockwise rotation of a right-handed frame
  (``(1, 1, 1) @ R_x(90 deg) == (1, -1, 1)``). They equal USD's
  ``Gf.Matrix4d().SetRotate(Gf.Rotation(axis, degrees))``.
* Yaw-pitch-roll is D3DXMatrixRotationYawPitchRoll: roll about Z first, then
  pitch about X, then yaw about Y: ``R_z(roll) @ R_x(pitch) @ R_y(yaw)``.
* An Euler order names the axes in the order applied: ``"xyz"`` with angles
  (a, b, c) is ``R_x(a) @ R_y(b) @ R_z(c)``.
* Quaternions are (w, x, y, z), scalar first; ``q = (cos(t/2), sin(t/2) * axis)``
  is the rotation ``rotation_axis(axis, t)``.
* Angles are radians everywhere in fkcore (``*_rad`` in names).

Every function takes arrays with any leading batch shape and returns float64
arrays of shape ``(..., 4, 4)``.
"""

from __future__ import annotations

import numpy as np

# The plane each principal rotation turns: for axis k, (a, b) = PLANES[k] and
# R[a, a] = R[b, b] = cos, R[a, b] = sin, R[b, a] = -sin. This one table lets
# the matrix stack rotate two rows (or columns) in place instead of
# multiplying whole matrices.
PLANES = {0: (1, 2), 1: (2, 0), 2: (0, 1)}
AXIS_INDEX = {"x": 0, "y": 1, "z": 2}

# Norms between these are computed directly; outside them (or not finite)
# the vector is first divided by its largest component, so that squaring
# neither overflows (1e308) nor underflows (1e-320) to a wrong length.
_SAFE_NORM_RANGE = (1e-150, 1e150)


def vector_norm(v, axis: int = -1, keepdims: bool = False) -> np.ndarray:
    """Euclidean lengths along ``axis``, without overflow or underflow: a
    vector of huge or tiny components gets its true length (infinity only
    when the length itself is beyond a double, or a component is), and no
    numpy warning is raised."""
    v = np.asarray(v, dtype=np.float64)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        n = np.linalg.norm(v, axis=axis, keepdims=True)
        risky = ~((n > _SAFE_NORM_RANGE[0]) & (n < _SAFE_NORM_RANGE[1]))
        if risky.any():
            big = np.max(np.abs(v), axis=axis, keepdims=True)
            safe = np.where((big > 0) & np.isfinite(big), big, 1.0)
            scaled = big * np.linalg.norm(v / safe, axis=axis, keepdims=True)
            scaled = np.where(np.isfinite(big), scaled, big)
            n = np.where(risky, scaled, n)
    return n if keepdims else np.squeeze(n, axis=axis)


def unit_vectors(v, axis: int = -1) -> np.ndarray:
    """``v`` divided by its length along ``axis``, computed safely (each
    vector is divided by its largest component first); a zero vector stays
    zero, a vector with a non-finite component gives NaN."""
    v = np.asarray(v, dtype=np.float64)
    with np.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):
        big = np.max(np.abs(v), axis=axis, keepdims=True)
        scaled = np.divide(v, big, out=np.zeros_like(v), where=big > 0)
        n = np.linalg.norm(scaled, axis=axis, keepdims=True)
        return np.divide(scaled, n, out=np.zeros_like(v), where=n > 0)


def sincos(angle_rad, *, work=None):
    """``(cos, sin)`` of angles, from one tangent of the half angle.

    numpy's float64 sin and cos run an order of magnitude slower than its
    vectorised tangent on the machines fk targets; the half-angle identities
    ``cos = (1 - t^2) / (1 + t^2)``, ``sin = 2 t / (1 + t^2)`` with
    ``t = tan(angle / 2)`` give both from one call, within a few units in the
    last place of 1 (checked in the tests against ``np.sin``/``np.cos``).

    ``work``: scratch of at least three times the angles' size; cos and sin
    are then views of it (valid until its next use). A walk passes one
    buffer to every joint's call: fresh arrays of a chunk's angles cost
    more in page faults than the arithmetic (2-3x the whole call).
    """
    t = np.multiply(angle_rad, 0.5) if work is None else None
    if t is not None and np.ndim(t) == 0:
        t = np.tan(t)
        return (1.0 - t * t) / (1.0 + t * t), (t + t) / (1.0 + t * t)
    if work is None:
        den, cos = np.empty_like(t), np.empty_like(t)
    else:
        shape = np.shape(angle_rad)
        size = int(np.prod(shape))
        t, den, cos = (work[k * size:(k + 1) * size].reshape(shape) for k in range(3))
        np.multiply(angle_rad, 0.5, out=t)
    # (the same operations in the same order either way: the same bits)
    np.tan(t, out=t)
    np.multiply(t, t, out=den)       # t^2
    np.subtract(1.0, den, out=cos)   # 1 - t^2
    den += 1.0                       # 1 + t^2
    cos /= den
    sin = np.add(t, t, out=t)        # 2 t
    sin /= den
    return cos, sin


def _identity(shape) -> np.ndarray:
    m = np.zeros(tuple(shape) + (4, 4))
    m[..., 0, 0] = m[..., 1, 1] = m[..., 2, 2] = m[..., 3, 3] = 1.0
    return m



def identity(shape=()) -> np.ndarray:
    """Identity matrices, shape ``shape + (4, 4)``."""
    return _identity(shape)


def principal_rotation(axis_index: int, angle_rad) -> np.ndarray:
    """Rotation about X (0), Y (1) or Z (2), shape ``angle.shape + (4, 4)``."""
    angle_rad = np.asarray(angle_rad, dtype=np.float64)
    c, s = sincos(angle_rad)
    m = _identity(angle_rad.shape)
    a, b = PLANES[axis_index]
    m[..., a, a] = c
    m[..., b, b] = c
    m[..., a, b] = s
    m[..., b, a] = -s
    return m


def rotation_x(angle_rad) -> np.ndarray:
    """The tutorial's R_x(angle)."""
    return principal_rotation(0, angle_rad)


def rotation_y(angle_rad) -> np.ndarray:
    """The tutorial's R_y(angle)."""
    return principal_rotation(1, angle_rad)


def rotation_z(angle_rad) -> np.ndarray:
    """The tutorial's R_z(angle)."""
    return principal_rotation(2, angle_rad)


def rotation_axis(axis, angle_rad) -> np.ndarray:
    """Rotation by ``angle`` about ``axis`` (shape (..., 3), normalised here).

    ``rotation_axis((1, 0, 0), t) == rotation_x(t)``; like
    D3DXMatrixRotationAxis but in the right-handed sense of ``rotation_x``.
    """
    axis = np.asarray(axis, dtype=np.float64)
    if not np.all(np.isfinite(axis)):
        raise ValueError("rotation axis is not finite")
    if np.any(np.all(axis == 0, axis=-1)):
        raise ValueError("rotation axis has zero length")
    k = unit_vectors(axis)
    angle_rad = np.asarray(angle_rad, dtype=np.float64)
    shape = np.broadcast_shapes(k.shape[:-1], angle_rad.shape)
    k = np.broadcast_to(k, shape + (3,))
    c, s = sincos(np.broadcast_to(angle_rad, shape))
    c = c[..., None, None]
    s = s[..., None, None]
    kx, ky, kz = k[..., 0], k[..., 1], k[..., 2]
    cross = np.zeros(shape + (3, 3))  # [k]x of the column-vector form
    cross[..., 0, 1], cross[..., 0, 2] = -kz, ky
    cross[..., 1, 0], cross[..., 1, 2] = kz, -kx
    cross[..., 2, 0], cross[..., 2, 1] = -ky, kx
    outer = k[..., :, None] * k[..., None, :]
    # Row-vector matrix = transpose of Rodrigues' c I + s [k]x + (1 - c) k k^T.
    r3 = c * np.eye(3) - s * cross + (1.0 - c) * outer
    m = _identity(shape)
    m[..., :3, :3] = r3
    return m


def rotation_euler(order: str, angles_rad) -> np.ndarray:
    """Product of principal rotations in the order applied.

    ``order`` is one to three of "x", "y", "z"; ``angles_rad`` has shape
    ``(..., len(order))``. ``rotation_euler("xyz", (a, b, c)) ==
    rotation_x(a) @ rotation_y(b) @ rotation_z(c)``.
    """
    angles_rad = np.asarray(angles_rad, dtype=np.float64)
    if angles_rad.shape[-1:] != (len(order),):
        raise ValueError(f"Euler order {order!r} needs {len(order)} angles")
    m = principal_rotation(AXIS_INDEX[order[0]], angles_rad[..., 0])
    for i, letter in enumerate(order[1:], start=1):
        m = m @ principal_rotation(AXIS_INDEX[letter], angles_rad[..., i])
    return m


def rotation_yaw_pitch_roll(yaw_rad, pitch_rad, roll_rad) -> np.ndarray:
    """D3DXMatrixRotationYawPitchRoll: ``R_z(roll) @ R_x(pitch) @ R_y(yaw)``."""
    yaw, pitch, roll = np.broadcast_arrays(
        np.asarray(yaw_rad, dtype=np.float64),
        np.asarray(pitch_rad, dtype=np.float64),
        np.asarray(roll_rad, dtype=np.float64),
    )
    return rotation_euler("zxy", np.stack([roll, pitch, yaw], axis=-1))


def translation(offset) -> np.ndarray:
    """The tutorial's T(tx, ty, tz): ``offset`` of shape (..., 3) in row 4."""
    offset = np.asarray(offset, dtype=np.float64)
    m = _identity(offset.shape[:-1])
    m[..., 3, :3] = offset
    return m


def scaling(factors) -> np.ndarray:
    """The tutorial's S(sx, sy, sz): ``factors`` of shape (..., 3)."""
    factors = np.asarray(factors, dtype=np.float64)
    m = _identity(factors.shape[:-1])
    m[..., 0, 0] = factors[..., 0]
    m[..., 1, 1] = factors[..., 1]
    m[..., 2, 2] = factors[..., 2]
    return m


def matrix_from_quat_wxyz(quat_wxyz, normalize: bool = True, *, out=None, work=None) -> np.ndarray:
    """Rotation matrices from quaternions (w, x, y, z), shape (..., 4, 4).

    ``normalize=False`` uses the numbers as given, as USD's GfMatrix does
    (a slightly non-unit quaternion then gives a slightly non-rigid matrix).
    ``out`` (C-contiguous, (..., 4, 4)) receives the matrices; ``work``, at
    least 15 floats per quaternion, is scratch: callers converting many
    chunks pass the same buffers to each, so no chunk allocates memory.
    """
    q = np.asarray(quat_wxyz, dtype=np.float64)
    if normalize:
        norm = vector_norm(q, keepdims=True)
        if np.any(norm == 0):
            raise ValueError("quaternion has zero length")
        q = q / norm if np.all((norm > _SAFE_NORM_RANGE[0]) & (norm < _SAFE_NORM_RANGE[1])) else unit_vectors(q)
    # Every entry is a fixed combination of the ten products of the
    # components and 1, so all matrices come out of one BLAS product
    # (F x 11) @ (11 x 16), already in (..., 4, 4) memory order of q's
    # leading axes (a transposed view of q gives transposed matrices, with
    # this one copy to component-major rows as the only rearrangement).
    lead = q.shape[:-1]
    n = q.size // 4
    if work is None:
        work = np.empty(15 * n)
    components = np.moveaxis(q, -1, 0)
    if not components.flags.c_contiguous:      # (USD's keys are kept component by component)
        components = work[:4 * n].reshape((4,) + lead)
        np.copyto(components, np.moveaxis(q, -1, 0))
    w, x, y, z = components.reshape(4, n)
    products = work[4 * n:15 * n].reshape(11, n)
    for row, (a, b) in enumerate(((w, w), (x, x), (y, y), (z, z), (w, x), (w, y), (w, z),
                                  (x, y), (x, z), (y, z))):
        np.multiply(a, b, out=products[row])
    products[10] = 1.0
    result = np.empty((n, 16)) if out is None else out.reshape(n, 16)
    # In runs of rows small enough that the BLAS stays on one thread: its
    # threads on one skinny product were 2-10x slower here, more so when
    # the machine is busy (the walk's own threads, other processes).
    for start in range(0, n, _QUAT_RUN):
        stop = min(start + _QUAT_RUN, n)
        np.matmul(products[:, start:stop].T, _QUAT_TO_MATRIX, out=result[start:stop])
    return result.reshape(lead + (4, 4))


_QUAT_RUN = 2048


def _quat_to_matrix_table() -> np.ndarray:
    """(11, 16): products (ww, xx, yy, zz, wx, wy, wz, xy, xz, yz, 1) to the
    16 entries of the row-vector rotation matrix (the transpose of the usual
    column-vector one)."""
    k = {name: i for i, name in enumerate(("ww", "xx", "yy", "zz", "wx", "wy", "wz", "xy", "xz", "yz", "1"))}
    entries = {
        0: {"1": 1, "yy": -2, "zz": -2}, 1: {"xy": 2, "wz": 2}, 2: {"xz": 2, "wy": -2},
        4: {"xy": 2, "wz": -2}, 5: {"1": 1, "xx": -2, "zz": -2}, 6: {"yz": 2, "wx": 2},
        8: {"xz": 2, "wy": 2}, 9: {"yz": 2, "wx": -2}, 10: {"1": 1, "xx": -2, "yy": -2},
        15: {"1": 1},
    }
    table = np.zeros((11, 16))
    for cell, terms in entries.items():
        for name, coefficient in terms.items():
            table[k[name], cell] = coefficient
    return table


_QUAT_TO_MATRIX = _quat_to_matrix_table()


def quat_wxyz_from_matrix(matrix) -> np.ndarray:
    """Unit quaternions (w, x, y, z), ``w >= 0``, of the rotation part.

    Scale is divided out of each row first, so a matrix with positive scale
    gives the quaternion of its rotation. Shape ``(..., 4)``.
    """
    m = np.asarray(matrix, dtype=np.float64)[..., :3, :3]
    r = unit_vectors(m)
    # r is the transpose of the column-vector rotation: R_col[i, j] = r[j, i].
    d0, d1, d2 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    a12, a20, a01 = r[..., 1, 2] - r[..., 2, 1], r[..., 2, 0] - r[..., 0, 2], r[..., 0, 1] - r[..., 1, 0]
    s01, s02, s12 = r[..., 0, 1] + r[..., 1, 0], r[..., 0, 2] + r[..., 2, 0], r[..., 1, 2] + r[..., 2, 1]
    # Shepperd's method: divide by the largest of 4w, 4x, 4y, 4z, for stability.
    four = 2.0 * np.sqrt(np.maximum(1.0 + np.stack(
        [d0 + d1 + d2, d0 - d1 - d2, d1 - d0 - d2, d2 - d0 - d1], axis=-1), 0.0))
    pick = np.argmax(four, axis=-1)
    big = np.take_along_axis(four, pick[..., None], axis=-1)[..., 0]
    big = np.where(big > 0, big, 1.0)
    rows = np.stack([
        np.stack([0.25 * big, a12 / big, a20 / big, a01 / big], axis=-1),
        np.stack([a12 / big, 0.25 * big, s01 / big, s02 / big], axis=-1),
        np.stack([a20 / big, s01 / big, 0.25 * big, s12 / big], axis=-1),
        np.stack([a01 / big, s02 / big, s12 / big, 0.25 * big], axis=-1),
    ], axis=-2)
    q = np.take_along_axis(rows, pick[..., None, None], axis=-2)[..., 0, :]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


# Quaternion order: fk holds (w, x, y, z) everywhere; glTF and USD's Vt
# arrays store (x, y, z, w). Files are converted with these two, at the edge.
def wxyz_from_xyzw(q) -> np.ndarray:
    """(..., 4) quaternions (x, y, z, w), as glTF and Vt store them, in fk's (w, x, y, z)."""
    return np.asarray(q)[..., [3, 0, 1, 2]]


def xyzw_from_wxyz(q) -> np.ndarray:
    """(..., 4) quaternions in fk's (w, x, y, z), as glTF and Vt store them (x, y, z, w)."""
    return np.asarray(q)[..., [1, 2, 3, 0]]


def compose_trs(translation, quat_wxyz, scale, normalize: bool = True, *, out=None, work=None) -> np.ndarray:
    """Row-vector ``S @ R @ T`` (glTF's and USD's column-vector ``T * R * S``),
    shape (..., 4, 4); ``out`` and ``work`` as in ``matrix_from_quat_wxyz``."""
    m = matrix_from_quat_wxyz(quat_wxyz, normalize=normalize, out=out, work=work)
    scale = np.asarray(scale, dtype=np.float64)
    if not np.all(scale == 1.0):
        m[..., :3, :3] *= scale[..., :, None]
    m[..., 3, :3] = translation
    return m


def decompose_trs(matrix) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(translation (..., 3), rotation (w, x, y, z) (..., 4), scale (..., 3))
    of row-vector matrices ``S @ R @ T``: the inverse of ``compose_trs`` for
    positive scale without shear (``trs_problem`` says whether a matrix is one)."""
    m = np.asarray(matrix, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        return m[..., 3, :3].copy(), quat_wxyz_from_matrix(m), vector_norm(m[..., :3, :3])


# How far an affine matrix's last column may stray from (0, 0, 0, 1): float32
# sources (glTF's matrices) hold it to about 1e-7; a projective one strays far.
AFFINE_ATOL = 1e-6


def not_affine(matrices) -> np.ndarray:
    """Per row-vector matrix (..., 4, 4), whether its last column (a
    column-vector matrix's last row) is not (0, 0, 0, 1) within AFFINE_ATOL."""
    m = np.asarray(matrices, dtype=np.float64)
    return ~np.all(np.abs(m[..., :, 3] - (0.0, 0.0, 0.0, 1.0)) <= AFFINE_ATOL, axis=-1)


def exactly_affine(matrices) -> np.ndarray:
    """A copy of ``matrices`` with their last column exactly (0, 0, 0, 1):
    what glTF must hold (its validator checks it exactly)."""
    m = np.array(matrices, dtype=np.float64)
    m[..., :, 3] = (0.0, 0.0, 0.0, 1.0)
    return m


def trs_problem(matrix) -> str | None:
    """Why ``matrix`` (..., 4, 4) is not translation, rotation and positive
    scale (so TRS files such as glTF cannot hold it exactly): "overflow",
    "zero scale" or "shear", or None."""
    a = np.asarray(matrix, dtype=np.float64)[..., :3, :3]
    scale = vector_norm(a)
    if not np.all(np.isfinite(scale)):
        return "overflow"
    if np.any(scale <= 0):
        return "zero scale"
    r = unit_vectors(a)
    # float32 sources are orthonormal to about 1e-6 only; real shear is far larger
    if not np.allclose(np.swapaxes(r, -1, -2) @ r, np.eye(3), atol=1e-4) or np.any(np.linalg.det(r) < 0):
        return "shear"
    return None
