"""Joint coordinate tables: CSV, TSV, JSON and JSON Lines.

Long format, one row per frame per joint, frames in order, joints in skeleton
order. Columns (the README's "Joint tables" section is the reference):

    frame, joint, x, y, z              always, in this order
    time                               when the frames have times
    <attribute>                        per-joint columns a format adds (glTF node)
    parent                             --columns parent
    qw, qx, qy, qz                     --columns quat (rotation part, w >= 0)
    m00 ... m33                        --columns matrix (row-major, row vectors)

Numbers are written with the shortest text that reads back as the same
float64 (full round-trip precision) unless a precision is asked for; -0.0 is
written as 0.0.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import BinaryIO, Sequence

import numpy as np

from . import transforms
from .skeleton import Skeleton

EXTRA_COLUMNS = ("parent", "quat", "matrix")
# Rows formatted per batch: bounds memory for long animations.
ROWS_PER_BATCH = 65536
# From this many rows a CSV/TSV table at full precision is formatted in bulk
# (fast_tables: the same bytes; pyarrow's import pays for itself from here).
BULK_ROWS = 200_000


@dataclass
class TableSpec:
    fmt: str = "csv"
    columns: tuple[str, ...] = ()
    joints: Sequence[int] | None = None        # subset, skeleton indices
    precision: int | None = None               # significant digits; None = round trip
    space: str = "world"


def header(skeleton: Skeleton, spec: TableSpec, has_times: bool) -> list[str]:
    cols = ["frame", "joint", "x", "y", "z"]
    if has_times:
        cols.append("time")
    cols += list(skeleton.attributes)
    if "parent" in spec.columns:
        cols.append("parent")
    if "quat" in spec.columns:
        cols += ["qw", "qx", "qy", "qz"]
    if "matrix" in spec.columns:
        cols += [f"m{i}{j}" for i in range(4) for j in range(4)]
    return cols


def write_table(out: BinaryIO, skeleton: Skeleton, matrices: np.ndarray, spec: TableSpec,
                times: np.ndarray | None = None, meta: dict | None = None,
                frame_offset: int = 0, with_header: bool = True, bulk: bool | None = None) -> None:
    """Write ``matrices`` (F, J, 4, 4) as a table in ``spec.fmt`` to ``out``.

    ``frame_offset`` numbers the first frame (for tables written in batches);
    ``with_header`` writes the CSV/TSV header line; ``bulk`` says whether
    the bulk writer may take a CSV/TSV (None: when these rows are many; a
    table written in blocks decides once for all of them).
    """
    joints = _table_joints(skeleton, spec)
    if spec.fmt == "json":
        _write_json(out, skeleton, matrices, spec, joints, times, meta or {})
        return
    n_frames = matrices.shape[0]
    frames_per_batch = _frames_per_batch(joints)
    if spec.fmt in ("csv", "tsv"):
        if with_header:
            _require_finite_columns(matrices, spec, joints, skeleton, frame_offset)
        sep = _delimited_start(out, skeleton, spec, times is not None, with_header)
        if bulk is None:
            bulk = n_frames * len(joints) >= BULK_ROWS
        if spec.precision is None and bulk:
            from .fast_tables import write_delimited

            write_delimited(out, skeleton, matrices, spec, joints, times, frame_offset, sep, frames_per_batch)
            return
        for start in range(0, n_frames, frames_per_batch):
            stop = min(n_frames, start + frames_per_batch)
            out.write(_delimited_rows(skeleton, matrices[start:stop], spec, joints,
                                      None if times is None else times[start:stop],
                                      start + frame_offset, sep))
    elif spec.fmt == "jsonl":
        for start in range(0, n_frames, frames_per_batch):
            stop = min(n_frames, start + frames_per_batch)
            out.write(_jsonl_rows(skeleton, matrices[start:stop], spec, joints,
                                  None if times is None else times[start:stop], start + frame_offset))
    else:
        raise ValueError(f"unknown table format {spec.fmt!r}")


# Joint-frames posed and written at a time by ``write_posed`` (25 MB of
# matrices, 8,192 frames of a 24-joint skeleton): memory bounded by a block
# instead of the whole run (100,000 frames of 100 joints are 1.3 GB of
# matrices), and faster than all frames at once, whose fresh pages cost more
# to fault in on this project's VMs than posing into them. Below 32 MB, the
# most glibc's malloc raises its mmap threshold to, a block's matrices reuse
# the memory the block before them freed instead of fresh pages from the
# kernel every block (100,000 humanoid frames posed and written: 0.37 s of
# system time in blocks of 50 MB, 0.11 s in these).
BLOCK_JOINT_FRAMES = 196_608


def write_posed(out: BinaryIO, skeleton: Skeleton, poses, spec: TableSpec, frame_offset: int = 0,
                with_header: bool = True) -> None:
    """Pose ``poses`` (``spec.space``: world or local matrices) and write
    their CSV, TSV or JSON Lines table, a block of frames at a time: memory
    bounded by a block, and the same bytes as posing every frame at once
    (every block has at least 65 frames, so forward takes the drive it takes
    for the whole; a short tail joins the block before it). An error in a
    later block comes after earlier blocks were written: give it an output
    that is written whole or not at all (``fkcore.output.open_output`` of a
    file)."""
    from .kinematics import forward, local_transforms

    if spec.fmt not in ("csv", "tsv", "jsonl"):
        raise ValueError(f"write_posed writes csv, tsv or jsonl, not {spec.fmt!r}")
    n = poses.n_frames
    n_rows = n * (skeleton.n_joints if spec.joints is None else len(spec.joints))
    step = max(65, BLOCK_JOINT_FRAMES // max(1, skeleton.n_joints))
    starts = list(range(0, n, step))
    if len(starts) > 1 and n - starts[-1] < 65:
        starts.pop()
    stops = starts[1:] + [n]
    pose = forward if spec.space == "world" else local_transforms

    def posed(k):
        block = poses.frames(starts[k], stops[k]) if len(starts) > 1 else poses
        return block, pose(skeleton, block, first_frame=frame_offset + starts[k])

    if len(starts) == 1:            # a small table: no thread (nor its import) for one block
        block, matrices = posed(0)
        write_table(out, skeleton, matrices, spec, times=block.times, frame_offset=frame_offset,
                    with_header=with_header, bulk=n_rows >= BULK_ROWS)
        return
    # The next block is posed in a thread while this one is written (numpy
    # and the writer release the GIL): two blocks in hand at most. A bulk
    # table is one writer's for all blocks (its threads never wait for the
    # end of a block); it starts where write_table would have, after the
    # first block is posed.
    import contextlib
    from concurrent.futures import ThreadPoolExecutor

    bulk_table = spec.fmt in ("csv", "tsv") and spec.precision is None and n_rows >= BULK_ROWS
    with contextlib.ExitStack() as stack:
        ahead = stack.enter_context(ThreadPoolExecutor(1))
        coming = ahead.submit(posed, 0)
        writer = None
        for k, start in enumerate(starts):
            block, matrices = coming.result()
            if k + 1 < len(starts):
                coming = ahead.submit(posed, k + 1)
            if bulk_table and writer is None:
                if with_header:
                    _require_finite_columns(matrices, spec, _table_joints(skeleton, spec), skeleton, frame_offset)
                writer = stack.enter_context(_bulk_writer(out, skeleton, spec, block.times is not None, with_header))
            if writer is not None:
                writer.write(matrices, block.times, frame_offset + start)
            else:
                write_table(out, skeleton, matrices, spec, times=block.times, frame_offset=frame_offset + start,
                            with_header=with_header and start == 0, bulk=False)


def _bulk_writer(out, skeleton: Skeleton, spec: TableSpec, has_times: bool, with_header: bool):
    """A fast_tables.DelimitedWriter for the rows of a CSV/TSV table at full
    precision, after its header (when ``with_header``): what write_table
    writes first for such a table."""
    from .fast_tables import DelimitedWriter

    joints = _table_joints(skeleton, spec)
    sep = _delimited_start(out, skeleton, spec, has_times, with_header)
    return DelimitedWriter(out, skeleton, spec, joints, sep, _frames_per_batch(joints))


def _table_joints(skeleton: Skeleton, spec: TableSpec) -> np.ndarray:
    """The joints a table has rows for, once its names are known to be text."""
    _require_unicode_names(skeleton)
    return np.arange(skeleton.n_joints) if spec.joints is None else np.asarray(spec.joints)


def _frames_per_batch(joints: np.ndarray) -> int:
    return max(1, ROWS_PER_BATCH // max(1, len(joints)))


def _delimited_start(out: BinaryIO, skeleton: Skeleton, spec: TableSpec, has_times: bool, with_header: bool) -> bytes:
    """A CSV/TSV table's separator, its header line written first when
    ``with_header``."""
    sep = b"," if spec.fmt == "csv" else b"\t"
    if with_header:
        out.write(sep.join(c.encode() for c in header(skeleton, spec, has_times)) + b"\n")
    return sep


def _require_unicode_names(skeleton: Skeleton) -> None:
    """Names must be valid Unicode to be written (readers refuse lone
    surrogates; this keeps any other source from failing mid-table with an
    encoding error)."""
    from .errors import InputError
    from .jsontext import is_unicode

    for name in skeleton.names:
        if not is_unicode(name):
            raise InputError(f"joint {name!r}: its name is not valid Unicode (a lone surrogate)")
    for column, values in skeleton.attributes.items():
        for value in values:
            if isinstance(value, str) and not is_unicode(value):
                raise InputError(f"{column} {value!r} is not valid Unicode (a lone surrogate)")


def _blocks(matrices: np.ndarray, spec: TableSpec, joints: np.ndarray, skeleton: Skeleton, first_frame: int):
    """Positions (rows, 3) and the optional numeric tail (rows, K) or None."""
    # + 0.0: -0.0 -> 0.0, into a new contiguous array (F, k, 3), not a copy of
    # every matrix first
    positions = (matrices[:, joints, 3, :3] + 0.0).reshape(-1, 3)
    tail = []
    if "quat" in spec.columns or "matrix" in spec.columns:
        sel = matrices[:, joints]                               # (F, k, 4, 4)
    with np.errstate(over="ignore", invalid="ignore"):
        if "quat" in spec.columns:
            tail.append(transforms.quat_wxyz_from_matrix(sel).reshape(-1, 4))
        if "matrix" in spec.columns:
            tail.append(sel.reshape(-1, 16))
    tail = np.concatenate(tail, axis=1) + 0.0 if tail else None
    if tail is not None:
        _require_finite(tail, joints, skeleton, first_frame)
    return positions, tail


def _require_finite_columns(matrices: np.ndarray, spec: TableSpec, joints: np.ndarray, skeleton: Skeleton,
                            first_frame: int) -> None:
    """The rotation columns of the first batch of rows are numbers, checked
    before the header line is written: a table refused for them
    (``_require_finite``) in its first batch is then refused before any of
    its bytes, on stdout too, not after a header alone (a later batch is
    refused after the rows before it, as ever). Only a batch with a matrix
    that is not finite gets the columns made, to find and name it."""
    batch = matrices[:_frames_per_batch(joints)]
    if ("quat" in spec.columns or "matrix" in spec.columns) and not np.isfinite(batch[:, joints]).all():
        _blocks(batch, spec, joints, skeleton, first_frame)


def _require_finite(rows: np.ndarray, joints: np.ndarray, skeleton: Skeleton, first_frame: int) -> None:
    """Rotation columns (one row per frame and joint) must be numbers: forward
    checks positions, and a rotation part can overflow (scales of 1e200 on
    two joints) under a position that does not."""
    if np.isfinite(rows).all():
        return
    from .errors import InputError

    row = int(np.argwhere(~np.isfinite(rows).all(axis=1))[0, 0])
    frame, joint = divmod(row, len(joints))
    raise InputError(f"joint {skeleton.names[joints[joint]]!r}: its rotation is not finite in frame "
                     f"{first_frame + frame} (the scales or values overflow)")


def _format_numbers(block: np.ndarray, precision: int | None, sep: bytes) -> list[bytes]:
    """One byte string per row of ``block``, values joined by ``sep``."""
    if precision is None:
        import orjson  # shortest round-trip float text, in C, ~20 ns a value

        body = orjson.dumps(np.ascontiguousarray(block), option=orjson.OPT_SERIALIZE_NUMPY)
        rows = body[2:-2].split(b"],[")
        return rows if sep == b"," else [r.replace(b",", sep) for r in rows]
    fmt = sep.join([b"%.*g"] * block.shape[1])
    p = int(precision)
    return [fmt % tuple(itertools.chain.from_iterable((p, v) for v in row)) for row in block.tolist()]


def _text_cells(skeleton: Skeleton, spec: TableSpec, joints: np.ndarray) -> list[list]:
    """Per selected joint: its attribute values, then its parent's name."""
    cells = []
    for j in joints.tolist():
        row = [skeleton.attributes[k][j] for k in skeleton.attributes]
        if "parent" in spec.columns:
            p = int(skeleton.parents[j])
            row.append(skeleton.names[p] if p >= 0 else None)
        cells.append(row)
    return cells


