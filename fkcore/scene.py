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
    times_per_second : units of the file's times in a second: 1 where they
        are seconds (glTF, BVH, angle sets), timeCodesPerSecond for USD,
        whose times are time codes; ``--fps`` counts frames per second
    meters_per_unit : metres per unit of length (USD states it; else from
        ``length_unit``, metres when unknown)
    state : the reading format's own typed record for its later steps
        (meshes, skins, ``fk info``); only that format's package reads it
    """

    skeleton: Skeleton
    source: str
    format: str
    name: str | None = None
    length_unit: str | None = None
    up_axis: str = "y"
    animations: list = field(default_factory=list)
    default_times: object = None
    times_per_second: float = 1.0
    meters_per_unit: float | None = None
    state: object = None

    def __post_init__(self):
        if self.meters_per_unit is None:
            self.meters_per_unit = meters_per(self.length_unit)


METERS_PER_UNIT = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}


def meters_per(length_unit: str | None) -> float:
    """Metres in one ``length_unit``: a name of METERS_PER_UNIT, or "<number> m"
    (as fk writes a unit with no name, from USD's metersPerUnit); metres
    when it is unknown or not given."""
    import math

    if length_unit in METERS_PER_UNIT:
        return METERS_PER_UNIT[length_unit]
    number, _, unit = (length_unit or "").partition(" ")
    try:
        value = float(number)
    except ValueError:
        return 1.0
    return value if unit == "m" and math.isfinite(value) and value > 0 else 1.0
