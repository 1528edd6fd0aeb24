"""A comparison's result, and the tolerance test tables and meshes share."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Comparison:
    equal: bool
    summary: str
    worst: list = field(default_factory=list)     # [{"frame", "joint", "column", "a", "b", "error"}] or similar

    def as_dict(self) -> dict:
        return {"equal": self.equal, "summary": self.summary, "worst": self.worst}


def beyond_tolerance(va, vb, scale, atol, rtol, finite=None) -> tuple[np.ndarray, np.ndarray]:
    """(which values differ, their errors for ranking). Equal means
    identical (an infinity equals itself, and only itself) or, where both
    values are finite (``finite``, default: va and vb are), within atol +
    rtol * scale, the scale capped at the largest double (an infinite
    expected value never makes the tolerance infinite); NaN is never equal
    to anything, and ranks as the worst error."""
    with np.errstate(invalid="ignore", over="ignore"):
        if finite is None:
            finite = np.isfinite(va) & np.isfinite(vb)
        error = np.abs(va - vb)
        tolerance = atol + rtol * np.minimum(np.where(np.isnan(scale), np.inf, scale), np.finfo(np.float64).max)
        equal = (va == vb) | (finite & (error <= tolerance))
    error = np.where(equal & ~np.isfinite(error), 0.0, error)
    error = np.where(np.isnan(error), np.inf, error)
    return ~equal, error
