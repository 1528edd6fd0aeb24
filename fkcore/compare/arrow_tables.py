"""Joint tables read by Apache Arrow: Parquet tables, and large CSV and TSV
tables by Arrow's CSV reader (in C++, some 20x the csv module's speed) when
they are plainly fk's tables.

Arrow reads the body only when both readers would split it into the same
rows and cells: no quote character anywhere, a carriage return only before
a newline, no line over the csv module's field limit (``fast_tables``'s
checks), no "0x" or "(" (hex frames and NaN payloads: numbers to Arrow
only). Its parse then refuses what the general reader might take another
way (a ragged row, a frame that is not plain digits, a number Python's
float() reads but Arrow does not): the general reader then reads the table,
and names any error. tests/test_compare_tables.py holds both readers to the
same tables, numbers to the bit.

A Parquet table has fk pose's columns, typed (``fkcore.parquet``): its
footer's row count and decoded sizes are checked against the limits before
any column is read, then every column's type and missing values.

Imported only for Parquet and for tables of ARROW_TABLE_BYTES or more
(pyarrow costs ~70 ms).
"""

from __future__ import annotations

import io

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pa_csv

from .. import limits
from ..errors import InputError
from ..fast_tables import _lines_within
from ..parquet import short_error
from .tables import BATCH_ROWS, NUMERIC_COLUMNS, Table, _Builder, _check_header, csv_field_limit


# What Arrow reads as a number and Python's int() and float() refuse: hex
# frames (0x10 as 16, 0xFFFFFFFFFFFFFFFF wrapped to -1) and NaN payloads
# (nan(1)). A body holding any is left to the general reader.
_ARROW_ONLY_NUMBERS = (b"0x", b"0X", b"(")


def plain_table(data: bytes, start: int, header: list[str], delimiter: str, source: str, place) -> Table | None:
    """The table whose header is ``header`` and whose body is ``data[start:]``
    (UTF-8), or None when the general reader must read it. Repeated rows are
    refused as the general reader refuses them (``place`` names rows)."""
    if data.find(b'"', start) >= 0 or not _lines_within(data, start, csv_field_limit()):
        return None
    if any(data.find(text, start) >= 0 for text in _ARROW_ONLY_NUMBERS):
        return None
    if data.find(b"\r", start) >= 0 and data.count(b"\r", start) != data.count(b"\r\n", start):
        return None
    names = [f"c{i}" for i in range(len(header))]
    types = {n: pa.int64() if h == "frame" else pa.float64() if h in NUMERIC_COLUMNS else pa.string()
             for n, h in zip(names, header)}
    try:
        table = pa_csv.read_csv(
            pa.BufferReader(pa.py_buffer(data).slice(start)),
            read_options=pa_csv.ReadOptions(column_names=names),
            parse_options=pa_csv.ParseOptions(delimiter=delimiter, quote_char=False, escape_char=False,
                                              newlines_in_values=False, ignore_empty_lines=True),
            convert_options=pa_csv.ConvertOptions(column_types=types, null_values=[], strings_can_be_null=False,
                                                  quoted_strings_can_be_null=False))
    except (pa.ArrowException, ValueError):
        return None
    others = [(n, h) for n, h in zip(names, header) if h not in ("frame", "joint")]
    builder = _Builder([h for _, h in others], source, place, json=False)
    if table.num_rows * builder.width > builder.limit:
        return None                      # the general reader refuses it at the row that goes over
    joints = pc.dictionary_encode(table.column(names[header.index("joint")])).combine_chunks()
    builder.frames = [table.column(names[header.index("frame")]).to_numpy().astype(np.int64, copy=False)]
    builder.codes = [joints.indices.to_numpy(zero_copy_only=False).astype(np.int64)]
    builder.names = {name: code for code, name in enumerate(joints.dictionary.to_pylist())}
    builder.values = {h: [table.column(n).to_numpy() if h in NUMERIC_COLUMNS else table.column(n).to_pylist()]
                      for n, h in others}
    builder.count = table.num_rows
    return builder.table()


