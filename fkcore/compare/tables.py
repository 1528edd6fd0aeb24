"""Joint tables compared row by row: reading fk's tables (CSV, TSV, JSON,
JSON Lines, Parquet), and comparing two by frame and joint over every numeric column
both share.

CSV and TSV tables may hold ``inf``, ``-inf`` and ``nan`` cells (compared
so); JSON and JSON Lines tables hold finite numbers only: JSON has no
infinity, and a number too large for a double (``1e400``) is bad input
naming its place, not read as infinity.

A table is kept by column (``Table``): a float64 array per numeric column,
an int64 array of frames and of joint codes, a list per text column. A row
of Python dicts took some 30 bytes of memory per byte of CSV (3.5 GB and a
minute for fk pose's 100,000 humanoid frames); columns take about what the
file does. Rows are checked a batch at a time, in one array operation per
column; a batch that fails is read again row by row, so the error names the
first bad row in the file and says what the row-by-row reader said.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from .. import jsontext, limits
from ..errors import InputError
from ..files import read_input
from .comparison import Comparison, beyond_tolerance

# Columns fk writes as numbers: a cell of one that is not a number is a broken table.
NUMERIC_COLUMNS = frozenset(["x", "y", "z", "time", "node", "qw", "qx", "qy", "qz",
                             *(f"m{r}{c}" for r in range(4) for c in range(4))])

# Rows checked and stored at once: large enough for array operations to
# pay, small enough that a batch's Python lists stay a few MB.
BATCH_ROWS = 16384
# CSV tables from this size are read by Arrow where they plainly can be
# (arrow_tables): pyarrow's import (~70 ms) is then a fraction of the read.
ARROW_TABLE_BYTES = 2_000_000

_INT64 = np.iinfo(np.int64)


class Table:
    """A joint table by column. Row r is frame ``frames[r]`` of joint
    ``names[codes[r]]``; ``values[c]`` holds column c's cells (a float64
    array for fk's numeric columns, else a list of the cells as read), for
    the columns other than frame and joint, in the file's order."""

    __slots__ = ("frames", "codes", "names", "columns", "values")

    def __init__(self, frames, codes, names, columns, values):
        self.frames, self.codes, self.names, self.columns, self.values = frames, codes, names, columns, values

    def __len__(self) -> int:
        return len(self.frames)


def read_table(path) -> Table:
    """The joint table in ``path`` (CSV, TSV, JSON, JSON Lines, Parquet); every row
    has the same columns, numeric columns hold floats. A table that is not
    one (ragged rows, a frame that is not a whole number, a repeated row,
    text in a numeric column, no rows) is an InputError naming the row."""
    source = str(path)
    data = read_input(path, max_bytes=4 << 30, what="a joint table")
    suffix = Path(source).suffix.lower()
    if suffix == ".parquet":
        from .arrow_tables import parquet_table

        table = parquet_table(data, source)
        if not len(table):
            raise InputError("the table has no rows", source)
        return table
    csv_like = suffix in (".csv", ".tsv")
    try:
        # (a CSV table is read as a stream of lines; ASCII needs no decoding to be UTF-8)
        text = None if csv_like and data.isascii() else data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise InputError(f"not UTF-8 text (byte {err.start})", source) from None
    if csv_like:
        del text
        table = _csv_table(data, "\t" if suffix == ".tsv" else ",", source)
    elif suffix == ".json":
        table = _json_table(text, source)
    else:
        table = _jsonl_table(text, source)
    if table is None or not len(table):
        raise InputError("the table has no rows", source)
    return table


# -- building a table a batch of rows at a time -----------------------------------------------------------------

