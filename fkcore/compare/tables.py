"""Joint tables compared row by row: reading fk's tables (CSV, TSV, JSON,
JSON Lines), and comparing two by frame and joint over every numeric column
both share.

CSV and TSV tables may hold ``inf``, ``-inf`` and ``nan`` cells (compared
so); JSON and JSON Lines tables hold finite numbers only: JSON has no
infinity, and a number too large for a double (``1e400``) is bad input
naming its place, not read as infinity.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from .. import limits
from ..errors import InputError
from ..files import read_input
from .comparison import Comparison, beyond_tolerance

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
    from ..jsontext import shown

    return shown(value)


def _load_json(text: str, source: str, where: str = ""):
    """A JSON document of a table: not JSON, NaN or Infinity (JSON has
    neither), nesting too deep and keys given twice in one object are
    InputErrors, led by ``where`` ("line 3: ")."""
    from .. import jsontext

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
        bad, error = beyond_tolerance(va, vb, np.abs(vb), atol, rtol)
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
