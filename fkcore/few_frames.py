"""The few-frames drive of forward kinematics: a handful of numpy calls,
whatever the number of joints.

For one pose, numpy's cost is per call, not per number, so this drive makes
the number of calls independent of the skeleton's size:

* **Local matrices in one product.** A joint's motion is at most three
  rotation factors and a translation, ``F0 @ F1 @ F2 @ T`` (first applied
  first), and every rotation factor, about a principal or an arbitrary axis,
  is ``P0 + cos(t) P1 + sin(t) P2`` with constant matrices (Rodrigues).
  Multiplied out with the rest transform, a joint's local matrix is a sum of
  the monomials ``t0[a] t1[b] t2[c]`` (each ``t`` being ``(1, cos, sin)`` of
  its factor's angle) times constant matrices, plus each translation value
  times a constant row: one batched product over joints of (monomials and
  translation values) @ (constants), the constants built once per skeleton.
  An arbitrary axis costs the same as a principal one.
* **Composition by pointer jumping.** Every joint holds the product of the
  local matrices from itself up to (not including) an ancestor; each step
  multiplies on that ancestor's product and jumps to its ancestor, so all
  joints are composed in ceil(log2(depth)) batched matmuls instead of one
  matmul per joint.

Products are associated differently from the walk of the matrix stack, so
this drive may differ from the others in the last place; it is
deterministic.
"""

from __future__ import annotations

import numpy as np

from functools import lru_cache

from . import transforms
from .skeleton import Skeleton


def _factor_basis(rotate, slot_axes: list) -> None:
    """Append to ``slot_axes`` the (P0, P1, P2) of each rotation factor of
    ``rotate`` (a channel's ``rotate``), first applied first."""
    if rotate == "ypr":
        letters = "zxy"                    # R_z(roll) R_x(pitch) R_y(yaw)
    elif isinstance(rotate, tuple):
        slot_axes.append(_axis_basis(tuple(float(c) for c in rotate)))
        return
    else:
        letters = rotate or ""
    for letter in letters:
        slot_axes.append(_axis_basis(_UNIT_AXES[transforms.AXIS_INDEX[letter]]))


_UNIT_AXES = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@lru_cache(maxsize=4096)     # skeletons share a few axes: opening a file builds each once
def _axis_basis(axis: tuple) -> np.ndarray:
    """(3, 4, 4): the row-vector rotation about unit ``axis`` by t is
    ``P0 + cos(t) P1 + sin(t) P2`` (the transpose of Rodrigues' formula).
    Read-only: it is cached."""
    u = np.array(axis, dtype=np.float64)
    outer = np.outer(u, u)
    basis = np.zeros((3, 4, 4))
    basis[0, :3, :3] = outer
    basis[0, 3, 3] = 1.0
    basis[1, :3, :3] = np.eye(3) - outer
    skew = np.zeros((3, 3))
    skew[0, 1], skew[0, 2], skew[1, 2] = u[2], -u[1], u[0]
    basis[2, :3, :3] = skew - skew.T
    basis.flags.writeable = False
    return basis


_EMPTY_SLOT = np.stack([np.eye(4), np.zeros((4, 4)), np.zeros((4, 4))])


