"""The figure a plot draws: the joints that bones join, as a skeleton of
their own (names, parents, children), and their positions.

A file's transform-only nodes (a glTF scene root, an armature node, the
skinned mesh's own node) place the skeleton but are no part of it: drawn,
they would be bones to nowhere (a "third leg" to the scene's origin). The
format says which joints are bones (``Format.bone_joints``); the others are
left out of the plot, its fit and its automatic view.
"""

from __future__ import annotations

import numpy as np


class Figure:
    """A skeleton's drawn joints: ``joints`` (K,) their indices in the
    skeleton, parents first; ``names``, ``parents`` (K,) (-1: no drawn
    ancestor) and ``children`` among them, as ``fkcore.Skeleton`` has."""

    def __init__(self, skeleton, joints=None):
        every = skeleton.parents
        self.joints = np.arange(skeleton.n_joints) if joints is None else np.array(sorted(joints), dtype=np.int64)
        place = {int(j): k for k, j in enumerate(self.joints)}
        # each joint's nearest drawn ancestor, parents first (the skeleton's
        # order), from its parent's: one step a joint, where walking up from
        # each was quadratic in a comb of undrawn nodes
        nearest = [-1] * len(every)
        for j, p in enumerate(every.tolist()):
            nearest[j] = -1 if p < 0 else p if p in place else nearest[p]
        parents = [place[nearest[j]] if nearest[j] >= 0 else -1 for j in self.joints.tolist()]
        self.names = [skeleton.names[j] for j in self.joints.tolist()]
        self.parents = np.array(parents, dtype=np.int64)
        kids: list[list[int]] = [[] for _ in self.names]
        for k, p in enumerate(parents):
            if p >= 0:
                kids[p].append(k)
        self.children = tuple(tuple(k) for k in kids)

    @property
    def n_joints(self) -> int:
        return len(self.names)

    def end_effectors(self) -> tuple[int, ...]:
        return tuple(k for k in range(self.n_joints) if not self.children[k])

    def positions(self, positions: np.ndarray) -> np.ndarray:
        """(F, K, 3) of the drawn joints, from (F, J, 3) of all."""
        return np.ascontiguousarray(positions[:, self.joints])

    def index(self, joints) -> list[int]:
        """The drawn joints' places (K) of skeleton joints."""
        place = {int(j): k for k, j in enumerate(self.joints)}
        return [place[int(j)] for j in joints]
