"""Write the joint coordinate table: one row per frame per joint.

The table is CSV on stdout unless -o or --format say otherwise. Columns:
frame, joint, x, y, z (world positions), then time when the frames have
times, then what --columns adds: parent; quat (qw, qx, qy, qz of the
rotation); matrix (m00 ... m33, row-major, row vectors). Numbers keep full
round-trip precision unless --precision is given.

examples:
  fk pose samples/arm4/arm4.json -a samples/arm4/arm4.angles.csv
  fk pose arm.json --set link1=30 --columns parent,quat -o pose.tsv
  fk pose humanoid.json -a walk.angles.json --format json -o walk.table.json
"""

from __future__ import annotations

from pathlib import Path

from . import common
from .text import count

EXTENSION_FORMATS = {".csv": "csv", ".tsv": "tsv", ".json": "json", ".jsonl": "jsonl", ".ndjson": "jsonl",
                     ".parquet": "parquet"}


def add_arguments(parser) -> None:
    common.add_hierarchy(parser, split_frames=True)
    common.add_angles(parser)
    common.add_times(parser)
    out = parser.add_argument_group("output")
    out.add_argument("-o", "--output", metavar="OUT",
                     help="output file, written whole or not at all (default: stdout)")
    out.add_argument("--format", choices=("csv", "tsv", "json", "jsonl", "parquet"),
                     help="table format (default: from OUT's extension, else csv); parquet: typed columns, "
                          "exact doubles")
    out.add_argument("--columns", metavar="LIST", default="",
                     help="more columns, comma-separated: parent, quat, matrix")
    out.add_argument("--joints", metavar="LIST",
                     help="only these joints, comma-separated (default: all, in skeleton order)")
    out.add_argument("--space", choices=("world", "local"), default="world",
                     help="world matrices, or each joint's local matrix relative to its parent")
    out.add_argument("--precision", type=int, metavar="DIGITS",
                     help="significant digits (default: the shortest text that reads back exactly)")
    out.add_argument("-q", "--quiet", action="store_true", help="no note on stderr after writing OUT")
    out.add_argument("--explain", metavar="JOINT",
                     help="instead of the table: the matrix-stack operations, with each matrix, that place JOINT "
                          "(one file, not a batch)")
    out.add_argument("--frame", type=int, metavar="K", help="the frame --explain explains (default 0)")


def run(args) -> int:
    import sys

    import fkcore
    from fkcore.errors import InputError
    from fkcore.tables import EXTRA_COLUMNS, TableSpec, write_posed, write_table

    from fkcore.output import resolve

    from .output import inputs_of, open_output, plan

    plan([args.output], inputs_of(args))
    columns = tuple(common.comma_list(args.columns))
    for col in columns:
        if col not in EXTRA_COLUMNS:
            raise InputError(f"unknown column set {col!r} (choose from {', '.join(EXTRA_COLUMNS)})", "--columns")
    if args.precision is not None and not 1 <= args.precision <= 17:
        raise InputError("digits must be between 1 and 17", "--precision")
    fmt = table_format(args)
    part = getattr(args, "frame_range", None)          # (start, stop): one part of --split-frames
    if fmt == "parquet" and args.output in (None, "-") and part is None:
        from .output import refuse_binary_terminal

        refuse_binary_terminal("-", "parquet")
    if args.frame is not None and args.explain is None:
        raise InputError("--frame picks the frame --explain explains; give --explain JOINT too", "--frame")

    scene = common.load_scene(args)
    skeleton = scene.skeleton
    joints = None
    if args.joints:
        joints = skeleton.resolve_list(args.joints, "--joints")
    if args.angles == "-" and args.explain is None and fmt in ("csv", "tsv", "jsonl") and not (
            args.time or args.frames or args.fps or args.animation):
        with open_output(args.output) as out:
            n_frames = _stream(args, skeleton, TableSpec(fmt=fmt, columns=columns, joints=joints,
                                                         precision=args.precision, space=args.space), out)
        if args.output and args.output != "-" and not args.quiet:
            sys.stderr.write(f"fk: wrote {args.output} ({count(n_frames, 'frame')}, streamed, {fmt})\n")
        return 0
    poses = common.load_poses(args, scene)
    first = 0
    if part is not None:
        first = part[0]
        poses = poses.frames(*part)
    if args.explain is not None:
        return _explain(args, skeleton, poses)
    spec = TableSpec(fmt=fmt, columns=columns, joints=joints, precision=args.precision, space=args.space)
    if fmt in ("csv", "tsv", "jsonl") and resolve(args.output).kind == "file":
        with open_output(args.output) as out:        # written whole or not at all: blocks may go in turn
            write_posed(out, skeleton, poses, spec, frame_offset=first, with_header=first == 0)
        return _said_written(args, skeleton, joints, poses, fmt)
    if args.space == "world":
        matrices = fkcore.forward(skeleton, poses, first_frame=first)
    else:
        matrices = fkcore.local_transforms(skeleton, poses, first_frame=first)
    meta = {"source": scene.source, "length_unit": scene.length_unit}
    if fmt == "parquet":
        from fkcore.parquet import table_bytes

        data = table_bytes(skeleton, matrices, spec, times=poses.times, frame_offset=first)   # whole, before the output opens
        with open_output(args.output) as out:
            out.write(data)
    else:
        with open_output(args.output) as out:
            write_table(out, skeleton, matrices, spec, times=poses.times, meta=meta, frame_offset=first,
                        with_header=first == 0)
    return _said_written(args, skeleton, joints, poses, fmt)