def _delimited_rows(skeleton, matrices, spec, joints, times, first_frame, sep) -> bytes:
    n_frames, k = matrices.shape[0], len(joints)
    positions, tail = _blocks(matrices, spec, joints, skeleton, first_frame)
    xyz = _format_numbers(positions, spec.precision, sep)
    names = [_quote(str(skeleton.names[j]), sep) for j in joints.tolist()]
    prefixes = [b"%d" % (first_frame + f) + sep + name + sep for f in range(n_frames) for name in names]
    text = _text_cells(skeleton, spec, joints)
    if times is None and tail is None and not any(text):
        # The common case: one C-level join over (prefix, numbers, newline).
        return b"".join(itertools.chain.from_iterable(zip(prefixes, xyz, itertools.repeat(b"\n"))))
    time_cells = (None if times is None else
                  _format_numbers(np.asarray(times, dtype=np.float64)[:, None] + 0.0, spec.precision, sep))
    text_cells = [[_quote("" if v is None else str(v), sep) for v in row] for row in text]
    tail_cells = None if tail is None else _format_numbers(tail, spec.precision, sep)
    lines = []
    for r in range(n_frames * k):
        f, jj = divmod(r, k)
        cells = [prefixes[r] + xyz[r]]
        if time_cells is not None:
            cells.append(time_cells[f])
        cells += text_cells[jj]
        if tail_cells is not None:
            cells.append(tail_cells[r])
        lines.append(sep.join(cells))
    return b"\n".join(lines) + b"\n"