class _Builder:
    """Checks and stores batches of rows. A batch is given as lists: its
    frames, its joints and each column's cells. Rows are numbered from 0 in
    the file's order; ``place(number)`` says where one is ("row 12", "line
    3", ...), for messages.

    ``json``: cells as JSON parsed them (numbers must be int or float and
    finite; frames int); else CSV text (numbers parsed with float(), frames
    with int())."""

    def __init__(self, columns: list[str], source: str, place, json: bool):
        self.columns, self.source, self.place, self.json = columns, source, place, json
        self.numeric = [c in NUMERIC_COLUMNS for c in columns]
        self.frames: list[np.ndarray] = []
        self.codes: list[np.ndarray] = []
        self.values: dict[str, list] = {c: [] for c in columns}
        self.names: dict[str, int] = {}
        self.count = 0
        # the bound the row-by-row reader kept: rows x (columns + frame and joint) cells
        self.width = len(columns) + 2
        self.limit = limits.LIMITS.elements
        self.allowed = self.limit // self.width

    def add(self, frames: list, joints: list, cells: list) -> None:
        over = self.count + len(frames) > self.allowed
        if over:                                        # the rows up to the one that goes over
            keep = self.allowed - self.count + 1
            frames, joints, cells = frames[:keep], joints[:keep], [c[:keep] for c in cells]
        batch = self._checked(frames, joints, cells)
        if batch is None:
            self._raise_first_error(frames, joints, cells)
        frame_array, codes, columns = batch
        self.frames.append(frame_array)
        self.codes.append(codes)
        for name, column in zip(self.columns, columns):
            self.values[name].append(column)
        self.count += len(frames)
        if over:
            self.raise_repeat()
            raise limits.over("elements", self.count * self.width, "table cells", self.source)

    # -- batches given a row or a frame at a time (the JSON layouts)
    def new_batch(self) -> tuple[list, list, list]:
        """Empty (frames, joints, each column's cells) lists to fill."""
        return [], [], [[] for _ in self.columns]

    def add_if_full(self, batch) -> tuple[list, list, list]:
        """Store ``batch`` once it holds BATCH_ROWS rows; the batch to fill next."""
        if len(batch[0]) < BATCH_ROWS:
            return batch
        self.add(*batch)
        return self.new_batch()

    def finish(self, batch) -> Table | None:
        """Store what ``batch`` holds; the table (None: no rows)."""
        if batch[0]:
            self.add(*batch)
        return self.table()

    def table(self) -> Table | None:
        if not self.count:
            return None
        self.raise_repeat()
        values = {}
        for name, numeric in zip(self.columns, self.numeric):
            parts = self.values[name]
            values[name] = np.concatenate(parts) if numeric else [v for part in parts for v in part]
        return Table(np.concatenate(self.frames), np.concatenate(self.codes), list(self.names),
                     list(self.columns), values)

    # -- the batch in array operations: None when any row needs a closer look
    def _checked(self, frames, joints, cells):
        frame_array = self._frames(frames)
        if frame_array is None or set(map(type, joints)) - {str}:
            return None
        columns = []
        for column, numeric in zip(cells, self.numeric):
            if numeric:
                column = self._numbers(column)
                if column is None:
                    return None
            columns.append(column)
        names = self.names
        for name in dict.fromkeys(joints):        # new names coded in the order they come
            names.setdefault(name, len(names))
        codes = np.fromiter(map(names.__getitem__, joints), dtype=np.int64, count=len(joints))
        return frame_array, codes, columns

    def _frames(self, frames) -> np.ndarray | None:
        try:
            if self.json:
                if set(map(type, frames)) - {int}:
                    return None
                return np.array(frames, dtype=np.int64)
            return np.fromiter(map(int, frames), dtype=np.int64, count=len(frames))
        except (ValueError, OverflowError):
            return None

    def _numbers(self, column) -> np.ndarray | None:
        try:
            if self.json:
                if set(map(type, column)) - {int, float}:
                    return None
                values = np.array(column, dtype=np.float64)
                return values if np.isfinite(values).all() else None
            return np.fromiter(map(float, column), dtype=np.float64, count=len(column))
        except (ValueError, OverflowError):
            return None

    # -- a batch that failed, row by row as the file has them
    def _raise_first_error(self, frames, joints, cells) -> None:
        for i in range(len(frames)):
            frame = _whole_number(frames[i]) if not self.json else frames[i]
            problem = None
            if isinstance(frame, bool) or not isinstance(frame, int):
                problem = f"frame {frame!r} is not a whole number"
            elif not _INT64.min <= frame <= _INT64.max:
                problem = f"frame {frame} is beyond what fk compares (a 64-bit integer)"
            elif not isinstance(joints[i], str):
                problem = f"joint {joints[i]!r} is not a name"
            if problem:
                self.raise_repeat(frames[:i], joints[:i])
                raise InputError(f"{self.place(self.count + i)}: {problem}", self.source)
            for name, column, numeric in zip(self.columns, cells, self.numeric):
                problem = numeric and _cell_problem(column[i], self.json)
                if problem:
                    # (a row repeating an earlier one is refused as that, before its cells are read)
                    self.raise_repeat(frames[:i + 1], joints[:i + 1])
                    raise InputError(f"{self.place(self.count + i)}: column {name!r} {problem}", self.source)
        raise AssertionError("a batch refused in bulk passed row by row")     # pragma: no cover

    def raise_repeat(self, frames=(), joints=()) -> None:
        """Refuse the first row (in the file's order) whose frame and joint
        came before, over the rows stored and then the given ones (checked)."""
        names = dict(self.names)
        extra_codes = [names.setdefault(j, len(names)) for j in joints]
        extra_frames = [_whole_number(f) if not self.json else f for f in frames]
        all_frames = np.concatenate(self.frames + [np.array(extra_frames, dtype=np.int64)])
        all_codes = np.concatenate(self.codes + [np.array(extra_codes, dtype=np.int64)])
        if len(all_frames) < 2:
            return
        order = np.lexsort((all_codes, all_frames))            # stable: repeats in the file's order
        f, c = all_frames[order], all_codes[order]
        same = np.concatenate([[False], (f[1:] == f[:-1]) & (c[1:] == c[:-1])])
        if not same.any():
            return
        later = np.flatnonzero(same)                  # sorted positions of rows that repeat one before
        run_start = np.maximum.accumulate(np.where(same, 0, np.arange(len(same))))
        k = int(np.argmin(order[later]))              # the repeat that comes first in the file
        second, first = int(order[later[k]]), int(order[run_start[later[k]]])
        joint = list(names)[int(all_codes[second])]
        raise InputError(f"{self.place(second)}: frame {int(all_frames[second])}, joint {joint!r} is in the table "
                         f"twice (first at {self.place(first)})", self.source)


