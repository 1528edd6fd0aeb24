"""What a URDF robot keeps for its later steps (visual geometry, ``fk info``)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Visual:
    """One ``<visual>`` of a link, as read (sizes checked, nothing built)."""

    link: str
    line: int
    origin: object                   # (4, 4) row-vector transform in the link's frame
    shape: str                       # "box", "cylinder", "sphere" or "mesh"
    size: tuple = ()                 # box: (x, y, z); cylinder: (radius, length); sphere: (radius,)
    filename: str | None = None      # mesh: as written
    scale: tuple = (1.0, 1.0, 1.0)   # mesh
    color: tuple | None = None       # RGBA 0..1


@dataclass
class UrdfJoint:
    """One URDF ``<joint>``: what ``fk info`` lists."""

    name: str
    type: str
    parent: str
    child: str
    line: int
    mimic: dict | None = None        # {"joint", "multiplier", "offset"} (radians or metres)


@dataclass
class UrdfState:
    robot: str
    joints: list = field(default_factory=list)        # UrdfJoint, file order
    visuals: list = field(default_factory=list)       # Visual, file order
    package_paths: dict = field(default_factory=dict) # package name -> folder (--package-path)
    allow_external_assets: bool = False