def _quote(cell: str, sep: bytes) -> bytes:
    """CSV quoting (RFC 4180) for cells holding the separator, quotes or newlines."""
    raw = cell.encode()
    if sep in raw or b'"' in raw or b"\n" in raw or b"\r" in raw:
        return b'"' + raw.replace(b'"', b'""') + b'"'
    return raw


def _rounded(values: list, precision: int | None) -> list:
    if precision is None:
        return values
    return [float(f"{v:.{precision}g}") for v in values]


def _jsonl_rows(skeleton, matrices, spec, joints, times, first_frame) -> bytes:
    """The JSON Lines rows of a batch: one object a row, keys in the
    header's order. Each row's text is put together from pieces made once
    (a joint's name and text cells, the keys) and the numbers' text, which
    orjson formats for the whole batch in one call: the bytes of
    ``orjson.dumps`` of each row's dict (``_jsonl_rows_by_dict``, which a
    test holds this to), about six times faster."""
    import orjson

    positions, tail = _blocks(matrices, spec, joints, skeleton, first_frame)
    cols = header(skeleton, spec, times is not None)
    if len(set(cols)) != len(cols):     # a name twice: a dict keeps the first place and the last value
        return _jsonl_rows_by_dict(skeleton, positions, tail, spec, joints, times, first_frame)
    n_frames, k = matrices.shape[0], len(joints)
    names = [orjson.dumps(str(skeleton.names[j])) for j in joints.tolist()]
    heads = [b'{"frame":%d,"joint":' % (first_frame + f) + name + b',"x":' for f in range(n_frames) for name in names]
    xyz = _json_numbers(positions, spec.precision)
    text_names, tail_names = _cell_and_tail_names(cols, times is not None, tail)
    text = [b"".join(b"," + orjson.dumps(key) + b":" + orjson.dumps(value) for key, value in zip(text_names, row))
            for row in _text_cells(skeleton, spec, joints)]
    if times is None and tail is None and not any(text):
        # The common case: one C-level join over every row's pieces.
        return b"".join(itertools.chain.from_iterable(zip(
            heads, xyz[0::3], itertools.repeat(b',"y":'), xyz[1::3], itertools.repeat(b',"z":'), xyz[2::3],
            itertools.repeat(b"}\n"))))
    time_cells = (None if times is None else
                  [b',"time":' + t for t in _json_numbers(np.asarray(times, dtype=np.float64) + 0.0, spec.precision)])
    if tail is not None:
        keys = [b"," + orjson.dumps(name) + b":" for name in tail_names]
        width = len(keys)
        values = _json_numbers(tail, spec.precision)
    lines = []
    for r in range(n_frames * k):
        f, jj = divmod(r, k)
        pieces = [heads[r], xyz[3 * r], b',"y":', xyz[3 * r + 1], b',"z":', xyz[3 * r + 2]]
        if time_cells is not None:
            pieces.append(time_cells[f])
        pieces.append(text[jj])
        if tail is not None:
            pieces += itertools.chain.from_iterable(zip(keys, values[width * r:width * (r + 1)]))
        pieces.append(b"}\n")
        lines.append(b"".join(pieces))
    return b"".join(lines)