def _said_written(args, skeleton, joints, poses, fmt) -> int:
    import sys

    if args.output and args.output != "-" and not args.quiet:
        n_joints = skeleton.n_joints if joints is None else len(joints)
        sys.stderr.write(f"fk: wrote {args.output} ({count(poses.n_frames, 'frame')} x {count(n_joints, 'joint')}, {fmt})\n")
    return 0


def table_format(args) -> str:
    """The table format: --format, else OUT's extension, else CSV."""
    from fkcore.errors import InputError

    suffix = Path(args.output or "").suffix.lower()
    if args.format is None and suffix and suffix not in EXTENSION_FORMATS:
        raise InputError(f"cannot write {suffix!r} tables (fk pose writes: {', '.join(EXTENSION_FORMATS)}; "
                         "or say which with --format)", args.output)
    return args.format or EXTENSION_FORMATS.get(suffix, "csv")


def _explain(args, skeleton, poses) -> int:
    import sys

    from fkcore.errors import InputError
    from fkcore.explain import explain

    joint = skeleton.resolve(args.explain, "--explain")
    args.frame = 0 if args.frame is None else args.frame
    if not 0 <= args.frame < poses.n_frames:
        raise InputError(f"frame {args.frame} is not among the {count(poses.n_frames, 'frame')}", "--frame")
    base = {j: m[args.frame] for j, m in (poses.base_local or {}).items()}
    sys.stdout.write(explain(skeleton, poses.values[args.frame], joint, base))
    return 0


# Frames per batch when streaming: bounds memory, keeps the core batched.
STREAM_BATCH = 4096