def _cell_problem(value, json: bool) -> str | None:
    """What is wrong with a numeric column's cell, as the rest of the message."""
    if not json:
        value = _csv_number(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"holds {_shown(value)}, not a number"
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if json and not math.isfinite(number):
        return "holds a number too large for a double (it overflows to infinity; JSON has no infinity)"
    return None


# -- the three layouts -------------------------------------------------------------------------------------------

def _csv_table(data: bytes, delimiter: str, source: str) -> Table | None:
    reader = csv.reader(_lines(data), delimiter=delimiter)
    builder, rows = None, []
    try:
        header = next(reader, None)
        if header is None:
            raise InputError("the table is empty", source)
        _check_header(header, source)
        frame_at, joint_at = header.index("frame"), header.index("joint")
        others = [k for k, name in enumerate(header) if k not in (frame_at, joint_at)]
        place = _csv_place(data, delimiter)
        body = data.find(b"\n") + 1
        # (Arrow reads from the first newline: the header must end there, not at a lone CR)
        header_ends = data.find(b"\r", 0, body) in (-1, body - 2)
        if len(data) >= ARROW_TABLE_BYTES and body and data.find(b'"', 0, body) < 0 and header_ends:
            from .arrow_tables import plain_table

            table = plain_table(data, body, header, delimiter, source, place)
            if table is not None:
                return table
        builder = _Builder([header[k] for k in others], source, place, json=False)

        def flush(rows):
            columns = list(zip(*rows))
            builder.add(columns[frame_at], columns[joint_at], [columns[k] for k in others])

        append = rows.append
        for fields in reader:                # (checked a batch at a time, in bulk)
            append(fields)
            if len(rows) == BATCH_ROWS:
                _flush_csv(rows, len(header), flush, builder)
        _flush_csv(rows, len(header), flush, builder)
    except csv.Error as err:
        if builder is not None:
            _flush_csv([r for r in rows if r], None, flush, builder)
            builder.raise_repeat()
        raise InputError(f"row {reader.line_num}: not CSV ({err})", source) from None
    return builder.table()


def _flush_csv(rows: list, width: int | None, flush, builder) -> None:
    """Store the rows read (emptied after), skipping blank ones; a row of
    another length than ``width`` (None: any) is refused after the rows
    before it."""
    batch = [r for r in rows if r] if not all(rows) else rows[:]
    rows.clear()
    ragged = width is not None and set(map(len, batch)) - {width}
    if ragged:
        bad = next(i for i, r in enumerate(batch) if len(r) != width)
        if bad:
            flush(batch[:bad])
        builder.raise_repeat()
        raise InputError(f"{builder.place(builder.count)} has {len(batch[bad])} fields, the header {width}",
                         builder.source)
    if batch:
        flush(batch)


def csv_field_limit() -> int:
    """The csv module's longest field: a longer line is an error there."""
    return csv.field_size_limit()


def _lines(data: bytes):
    """The table's text as a stream of lines (a StringIO of it would hold 4
    bytes a character; the text was checked to be UTF-8 already)."""
    return io.TextIOWrapper(io.BytesIO(data), encoding="utf-8-sig", newline="")


def _csv_place(data: bytes, delimiter: str):
    """``place`` of a CSV table: "row N", N the line row ``number`` (of the
    rows that are not blank) ends on, found by reading the file again (for
    a message only: no line numbers are kept for millions of rows)."""
    def place(number: int) -> str:
        reader = csv.reader(_lines(data), delimiter=delimiter)
        next(reader)
        seen = -1
        for fields in reader:
            seen += bool(fields)
            if seen == number and fields:
                return f"row {reader.line_num}"
        return "a row"                                                 # pragma: no cover
    return place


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
    try:
        return jsontext.parse(text, None, object_pairs_hook=jsontext.no_duplicate_keys)
    except InputError as err:
        message = err.message.replace("invalid JSON: ", "not JSON: ", 1)
        raise InputError(f"{where}{message}", source) from None


_BLOCKS = (("quat_wxyz", ("qw", "qx", "qy", "qz")), ("matrices", tuple(f"m{r}{c}" for r in range(4) for c in range(4))))


def _json_table(text: str, source: str) -> Table | None:
    doc = _load_json(text, source)
    if not isinstance(doc, dict) or not isinstance(doc.get("frames"), list) or not isinstance(doc.get("joints"), list):
        raise InputError("not an fk joint table (a JSON object with 'joints' and 'frames' lists)", source)
    joints, frames = doc["joints"], doc["frames"]
    n = len(joints)
    builder = batch = None
    for k, fr in enumerate(frames):
        here = f"frames[{k}]"
        if not isinstance(fr, dict):
            raise InputError(f"{here} is not an object", source)
        blocks = [("positions", ("x", "y", "z"))] + [(key, cols) for key, cols in _BLOCKS if key in fr]
        for key, cols in blocks:
            block = fr.get(key)
            if not isinstance(block, list) or len(block) != n or any(
                    not isinstance(v, list) or len(v) != len(cols) for v in block):
                raise InputError(f"{here}: {key!r} must hold {n} lists of {len(cols)} numbers", source)
        columns = [c for _, cols in blocks for c in cols] + (["time"] if "time" in fr else [])
        if builder is None:
            # row k * n + j is frames[k]'s joint j
            builder = _Builder(columns, source, lambda p: f"frames[{p // n}] joint {p % n}", json=True)
            first_columns = columns
            batch = builder.new_batch()
        elif columns != first_columns:
            raise InputError(f"{here}: its columns differ from frames[0]'s "
                             f"({', '.join(sorted(set(columns) ^ set(first_columns)))})", source)
        batch[0].extend([fr.get("frame")] * n)
        batch[1].extend(joints)
        at = 0
        for key, cols in blocks:
            for c in range(len(cols)):
                batch[2][at + c].extend(v[c] for v in fr[key])
            at += len(cols)
        if "time" in fr:
            batch[2][at].extend([fr["time"]] * n)
        batch = builder.add_if_full(batch)
    return None if builder is None else builder.finish(batch)


def _jsonl_table(text: str, source: str) -> Table | None:
    from array import array

    builder, keys, batch = None, None, None
    lines = array("q")                  # the line of each row, for messages
    for n, line in enumerate(jsontext.lines(text), 1):
        if not line.strip():
            continue
        here = f"line {n}"
        obj = _load_json(line, source, f"{here}: ")
        if not isinstance(obj, dict) or "frame" not in obj or "joint" not in obj:
            raise InputError(f"{here}: not a table row (an object with 'frame' and 'joint')", source)
        if keys is None:
            keys = (set(obj), n)
            columns = [c for c in obj if c not in ("frame", "joint")]
            builder = _Builder(columns, source, lambda p: f"line {lines[p]}", json=True)
            batch = builder.new_batch()
        elif set(obj) != keys[0]:
            if batch[0]:
                builder.add(*batch)               # an error in an earlier row comes first
            builder.raise_repeat()
            raise InputError(f"{here}: its keys differ from line {keys[1]}'s "
                             f"({', '.join(sorted(set(obj) ^ keys[0]))})", source)
        batch[0].append(obj["frame"])
        batch[1].append(obj["joint"])
        for column, cells in zip(columns, batch[2]):
            cells.append(obj[column])
        lines.append(n)
        batch = builder.add_if_full(batch)
    return None if builder is None else builder.finish(batch)


# -- comparing ---------------------------------------------------------------------------------------------------

def compare_tables(a: Table, b: Table, atol, rtol, worst=5, sources=("first table", "second table")) -> Comparison:
    # rows in the order of (frame, joint name), as sorted (frame, joint) keys are
    names = sorted(set(a.names) | set(b.names))
    rank = {name: r for r, name in enumerate(names)}
    ranks = [np.array([rank[n] for n in t.names], dtype=np.int64)[t.codes] for t in (a, b)]
    orders = [np.lexsort((r, t.frames)) for r, t in zip(ranks, (a, b))]
    (fa, fb), (ja, jb) = [t.frames[o] for t, o in zip((a, b), orders)], [r[o] for r, o in zip(ranks, orders)]
    if len(fa) != len(fb) or not ((fa == fb).all() and (ja == jb).all()):
        return _rows_differ(fa, ja, fb, jb, names)
    shared = [c for c in a.columns if c in b.columns]
    columns = [c for c in shared if all(_all_numbers(t.values[c]) for t in (a, b))]
    if not columns:
        raise InputError(f"shares no numeric column with {sources[1]}", sources[0])
    va = np.column_stack([_as_floats(a.values[c])[orders[0]] for c in columns])
    vb = np.column_stack([_as_floats(b.values[c])[orders[1]] for c in columns])
    with np.errstate(invalid="ignore"):
        bad, error = beyond_tolerance(va, vb, np.abs(vb), atol, rtol)
    text_diff = _text_differences(a, b, orders, [c for c in shared if c not in columns])
    order = np.argsort(-error, axis=None, kind="stable")[:worst]
    worst_rows = [{"frame": int(fa[i]), "joint": names[ja[i]], "column": columns[c], "a": float(va[i, c]),
                   "b": float(vb[i, c]), "error": float(error[i, c])}
                  for i, c in (np.unravel_index(o, error.shape) for o in order) if error.size]
    n_bad = int(bad.sum())
    if n_bad == 0 and not text_diff[0]:
        biggest = float(error.max()) if error.size else 0.0
        return Comparison(True, f"tables equal within atol {atol:g}, rtol {rtol:g}: {len(fa)} rows, "
                                f"largest difference {biggest:.3g}", worst_rows)
    count, first = text_diff
    summary = (f"tables differ: {n_bad} of {bad.size} values beyond atol {atol:g}, rtol {rtol:g}"
               + (f", {count} text cells differ" if count else ""))
    if worst_rows and n_bad:
        w = worst_rows[0]
        summary += f"; worst: frame {w['frame']}, joint {w['joint']!r}, {w['column']}: {w['a']!r} vs {w['b']!r}"
    elif count:
        row, column, x, y = first
        summary += f"; first: frame {int(fa[row])}, joint {names[ja[row]]!r}, {column}: {x!r} vs {y!r}"
    return Comparison(False, summary, worst_rows)


def _rows_differ(fa, ja, fb, jb, names) -> Comparison:
    """The comparison of tables whose (frame, joint) rows are not the same
    (each table's keys sorted, none repeated within a table)."""
    frames, joints = np.concatenate([fa, fb]), np.concatenate([ja, jb])
    side = np.repeat([0, 1], [len(fa), len(fb)])
    order = np.lexsort((side, joints, frames))
    f, j = frames[order], joints[order]
    pair = (f[1:] == f[:-1]) & (j[1:] == j[:-1])
    matched = np.zeros(len(order), dtype=bool)
    matched[1:] |= pair
    matched[:-1] |= pair
    only = order[~matched]
    only_a, only_b = only[side[only] == 0], only[side[only] == 1]
    first = (only_a if len(only_a) else only_b)[0]       # sorted by (frame, joint), as the rows are
    where = "first" if len(only_a) else "second"
    return Comparison(False, f"rows differ: {len(only_a)} only in the first table, {len(only_b)} only in the "
                             f"second (e.g. frame {int(frames[first])}, joint {names[joints[first]]!r} in the {where})")


def _text_differences(a: Table, b: Table, orders, columns) -> tuple[int, tuple | None]:
    """(how many text cells differ, the first by row then column: (row, column, a's, b's))."""
    count, first = 0, None
    for column in columns:
        xs = [a.values[column][i] for i in orders[0].tolist()]
        ys = [b.values[column][i] for i in orders[1].tolist()]
        differs = [row for row, (x, y) in enumerate(zip(xs, ys)) if str(x) != str(y)]
        count += len(differs)
        if differs and (first is None or differs[0] < first[0]):
            first = (differs[0], column, xs[differs[0]], ys[differs[0]])
    return count, first


def _all_numbers(values) -> bool:
    return isinstance(values, np.ndarray) or all(map(_is_number, values))


def _as_floats(values) -> np.ndarray:
    return values if isinstance(values, np.ndarray) else np.array([float(v) for v in values], dtype=np.float64)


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