def _cell_and_tail_names(cols: list, has_times: bool, tail) -> tuple[list, list]:
    """The header's names of the text cells (after frame, joint, x, y, z and
    time) and of the numeric tail (quat, matrix: ``tail``'s columns)."""
    width = 0 if tail is None else tail.shape[1]
    return cols[5 + has_times:len(cols) - width], cols[len(cols) - width:]


def _json_numbers(block: np.ndarray, precision: int | None) -> list[bytes]:
    """orjson's text of each number of ``block``, in row-major order, rounded
    to ``precision`` significant digits first (as ``_rounded``)."""
    import orjson

    flat = np.ascontiguousarray(block, dtype=np.float64).ravel()
    if precision is not None:
        flat = np.array(_rounded(flat.tolist(), precision), dtype=np.float64)
    return orjson.dumps(flat, option=orjson.OPT_SERIALIZE_NUMPY)[1:-1].split(b",") if len(flat) else []


def _jsonl_rows_by_dict(skeleton, positions, tail, spec, joints, times, first_frame) -> bytes:
    """The JSON Lines rows, one dict a row through ``orjson.dumps``: the
    definition ``_jsonl_rows`` keeps to, and its way for a header that
    names a column twice."""
    import orjson

    text_names, tail_names = _cell_and_tail_names(header(skeleton, spec, times is not None), times is not None, tail)
    text = _text_cells(skeleton, spec, joints)
    tail_rows = tail.tolist() if tail is not None else None
    k = len(joints)
    lines = []
    for r, (x, y, z) in enumerate(positions.tolist()):
        f, jj = divmod(r, k)
        obj = {"frame": first_frame + f, "joint": skeleton.names[int(joints[jj])]}
        obj.update(zip("xyz", _rounded([x, y, z], spec.precision)))
        if times is not None:
            obj["time"] = _rounded([float(times[f]) + 0.0], spec.precision)[0]
        obj.update(zip(text_names, text[jj]))
        if tail_rows is not None:
            obj.update(zip(tail_names, _rounded(tail_rows[r], spec.precision)))
        lines.append(orjson.dumps(obj))
    return b"\n".join(lines) + b"\n"


