"""What a USD stage keeps for its later steps (meshes, blend shapes, ``fk info``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class UsdState:
    stage: object                  # the composed Usd.Stage
    skeleton_prim: object          # the Skeleton prim read
    bind: np.ndarray | None        # its bindTransforms (J, 4, 4), world space
    skel_to_world: np.ndarray      # its world transform at the default time
    time_codes_per_second: float
    blend_shape_tracks: dict = field(default_factory=dict)   # blend shape name -> Track of its weight
    animation_prim: object = None  # the SkelAnimation it is posed from, if any


@dataclass
class UsdMeshOrigin:
    # (name, sub-shape index or None, weight) rows of its blend shapes and in-betweens
    blend_shapes: list | None = None
