"""Array helpers that numpy has, without what numpy's import for them.

numpy 2's ``np.unique`` asks ``np.ma.is_masked`` of its input, so the first
call in a process imports numpy.ma: about 10 ms, as much as the rest of
``fk pose``'s own start-up beyond numpy. fk only ever needs the sorted
distinct values of a plain array of numbers.
"""

from __future__ import annotations

import numpy as np


def sorted_unique(values) -> np.ndarray:
    """The distinct values of ``values`` (flattened), sorted: what
    ``np.unique`` gives for integers and finite floats (a NaN is not
    equal to itself, so each NaN would be kept)."""
    ordered = np.sort(np.asarray(values).ravel())
    if len(ordered) < 2:
        return ordered
    keep = np.empty(len(ordered), dtype=bool)
    keep[0] = True
    np.not_equal(ordered[1:], ordered[:-1], out=keep[1:])
    return ordered[keep]


def median(values) -> float:
    """``np.median`` of all of ``values`` (NaN if any is NaN), which imports
    numpy.ma at its first call too."""
    ordered = np.sort(np.asarray(values, dtype=np.float64).ravel())
    n = len(ordered)
    if n == 0:
        raise ValueError("the median of no values")
    if np.isnan(ordered[-1]):            # NaN sorts last
        return float("nan")
    mid = n // 2
    # (Python floats: an overflow to inf is silent, as numpy's would not be)
    return float(ordered[mid]) if n % 2 else (float(ordered[mid - 1]) + float(ordered[mid])) / 2