def parquet_table(data: bytes, source: str) -> Table:
    """The joint table of a Parquet file (fk pose -o t.parquet's columns)."""
    import pyarrow.parquet as pq

    try:
        file = pq.ParquetFile(io.BytesIO(data))
        meta, names = file.metadata, file.schema_arrow.names
        # (text read as dictionaries: its decoded size is measured before it is expanded)
        file = pq.ParquetFile(io.BytesIO(data), metadata=meta, read_dictionary=_flat_columns(file))
        decoded = sum(meta.row_group(g).column(c).total_uncompressed_size
                      for g in range(meta.num_row_groups) for c in range(meta.num_columns))
    except (pa.ArrowException, OSError, ValueError) as err:
        raise InputError(f"not a readable Parquet file ({short_error(err)})", source) from None
    _check_header(names, source)
    others = [h for h in names if h not in ("frame", "joint")]
    builder = _Builder(others, source, lambda n: f"row {n + 1}", json=False)
    if meta.num_rows > builder.allowed:
        raise limits.over("elements", meta.num_rows * builder.width, "table cells", source)
    limits.check("input_mib", -(-decoded // (1 << 20)), "MiB of Parquet columns once decoded", source)
    try:
        table = _read_within_limits(file, builder.allowed, builder.width, source)
    except InputError:                   # (an InputError is a ValueError: a limit's, kept as it is)
        raise
    except (pa.ArrowException, OSError, ValueError) as err:
        raise InputError(f"not a readable Parquet file ({short_error(err)})", source) from None
    for name in names:
        column = table.column(name)
        kinds, wanted = _column_kinds(name)
        if not any(kind(column.type) for kind in kinds):
            raise InputError(f"column {name!r} holds {column.type}, not {wanted}", source)
        if column.null_count and name in ("frame", "joint", *NUMERIC_COLUMNS):
            row = int(np.argmax(np.asarray(column.is_null())))
            raise InputError(f"row {row + 1}, column {name!r}: no value", source)
    joints = pc.dictionary_encode(table.column("joint")).combine_chunks()
    builder.frames = [_frames(table.column("frame"), source)]
    builder.codes = [joints.indices.to_numpy(zero_copy_only=False).astype(np.int64)]
    builder.names = {name: code for code, name in enumerate(joints.dictionary.to_pylist())}
    # (a missing text, a root's parent, is the empty cell CSV writes for it)
    builder.values = {h: [table.column(h).to_numpy().astype(np.float64) if h in NUMERIC_COLUMNS
                          else ["" if v is None else v for v in table.column(h).to_pylist()]] for h in others}
    builder.count = table.num_rows
    return builder.table() or Table(np.zeros(0, np.int64), np.zeros(0, np.int64), [], others, {})


def _column_kinds(name: str) -> tuple[tuple, str]:
    """The Arrow types a Parquet table's column may hold, and their name for messages."""
    numbers = (pa.types.is_integer, pa.types.is_floating)
    if name == "frame":
        return (pa.types.is_integer,), "whole numbers"
    if name == "joint":
        return (pa.types.is_string,), "names"
    if name in NUMERIC_COLUMNS:
        return numbers, "numbers"
    return (pa.types.is_string, *numbers), "text or numbers"


def _flat_columns(file) -> list[str]:
    """The columns that are not nested (what read_dictionary may name)."""
    leaves = {file.schema.column(i).path for i in range(len(file.schema))}
    return [name for name in file.schema_arrow.names if name in leaves]


def _read_within_limits(file, allowed_rows: int, width: int, source: str) -> pa.Table:
    """The file's rows, read a batch at a time, its rows and decoded bytes
    counted as they come: the footer's sizes can lie, and omit what
    dictionary-encoded text expands to (a 1 MB file of one 10 kB joint name
    on a million rows decoded to 10 GB)."""
    batches, rows, decoded = [], 0, 0
    for batch in file.iter_batches(batch_size=BATCH_ROWS):
        rows += batch.num_rows
        if rows > allowed_rows:
            raise limits.over("elements", rows * width, "table cells", source)
        decoded += sum(map(_decoded_bytes, batch.columns))
        limits.check("input_mib", -(-decoded // (1 << 20)), "MiB of Parquet columns once decoded", source)
        batches.append(pa.record_batch([_expanded(c) for c in batch.columns], names=batch.schema.names))
    if not batches:
        return pa.schema([pa.field(f.name, _expanded_type(f.type)) for f in file.schema_arrow]).empty_table()
    return pa.Table.from_batches(batches)


def _decoded_bytes(column) -> int:
    """The bytes ``column`` takes once its dictionary (if any) is expanded."""
    if not pa.types.is_dictionary(column.type):
        return column.nbytes
    lengths = pc.take(pc.binary_length(column.dictionary), column.indices)
    return (pc.sum(lengths).as_py() or 0) + 4 * len(column)


def _expanded(column):
    return column.cast(column.type.value_type) if pa.types.is_dictionary(column.type) else column


def _expanded_type(type_):
    return type_.value_type if pa.types.is_dictionary(type_) else type_


def _frames(column, source: str) -> np.ndarray:
    """The frame column as int64: a uint64 frame past int64's range is
    refused as the CSV reader refuses it (cast, it wrapped to a negative
    frame and matched another table's)."""
    if column.type == pa.uint64() and len(column):
        beyond = pc.greater(column, pa.scalar(np.iinfo(np.int64).max, pa.uint64())).to_numpy()
        if beyond.any():
            row = int(np.argmax(beyond))
            raise InputError(f"row {row + 1}: frame {column[row].as_py()} is beyond what fk compares "
                             "(a 64-bit integer)", source)
    return column.to_numpy().astype(np.int64)