class FewFramesProgram:
    """What the few-frames drive derives from one skeleton (built once).

    Features of a frame, one row: ``[1, cos of every angle, sin of every
    angle, every value]``; ``slot_feature`` (J, S, 3 + T) picks each
    joint's ``(1, cos, sin)`` per rotation slot (an unused slot picks 1s:
    its P1 and P2 are zero), the last slot also its translation values (or
    1s, with zero constants). ``constants`` (J, M, 16) multiplies the M
    monomials of those picks into local matrices.
    """

    def __init__(self, skeleton: Skeleton):
        n_joints = skeleton.n_joints
        self.n_joints = n_joints
        self.angle_values = np.flatnonzero(skeleton.value_is_angle)
        n_angles = len(self.angle_values)
        angle_column = np.cumsum(skeleton.value_is_angle) - 1
        cos0, sin0, value0 = 1, 1 + n_angles, 1 + 2 * n_angles
        bases: list[list[np.ndarray]] = []
        slot_feature: list[list[tuple[int, int, int]]] = []
        moves: list[list[tuple[int, np.ndarray]]] = []
        for j, ch in enumerate(skeleton.channels):
            start = int(skeleton.value_start[j])
            axes: list[np.ndarray] = []
            _factor_basis(ch.rotate, axes)
            if ch.rotate == "ypr":
                values = [start + 2, start + 1, start]
            else:
                values = list(range(start, start + len(axes)))
            bases.append(axes)
            slot_feature.append([(0, cos0 + angle_column[v], sin0 + angle_column[v]) for v in values])
            first = start + ch.rotation_count
            if isinstance(ch.translate, tuple):
                moves.append([(first, np.array(ch.translate, dtype=np.float64))])
            elif ch.translate:
                moves.append([(first + i, _UNIT_AXES[transforms.AXIS_INDEX[c]]) for i, c in enumerate(ch.translate)])
            else:
                moves.append([])
        self.n_slots = max(1, max(len(b) for b in bases))
        n_moves = max(len(m) for m in moves)
        # The last slot's picks also take the translation values: monomials
        # (1, ..., 1, value) carry them, all others with a value are zero.
        last = 3 + n_moves
        self.slot_feature = np.zeros((n_joints, self.n_slots, last), dtype=np.intp)
        n_mono = 3 ** (self.n_slots - 1) * last
        rotations = np.empty((n_joints, self.n_slots, 3, 4, 4))
        rotations[:] = _EMPTY_SLOT
        translation = np.zeros((n_joints, n_moves, 4, 4))
        for j in range(n_joints):
            for k, picks in enumerate(slot_feature[j]):
                self.slot_feature[j, k, :3] = picks
            if bases[j]:
                rotations[j, :len(bases[j])] = bases[j]
            for k, (value, direction) in enumerate(moves[j]):
                self.slot_feature[j, -1, 3 + k] = value0 + value
                translation[j, k, 3, :3] = direction            # T(t d) adds t d to row 4
        # Every monomial's matrix, all joints at once: the product of one
        # basis matrix per slot (a translation's comes out as its row alone
        # with the 1s of the rotations, zero with any cos or sin: R @ T adds
        # t d to row 4 whatever R).
        products = np.broadcast_to(np.eye(4), (n_joints, 1, 4, 4))
        for k in range(self.n_slots):
            basis = rotations[:, k] if k < self.n_slots - 1 else np.concatenate([rotations[:, k], translation], axis=1)
            products = (products[:, :, None] @ basis[:, None]).reshape(n_joints, -1, 4, 4)
        motion = products                                    # each monomial's constant, before the rest
        self.n_mono = n_mono
        rest = skeleton.rest_local
        # Motion @ Rest for every constant: the rest transform folded in once.
        self.constants = (motion @ rest[:, None]).reshape(n_joints, n_mono, 16)
        self.motion_constants = motion.reshape(n_joints, n_mono, 16)
        self.steps = jumps(skeleton.parents)

    def features(self, values: np.ndarray) -> np.ndarray:
        """(F, J, M): each joint's monomials, translation values among them."""
        n_frames = values.shape[0]
        angles = values[:, self.angle_values]
        row = np.concatenate([np.ones((n_frames, 1)), np.cos(angles), np.sin(angles), values], axis=1)
        picked = row[:, self.slot_feature]                                   # (F, J, S, 3 + T)
        last = self.n_slots - 1
        product = picked[:, :, 0, :None if last == 0 else 3]
        for k in range(1, self.n_slots):
            factor = picked[:, :, k, :None if k == last else 3]
            product = (product[..., :, None] * factor[:, :, None, :]).reshape(n_frames, self.n_joints, -1)
        return product

    def local(self, values: np.ndarray, base_local=None) -> np.ndarray:
        """Every joint's local matrix, (F, J, 4, 4); ``base_local`` maps a
        joint to its animated (F, 4, 4) matrices, which replace its rest."""
        features = self.features(values)
        local = np.matmul(features[:, :, None, :], self.constants).reshape(values.shape[0], self.n_joints, 4, 4)
        for j in base_local or ():
            motion = np.matmul(features[:, j, None, :], self.motion_constants[j]).reshape(-1, 4, 4)
            local[:, j] = motion @ base_local[j]
        return local

    def compose(self, local: np.ndarray) -> np.ndarray:
        """World matrices (F, J, 4, 4) from local ones, in place."""
        return compose_by_jumps(self.steps, local)


def compose_by_jumps(steps: list, local: np.ndarray) -> np.ndarray:
    """World matrices (F, J, 4, 4) from local ones, in place, by the
    pointer jumping ``steps`` (``jumps``): after step k each joint holds
    the product up to its 2**k-th ancestor."""
    world = local
    for joints, ancestors in steps:
        world[:, joints] = world[:, joints] @ world[:, ancestors]
    return world


def jumps(parents: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Pointer jumping's steps: (joints, their current ancestors) for the
    joints that still have one, then every ancestor jumps to its own."""
    ancestor = np.asarray(parents, dtype=np.intp).copy()
    steps = []
    while True:
        joints = np.flatnonzero(ancestor >= 0)
        if not len(joints):
            return steps
        steps.append((joints, ancestor[joints].copy()))
        ancestor[joints] = ancestor[ancestor[joints]]       # past a root: -1
