"""Large CSV and TSV tables in bulk: wide angle sets read and joint tables
written with Apache Arrow's C++ kernels (pyarrow), where the general code in
``poses`` and ``tables`` spends its time in Python, row by row.

Each side gives exactly what the general code gives, or stands aside:

* ``plain_numbers`` reads a table whose body is plain numbers (digits,
  signs, points, exponents, delimiters, newlines) and returns None for
  anything else: spaces, quotes, comments, blank-looking lines, non-finite
  values, ragged rows. The general reader then reads it, and names any
  error, so messages never depend on which path ran.
* ``write_delimited`` and ``DelimitedWriter`` format numbers with orjson as
  ``tables._format_numbers`` does (one call for a whole batch, the same
  shortest round-trip text) and let Arrow join the cells of every row,
  instead of a Python list per row; ``delimited_rows`` is one batch of it,
  the bytes ``tables._delimited_rows`` gives.

Imported only for large tables (pyarrow costs ~70 ms to import).
"""

from __future__ import annotations

import csv
import functools
import math

import numpy as np
import orjson
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pa_csv

from . import tables



# -- reading -----------------------------------------------------------------

def plain_numbers(data: bytes, start: int, delimiter: str, max_rows: int) -> tuple[list[str], list] | None:
    """(header cells, chunks) of the wide table in ``data[start:]`` (UTF-8)
    when its first line is its header and its body holds only plain, finite
    numbers in rows as long as the header; None for any other table (or more
    than ``max_rows`` rows), which the general reader then reads. A chunk is
    a run of rows: a list of an array of each column's values there (views
    of Arrow's memory, read-only)."""
    end = data.find(b"\n", start)
    try:
        header = _header_cells(data[start:end].decode(), delimiter) if end >= 0 else None
    except UnicodeDecodeError:
        return None
    if header is None or not _plain_body(data, end + 1):
        return None
    names = [f"c{i}" for i in range(len(header))]
    try:
        table = pa_csv.read_csv(
            pa.BufferReader(pa.py_buffer(data).slice(end + 1)),
            read_options=pa_csv.ReadOptions(column_names=names),
            parse_options=pa_csv.ParseOptions(delimiter=delimiter, quote_char=False, escape_char=False,
                                              newlines_in_values=False, ignore_empty_lines=True),
            convert_options=pa_csv.ConvertOptions(column_types={n: pa.float64() for n in names}, null_values=[],
                                                  strings_can_be_null=False, quoted_strings_can_be_null=False))
        if table.num_rows == 0 or table.num_rows > max_rows:
            return None
        chunks = [[column.to_numpy(zero_copy_only=True) for column in batch.columns] for batch in table.to_batches()]
    except (pa.ArrowException, ValueError):    # a ragged row, a cell that is not a number
        return None
    return (header, chunks) if all(_finite(columns) for columns in chunks) else None


def _finite(columns: list) -> bool:
    """Whether every value of these arrays is finite: their sum is (inf and
    nan carry through a sum), or, where huge values overflow it, each is
    (quietly: finite values that overflow the sum are no error)."""
    with np.errstate(over="ignore", invalid="ignore"):
        total = sum(float(np.add.reduce(column)) for column in columns)
    return math.isfinite(total) or all(np.isfinite(column).all() for column in columns)


def _header_cells(line: str, delimiter: str) -> list[str] | None:
    """The header's cells as the general reader takes them, when ``line`` is
    a header alone (not blank, not a comment, no other line break in it)."""
    lines = line.splitlines()
    if len(lines) != 1 or not lines[0].strip() or lines[0].lstrip().startswith("#"):
        return None
    try:
        cells = next(csv.reader(lines, delimiter=delimiter, strict=True))
    except csv.Error:
        return None
    return [cell.strip() for cell in cells]


def _plain_body(data: bytes, start: int) -> bool:
    """Whether both readers split ``data[start:]`` into the same rows and
    cells, as far as Arrow's parse of it does not show: ASCII (no line break
    of Unicode's), a carriage return only before a newline, and no line
    longer than the csv module's field limit. Arrow's float parser then
    takes only what the general reader takes as the same finite number (or
    inf and nan, refused as not finite): tests/test_fast_tables.py holds it
    to that, so no byte needs to be checked here one at a time."""
    if not data.isascii() and not data[start:].isascii():     # (a header may name joints in any script)
        return False
    if data.find(b"\r", start) >= 0 and data.count(b"\r", start) != data.count(b"\r\n", start):
        return False
    return _lines_within(data, start, csv.field_size_limit())


