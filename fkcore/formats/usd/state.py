"""What a USD stage keeps for its later steps (meshes, blend shapes, ``fk info``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class UsdSkeleton:
    """One Skeleton prim read, and where its joints sit in the scene's skeleton."""

    prim: object                   # the Skeleton prim
    joints: list                   # its joint paths, in its own order
    first: int                     # scene index of its first joint (its joints follow in order)
    bind: np.ndarray | None        # its bindTransforms (J, 4, 4), in its own space
    skel_to_world: np.ndarray      # its world transform at the default time
    to_world: object = None        # times -> (F, 4, 4) of its world transform; None: identity always
    animation_prim: object = None  # the SkelAnimation it is posed from, if any
    animation_span: tuple | None = None                      # (first, last) time code of that animation
    # () -> {blend shape name: Track of its weight}, read when a mesh needs them
    read_blend_shapes: object = None

    def __post_init__(self):
        self._local = {j: i for i, j in enumerate(self.joints)}
        self._blend_shape_tracks = None

    def index(self, joint: str) -> int | None:
        """The scene index of one of its joint paths, or None."""
        local = self._local.get(joint)
        return None if local is None else self.first + local

    @property
    def blend_shape_tracks(self) -> dict:
        """{blend shape name: Track of its weight} of its animation ({} without one)."""
        if self._blend_shape_tracks is None:
            from ... import diagnostics

            with diagnostics.library_output():
                self._blend_shape_tracks = self.read_blend_shapes() if self.read_blend_shapes else {}
        return self._blend_shape_tracks

    def world_at(self, times) -> np.ndarray:
        """(F, 4, 4): its world transform at each of ``times`` (the default time when None)."""
        n = 1 if times is None else len(times)
        if times is not None and self.to_world is not None:
            return np.asarray(self.to_world(np.asarray(times, dtype=np.float64)))
        return np.broadcast_to(self.skel_to_world, (n, 4, 4))


@dataclass
class UsdState:
    stage: object                  # the composed Usd.Stage
    skeletons: list                # the UsdSkeletons read, in stage order (one, or every one of the stage)
    time_codes_per_second: float

    def __post_init__(self):
        # by prim path: a stage of many characters looks one up per mesh
        self._by_path = {str(s.prim.GetPath()): k for k, s in enumerate(self.skeletons)}

    def skeleton_of(self, prim) -> int | None:
        """The index in ``skeletons`` of a Skeleton prim, or None when it was not read."""
        return self._by_path.get(str(prim.GetPath()))


@dataclass
class UsdMeshOrigin:
    # (name, sub-shape index or None, weight) rows of its blend shapes and in-betweens
    blend_shapes: list | None = None
    skeleton: int | None = None    # index in UsdState.skeletons of the skeleton that skins it
