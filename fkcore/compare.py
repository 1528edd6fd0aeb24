"""Comparing fk's outputs: joint tables, meshes and images, within tolerances.

Each comparator returns a ``Comparison``: equal or not, a one-line summary,
and the worst differences (for tables: by frame and joint). Tolerances are
``|a - b| <= atol + rtol * |b|`` for numbers and, for images, a per-pixel
threshold with a fraction of pixels allowed to fail (as OpenImageIO's idiff).

Values that are not finite are equal only when identical: inf equals inf,
-inf equals -inf, NaN equals nothing (not even NaN). The tolerance holds
between finite values only, so an infinity in the expected file (B) cannot
widen it to accept anything. CSV and TSV tables may hold ``inf``, ``-inf``
and ``nan`` cells (compared so); JSON and JSON Lines tables hold finite
numbers only: JSON has no infinity, and a number too large for a double
(``1e400``) is bad input naming its place, not read as infinity. A mesh
whose faces use a vertex it does not have is bad input.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import diagnostics, limits
from .errors import InputError
from .files import checked_file, read_input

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


# -- tables -------------------------------------------------------------------------

# Columns fk writes as numbers: a cell of one that is not a number is a broken table.
NUMERIC_COLUMNS = frozenset(["x", "y", "z", "time", "node", "qw", "qx", "qy", "qz",
                             *(f"m{r}{c}" for r in range(4) for c in range(4))])


def read_table(path) -> dict:
    """{(frame, joint): {column: value}} of a joint table (CSV, TSV, JSON,
    JSON Lines); every row has the same columns, numbers are floats. A table
    that is not one (ragged rows, a frame that is not a whole number, a
    repeated row, text in a numeric column, no rows) is an InputError naming
    the row."""
    source = str(path)
    data = read_input(path, max_bytes=4 << 30, what="a joint table")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise InputError(f"not UTF-8 text (byte {err.start})", source) from None
    suffix = Path(source).suffix.lower()
    if suffix in (".csv", ".tsv"):
        rows = _csv_rows(text, "\t" if suffix == ".tsv" else ",", source)
    elif suffix == ".json":
        rows = _json_table_rows(text, source)
    else:
        rows = _jsonl_rows(text, source)
    if not rows:
        raise InputError("the table has no rows", source)
    return rows


def _add_row(rows: dict, where: dict, frame, joint, cells: dict, where_text: str, source: str,
             finite: bool = False) -> None:
    """Put one row in ``rows``, refusing a (frame, joint) seen before (and,
    when ``finite``, as for JSON, a number that is not finite)."""
    if isinstance(frame, bool) or not isinstance(frame, int):
        raise InputError(f"{where_text}: frame {frame!r} is not a whole number", source)
    if not isinstance(joint, str):
        raise InputError(f"{where_text}: joint {joint!r} is not a name", source)
    key = (frame, joint)
    if key in rows:
        raise InputError(f"{where_text}: frame {frame}, joint {joint!r} is in the table twice "
                         f"(first at {where[key]})", source)
    for column in NUMERIC_COLUMNS.intersection(cells):
        value = cells[column]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{where_text}: column {column!r} holds {_shown(value)}, not a number", source)
        try:
            cells[column] = float(value)
        except OverflowError:
            cells[column] = math.inf
        if finite and not math.isfinite(cells[column]):
            raise InputError(f"{where_text}: column {column!r} holds a number too large for a double "
                             "(it overflows to infinity; JSON has no infinity)", source)
    rows[key] = cells
    where[key] = where_text
    limits.check("elements", len(rows) * (len(cells) + 2), "table cells", source)


def _csv_rows(text: str, delimiter: str, source: str) -> dict:
    reader = csv.reader(io.StringIO(text, newline=""), delimiter=delimiter)
    rows, where = {}, {}
    try:
        header = next(reader, None)
        if header is None:
            raise InputError("the table is empty", source)
        _check_header(header, source)
        frame_at, joint_at = header.index("frame"), header.index("joint")
        for fields in reader:
            line = f"row {reader.line_num}"
            if not fields:
                continue
            if len(fields) != len(header):
                raise InputError(f"{line} has {len(fields)} fields, the header {len(header)}", source)
            cells = {}
            for name, value in zip(header, fields):
                cells[name] = _csv_number(value) if name in NUMERIC_COLUMNS else value
            frame = _whole_number(cells.pop("frame"))
            joint = cells.pop("joint")
            _add_row(rows, where, frame, joint, cells, line, source)
    except csv.Error as err:
        raise InputError(f"row {reader.line_num}: not CSV ({err})", source) from None
    del frame_at, joint_at
    return rows


def _check_header(header: list[str], source: str) -> None:
    for needed in ("frame", "joint"):
        if needed not in header:
            raise InputError(f"the header has no {needed!r} column (not a joint table)", source)
    seen = set()
    for name in header:
        if name == "" or name in seen:
            raise InputError(f"the header has {'an empty' if name == '' else 'a repeated'} column name "
                             f"{name!r}", source)
        seen.add(name)


def _csv_number(text: str):
    """A CSV cell as a float, or the text itself when it is not a number."""
    try:
        return float(text)
    except ValueError:
        return text


def _whole_number(value):
    if isinstance(value, str):
        try:
            return int(value)
        except ValueError:
            return value
    return value


def _shown(value) -> str:
    from .jsontext import shown

    return shown(value)


def _load_json(text: str, source: str, where: str = ""):
    """A JSON document of a table: not JSON, NaN or Infinity (JSON has
    neither), nesting too deep and keys given twice in one object are
    InputErrors, led by ``where`` ("line 3: ")."""
    from . import jsontext

    try:
        return jsontext.parse(text, None, object_pairs_hook=jsontext.no_duplicate_keys)
    except InputError as err:
        message = err.message.replace("invalid JSON: ", "not JSON: ", 1)
        raise InputError(f"{where}{message}", source) from None


def _json_table_rows(text: str, source: str) -> dict:
    doc = _load_json(text, source)
    if not isinstance(doc, dict) or not isinstance(doc.get("frames"), list) or not isinstance(doc.get("joints"), list):
        raise InputError("not an fk joint table (a JSON object with 'joints' and 'frames' lists)", source)
    joints = doc["joints"]
    rows, where = {}, {}
    for k, fr in enumerate(doc["frames"]):
        here = f"frames[{k}]"
        if not isinstance(fr, dict):
            raise InputError(f"{here} is not an object", source)
        blocks = {"positions": list("xyz")}
        for key, cols in (("quat_wxyz", ["qw", "qx", "qy", "qz"]),
                          ("matrices", [f"m{r}{c}" for r in range(4) for c in range(4)])):
            if key in fr:
                blocks[key] = cols
        for key, cols in blocks.items():
            block = fr.get(key)
            if not isinstance(block, list) or len(block) != len(joints) or any(
                    not isinstance(v, list) or len(v) != len(cols) for v in block):
                raise InputError(f"{here}: {key!r} must hold {len(joints)} lists of {len(cols)} numbers", source)
        for j, name in enumerate(joints):
            cells = {}
            for key, cols in blocks.items():
                cells.update(zip(cols, fr[key][j]))
            if "time" in fr:
                cells["time"] = fr["time"]
            _add_row(rows, where, fr.get("frame"), name, cells, f"{here} joint {j}", source, finite=True)
    return rows


def _jsonl_rows(text: str, source: str) -> dict:
    rows, where, columns = {}, {}, None
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        here = f"line {n}"
        obj = _load_json(line, source, f"{here}: ")
        if not isinstance(obj, dict) or "frame" not in obj or "joint" not in obj:
            raise InputError(f"{here}: not a table row (an object with 'frame' and 'joint')", source)
        if columns is None:
            columns = (set(obj), n)
        elif set(obj) != columns[0]:
            raise InputError(f"{here}: its keys differ from line {columns[1]}'s "
                             f"({', '.join(sorted(set(obj) ^ columns[0]))})", source)
        frame, joint = obj.pop("frame"), obj.pop("joint")
        _add_row(rows, where, frame, joint, obj, here, source, finite=True)
    return rows


def compare_tables(a: dict, b: dict, atol, rtol, worst=5, sources=("first table", "second table")) -> Comparison:
    only_a, only_b = sorted(set(a) - set(b)), sorted(set(b) - set(a))
    if only_a or only_b:
        first = (only_a or only_b)[0]
        side = "first" if only_a else "second"
        return Comparison(False, f"rows differ: {len(only_a)} only in the first table, {len(only_b)} only in the "
                                 f"second (e.g. frame {first[0]}, joint {first[1]!r} in the {side})")
    keys = sorted(a)
    shared = [c for c in a[keys[0]] if c in b[keys[0]]]
    columns = [c for c in shared if all(_is_number(t[k][c]) for t in (a, b) for k in keys)]
    if not columns:
        raise InputError(f"shares no numeric column with {sources[1]}", sources[0])
    va = np.array([[float(a[k][c]) for c in columns] for k in keys], dtype=np.float64)
    vb = np.array([[float(b[k][c]) for c in columns] for k in keys], dtype=np.float64)
    with np.errstate(invalid="ignore"):
        bad, error = _beyond_tolerance(va, vb, np.abs(vb), atol, rtol)
    text_cols = [c for c in shared if c not in columns]
    text_diff = [(k, c) for k in keys for c in text_cols if str(a[k][c]) != str(b[k][c])]
    order = np.argsort(-error, axis=None, kind="stable")[:worst]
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
    if worst_rows and n_bad:
        w = worst_rows[0]
        summary += f"; worst: frame {w['frame']}, joint {w['joint']!r}, {w['column']}: {w['a']!r} vs {w['b']!r}"
    elif text_diff:
        (frame, joint), column = text_diff[0]
        summary += f"; first: frame {frame}, joint {joint!r}, {column}: {a[(frame, joint)][column]!r} vs " \
                   f"{b[(frame, joint)][column]!r}"
    return Comparison(False, summary, worst_rows)


def _beyond_tolerance(va, vb, scale, atol, rtol, finite=None) -> tuple[np.ndarray, np.ndarray]:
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


def _is_number(value) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, (int, float)):
        return True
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
        raise InputError("no such file" if not Path(source).exists() else "is not a file", source)
    suffix = Path(source).suffix.lower()
    if suffix.startswith(".usd"):
        return _read_usd_mesh(source)
    return _read_trimesh(source, suffix)


def _read_usd_mesh(source: str) -> tuple[np.ndarray, int]:
    from pxr import UsdGeom

    from .formats.usd import numeric_array, open_stage

    with diagnostics.library_output():
        stage = open_stage(source, source)
        meshes = [UsdGeom.Mesh(p) for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
        if not meshes:
            raise InputError("has no Mesh prims", source)
        points, faces, total = [], 0, 0
        for mesh in meshes:
            what = f"mesh {mesh.GetPath()}: points"
            value = mesh.GetPointsAttr().Get()
            if value is None:
                raise InputError(f"{what} are missing", source)
            total += len(value)
            limits.check("elements", total, "vertices", source)
            points.append(numeric_array(value, (3,), what, source))
            indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
            _check_face_indices(indices, len(value), f"mesh {mesh.GetPath()}: faceVertexIndices", source)
            faces += len(mesh.GetFaceVertexCountsAttr().Get() or [])
    return np.concatenate(points), faces


def _read_trimesh(source: str, suffix: str) -> tuple[np.ndarray, int]:
    import trimesh

    data = read_input(source, what="a mesh")
    resolver = _confined_resolver(Path(source).resolve().parent, source)
    try:
        with diagnostics.library_output():
            loaded = trimesh.load(io.BytesIO(data), file_type=suffix.lstrip("."), process=False, resolver=resolver)
    except InputError:
        raise
    except Exception as err:  # trimesh raises many kinds  # noqa: BLE001
        raise InputError(f"cannot read the mesh: {type(err).__name__}: {' '.join(str(err).split())[:200]}",
                         source) from None
    geoms = list(loaded.geometry.values()) if hasattr(loaded, "geometry") else [loaded]
    if not all(hasattr(g, "vertices") and hasattr(g, "faces") for g in geoms):
        raise InputError("holds geometry that is not a triangle mesh", source)
    limits.check("elements", sum(len(g.vertices) for g in geoms), "vertices", source)
    for k, g in enumerate(geoms):
        _check_face_indices(np.asarray(g.faces, dtype=np.int64), len(g.vertices),
                            f"mesh {k + 1}: faces" if len(geoms) > 1 else "faces", source)
    vertices = [np.asarray(g.vertices, dtype=np.float64).reshape(-1, 3) for g in geoms]
    if not vertices:
        raise InputError("has no meshes", source)
    return np.concatenate(vertices), sum(len(g.faces) for g in geoms)


def _check_face_indices(indices: np.ndarray, n_vertices: int, what: str, source: str) -> None:
    """Refuse faces that use a vertex the mesh does not have (a PLY face
    ``3 0 1 99999`` of a 3-vertex mesh): the mesh is broken, and comparing
    its vertices alone would call it equal."""
    if not indices.size:
        return
    bad = (indices < 0) | (indices >= n_vertices)
    if bad.any():
        at = np.unravel_index(int(np.argmax(bad)), indices.shape)
        place = f"face {at[0]}" if indices.ndim == 2 else f"index {at[0]}"
        raise InputError(f"{what}: {place} uses vertex {int(indices[at])}, but the mesh has "
                         f"{n_vertices:,} vertices (0 to {n_vertices - 1:,})", source)


def _confined_resolver(folder: Path, source: str):
    """A trimesh resolver that reads only files inside ``folder`` (a glTF's
    buffers, an OBJ's materials): ``..``, absolute paths and symlinks out are
    refused, as fk's own glTF reader refuses them."""
    from trimesh.resolvers import Resolver

    class Confined(Resolver):
        def __init__(self):
            pass

        def get(self, name):
            target = (folder / str(name).strip()).resolve()
            if folder not in target.parents:
                raise InputError(f"refers to {name!r}, outside its folder", source)
            return read_input(target, what="a file the mesh refers to")

        def write(self, name, data):
            raise InputError("trimesh tried to write beside the mesh", source)

        def namespaced(self, namespace):
            return self

        def keys(self):
            return []

    return Confined()


def compare_meshes(a, b, atol, rtol, worst=5) -> Comparison:
    va, fa = read_mesh(a)
    vb, fb = read_mesh(b)
    if va.shape != vb.shape or fa != fb:
        return Comparison(False, f"meshes differ in size: {len(va)} vertices, {fa} faces against "
                                 f"{len(vb)} vertices, {fb} faces")
    with np.errstate(invalid="ignore", over="ignore"):
        distance = np.linalg.norm(va - vb, axis=1)
        scale = np.linalg.norm(vb, axis=1)
    same = np.all(va == vb, axis=1)       # identical vertices (infinite ones too) are equal
    finite = np.all(np.isfinite(va), axis=1) & np.all(np.isfinite(vb), axis=1)
    bad, distance = _beyond_tolerance(np.where(same, 0.0, distance), np.zeros_like(distance), scale, atol, rtol,
                                      finite=finite | same)
    n_bad = int(bad.sum())
    order = np.argsort(-distance, kind="stable")[:worst]
    worst_rows = [{"vertex": int(i), "distance": float(distance[i])} for i in order]
    biggest = float(distance.max()) if len(distance) else 0.0
    if n_bad:
        return Comparison(False, f"meshes differ: {n_bad} of {len(va)} vertices move more than the tolerance "
                                 f"(worst: vertex {int(order[0])}, {biggest:.3g})", worst_rows)
    return Comparison(True, f"meshes equal: {len(va)} vertices, {fa} faces, largest distance {biggest:.3g}",
                      worst_rows)


# -- images ------------------------------------------------------------------------

def read_image(path):
    """An OpenImageIO ImageBuf with its pixels read, or an InputError naming
    the file: missing, not a regular file, too large, not an image, or broken
    (a truncated PNG is bad input, not a difference). What libpng prints on
    the way is kept off stderr."""
    import OpenImageIO as oiio

    source = str(path)
    checked_file(source, "image file", source)
    with diagnostics.library_output():
        buf = oiio.ImageBuf(source)
        spec = buf.spec() if not buf.has_error else None
        if spec is not None and not buf.has_error:
            limits.check("elements", spec.width * spec.height * max(spec.depth, 1) * spec.nchannels,
                         "pixel values", source)
            buf.read(0, 0, True)
        error = buf.geterror() if buf.has_error else ""
        oiio.geterror()                     # clear what the failed read left behind
    if error or spec is None or spec.width * spec.height == 0:
        reason = " ".join(error.split())[:200] or "no pixels"
        raise InputError(f"cannot read the image: {reason}", source)
    return buf


def compare_images(a, b, pixel_threshold, fail_fraction) -> Comparison:
    import OpenImageIO as oiio

    bufs = [read_image(a), read_image(b)]
    sa, sb = bufs[0].spec(), bufs[1].spec()
    if (sa.width, sa.height, sa.nchannels) != (sb.width, sb.height, sb.nchannels):
        return Comparison(False, f"images differ in size: {sa.width}x{sa.height}x{sa.nchannels} against "
                                 f"{sb.width}x{sb.height}x{sb.nchannels}")
    with diagnostics.library_output():
        result = oiio.ImageBufAlgo.compare(bufs[0], bufs[1], pixel_threshold, pixel_threshold)
    total = sa.width * sa.height
    # OpenImageIO counts a NaN pixel as passing (NaN > threshold is false)
    nfail = int(result.nfail) + _nan_pixels_passed(bufs, pixel_threshold)
    fraction = nfail / total
    worst = [{"x": int(result.maxx), "y": int(result.maxy), "channel": int(result.maxc), "error": float(result.maxerror)}]
    text = (f"{nfail} of {total} pixels ({fraction:.2%}) differ by more than {pixel_threshold:.3g}; "
            f"largest {result.maxerror:.3g} at ({result.maxx}, {result.maxy})")
    if fraction > fail_fraction or nfail > int(result.nfail):
        return Comparison(False, "images differ: " + text, worst)
    return Comparison(True, "images equal within tolerance: " + text, worst)


def _nan_pixels_passed(bufs, threshold) -> int:
    """Pixels with a NaN channel in either float image that OpenImageIO did
    not already fail on another channel: NaN is never equal to anything."""
    import OpenImageIO as oiio

    if not any(buf.spec().format.basetype in (oiio.FLOAT, oiio.HALF, oiio.DOUBLE) for buf in bufs):
        return 0
    pa, pb = (np.asarray(buf.get_pixels(oiio.FLOAT), dtype=np.float64) for buf in bufs)
    nan = np.any(np.isnan(pa) | np.isnan(pb), axis=-1)
    with np.errstate(invalid="ignore"):
        failed = np.any(np.abs(pa - pb) > threshold, axis=-1)
    return int(np.count_nonzero(nan & ~failed))