def _write_json(out, skeleton, matrices, spec, joints, times, meta):
    import orjson

    sel = matrices[:, joints]
    idx = joints.tolist()

    def numbers(a):
        a = np.ascontiguousarray(a + 0.0)
        if spec.precision is not None:
            return [[float(f"{v:.{spec.precision}g}") for v in row] for row in a.reshape(a.shape[0], -1).tolist()]
        return a

    frames = []
    for f in range(sel.shape[0]):
        frame = {"frame": f}
        if times is not None:
            frame["time"] = float(times[f]) + 0.0
        frame["positions"] = numbers(sel[f, :, 3, :3])
        if "quat" in spec.columns:
            with np.errstate(over="ignore", invalid="ignore"):
                quat = transforms.quat_wxyz_from_matrix(sel[f])
            _require_finite(quat, joints, skeleton, f)
            frame["quat_wxyz"] = numbers(quat)
        if "matrix" in spec.columns:
            _require_finite(sel[f].reshape(-1, 16), joints, skeleton, f)
            frame["matrices"] = numbers(sel[f].reshape(-1, 16))
        frames.append(frame)
    doc = {
        "format": "fk-table",
        "version": 1,
        **meta,
        "space": spec.space,
        "joints": [skeleton.names[j] for j in idx],
        "parents": [skeleton.names[int(skeleton.parents[j])] if skeleton.parents[j] >= 0 else None for j in idx],
    }
    for name, values in skeleton.attributes.items():
        doc[name] = [values[j] for j in idx]
    doc["frames"] = frames
    out.write(orjson.dumps(doc, option=orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_INDENT_2))
    out.write(b"\n")
