"""``--split-frames N``: one long angle set or animation posed by fk pose in
tasks of N frames (local workers or Dask), the parts joined in order into
one table with the same bytes as one run: each part numbers its frames from
where it starts, and only the first writes the header."""

from __future__ import annotations

import argparse

from . import exitcodes

SPLITS = ("csv", "tsv", "jsonl", "parquet")       # tables whose rows stand alone (not one JSON document)


def run(command: str, module, args, paths: list[str], run_tasks) -> int:
    import sys

    from fkcore.errors import InputError

    from . import common
    from .output import inputs_of, open_output, plan

    size = args.split_frames
    if command != "pose":
        raise InputError("splits the frames of fk pose (its joint table)", "--split-frames")
    if len(paths) != 1:
        raise InputError("splits one long input; for many files, a batch already runs one task a file",
                         "--split-frames")
    if size < 1:
        raise InputError(f"must be at least 1 frame, got {size}", "--split-frames")
    fmt = module.table_format(args)
    if fmt not in SPLITS:
        raise InputError(f"a {fmt} table is one document; split {', '.join(SPLITS)} tables", "--split-frames")
    if "-" in (args.angles, paths[0]) or args.explain is not None:
        raise InputError("needs the angle set and hierarchy as files (every task reads them), and a table",
                         "--split-frames")
    plan([args.output], [paths[0]] + inputs_of(args))
    whole = _copy(args, hierarchy=paths[0])
    poses = common.load_poses(whole, common.load_scene(whole))
    tasks = [(module.__name__, _copy(whole, output="-", format=fmt, quiet=True, frame_range=part))
             for part in cuts(poses, size)]
    n_frames = poses.n_frames
    results = run_tasks(tasks)
    failed = next(((code, err) for code, _, err in results if code != 0), None)
    if failed is not None:
        sys.stderr.write(failed[1])
        return failed[0]
    parts = [out for _, out, _ in results]
    data = _joined_parquet(parts) if fmt == "parquet" else b"".join(parts)
    with open_output(args.output) as out:
        out.write(data)
    if args.output not in (None, "-") and not args.quiet:
        sys.stderr.write(f"fk: wrote {args.output} ({n_frames:,} frames in {len(tasks)} parts, {fmt})\n")
    return exitcodes.OK


def cuts(poses, size: int) -> list[tuple[int, int]]:
    """(start, stop) of each part. fkcore.forward takes one of three drives by
    the frames it is given (a few frames; an animation with no values on top;
    many frames), equal to a unit in the last place only: every part must
    take the drive the whole would, so a short last part joins the one
    before, and a split that would change the drive is not made."""
    import numpy as np

    from fkcore.stack import SMALL_BATCH

    n = poses.n_frames
    size = max(size, SMALL_BATCH + 1)
    starts = list(range(0, n, size))
    if n <= SMALL_BATCH or len(starts) == 1:
        return [(0, n)]
    if n - starts[-1] <= SMALL_BATCH:
        starts.pop()
    parts = list(zip(starts, starts[1:] + [n]))
    animated = bool(poses.base_local) and not np.any(poses.values)
    if bool(poses.base_local) and not animated and any(not np.any(poses.values[a:b]) for a, b in parts):
        return [(0, n)]
    return parts


def _copy(args, **changes):
    copy = argparse.Namespace(**vars(args))
    copy.split_frames = None
    for key, value in changes.items():
        setattr(copy, key, value)
    return copy


def _joined_parquet(parts: list[bytes]) -> bytes:
    """One Parquet file of the parts' rows, in order, written as one table is."""
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.concat_tables([pq.read_table(io.BytesIO(part)) for part in parts]).combine_chunks()
    sink = io.BytesIO()
    pq.write_table(table, sink)
    return sink.getvalue()
