"""``MatrixStack``: the tutorial's ID3DXMatrixStack, batched over frames.

Every entry holds N 4x4 float64 matrices, one per frame, so one depth-first
walk of a joint tree poses all frames at once. The vocabulary and the
multiplication order are the tutorial's (Fig.12), in row vectors:

* ``op(...)`` multiplies on the right: ``top = top @ M``;
* ``op_local(...)`` multiplies on the left: ``top = M @ top``;
* ``push()`` duplicates the top, ``pop()`` discards it (never the last entry).

Angles are radians, as D3DX takes them. A parameter may be a scalar (the same
for every frame) or an array of shape (N,) (one value per frame); matrices may
be (4, 4) or (N, 4, 4).

Implementation notes, for the next engineer:

* Entries are (N, 4, 4) arrays whose memory is usually laid out element-major
  ("structure of arrays", shape (4, 4, N) underneath), so that an in-place
  rotation touches two contiguous rows of N values per matrix element instead
  of N tiny matrices: principal rotations and translations cost a handful of
  vectorised multiply-adds over frames.
* ``push`` does not copy: the new top shares the array below it, and the first
  operation that changes a shared top copies it (copy-on-write). ``top()``
  hands out a read-only view and marks the top shared for the same reason.
* A walk that keeps every joint's matrices has the top stored in its own
  result array (``keep_top_in``, ``multiply_local_into``), so nothing is
  copied out afterwards.
* While every matrix put on the stack is affine (last column 0, 0, 0, 1), the
  stack knows it and skips the constant column.
"""

from __future__ import annotations

import numpy as np

from . import transforms
from .errors import StackUnderflowError

# Below this many frames, numpy's per-call overhead dominates and a batched
# matmul of small matrices beats element-wise arithmetic over frames.
SMALL_BATCH = 64

_UNIT_AXES = {(1.0, 0.0, 0.0): 0, (0.0, 1.0, 0.0): 1, (0.0, 0.0, 1.0): 2}


def _empty_soa(n: int) -> np.ndarray:
    """An uninitialised (n, 4, 4) array with element-major memory."""
    return np.empty((4, 4, n)).transpose(2, 0, 1)


def _is_affine(m: np.ndarray) -> bool:
    col = m[..., :, 3]
    return bool(np.all(col[..., :3] == 0.0) and np.all(col[..., 3] == 1.0))