def _lines_within(data: bytes, start: int, limit: int) -> bool:
    """Whether no line of ``data[start:]`` is longer than ``limit``, from a
    probe every ``limit // 2`` bytes: a line longer than ``limit`` holds a
    probe with no newline in the ``limit // 2`` bytes after it. (A probe
    with none is rare: the lines are then measured.)"""
    step = limit // 2
    if step < 1:
        return False
    if all(data.find(b"\n", at, at + step + 1) >= 0 for at in range(start, len(data) - step, step)):
        return True
    line_start = start
    while (at := data.find(b"\n", line_start)) >= 0:
        if at - line_start > limit:
            return False
        line_start = at + 1
    return len(data) - line_start <= limit


# -- writing -----------------------------------------------------------------

def write_delimited(out, skeleton, matrices, spec, joints, times, first_frame, sep, frames_per_batch) -> None:
    """What ``tables.write_table`` writes for the rows of ``matrices`` (no
    header), batch by batch (see DelimitedWriter)."""
    with DelimitedWriter(out, skeleton, spec, joints, sep, frames_per_batch) as writer:
        writer.write(matrices, times, first_frame)


class DelimitedWriter:
    """The rows of one table, given in parts (``write``: all frames, or the
    blocks ``tables.write_posed`` poses), as ``tables.write_table`` writes
    them, a batch of rows at a time. orjson formats a batch's numbers on the
    caller's thread (it holds the GIL); two threads cut that text into cells
    and let Arrow join each row's cells (a batch each, releasing the GIL)
    while the next batches are formatted, and the caller's thread gives the
    joined rows to the file in order: a few batches in hand at most. The
    writes stay on the caller's thread so that a signal interrupts a write
    that blocks (a pipe nobody reads) as it does the general writer's, and
    no thread of ours is ever left waiting on the file. What was formatted
    is written when the table ends early with an error (as the general
    writer would have written it), nothing after a failed write or a
    batch that failed to be joined, and nothing more when an interruption
    (KeyboardInterrupt) ends it."""

    IN_HAND = 3

    def __init__(self, out, skeleton, spec, joints, sep: bytes, frames_per_batch: int):
        from collections import deque
        from concurrent.futures import ThreadPoolExecutor

        self._out, self._frames_per_batch = out, frames_per_batch
        self._table = (skeleton, spec, joints, sep)
        self._fixed: dict = {}                   # the pieces every batch of a length shares
        self._joiners = ThreadPoolExecutor(max_workers=2, thread_name_prefix="fk-table-join")
        self._in_hand = deque()
        self._failed = False

    def write(self, matrices, times, first_frame: int) -> None:
        skeleton, spec, joints, sep = self._table
        n = matrices.shape[0]
        per_batch = -(-n // -(-n // self._frames_per_batch)) if n else 1     # batches of even length
        for start in range(0, n, per_batch):
            stop = min(n, start + per_batch)
            pieces = row_pieces(skeleton, matrices[start:stop], spec, joints,
                                None if times is None else times[start:stop], first_frame + start, sep, self._fixed)
            while len(self._in_hand) >= self.IN_HAND:
                self._write_oldest()
            self._in_hand.append(self._joiners.submit(join_rows, pieces))

    def _write_oldest(self) -> None:
        joined = self._in_hand.popleft()
        try:
            rows = joined.result()
            if not self._failed:                 # nothing after a failed write, or a batch not joined
                self._out.write(rows)
        except BaseException:
            self._failed = True
            raise

    def close(self, interrupted: bool = False) -> None:
        """Write what is in hand (none of it when ``interrupted``)."""
        try:
            if interrupted:
                self._failed = True
            else:
                while self._in_hand and not self._failed:
                    self._write_oldest()
        finally:
            self._in_hand.clear()
            self._joiners.shutdown(cancel_futures=True)

    def __enter__(self):
        return self

    def __exit__(self, kind, value, traceback) -> None:
        self.close(interrupted=kind is not None and not issubclass(kind, Exception))


def delimited_rows(skeleton, matrices, spec, joints, times, first_frame, sep) -> memoryview:
    """The bytes ``tables._delimited_rows`` gives for the same arguments
    (full round-trip precision only)."""
    return join_rows(row_pieces(skeleton, matrices, spec, joints, times, first_frame, sep))


def join_rows(pieces: list) -> memoryview:
    """The rows whose pieces ``row_pieces`` gives, as bytes: the pieces left
    to this step made first (in the writer's thread)."""
    arrays = [piece() if callable(piece) else piece for piece in pieces]
    return _contents(pc.binary_join_element_wise(*arrays, b""))


def row_pieces(skeleton, matrices, spec, joints, times, first_frame, sep, fixed: dict | None = None) -> list:
    """The pieces of every row, in order, to be joined with nothing between
    them: binary arrays of one cell per row, each cell carrying the byte that
    follows it (a separator, or the newline after the last), or functions
    that make such an array from what was formatted here (``join_rows`` calls
    them). ``fixed`` keeps the pieces that only depend on the batch's length
    (frame and joint of each row, names, text columns) for the next batch."""
    n_frames = matrices.shape[0]
    positions, tail = tables._blocks(matrices, spec, joints, skeleton, first_frame)
    key = (n_frames, times is not None, tail is not None)
    shared = None if fixed is None else fixed.get(key)
    if shared is None:
        shared = _shared_pieces(skeleton, spec, joints, n_frames, times is not None, tail is not None, sep)
        if fixed is not None:
            fixed[key] = shared
    frame_of_row, names, text, ends = shared
    pieces = [functools.partial(_frame_cells, first_frame, n_frames, frame_of_row), names,
              functools.partial(_cells, _number_text(positions), positions.shape, sep, ends["xyz"])]
    if times is not None:
        column = np.asarray(times, dtype=np.float64)[:, None] + 0.0
        pieces.append(functools.partial(_taken_cells, _number_text(column), column.shape, sep, ends["time"],
                                        frame_of_row))
    if text is not None:
        pieces.append(text)
    if tail is not None:
        pieces.append(functools.partial(_cells, _number_text(tail), tail.shape, sep, b"\n"))
    return pieces


def _shared_pieces(skeleton, spec, joints, n_frames: int, has_times: bool, has_tail: bool, sep: bytes):
    """(frame of each row, each row's joint name between separators, each
    row's text cells or None, the byte after each block of numbers)."""
    k = len(joints)
    text = tables._text_cells(skeleton, spec, joints)
    has_text = bool(text and text[0])
    last = "tail" if has_tail else "text" if has_text else "time" if has_times else "xyz"
    ends = {name: b"\n" if last == name else sep for name in ("xyz", "time", "text")}
    joint_of_row = pa.array(np.tile(np.arange(k), n_frames))
    names = pa.array([sep + tables._quote(str(skeleton.names[j]), sep) + sep for j in joints.tolist()], pa.binary())
    cells = None
    if has_text:
        rows = [sep.join(tables._quote("" if v is None else str(v), sep) for v in row) + ends["text"] for row in text]
        cells = pc.take(pa.array(rows, pa.binary()), joint_of_row)
    return pa.array(np.repeat(np.arange(n_frames), k)), pc.take(names, joint_of_row), cells, ends


def _frame_cells(first_frame: int, n_frames: int, frame_of_row: pa.Array) -> pa.Array:
    """Each row's frame number."""
    frames = pa.array(np.arange(first_frame, first_frame + n_frames, dtype=np.int64)).cast(pa.string())
    return pc.take(frames.cast(pa.binary()), frame_of_row)


def _number_text(block: np.ndarray) -> bytes:
    """orjson's text of ``block``'s numbers, row after row, as one JSON list:
    the shortest round-trip text of each (``tables._format_numbers``)."""
    return orjson.dumps(np.ascontiguousarray(block).ravel(), option=orjson.OPT_SERIALIZE_NUMPY)


def _number_cells(block: np.ndarray, sep: bytes, end: bytes) -> pa.Array:
    """One binary cell per row of ``block``: its numbers as
    ``tables._format_numbers`` writes them, joined by ``sep``, and ``end``
    after the last."""
    return _cells(_number_text(block), block.shape, sep, end)


def _taken_cells(listing: bytes, shape, sep: bytes, end: bytes, indices: pa.Array) -> pa.Array:
    return pc.take(_cells(listing, shape, sep, end), indices)


def _cells(listing: bytes, shape, sep: bytes, end: bytes) -> pa.Array:
    """The cells of ``_number_cells`` from the text ``_number_text`` gave for
    a block of that ``shape``: its commas become the separators and the row
    ends, and the cells are that text, cut at the row ends."""
    n, width = shape
    if n == 0:
        return pa.array([], pa.binary())
    body = np.frombuffer(listing, np.uint8)[1:].copy()          # "a,b,...,z]"
    commas = np.flatnonzero(body == ord(","))
    if sep != b",":
        body[commas] = ord(sep)
    ends = np.empty(n, np.int64)
    ends[:-1] = commas[width - 1::width]
    ends[-1] = len(body) - 1                                     # the closing bracket
    body[ends] = ord(end)
    offsets = np.empty(n + 1, np.int32)          # a batch's text is far below 2 GiB (ROWS_PER_BATCH)
    offsets[0] = 0
    offsets[1:] = ends + 1
    return pa.Array.from_buffers(pa.binary(), n, [None, pa.py_buffer(offsets), pa.py_buffer(body)])


def _contents(array: pa.Array) -> memoryview:
    """The bytes of a binary array's values, end to end (no copy)."""
    offsets_buffer, data = array.buffers()[1:]
    offsets = np.frombuffer(offsets_buffer, np.int32)
    return memoryview(data)[int(offsets[array.offset]):int(offsets[array.offset + len(array)])]
