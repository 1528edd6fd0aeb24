"""What a BVH file keeps for its later steps: its motion, as an angle set."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class BvhState:
    frames: np.ndarray              # (F, skeleton.n_values): the MOTION rows in fk's value order, radians
    frame_time: float               # seconds per frame (Frame Time:)
    channels: dict = field(default_factory=dict)   # joint name -> its CHANNELS as the file lists them
    end_sites: tuple = ()           # names fk gave the End Sites (<parent>_end)