class MatrixStack:
    """A stack of batched 4x4 matrices; starts with one identity entry.

    Parameters
    ----------
    n_frames : int
        N, the number of matrices every entry holds.
    """

    def __init__(self, n_frames: int = 1):
        if int(n_frames) < 1:
            raise ValueError("a matrix stack needs at least one frame")
        self._n = int(n_frames)
        self._entries: list[np.ndarray] = [transforms.identity((self._n,))]
        self._shared: list[bool] = [False]
        self._affine: list[bool] = [True]
        self._work: np.ndarray | None = None

    # -- inspection --------------------------------------------------------
    @property
    def n_frames(self) -> int:
        return self._n

    def __len__(self) -> int:
        return len(self._entries)

    def top(self) -> np.ndarray:
        """The top entry, shape (N, 4, 4), read-only (copy it to change it)."""
        view = self._entries[-1].view()
        view.flags.writeable = False
        self._shared[-1] = True
        return view

    # -- stack discipline --------------------------------------------------
    def push(self) -> None:
        """Duplicate the top entry (ID3DXMatrixStack::Push)."""
        self._entries.append(self._entries[-1])
        self._shared[-1] = True
        self._shared.append(True)
        self._affine.append(self._affine[-1])

    def pop(self) -> None:
        """Discard the top entry (ID3DXMatrixStack::Pop)."""
        if len(self._entries) == 1:
            raise StackUnderflowError("pop would remove the last entry of the matrix stack")
        self._entries.pop()
        self._shared.pop()
        self._affine.pop()

    def load_identity(self) -> None:
        self._set_top(transforms.identity((self._n,)), affine=True)

    def load_matrix(self, matrix) -> None:
        m = self._batched(matrix)
        self._set_top(np.array(m, dtype=np.float64), affine=_is_affine(m))

    # -- general products --------------------------------------------------
    def multiply(self, matrix) -> None:
        """``top = top @ M`` (ID3DXMatrixStack::MultMatrix)."""
        self._product(matrix, local=False)

    def multiply_local(self, matrix) -> None:
        """``top = M @ top`` (ID3DXMatrixStack::MultMatrixLocal)."""
        self._product(matrix, local=True)

    # -- translation ----------------------------------------------------------
    def translate(self, x, y, z) -> None:
        """``top = top @ T(x, y, z)``."""
        t = [self._param(v) for v in (x, y, z)]
        top = self._writable_top()
        rows = slice(3, 4) if self._affine[-1] else slice(0, 4)
        w = top[:, rows, 3]  # (N, rows): the w column scales the offset
        for k in range(3):
            top[:, rows, k] += w * (t[k][:, None] if np.ndim(t[k]) else t[k])

    def translate_local(self, x, y, z) -> None:
        """``top = T(x, y, z) @ top``: row 4 gains x*row1 + y*row2 + z*row3."""
        t = [self._param(v) for v in (x, y, z)]
        soa = self._writable_top().transpose(1, 2, 0)
        cols = 3 if self._affine[-1] else 4
        if all(np.ndim(v) == 0 for v in t):
            if t[0] or t[1] or t[2]:
                soa[3, :cols] += np.tensordot(np.array(t, dtype=np.float64), soa[:3, :cols], axes=1)
        else:
            for k in range(3):
                soa[3, :cols] += soa[k, :cols] * t[k]

    # -- rotation -------------------------------------------------------------
    def rotate_axis(self, axis, angle_rad) -> None:
        """``top = top @ R(axis, angle)`` (D3DX RotateAxis)."""
        self._rotate_axis(axis, angle_rad, local=False)

    def rotate_axis_local(self, axis, angle_rad) -> None:
        """``top = R(axis, angle) @ top`` (D3DX RotateAxisLocal)."""
        self._rotate_axis(axis, angle_rad, local=True)

    def rotate_yaw_pitch_roll(self, yaw_rad, pitch_rad, roll_rad) -> None:
        """``top = top @ R_z(roll) @ R_x(pitch) @ R_y(yaw)``."""
        for axis, angle in ((2, roll_rad), (0, pitch_rad), (1, yaw_rad)):
            self.rotate_principal(axis, *transforms.sincos(self._param(angle)), local=False)

    def rotate_yaw_pitch_roll_local(self, yaw_rad, pitch_rad, roll_rad) -> None:
        """``top = R_z(roll) @ R_x(pitch) @ R_y(yaw) @ top``."""
        for axis, angle in ((1, yaw_rad), (0, pitch_rad), (2, roll_rad)):
            self.rotate_principal(axis, *transforms.sincos(self._param(angle)), local=True)

    def rotate_principal(self, axis_index: int, cos, sin, *, local: bool) -> None:
        """Rotate about X (0), Y (1) or Z (2), given the angle's cos and sin.

        The fast path under every rotation: two rows (local) or two columns
        of the top change, see ``transforms.PLANES``.
        """
        a, b = transforms.PLANES[axis_index]
        top = self._writable_top()
        soa = top.transpose(1, 2, 0)
        if local:
            cols = 3 if self._affine[-1] else 4
            ea, eb = soa[a, :cols], soa[b, :cols]
        else:
            ea, eb = soa[:, a], soa[:, b]
        sa, sb = self._scratch(ea.shape)
        np.multiply(ea, sin, out=sa)
        np.multiply(eb, sin, out=sb)
        ea *= cos
        eb *= cos
        if local:      # (R E)[a] = c Ea + s Eb,  (R E)[b] = c Eb - s Ea
            ea += sb
            eb -= sa
        else:          # (E R)[:, a] = c Ea - s Eb,  (E R)[:, b] = c Eb + s Ea
            ea -= sb
            eb += sa

    # -- scale -----------------------------------------------------------------
    def scale(self, x, y, z) -> None:
        """``top = top @ S(x, y, z)``: column k scales by factor k."""
        top = self._writable_top()
        for k, v in enumerate((x, y, z)):
            v = self._param(v)
            top[:, :, k] *= v[:, None] if np.ndim(v) else v

    def scale_local(self, x, y, z) -> None:
        """``top = S(x, y, z) @ top``: row k scales by factor k."""
        top = self._writable_top()
        for k, v in enumerate((x, y, z)):
            v = self._param(v)
            top[:, k, :] *= v[:, None] if np.ndim(v) else v

    # -- the top in the caller's array ----------------------------------------
    # For a walk that keeps every joint's matrices (``fkcore.kinematics``):
    # each joint's top is computed in the slice of the result that returns it.
    def keep_top_in(self, out: np.ndarray) -> None:
        """Store the top in ``out``, shape (N, 4, 4), from now on: it is copied
        there unless it is there already, and later operations on this entry
        change ``out`` in place (until ``push`` or ``top`` shares it). An
        element-major ``out`` keeps the in-place operations fast."""
        if self._entries[-1] is not out:
            out[...] = self._entries[-1]
            self._entries[-1] = out       # affine stays as it was
            self._shared[-1] = False

    def multiply_local_into(self, affine: np.ndarray, out: np.ndarray) -> None:
        """``top = M @ top``, computed into ``out``, which then stores the top
        as ``keep_top_in`` does.

        The per-joint step of a walk, so nothing is checked: ``affine`` must be
        a float64 (N, 4, 4) array whose last column is (0, 0, 0, 1), and
        ``out`` a float64 (N, 4, 4) array that overlaps neither it nor the top.
        """
        np.matmul(affine, self._entries[-1], out=out)
        self._entries[-1] = out       # inline: once per joint per call
        self._shared[-1] = False      # (and affine stays as it was)

    def multiply_local_constant_into(self, matrix: np.ndarray, out: np.ndarray) -> None:
        """``top = M @ top`` for one constant (4, 4) ``M``, computed into
        ``out``, which then stores the top as ``keep_top_in`` does.

        Over element-major entries this is four matrix products (4x4 by 4xN,
        one per column of the tops; three when both are affine) straight
        into ``out``: no copy and no
        allocation, and none of the threading a BLAS gives one large product
        (which two walks on two threads would oversubscribe). ``out``: an
        element-major float64 (N, 4, 4) array that overlaps neither ``M`` nor
        the top.
        """
        tops, outs = self._entries[-1].transpose(2, 1, 0), out.transpose(2, 1, 0)
        columns = 3 if self._affine[-1] and matrix[:, 3].tolist() == [0.0, 0.0, 0.0, 1.0] else 4
        if columns == 3:
            # Affine by affine: the last column is M's own (0, 0, 0, 1), so
            # three of the four products suffice (the same bits in the rest).
            outs[3] = matrix[:, 3:]
        else:
            self._affine[-1] = False
        if self._n == 1:
            # One frame: the BLAS would take its matrix-vector product, whose
            # sums round otherwise; a frame must come out the same in any
            # chunk of frames (--split-frames, blocks, threads).
            pair = np.zeros((columns, 4, 2))
            pair[..., :1] = tops[:columns]
            outs[:columns] = np.matmul(matrix, pair)[..., :1]
        else:
            np.matmul(matrix, tops[:columns], out=outs[:columns])
        self._entries[-1] = out
        self._shared[-1] = False

    def translate_local_into(self, offset, out: np.ndarray) -> None:
        """``top = T(offset) @ top`` for one constant offset (3 numbers),
        computed into ``out`` (as ``multiply_local_constant_into``): the first
        three rows are copied, the fourth gains ``x row1 + y row2 + z row3``
        with only the offset's non-zero terms, so a zero offset keeps the
        position exact under rows that overflowed."""
        top = self._entries[-1].transpose(1, 2, 0)
        dst = out.transpose(1, 2, 0)
        np.copyto(dst[:3], top[:3])
        terms = [(float(t), k) for k, t in enumerate(offset) if t != 0.0]
        if terms:
            t, k = terms[0]
            row = np.multiply(top[k], t, out=dst[3])
            if len(terms) > 1:
                term, _ = self._scratch(row.shape)      # (no fresh array per joint: page faults)
                for t, k in terms[1:]:
                    row += np.multiply(top[k], t, out=term)
            row += top[3]
        else:
            np.copyto(dst[3], top[3])
        self._entries[-1] = out
        self._shared[-1] = False

    # -- internals -------------------------------------------------------------
    def _param(self, value):
        """A scalar float, or a float64 array of shape (N,)."""
        arr = np.asarray(value, dtype=np.float64)
        if arr.ndim == 0:
            return float(arr)
        if arr.shape != (self._n,):
            raise ValueError(f"expected a scalar or shape ({self._n},), got {arr.shape}")
        return arr

    def _batched(self, matrix) -> np.ndarray:
        m = np.asarray(matrix, dtype=np.float64)
        if m.shape == (4, 4):
            return np.broadcast_to(m, (self._n, 4, 4))
        if m.shape != (self._n, 4, 4):
            raise ValueError(f"expected a (4, 4) or ({self._n}, 4, 4) matrix, got {m.shape}")
        return m

    def _scratch(self, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Two reusable work arrays of ``shape`` (rows, N): no allocation per op."""
        size = shape[0] * shape[1]
        if self._work is None or self._work.shape[1] < size:
            self._work = np.empty((2, 4 * self._n))
        return self._work[0, :size].reshape(shape), self._work[1, :size].reshape(shape)

    def _set_top(self, array: np.ndarray, *, affine: bool) -> None:
        self._entries[-1] = array
        self._shared[-1] = False
        self._affine[-1] = affine

    def _writable_top(self) -> np.ndarray:
        if self._shared[-1]:
            self._detach(_empty_soa(self._n))
        return self._entries[-1]

    def _detach(self, out: np.ndarray) -> None:
        """Make the top a private copy stored in ``out`` (shape (N, 4, 4))."""
        out[...] = self._entries[-1]
        self._set_top(out, affine=self._affine[-1])

    def _product(self, matrix, *, local: bool) -> None:
        m = np.asarray(matrix, dtype=np.float64)
        if m.shape != (4, 4):
            m = self._batched(m)
        top = self._entries[-1]
        affine = self._affine[-1] and _is_affine(m)
        if m.shape == (4, 4):
            # One constant matrix for all frames: a single BLAS product over
            # the element-major layout.
            soa = top.transpose(1, 2, 0)
            if local:
                result = np.tensordot(m, soa, axes=1)                      # (4, 4, N)
            else:
                result = np.tensordot(soa, m, axes=([1], [0])).transpose(0, 2, 1)
            self._set_top(result.transpose(2, 0, 1), affine=affine)
            return
        # Per-frame matrices: numpy's batched matmul beats an einsum over the
        # element-major layout here.
        result = np.matmul(m, top) if local else np.matmul(top, m)
        self._set_top(result, affine=affine)

    def _rotate_axis(self, axis, angle_rad, *, local: bool) -> None:
        axis = np.asarray(axis, dtype=np.float64)
        if axis.shape != (3,):
            raise ValueError("rotation axis must be a 3-vector")
        norm = float(np.linalg.norm(axis))
        if norm == 0.0 or not np.isfinite(norm):
            raise ValueError("rotation axis must be finite and non-zero")
        unit = tuple(float(v) for v in axis / norm)
        angle = self._param(angle_rad)
        principal = _UNIT_AXES.get(unit)
        if principal is None:
            negated = _UNIT_AXES.get(tuple(-v for v in unit))
            if negated is not None:
                principal, angle = negated, -angle
        if principal is not None:
            self.rotate_principal(principal, *transforms.sincos(angle), local=local)
            return
        r = transforms.rotation_axis(axis, np.broadcast_to(angle, (self._n,)))
        self._product(r, local=local)
