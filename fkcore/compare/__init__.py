"""Comparing fk's outputs: joint tables, meshes and images, within tolerances.

Each comparator returns a ``Comparison``: equal or not, a one-line summary,
and the worst differences (for tables: by frame and joint). Tolerances are
``|a - b| <= atol + rtol * |b|`` for numbers and, for images, a per-pixel
threshold with a fraction of pixels allowed to fail (as OpenImageIO's idiff).

Values that are not finite are equal only when identical: inf equals inf,
-inf equals -inf, NaN equals nothing (not even NaN). The tolerance holds
between finite values only, so an infinity in the expected file (B) cannot
widen it to accept anything.

``compare`` picks the comparator by the files' extensions (``kind_of``):
``tables`` (read and compared by frame and joint), ``meshes`` (vertex by
vertex) and ``images`` (pixel by pixel, read with ``fkcore.images``).
"""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import InputError
from ..formats import suffixes as format_suffixes
from .comparison import Comparison
from .images import compare_images
from .meshes import compare_meshes, read_mesh
from .tables import compare_tables, read_table

__all__ = ["DEFAULT_ATOL", "DEFAULT_FAIL_FRACTION", "DEFAULT_PIXEL_THRESHOLD", "DEFAULT_RTOL", "Comparison",
           "compare", "compare_images", "compare_meshes", "compare_tables", "kind_of", "read_mesh", "read_table",
           "tolerance_problem"]

TABLE_SUFFIXES = (".csv", ".tsv", ".json", ".jsonl", ".ndjson", ".parquet")
MESH_SUFFIXES = format_suffixes("meshes")          # what fk mesh writes
IMAGE_SUFFIXES = (".png", ".gif", ".jpg", ".jpeg", ".tif", ".tiff", ".exr")
DEFAULT_ATOL, DEFAULT_RTOL = 1e-9, 1e-9
DEFAULT_PIXEL_THRESHOLD, DEFAULT_FAIL_FRACTION = 2.0 / 255, 0.0


def kind_of(path) -> str:
    suffix = Path(str(path)).suffix.lower()
    for kind, suffixes in (("table", TABLE_SUFFIXES), ("mesh", MESH_SUFFIXES), ("image", IMAGE_SUFFIXES)):
        if suffix in suffixes:
            return kind
    if str(path) == "-":
        raise InputError("fk diff compares two files, not stdin: write the output to a file first "
                         "(fk pose ... -o new.csv)", "-")
    raise InputError(f"cannot compare {repr(suffix) + ' files' if suffix else 'a file without an extension'} "
                     "(tables .csv .tsv .json .jsonl .parquet, meshes .glb .obj .ply .stl .usd*, images .png ...)", str(path))


def compare(a, b, *, atol=DEFAULT_ATOL, rtol=DEFAULT_RTOL, pixel_threshold=DEFAULT_PIXEL_THRESHOLD,
            fail_fraction=DEFAULT_FAIL_FRACTION, worst=5) -> Comparison:
    tolerances = {"atol": atol, "rtol": rtol, "threshold": pixel_threshold, "fail_fraction": fail_fraction}
    for name, value in tolerances.items():
        problem = tolerance_problem(name, value)
        if problem:
            raise InputError(problem, f"--{name.replace('_', '-')}")
    ka, kb = kind_of(a), kind_of(b)
    if ka != kb:
        raise InputError(f"is {_a(ka)}, and {b} is {_a(kb)}: nothing to compare", str(a))
    if ka == "table":
        return compare_tables(read_table(a), read_table(b), atol, rtol, worst, sources=(str(a), str(b)))
    if ka == "mesh":
        return compare_meshes(a, b, atol, rtol, worst)
    return compare_images(a, b, pixel_threshold, fail_fraction)


def _a(kind: str) -> str:
    """``kind`` with its article: 'a table', 'a mesh', 'an image'."""
    return f"{'an' if kind[0] in 'aeiou' else 'a'} {kind}"


def tolerance_problem(name: str, value) -> str | None:
    """What is wrong with a tolerance (atol, rtol, threshold, fail_fraction),
    or None: it must be a finite number of at least 0 (at most 1 for
    fail_fraction). A NaN tolerance would let every comparison pass."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"{name} must be a number, got {type(value).__name__} {value!r}"
    if not math.isfinite(value) or value < 0 or (name == "fail_fraction" and value > 1):
        wanted = "a number from 0 to 1" if name == "fail_fraction" else "a finite number of at least 0"
        return f"{name} must be {wanted}, got {value!r}"
    return None

