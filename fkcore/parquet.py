"""Parquet: joint tables out (``fk pose -o t.parquet``) and angle sets in.

A table has the CSV table's columns, typed: ``frame`` int64, ``joint`` and
text attributes strings, ``parent`` a string (null for roots), whole-number
attributes (glTF ``node``) int64, every coordinate float64, the exact doubles
fk computed. An angle set has the wide CSV angle set's columns (``frame``,
``time``, ``<joint>`` or ``<joint>.<i>``), numbers only. pyarrow (Apache
Arrow's Python library) reads and writes them, imported only here.
"""

from __future__ import annotations

import io

import numpy as np

from .errors import InputError
from .skeleton import Skeleton

MAGIC = b"PAR1"


def table_bytes(skeleton: Skeleton, matrices: np.ndarray, spec, times=None, frame_offset: int = 0) -> bytes:
    """The Parquet file of a joint table (``tables.write_table``'s columns);
    ``frame_offset`` numbers the first frame (a part of a longer table)."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    from .tables import _blocks, _require_unicode_names, header

    if spec.precision is not None:
        raise InputError("Parquet stores the exact doubles; --precision is for text tables", "--precision")
    _require_unicode_names(skeleton)
    joints = np.arange(skeleton.n_joints) if spec.joints is None else np.asarray(spec.joints)
    n_frames, k = matrices.shape[0], len(joints)
    positions, tail = _blocks(matrices, spec, joints, skeleton, 0)
    rows_of_joint = pa.array(np.tile(np.arange(k), n_frames))

    def per_row(values, kind):
        """One value per selected joint, repeated for every frame (in C)."""
        return pc.take(pa.array(values, kind), rows_of_joint)

    columns = {"frame": pa.array(np.repeat(np.arange(frame_offset, frame_offset + n_frames, dtype=np.int64), k)),
               "joint": per_row([skeleton.names[j] for j in joints.tolist()], pa.string())}
    for axis, name in enumerate("xyz"):
        columns[name] = pa.array(np.ascontiguousarray(positions[:, axis]))
    if times is not None:
        columns["time"] = pa.array(np.repeat(np.asarray(times, dtype=np.float64) + 0.0, k))
    for name, values in skeleton.attributes.items():
        picked = [values[j] for j in joints.tolist()]
        whole = all(isinstance(v, int) and not isinstance(v, bool) for v in picked)
        columns[name] = per_row(picked, pa.int64()) if whole else \
            per_row([None if v is None else str(v) for v in picked], pa.string())
    if "parent" in spec.columns:
        parents = [skeleton.names[int(skeleton.parents[j])] if skeleton.parents[j] >= 0 else None
                   for j in joints.tolist()]
        columns["parent"] = per_row(parents, pa.string())
    names = header(skeleton, spec, times is not None)
    if tail is not None:
        for c, name in enumerate(names[len(names) - tail.shape[1]:]):
            columns[name] = pa.array(np.ascontiguousarray(tail[:, c]))
    table = pa.table({name: columns[name] for name in names})
    sink = io.BytesIO()
    pq.write_table(table, sink)
    return sink.getvalue()


def angle_columns(data: bytes, skeleton: Skeleton, source: str, max_frames: int) -> tuple[list[str], np.ndarray]:
    """(column names, float64 values (frames, columns)) of a Parquet angle
    set; InputError for a file that is not one, more rows than ``max_frames``
    (checked from the footer, before any column is read), a column that is
    not numbers, or a missing value."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        file = pq.ParquetFile(io.BytesIO(data))
        n_rows, names = file.metadata.num_rows, file.schema_arrow.names
    except (pa.ArrowException, OSError, ValueError) as err:
        raise InputError(f"not a readable Parquet file ({short_error(err)})", source) from None
    if n_rows > max_frames:
        raise InputError(f"{n_rows:,} frames, over the limit of {max_frames:,} (--max-frames)", source)
    if len(names) > skeleton.n_values + 2:
        raise InputError(f"{len(names):,} columns; the hierarchy has {skeleton.n_values} values "
                         "(and a frame and a time column)", source)
    try:
        table = file.read()
    except (pa.ArrowException, OSError, ValueError) as err:
        raise InputError(f"not a readable Parquet file ({short_error(err)})", source) from None
    values = np.empty((n_rows, len(names)))
    for c, name in enumerate(names):
        column = table.column(c)
        if not (pa.types.is_integer(column.type) or pa.types.is_floating(column.type)):
            raise InputError(f"column {name!r} holds {column.type}, not numbers", source)
        if column.null_count:
            row = int(np.argmax(np.asarray(column.is_null())))
            raise InputError(f"row {row + 1}, column {name!r}: no value", source)
        values[:, c] = column.to_numpy().astype(np.float64)
    return names, values


def short_error(err: Exception, width: int = 160) -> str:
    """An Arrow error's message on one line, cut to ``width``."""
    text = " ".join(str(err).split())
    return text if len(text) <= width else text[: width - 3] + "..."
