"""Large CSV and TSV tables in bulk: wide angle sets read and joint tables
written with Apache Arrow's C++ kernels (pyarrow), where the general code in
``poses`` and ``tables`` spends its time in Python, row by row.

Each side gives exactly what the general code gives, or stands aside:

* ``plain_numbers`` reads a table whose body is plain numbers (digits,
  signs, points, exponents, delimiters, newlines) and returns None for
  anything else: spaces, quotes, comments, blank-looking lines, non-finite
  values, ragged rows. The general reader then reads it, and names any
  error, so messages never depend on which path ran.
* ``write_delimited`` formats numbers with orjson as
  ``tables._format_numbers`` does (one call for a whole block, the same
  shortest round-trip text) and lets Arrow join the cells of every row,
  instead of a Python list per row; ``delimited_rows`` is one batch of it,
  the bytes ``tables._delimited_rows`` gives.

Imported only for large tables (pyarrow costs ~70 ms to import).
"""

from __future__ import annotations

import csv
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
    nan carry through a sum), or, where huge values overflow it, each is."""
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
    header), batch by batch. Arrow joins a batch's cells and the file takes
    them in a thread of their own (both release the GIL) while this one
    formats the next batch's numbers: two batches in hand at most."""
    from concurrent.futures import ThreadPoolExecutor

    n_frames = matrices.shape[0]
    pending = None
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="fk-table") as writer:
        try:
            for start in range(0, n_frames, frames_per_batch):
                stop = min(n_frames, start + frames_per_batch)
                pieces = row_pieces(skeleton, matrices[start:stop], spec, joints,
                                    None if times is None else times[start:stop], first_frame + start, sep)
                if pending is not None:
                    pending.result()
                pending = writer.submit(lambda p: out.write(join_rows(p)), pieces)
        finally:
            if pending is not None:        # what was formatted is written, as the general writer would have
                pending.result()


def delimited_rows(skeleton, matrices, spec, joints, times, first_frame, sep) -> memoryview:
    """The bytes ``tables._delimited_rows`` gives for the same arguments
    (full round-trip precision only)."""
    return join_rows(row_pieces(skeleton, matrices, spec, joints, times, first_frame, sep))


def join_rows(pieces: list) -> memoryview:
    """The rows whose pieces ``row_pieces`` gives, as bytes."""
    return _contents(pc.binary_join_element_wise(*pieces, b""))


def row_pieces(skeleton, matrices, spec, joints, times, first_frame, sep) -> list:
    """The pieces of every row, in order, to be joined with nothing between
    them: arrays of cells (one per row) and the separators (scalars). A block
    of numbers carries the byte after its last cell (see _number_cells)."""
    n_frames, k = matrices.shape[0], len(joints)
    positions, tail = tables._blocks(matrices, spec, joints, skeleton, first_frame)
    text = tables._text_cells(skeleton, spec, joints)
    frame_of_row = pa.array(np.repeat(np.arange(n_frames), k))
    joint_of_row = pa.array(np.tile(np.arange(k), n_frames))
    frames = pa.array(np.arange(first_frame, first_frame + n_frames, dtype=np.int64)).cast(pa.string())
    names = pa.array([tables._quote(str(skeleton.names[j]), sep) for j in joints.tolist()], pa.binary())
    newline = b"\n"
    last = ("tail" if tail is not None else "text" if text and text[0] else
            "time" if times is not None else "xyz")
    pieces = [pc.take(frames.cast(pa.binary()), frame_of_row), sep, pc.take(names, joint_of_row), sep,
              _number_cells(positions, sep, newline if last == "xyz" else sep)]
    if times is not None:
        column = np.asarray(times, dtype=np.float64)[:, None] + 0.0
        pieces.append(pc.take(_number_cells(column, sep, newline if last == "time" else sep), frame_of_row))
    for c in range(len(text[0]) if text else 0):
        cells = [tables._quote("" if row[c] is None else str(row[c]), sep) for row in text]
        pieces += [pc.take(pa.array(cells, pa.binary()), joint_of_row),
                   newline if last == "text" and c == len(text[0]) - 1 else sep]
    if tail is not None:
        pieces.append(_number_cells(tail, sep, newline))
    return pieces


def _number_cells(block: np.ndarray, sep: bytes, end: bytes) -> pa.Array:
    """One binary cell per row of ``block``: its numbers as
    ``tables._format_numbers`` writes them, joined by ``sep``, and ``end``
    after the last. orjson writes the whole block as one JSON list; its
    commas become the separators and the row ends, and the cells are that
    text, cut at the row ends."""
    n, width = block.shape
    if n == 0:
        return pa.array([], pa.binary())
    listing = orjson.dumps(np.ascontiguousarray(block).ravel(), option=orjson.OPT_SERIALIZE_NUMPY)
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
