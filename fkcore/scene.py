"""``Scene``: what every reader returns, whatever the file format."""

from __future__ import annotations

from dataclasses import dataclass, field

from .skeleton import Skeleton


@dataclass
class Scene:
    """A hierarchy as read from one file.

    skeleton : the joints, parents first
    source : the file it came from
    format : the reader's name ("json", ...)
    name : the hierarchy's own name, if it has one
    length_unit : the unit of offsets and positions, if the file states one
    up_axis : "x", "y" or "z": the file's up direction (for plots)
    animations : the file's animations (``fkcore.animation.Animation``)
    default_times : times to pose when none are asked for (USD: the stage's
        time codes when it has an animation), or None for the rest pose
    metadata : what a format keeps for its own later steps (meshes, skins)
    """

    skeleton: Skeleton
    source: str
    format: str
    name: str | None = None
    length_unit: str | None = None
    up_axis: str = "y"
    animations: list = field(default_factory=list)
    default_times: object = None
    metadata: dict = field(default_factory=dict)
