"""What a JSON hierarchy keeps for its later steps (link geometry, writing it back)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class JsonState:
    geometry: dict = field(default_factory=dict)    # joint name -> its shapes, as written
    angle_scale: float = math.pi / 180.0             # radians per unit of the file's angles