def _stream(args, skeleton, spec, out) -> int:
    """``-a -``: read CSV or JSON Lines from stdin and write the rows of the
    frames that have arrived whenever the input pauses (and every
    STREAM_BATCH frames), so a slow producer sees its rows at once and an
    endless stream runs in bounded memory."""
    from fkcore import poses as angle_sets
    from fkcore.files import stdin_stream
    from fkcore.limits import LIMITS
    from fkcore.streams import line_batches
    from fkcore.tables import write_table

    from fkcore.limits import check_posing

    check_posing(1, skeleton.n_joints, "<stdin>")
    # a batch's matrices within --max-elements too, however many joints
    per_batch = max(1, min(STREAM_BATCH, LIMITS.elements // (16 * skeleton.n_joints)))
    batches = line_batches(stdin_stream(), max_lines=per_batch, max_line_bytes=LIMITS.input_bytes)
    frame = 0
    for poses, whole in _angle_batches(batches, skeleton, args):
        if args.set:
            poses = angle_sets.apply_sets(poses, skeleton, args.set, angle_unit=args.angle_unit)
        poses = angle_sets.check_limits(poses, skeleton, clamp=args.clamp, source="<stdin>", first_frame=frame)
        matrices = _posed_batch(skeleton, poses, spec.space, frame, whole)
        write_table(out, skeleton, matrices, spec, times=poses.times, frame_offset=frame, with_header=frame == 0)
        out.flush()
        frame += poses.n_frames
    return frame


def _posed_batch(skeleton, poses, space: str, first_frame: int, whole: bool):
    """A streamed batch's matrices, with the bits a file of these frames
    gives at any pace. How many frames a batch holds depends on how fast
    they came, and forward poses a few (up to SMALL_BATCH) by another drive,
    equal only to within an ulp: a short batch is posed padded with copies
    of its last frame to the many-frames drive, as every block of a file's
    table is (local matrices do not depend on the count). A ``whole`` angle
    set (a JSON document, read whole) is posed as its file is."""
    import numpy as np

    import fkcore
    from fkcore.stack import SMALL_BATCH

    if space != "world":
        return fkcore.local_transforms(skeleton, poses, first_frame=first_frame)
    n = poses.n_frames
    if n > SMALL_BATCH or whole:
        return fkcore.forward(skeleton, poses, first_frame=first_frame)
    padded = np.concatenate([poses.values, np.repeat(poses.values[-1:], SMALL_BATCH + 1 - n, axis=0)])
    return fkcore.forward(skeleton, fkcore.Poses(padded), first_frame=first_frame)[:n]


def _angle_batches(batches, skeleton, args):
    """(poses, whether they are the whole angle set) from batches of stdin's
    lines: CSV/TSV (the first line is the header), JSON Lines, or one JSON
    document (read whole)."""
    import json

    from fkcore import poses as angle_sets
    from fkcore.errors import InputError
    from fkcore.limits import LIMITS

    head = []
    for batch in batches:                          # the first line that is not blank
        head = [line for line in batch if line.strip()] if not head else head
        if head:
            break
    if not head:
        raise InputError("the angle set is empty", "<stdin>")
    first = head[0]
    if first.startswith(angle_sets.PARQUET_MAGIC):
        raise InputError("a Parquet angle set is read from a file (-a FILE.parquet), not streamed from stdin",
                         "<stdin>")
    if first.startswith(b"\xef\xbb\xbf"):          # a UTF-8 byte order mark, which a file's reader skips too
        first = first[3:]
    kind = "jsonl" if first.lstrip().startswith(b"{") else ("tsv" if b"\t" in first else "csv")
    if kind == "jsonl":
        try:
            whole = "frames" in json.loads(first)   # a whole angle-set document on one line
        except (ValueError, RecursionError):
            whole = True                            # one JSON document over several lines
        if whole:
            data, size = list(head), sum(map(len, head))
            for batch in batches:
                data += batch
                size += sum(map(len, batch))
                if size > LIMITS.input_bytes:
                    raise InputError(f"longer than {LIMITS.input_mib} MiB, fk's limit for an angle set "
                                     "(--max-input-mib raises it)", "<stdin>")
            yield angle_sets.parse_angles(_decoded(b"".join(data), 0), skeleton, fmt="json", source="<stdin>",
                                          angle_unit=args.angle_unit), True
            return
    header = None if kind == "jsonl" else first
    rest = head if kind == "jsonl" else head[1:]
    done = 0                                       # data lines parsed so far
    any_frames = False
    timed = None                                   # whether the stream's frames have times (its first batch's)
    for lines in _with_first(rest, batches):
        lines = [line for line in lines if line.strip()]
        if not lines:
            continue
        text = (header or b"").decode("utf-8-sig", "replace") + _decoded(b"".join(lines), done + (header is not None))
        try:
            poses = angle_sets.parse_angles(text, skeleton, fmt=kind, source="<stdin>", angle_unit=args.angle_unit)
        except InputError as err:
            if done:
                err.message = f"{err.message} (in the batch of frames from {done})"
            raise
        if timed is None:
            timed = poses.times is not None
        elif timed != (poses.times is not None):
            # a batch holds itself to this; the table's columns need the whole stream to
            raise InputError(f'frame {done}: give "time" on every line or on none', "<stdin>")
        any_frames = True
        done += len(lines)
        yield poses, False
    if not any_frames:
        raise InputError("the angle set has a header but no frames", "<stdin>")


def _with_first(first, batches):
    if first:
        yield first
    yield from batches


def _decoded(data: bytes, first_line: int) -> str:
    """``data`` as text; InputError naming the stream's line that is not UTF-8."""
    from fkcore.errors import InputError

    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = first_line + data[:err.start].count(b"\n") + 1
        raise InputError(f"line {line}: not UTF-8 text", "<stdin>") from None
