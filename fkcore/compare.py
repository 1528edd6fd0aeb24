"""Comparing fk's outputs: joint tables, meshes and images, within tolerances.

Each comparator returns a ``Comparison``: equal or not, a one-line summary,
and the worst differences (for tables: by frame and joint). Tolerances are
``|a - b| <= atol + rtol * |b|`` for numbers and, for images, a per-pixel
threshold with a fraction of pixels allowed to fail (as OpenImageIO's idiff).
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .files import read_input

TABLE_SUFFIXES = (".csv", ".tsv", ".json", ".jsonl", ".ndjson")
MESH_SUFFIXES = (".glb", ".gltf", ".obj", ".ply", ".stl", ".usda", ".usdc", ".usdz")
IMAGE_SUFFIXES = (".png", ".gif", ".jpg", ".jpeg", ".tif", ".tiff", ".exr")
DEFAULT_ATOL, DEFAULT_RTOL = 1e-9, 1e-9
DEFAULT_PIXEL_THRESHOLD, DEFAULT_FAIL_FRACTION = 2.0 / 255, 0.0


@dataclass
class Comparison:
    equal: bool
    summary: str
    worst: list = field(default_factory=list)     # [{"frame", "joint", "column", "a", "b", "error"}] or similar

    def as_dict(self) -> dict:
        return {"equal": self.equal, "summary": self.summary, "worst": self.worst}


def kind_of(path) -> str:
    suffix = Path(str(path)).suffix.lower()
    for kind, suffixes in (("table", TABLE_SUFFIXES), ("mesh", MESH_SUFFIXES), ("image", IMAGE_SUFFIXES)):
        if suffix in suffixes:
            return kind
    raise InputError(f"cannot compare {suffix or 'a file without extension'!r} files "
                     "(tables .csv .tsv .json .jsonl, meshes .glb .obj .ply .stl .usd*, images .png ...)", str(path))


def compare(a, b, *, atol=DEFAULT_ATOL, rtol=DEFAULT_RTOL, pixel_threshold=DEFAULT_PIXEL_THRESHOLD,
            fail_fraction=DEFAULT_FAIL_FRACTION, worst=5) -> Comparison:
    ka, kb = kind_of(a), kind_of(b)
    if ka != kb:
        raise InputError(f"is a {ka}, and {b} is a {kb}: nothing to compare", str(a))
    if ka == "table":
        return compare_tables(read_table(a), read_table(b), atol, rtol, worst)
    if ka == "mesh":
        return compare_meshes(a, b, atol, rtol, worst)
    return compare_images(a, b, pixel_threshold, fail_fraction)


# -- tables -------------------------------------------------------------------------

def read_table(path) -> dict:
    """{(frame, joint): {column: value}} of a joint table (CSV, TSV, JSON, JSON Lines)."""
    source = str(path)
    text = read_input(path, max_bytes=4 << 30, what="a joint table").decode("utf-8-sig", errors="replace")
    suffix = Path(source).suffix.lower()
    rows: dict = {}
    try:
        if suffix in (".csv", ".tsv"):
            reader = csv.DictReader(io.StringIO(text), delimiter="\t" if suffix == ".tsv" else ",")
            for row in reader:
                rows[(int(row["frame"]), row["joint"])] = {k: v for k, v in row.items() if k not in ("frame", "joint")}
        elif suffix == ".json":
            doc = json.loads(text)
            for fr in doc["frames"]:
                for j, name in enumerate(doc["joints"]):
                    cells = dict(zip("xyz", fr["positions"][j]))
                    for key, cols in (("quat_wxyz", ("qw", "qx", "qy", "qz")),
                                      ("matrices", [f"m{r}{c}" for r in range(4) for c in range(4)])):
                        if key in fr:
                            cells.update(zip(cols, fr[key][j]))
                    if "time" in fr:
                        cells["time"] = fr["time"]
                    rows[(int(fr["frame"]), name)] = cells
        else:
            for line in text.splitlines():
                if line.strip():
                    obj = json.loads(line)
                    rows[(int(obj.pop("frame")), obj.pop("joint"))] = obj
    except (KeyError, ValueError, TypeError) as err:
        raise InputError(f"not a joint table ({type(err).__name__}: {err})", source) from None
    if not rows:
        raise InputError("the table has no rows", source)
    return rows


def compare_tables(a: dict, b: dict, atol, rtol, worst=5) -> Comparison:
    only_a, only_b = sorted(set(a) - set(b)), sorted(set(b) - set(a))
    if only_a or only_b:
        first = (only_a or only_b)[0]
        side = "first" if only_a else "second"
        return Comparison(False, f"rows differ: {len(only_a)} only in the first table, {len(only_b)} only in the "
                                 f"second (e.g. frame {first[0]}, joint {first[1]!r} in the {side})")
    keys = sorted(a)
    columns = [c for c in a[keys[0]] if c in b[keys[0]] and _is_number(a[keys[0]][c])]
    va = np.array([[float(a[k][c]) for c in columns] for k in keys])
    vb = np.array([[float(b[k][c]) for c in columns] for k in keys])
    error = np.abs(va - vb)
    bad = error > atol + rtol * np.abs(vb)
    text_cols = [c for c in a[keys[0]] if c not in columns and c in b[keys[0]]]
    text_diff = [(k, c) for k in keys for c in text_cols if str(a[k][c]) != str(b[k][c])]
    order = np.argsort(-error, axis=None)[:worst]
    worst_rows = [{"frame": keys[i][0], "joint": keys[i][1], "column": columns[c], "a": float(va[i, c]),
                   "b": float(vb[i, c]), "error": float(error[i, c])}
                  for i, c in (np.unravel_index(o, error.shape) for o in order) if error.size]
    n_bad = int(bad.sum())
    if n_bad == 0 and not text_diff:
        biggest = float(error.max()) if error.size else 0.0
        return Comparison(True, f"tables equal within atol {atol:g}, rtol {rtol:g}: {len(keys)} rows, "
                                f"largest difference {biggest:.3g}", worst_rows)
    summary = (f"tables differ: {n_bad} of {bad.size} values beyond atol {atol:g}, rtol {rtol:g}"
               + (f", {len(text_diff)} text cells differ" if text_diff else ""))
    if worst_rows:
        w = worst_rows[0]
        summary += f"; worst: frame {w['frame']}, joint {w['joint']!r}, {w['column']}: {w['a']!r} vs {w['b']!r}"
    return Comparison(False, summary, worst_rows)


def _is_number(value) -> bool:
    try:
        float(value)
        return value != ""
    except (TypeError, ValueError):
        return False


# -- meshes ----------------------------------------------------------------------

def read_mesh(path) -> tuple[np.ndarray, int]:
    """(vertices (V, 3) in file order, face count) of a mesh file; several
    meshes in one file follow one another."""
    source = str(path)
    if not Path(source).is_file():
        raise InputError("no such file", source)
    suffix = Path(source).suffix.lower()
    if suffix.startswith(".usd"):
        from pxr import Usd, UsdGeom

        stage = Usd.Stage.Open(source)
        meshes = [UsdGeom.Mesh(p) for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
        if not meshes:
            raise InputError("has no Mesh prims", source)
        points = [np.array(m.GetPointsAttr().Get(), dtype=np.float64) for m in meshes]
        return np.concatenate(points), sum(len(m.GetFaceVertexCountsAttr().Get() or []) for m in meshes)
    import trimesh

    try:
        loaded = trimesh.load(source, process=False)
    except Exception as err:  # trimesh raises many kinds
        raise InputError(f"cannot read the mesh: {err}", source) from None
    geoms = list(loaded.geometry.values()) if hasattr(loaded, "geometry") else [loaded]
    return (np.concatenate([np.asarray(g.vertices, dtype=np.float64) for g in geoms]),
            sum(len(g.faces) for g in geoms))


def compare_meshes(a, b, atol, rtol, worst=5) -> Comparison:
    va, fa = read_mesh(a)
    vb, fb = read_mesh(b)
    if va.shape != vb.shape or fa != fb:
        return Comparison(False, f"meshes differ in size: {len(va)} vertices, {fa} faces against "
                                 f"{len(vb)} vertices, {fb} faces")
    distance = np.linalg.norm(va - vb, axis=1)
    limit = atol + rtol * np.linalg.norm(vb, axis=1)
    n_bad = int((distance > limit).sum())
    order = np.argsort(-distance)[:worst]
    worst_rows = [{"vertex": int(i), "distance": float(distance[i])} for i in order]
    biggest = float(distance.max()) if len(distance) else 0.0
    if n_bad:
        return Comparison(False, f"meshes differ: {n_bad} of {len(va)} vertices move more than the tolerance "
                                 f"(worst: vertex {int(order[0])}, {biggest:.3g})", worst_rows)
    return Comparison(True, f"meshes equal: {len(va)} vertices, {fa} faces, largest distance {biggest:.3g}",
                      worst_rows)


# -- images ------------------------------------------------------------------------

def compare_images(a, b, pixel_threshold, fail_fraction) -> Comparison:
    import OpenImageIO as oiio

    bufs = []
    for path in (a, b):
        if not Path(str(path)).is_file():
            raise InputError("no such file", str(path))
        buf = oiio.ImageBuf(str(path))
        if buf.has_error:
            raise InputError(f"cannot read the image: {buf.geterror()}", str(path))
        bufs.append(buf)
    sa, sb = bufs[0].spec(), bufs[1].spec()
    if (sa.width, sa.height, sa.nchannels) != (sb.width, sb.height, sb.nchannels):
        return Comparison(False, f"images differ in size: {sa.width}x{sa.height}x{sa.nchannels} against "
                                 f"{sb.width}x{sb.height}x{sb.nchannels}")
    result = oiio.ImageBufAlgo.compare(bufs[0], bufs[1], pixel_threshold, pixel_threshold)
    total = sa.width * sa.height
    fraction = result.nfail / total
    worst = [{"x": int(result.maxx), "y": int(result.maxy), "channel": int(result.maxc), "error": float(result.maxerror)}]
    text = (f"{result.nfail} of {total} pixels ({fraction:.2%}) differ by more than {pixel_threshold:.3g}; "
            f"largest {result.maxerror:.3g} at ({result.maxx}, {result.maxy})")
    if fraction > fail_fraction:
        return Comparison(False, "images differ: " + text, worst)
    return Comparison(True, "images equal within tolerance: " + text, worst)
