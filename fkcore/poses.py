"""Angle sets: one pose or many frames of joint values.

Formats (the README's "Angle sets" section is the reference):

* JSON, one pose: ``{"j1": [30, 45, 0], "root": 90}``; many frames:
  ``{"frames": [{...}, {...}], "units": "rad", "times": [0.0, 0.5]}``.
* JSON Lines: one pose object per line (``.jsonl``, ``.ndjson``).
* CSV/TSV, wide: header ``frame,<joint>,<joint>.<i>,...``; a one-value joint
  is a column ``<joint>``, a joint with several values has ``<joint>.0``,
  ``<joint>.1``, ... (or ``<joint>.yaw``, ``<joint>.tx``, ...). Optional
  ``frame`` and ``time`` columns.
* ``--set joint=v[,v...]`` on the command line, over every frame.
* In Python (``as_poses``, behind ``fkcore.forward``): a mapping is one pose
  as a JSON pose document, a list of mappings is frames.

Angles are degrees unless the file says ``"units": "rad"`` (or the caller
passes ``angle_unit="rad"``); they are converted to radians here, once.
Translations are lengths in the hierarchy's unit. Joints not mentioned stay
at rest (value 0).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from . import jsontext
from .errors import InputError
from .files import read_input
from .limits import LIMITS, check
from .skeleton import Skeleton, did_you_mean

ANGLE_UNITS = {"deg": math.pi / 180.0, "degrees": math.pi / 180.0, "rad": 1.0, "radians": 1.0}

# Refuse angle-set files larger than this before reading them whole.
MAX_ANGLE_FILE_BYTES = 2 << 30


@dataclass
class Poses:
    """Joint values per frame.

    values : ndarray, shape (F, skeleton.n_values); radians for angles,
        lengths for translations, in the skeleton's value order
    times : ndarray, shape (F,), or None; seconds (or time codes), when the
        frames have times
    base_local : {joint index: ndarray (F, 4, 4)}, or None; per-frame local
        matrices that replace those joints' rest transforms (an animation's
        pose), so that ``Local_j = Motion_j(values) @ base_local[j]``
    """

    values: np.ndarray
    times: np.ndarray | None = None
    base_local: dict | None = None

    @property
    def n_frames(self) -> int:
        return int(self.values.shape[0])

    def frames(self, start: int, stop: int) -> "Poses":
        """Frames ``start`` .. ``stop - 1`` (views, not copies)."""
        return Poses(self.values[start:stop], None if self.times is None else self.times[start:stop],
                     None if self.base_local is None else {j: m[start:stop] for j, m in self.base_local.items()})


def rest(skeleton: Skeleton, n_frames: int = 1) -> Poses:
    return Poses(np.zeros((n_frames, skeleton.n_values)))


def read_angles(path, skeleton: Skeleton, *, angle_unit: str | None = None,
                sets: Sequence[str] = (), clamp: bool = False) -> Poses:
    """Read an angle set from ``path`` (``"-"`` is stdin) for ``skeleton``.

    ``angle_unit`` ("deg" or "rad") applies where the file states none;
    ``sets`` are ``joint=v[,v...]`` overrides applied to every frame.
    Values outside a joint's limits are an error unless ``clamp``.
    """
    source = "<stdin>" if str(path) == "-" else str(path)
    data = read_input(path, max_bytes=MAX_ANGLE_FILE_BYTES, what="an angle set")
    if data.startswith(PARQUET_MAGIC):
        poses = _from_parquet(data, skeleton, source, _unit_scale(angle_unit or "deg", source))
    elif (poses := _from_large_table(data, path, skeleton, source, angle_unit)) is None:
        text = _decoded(data, path, source)
        poses = parse_angles(text, skeleton, fmt=_guess_format(path, text), source=source,
                             angle_unit=angle_unit)
    if sets:
        poses = apply_sets(poses, skeleton, sets, angle_unit=angle_unit)
    return check_limits(poses, skeleton, clamp=clamp, source=source)


def parse_angles(text: str, skeleton: Skeleton, *, fmt: str, source: str,
                 angle_unit: str | None = None) -> Poses:
    """Parse angle-set text in format ``fmt`` ("json", "jsonl", "csv", "tsv")."""
    default_scale = _unit_scale(angle_unit or "deg", source)
    try:
        if fmt == "json":
            return _from_json(_load_json(text, source), skeleton, source, default_scale)
        if fmt == "jsonl":
            return _from_jsonl(text, skeleton, source, default_scale)
        return _from_table(text, skeleton, source, default_scale, "\t" if fmt == "tsv" else ",")
    except InputError as err:
        raise err.with_source(source)


def apply_sets(poses: Poses, skeleton: Skeleton, sets: Sequence[str], *,
               angle_unit: str | None = None) -> Poses:
    """Apply ``joint=v[,v...]`` to every frame (over what a file says)."""
    scale = _unit_scale(angle_unit or "deg", "--set")
    values = poses.values.copy()
    for item in sets:
        name, sep, raw = item.partition("=")
        if not sep or not name:
            raise InputError(f"expected JOINT=VALUE[,VALUE...], got {item!r}", "--set")
        j = skeleton.resolve(name.strip(), "--set")
        texts = [v.strip(_SPACE) for v in raw.split(",")]
        try:
            numbers = [parse_number(v) for v in texts]
        except ValueError:
            raise InputError(f"joint {name!r}: values must be numbers (plain decimals such as -12.5 or "
                             f"1e-3), got {raw!r}", "--set") from None
        row = _joint_row(skeleton, j, numbers, scale, "--set", texts=texts)
        values[:, _slice(skeleton, j)] = row
    return Poses(values, poses.times, poses.base_local)


def sets_only(skeleton: Skeleton, sets: Sequence[str], *, angle_unit: str | None = None,
              clamp: bool = False) -> Poses:
    """One frame from ``--set`` items alone (no angle-set file)."""
    poses = apply_sets(rest(skeleton), skeleton, sets, angle_unit=angle_unit)
    return check_limits(poses, skeleton, clamp=clamp, source="--set")


def as_poses(poses, skeleton: Skeleton, *, what: str = "poses") -> Poses | None:
    """``poses`` in any form ``fkcore.forward`` takes, as Poses (None stays None).

    * ``Poses`` (``read_angles``, ``sets_only``, ...): as it is.
    * A mapping: one pose as a JSON pose document is, ``{"link0": 30, "j1":
      [30, 45, 0]}``: joint name -> a number or a list of numbers, angles in
      degrees (``"units": "rad"`` says radians), translations in the
      hierarchy's length unit; ``{"frames": [...], "units": ..., "times":
      ...}`` is many frames. Names, units, value counts, finiteness and
      limits are checked as for an angle-set file (InputError).
    * A list (or tuple) of mappings: frames, one pose each, in degrees.
    * A numpy array of shape (F, n_values) or (n_values,): values in the
      skeleton's value order (``skeleton.value_labels()``), radians for
      angles; checked only for its shape (ValueError).

    Anything else is a TypeError naming these forms.
    """
    if poses is None or isinstance(poses, Poses):
        return poses
    if isinstance(poses, np.ndarray):
        values = poses[np.newaxis] if poses.ndim == 1 else poses
        return Poses(values)
    if isinstance(poses, Mapping):
        doc = _json_like(poses)
    elif isinstance(poses, (list, tuple)) and poses and all(isinstance(p, Mapping) for p in poses):
        doc = {"frames": _json_like(poses)}
    else:
        raise TypeError(_wanted(poses, what))
    return check_limits(_from_json(doc, skeleton, what, ANGLE_UNITS["deg"]), skeleton, clamp=False, source=what)


def _json_like(value):
    """A mapping as the JSON document it stands for: mappings become dicts,
    tuples and numpy arrays lists, numpy numbers Python numbers (anything
    else is left for the pose checks to name)."""
    if isinstance(value, Mapping):
        return {key: _json_like(v) for key, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_like(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic) and not isinstance(value, np.bool_):
        return value.item()
    return value


def _wanted(poses, what: str) -> str:
    if isinstance(poses, (str, Path)):
        hint = "; to read an angle-set file, use fkcore.read_angles(path, skeleton)"
    elif isinstance(poses, (list, tuple)) and poses and all(isinstance(p, (int, float)) for p in poses):
        hint = "; for values in pose-vector order, give np.array([...]) in radians"
    else:
        hint = ""
    if isinstance(poses, (list, tuple)) and not poses:
        got = f"an empty {type(poses).__name__}"
    elif isinstance(poses, (list, tuple)):
        got = f"a {type(poses).__name__} holding {type(next(p for p in poses if not isinstance(p, Mapping))).__name__}"
    else:
        got = type(poses).__name__
    return (f"{what} must be a Poses (fkcore.read_angles), a mapping of joint name -> a number or a list of numbers, degrees for angles "
            f"(one pose, as an angle-set JSON pose), a list of such mappings (frames), a numpy array "
            f"of shape (frames, n_values) or (n_values,) in radians, or None (the rest pose); got {got}{hint}")


def combine(angles: Poses, animated: Poses, *, source: str) -> Poses:
    """Angle values on top of an animated pose, frame by frame.

    Either side may hold one frame, which then holds for every frame of the
    other; otherwise their frame counts must agree.
    """
    fa, ft = angles.n_frames, animated.n_frames
    if fa != ft and 1 not in (fa, ft):
        raise InputError(f"the angle set has {fa} frames and the animation {ft} times; "
                         "they must agree, or one of them must be a single frame", source)
    n = max(fa, ft)
    values = np.broadcast_to(angles.values, (n, angles.values.shape[1])).copy()
    base = {j: np.broadcast_to(m, (n, 4, 4)) for j, m in (animated.base_local or {}).items()}
    times = animated.times if animated.times is not None and len(animated.times) == n else angles.times
    return Poses(values, times, base)


def check_limits(poses: Poses, skeleton: Skeleton, *, clamp: bool, source: str, first_frame: int = 0) -> Poses:
    """``poses`` within the joints' limits (clamped when ``clamp``), with
    mimic values derived from their leaders; a value of its own given to a
    mimic joint (not 0, not the derived one) is an error. ``first_frame``
    numbers the first of these frames in messages (a batch of a stream)."""
    if skeleton.mimics:
        derived = skeleton.derive(poses.values)
        for target, origin, _, _ in skeleton.mimics:
            given = poses.values[:, target]
            if np.any((given != 0) & (given != derived[:, target])):
                joint, leader = (_alias_of(skeleton, _value_owner(skeleton, v)[0]) for v in (target, origin))
                raise InputError(f"joint {joint!r} follows joint {leader!r} (it mimics it): give {leader!r} a "
                                 "value instead", source)
    checked = _within_limits(poses, skeleton, clamp=clamp, source=source, first_frame=first_frame)
    return Poses(skeleton.derive(checked.values), checked.times, checked.base_local) if skeleton.mimics else checked


def _alias_of(skeleton: Skeleton, name: str) -> str:
    """The name an angle set gives a joint: its alias when it has one (URDF joint names)."""
    return next((alias for alias, j in skeleton.aliases.items() if skeleton.names[j] == name), name)


def _within_limits(poses: Poses, skeleton: Skeleton, *, clamp: bool, source: str, first_frame: int) -> Poses:
    lo, hi = skeleton.limits[:, 0], skeleton.limits[:, 1]
    if _all_within(poses.values, lo, hi):
        return poses
    if not np.all(np.isfinite(poses.values)):
        f, v = np.argwhere(~np.isfinite(poses.values))[0]
        joint, k = _value_owner(skeleton, v)
        label = value_label(skeleton, skeleton.index[joint], k)
        raise InputError(f"frame {first_frame + f}: joint {_alias_of(skeleton, joint)!r}: {label} is not finite "
                         f"({float(poses.values[f, v])!r})", source)
    outside = (poses.values < lo) | (poses.values > hi)
    if not outside.any():
        return poses
    if clamp:
        return Poses(np.clip(poses.values, lo, hi), poses.times, poses.base_local)
    f, v = np.argwhere(outside)[0]
    joint, k = _value_owner(skeleton, v)
    unit, scale = ("deg", 180.0 / math.pi) if skeleton.value_is_angle[v] else ("", 1.0)
    # as Python floats: a limit of 1e308 rad is inf degrees, not numpy's overflow warning on stderr
    value, low, high = (float(x) * scale for x in (poses.values[f, v], lo[v], hi[v]))
    shown = f"{value:g}{' ' + unit if unit else ''}"
    label = value_label(skeleton, skeleton.index[joint], k)
    # (named as an angle set names it: a URDF joint, not the link it moves)
    raise InputError(
        f"joint {_alias_of(skeleton, joint)!r}: {label} = {shown} is outside its limits "
        f"[{low:g}, {high:g}] (frame {first_frame + f}; --clamp clamps instead)", source)


def _all_within(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether every value is finite and within its column's [lo, hi]: from
    each column's least and greatest value (nan carries through both), two
    reductions and no array of the values' size; False sends the caller to
    the checks that name the first value that is not."""
    if values.size == 0:
        return True
    least, greatest = _column_extremes(values)
    return bool(np.isfinite(least).all() and np.isfinite(greatest).all()
                and (least >= lo).all() and (greatest <= hi).all())


def _column_extremes(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each column's min and max; the rows folded k at a time into rows k
    times as long first (a C-ordered array: a longer inner loop, faster)."""
    n, width = values.shape
    k = 16 if values.flags.c_contiguous and n >= 64 else 1
    whole = n - n % k
    folded = values[:whole].reshape(whole // k, k * width)
    least = folded.min(axis=0).reshape(k, width).min(axis=0)
    greatest = folded.max(axis=0).reshape(k, width).max(axis=0)
    if whole < n:
        least = np.minimum(least, values[whole:].min(axis=0))
        greatest = np.maximum(greatest, values[whole:].max(axis=0))
    return least, greatest


# -- reading -------------------------------------------------------------------

# The first bytes of hierarchy files no angle set starts with.
_HIERARCHY_MAGIC = ((b"glTF", "a binary glTF (GLB) file"), (b"#usda", "a USD layer"),
                    (b"PXR-USDC", "a USD layer"))


PARQUET_MAGIC = b"PAR1"


def _from_parquet(data: bytes, skeleton: Skeleton, source: str, scale: float) -> Poses:
    """A wide angle set stored as Parquet: the CSV angle set's columns, typed
    (angles in degrees unless --angle-unit says radians)."""
    from .parquet import angle_columns

    names, table = angle_columns(data, skeleton, source, LIMITS.frames)
    if not len(table):
        raise InputError("the angle set has no frames", source)
    return _from_columns(_column_targets(names, skeleton, source), table.T, len(table), skeleton, source, scale,
                         lambda r, c: repr(float(table[r, c])))


def _decoded(data: bytes, path, source: str) -> str:
    for magic, what in _HIERARCHY_MAGIC:
        if data.startswith(magic):
            raise InputError(f"this is {what}, {_HIERARCHY_HINT}", source)
    if data.startswith(b"PK\x03\x04") and Path(str(path)).suffix.lower() == ".usdz":
        raise InputError(f"this is a USD package, {_HIERARCHY_HINT}", source)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        raise InputError(f"not UTF-8 text (line {line}, byte {err.start})", source) from None


def _guess_format(path, text: str) -> str:
    suffix = Path(str(path)).suffix.lower()
    if suffix in (".json",):
        return "json"
    if suffix in (".jsonl", ".ndjson"):
        return "jsonl"
    if suffix == ".tsv":
        return "tsv"
    if suffix == ".csv":
        return "csv"
    head = text.lstrip()[:1]
    if head in ("{", "["):
        # A JSON document, or JSON Lines when it holds several lines of objects.
        try:
            json.loads(text)
            return "json"
        except (ValueError, RecursionError):
            return "jsonl"
    first = text.split("\n", 1)[0]
    return "tsv" if "\t" in first else "csv"


def _load_json(text: str, source: str):
    doc = jsontext.parse(text, source, object_pairs_hook=jsontext.no_duplicate_keys)
    # Values and times are checked as numbers where they are used; the walk
    # (for lone surrogates and integers too large for a float) runs only when
    # the text could hold them, so large angle sets are not walked twice.
    if jsontext.may_need_checking(text):
        jsontext.check_values(doc, source, finite=False)
    return doc


def _check_frames(n_frames: int, skeleton: Skeleton, source: str) -> None:
    """Refuse more frames (or frame values) than fk's limits before allocating them."""
    check("frames", n_frames, "frames in the angle set", source)
    check("elements", n_frames * skeleton.n_values, f"values in its {n_frames:,} frames", source)


def _from_json(doc, skeleton: Skeleton, source: str, default_scale: float) -> Poses:
    if not isinstance(doc, dict):
        raise InputError("an angle set is a JSON object (one pose, or {\"frames\": [...]})", source)
    other = _other_document(doc, skeleton)
    if other:
        raise InputError(other, source)
    if "frames" in doc:
        unknown = sorted(map(str, set(doc) - {"frames", "units", "times", "format", "version"}))
        if unknown:
            raise InputError(f"unknown key{'s' if len(unknown) > 1 else ''} beside \"frames\": "
                             f"{', '.join(unknown)}", source)
        frames = doc["frames"]
        if not isinstance(frames, list) or not frames:
            raise InputError("\"frames\" must be a non-empty list of pose objects", source)
        scale = _unit_scale(doc.get("units"), source) if "units" in doc else default_scale
        _check_frames(len(frames), skeleton, source)
        times = _times(doc.get("times"), len(frames), source)
    else:
        frames = [{k: v for k, v in doc.items() if k != "units"}]
        scale = _unit_scale(doc.get("units"), source) if "units" in doc else default_scale
        times = None
    values = np.zeros((len(frames), skeleton.n_values))
    for f, frame in enumerate(frames):
        if not isinstance(frame, dict):
            raise InputError(f"frame {f}: a pose is an object of joint name: a number or a list of numbers", source)
        _fill_row(values[f], frame, skeleton, scale, source, f"frame {f}: " if "frames" in doc else "")
    return Poses(values, times)


# What a document that is not an angle set is, by keys no angle set has (a
# key that names one of the skeleton's joints is a joint, whatever it says).
_HIERARCHY_HINT = "not an angle set (give it as the HIERARCHY argument)"


def _other_document(doc: dict, skeleton: Skeleton) -> str | None:
    """What ``doc`` is, when it is a joint hierarchy, a glTF document or a
    joint table given as an angle set; None when it may be an angle set."""
    def has(key, kind):
        return key in doc and isinstance(doc[key], kind) and skeleton.lookup(key) is None

    fmt = doc.get("format") if skeleton.lookup("format") is None else None
    if fmt == "fk-hierarchy" or (has("joints", list) and fmt is None and "frames" not in doc):
        return f"this is a joint hierarchy, {_HIERARCHY_HINT}"
    if has("asset", dict):
        return f"this is a glTF document, {_HIERARCHY_HINT}"
    if fmt == "fk-table" or _is_table_row(doc, skeleton):
        return ("this is a joint table (what fk pose writes), not an angle set "
                "(an angle set holds joint values: {\"<joint>\": number or [numbers]}, or {\"frames\": [...]})")
    return None


def _is_table_row(obj: dict, skeleton: Skeleton) -> bool:
    """Whether ``obj`` is a row of a JSON Lines joint table: a ``joint`` name
    and its position, where the skeleton has no joints of those names."""
    return all(k in obj and skeleton.lookup(k) is None for k in ("joint", "x", "y", "z"))


def _from_jsonl(text: str, skeleton: Skeleton, source: str, default_scale: float) -> Poses:
    rows, times = [], []
    walk = jsontext.may_need_checking(text)
    for lineno, line in enumerate(jsontext.lines(text), start=1):
        if not line.strip():
            continue
        if len(rows) == LIMITS.frames:
            _check_frames(len(rows) + 1, skeleton, source)
        try:
            obj = jsontext.parse(line, None, object_pairs_hook=jsontext.no_duplicate_keys)
            if walk:
                jsontext.check_values(obj, None, finite=False)
        except InputError as err:
            raise InputError(f"line {lineno}: {err.message}", source) from None
        if not isinstance(obj, dict):
            raise InputError(f"line {lineno}: each line is one pose object", source)
        scale = _unit_scale(obj.pop("units"), source) if "units" in obj else default_scale
        times.append(obj.pop("time", None))
        if (times[-1] is None) != (times[0] is None):
            raise InputError(f"line {lineno}: give \"time\" on every line or on none", source)
        if not rows and _is_table_row(obj, skeleton):
            raise InputError(f"line {lineno}: {_other_document(obj, skeleton)}", source)
        obj.pop("frame", None)
        row = np.zeros(skeleton.n_values)
        _fill_row(row, obj, skeleton, scale, source, f"line {lineno}: ")
        rows.append(row)
    if not rows:
        raise InputError("the angle set holds no frames", source)
    _check_frames(len(rows), skeleton, source)
    return Poses(np.array(rows), _times(times, len(rows), source) if times[0] is not None else None)


def _fill_row(row: np.ndarray, frame: dict, skeleton: Skeleton, scale: float, source: str, where: str):
    """One pose object into ``row``; ``where`` leads messages ("frame 3: ", "line 4: ")."""
    seen: dict[int, str] = {}       # a joint by its name and its alias (a URDF joint's): as a key given twice
    for name, value in frame.items():
        j = skeleton.lookup(name) if isinstance(name, str) else None
        if j is None:
            text = skeleton.not_found(name) if isinstance(name, str) else f"unknown joint {name!r}"
            raise InputError(f"{where}{text}", source)
        if j in seen:
            raise InputError(f"{where}{seen[j]!r} and {name!r} name the same joint", source)
        seen[j] = name
        numbers = value if isinstance(value, list) else [value]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in numbers):
            raise InputError(f"{where}joint {name!r}: values must be numbers", source)
        row[_slice(skeleton, j)] = _joint_row(skeleton, j, numbers, scale, source, where)


# From this many bytes a CSV/TSV angle set is first offered to the bulk
# reader (fast_tables: pyarrow's import pays for itself from here).
BULK_TABLE_BYTES = 2_000_000
_BOM = b"\xef\xbb\xbf"


def _from_large_table(data: bytes, path, skeleton: Skeleton, source: str, angle_unit: str | None) -> Poses | None:
    """``read_angles``'s Poses of a large CSV/TSV angle set of plain numbers,
    read in bulk from the bytes (no text made of them); None for any other
    input, which is then decoded and read as always."""
    if len(data) < BULK_TABLE_BYTES or any(data.startswith(magic) for magic, _ in _HIERARCHY_MAGIC):
        return None
    start = len(_BOM) if data.startswith(_BOM) else 0
    try:
        first_line = data[start:data.find(b"\n", start)].decode()
    except UnicodeDecodeError:
        return None
    fmt = _guess_format(path, first_line)        # as from the whole text, when the first line is the header
    if fmt not in ("csv", "tsv"):
        return None
    from .fast_tables import plain_numbers

    plain = plain_numbers(data, start, "\t" if fmt == "tsv" else ",", LIMITS.frames)
    if plain is None:
        return None
    return _from_plain(*plain, skeleton, source, _unit_scale(angle_unit or "deg", source))


def _from_plain(header: list[str], chunks: list, skeleton: Skeleton, source: str, scale: float) -> Poses:
    """Poses from what the bulk reader read (runs of rows, an array per
    column each; every value finite), checked as ``_from_table`` checks what
    it reads, in its order."""
    targets = _column_targets(header, skeleton, source)
    n_rows = sum(len(columns[0]) for columns in chunks)     # the bulk reader reads a column at least
    _check_frames(n_rows, skeleton, source)
    values = np.zeros((n_rows, skeleton.n_values))
    scaled = [(c, target, scale if skeleton.value_is_angle[target] else 1.0)
              for c, target in enumerate(targets) if target is not None and target != "time"]
    start = 0
    for columns in chunks:
        _fill_rows(values, start, columns, scaled)
        start += len(columns[0])
    times = None
    if "time" in targets:
        times = np.concatenate([columns[targets.index("time")] for columns in chunks])
    return Poses(values, times)


def _from_table(text: str, skeleton: Skeleton, source: str, scale: float, delimiter: str) -> Poses:
    if len(text) >= BULK_TABLE_BYTES and (data := _utf8(text)) is not None:
        from .fast_tables import plain_numbers

        plain = plain_numbers(data, 0, delimiter, LIMITS.frames)
        if plain is not None:
            return _from_plain(*plain, skeleton, source, scale)
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError("the angle set is empty", source)
    try:
        header = next(csv.reader([lines[0]], delimiter=delimiter, strict=True))
    except csv.Error as err:
        reason = "a quote is opened and never closed" if "unexpected end of data" in str(err) else str(err)
        raise InputError(f"the header is not a table row ({reason})", source) from None
    header = [h.strip() for h in header]
    targets = _column_targets(header, skeleton, source)
    body = "\n".join(lines[1:])
    if not body:
        raise InputError("the angle set has a header but no frames", source)
    rows = _csv_rows(body, delimiter, source)
    _check_frames(len(rows), skeleton, source)
    for r, row in enumerate(rows):
        if len(row) != len(header):
            raise InputError(f"row {r + 1}: {len(row)} fields, the header has {len(header)}", source)
    table = _table_numbers(body, rows, header, delimiter, source)
    return _from_columns(targets, table.T, len(table), skeleton, source, scale, lambda r, c: rows[r][c].strip())


def _utf8(text: str) -> bytes | None:
    try:
        return text.encode()
    except UnicodeEncodeError:                 # a lone surrogate: the general reader names it
        return None


def _column_targets(header: list[str], skeleton: Skeleton, source: str) -> list:
    """Per column of a wide angle set: the value it sets, "time", or None (frame)."""
    if all(c in header and skeleton.lookup(c) is None for c in ("joint", "x", "y", "z")):
        raise InputError("this is a joint table (what fk pose writes), not an angle set "
                         "(an angle set has a column per joint value: <joint> or <joint>.<i>)", source)
    targets = []
    seen: dict[int, str] = {}
    for col in header:
        if col == "frame":
            targets.append(None)
            continue
        if col == "time":
            if "time" in targets:
                raise InputError("the header names the column 'time' twice", source)
            targets.append("time")
            continue
        v = _column_value(col, skeleton, source)
        if v in seen:
            raise InputError(f"columns {seen[v]!r} and {col!r} set the same value", source)
        seen[v] = col
        targets.append(v)
    return targets


_ROWS_PER_BLOCK = 4096


def _from_columns(targets: list, columns, n_rows: int, skeleton: Skeleton, source: str, scale: float,
                  cell) -> Poses:
    """Poses from a wide angle set's numbers, ``columns[c]`` the ``n_rows``
    values of column c (a table's transpose, or separate arrays);
    ``cell(r, c)`` shows a value as the file holds it, for messages."""
    values = np.zeros((n_rows, skeleton.n_values))
    times = None
    scaled = []                                  # (column, value, factor)
    for c, target in enumerate(targets):
        if target == "time":
            times = np.array(columns[c])
            if not np.all(np.isfinite(times)):
                r = int(np.argwhere(~np.isfinite(times))[0, 0])
                raise InputError(f"row {r + 1}, column 'time': not a finite number: {cell(r, c)!r}", source)
        elif target is not None:
            column = columns[c]
            if not np.all(np.isfinite(column)):
                r = int(np.argmax(~np.isfinite(column)))
                joint, k = _value_owner(skeleton, target)
                raise InputError(f"row {r + 1} (frame {r}): joint {joint!r}: "
                                 f"{value_label(skeleton, skeleton.index[joint], k)} is not finite "
                                 f"({_cut(cell(r, c))})", source)
            scaled.append((c, target, scale if skeleton.value_is_angle[target] else 1.0))
    _fill_rows(values, 0, columns, scaled)
    return Poses(values, times)


def _fill_rows(values: np.ndarray, start: int, columns, scaled: list) -> None:
    """``values[start + r, target] = columns[c][r] * factor`` for each
    (c, target, factor) in ``scaled``: rows a block at a time, every column
    into it, so that the block stays in cache (a column at a time over all
    rows would touch every row's memory once per column)."""
    n_rows = len(columns[scaled[0][0]]) if scaled else 0
    for first in range(0, n_rows, _ROWS_PER_BLOCK):
        rows = slice(first, first + _ROWS_PER_BLOCK)
        into = slice(start + first, start + min(n_rows, first + _ROWS_PER_BLOCK))
        for c, target, factor in scaled:
            np.multiply(columns[c][rows], factor, out=values[into, target])


# A number as fk reads it from text (CSV cells, --set values): an optional
# sign, ASCII digits with an optional point, an optional exponent; or the
# words inf, infinity and nan (read, then refused as not finite where a
# value must be finite). Python's float() also takes "1_000", digits of other
# scripts ("\u0663") and surrounding Unicode spaces: none of those is a number here.
# The fraction is ``(?:\.[0-9]*)?``, not ``\.?[0-9]*``: that splits a run of
# digits between its two ``[0-9]`` in every way before giving up, and a cell of
# 20,000 digits and an x took 8 s to refuse (a 131,072-character cell, minutes).
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[+-]?(?:inf|infinity|nan)",
                     re.IGNORECASE)
_SPACE = " \t"


def parse_number(text: str) -> float:
    """``text`` (spaces and tabs around it allowed) as a float, when it is a
    plain decimal number (see ``_NUMBER``); else ValueError. The one parser
    of numbers in angle-set tables and ``--set``."""
    stripped = text.strip(_SPACE)
    if not _NUMBER.fullmatch(stripped):
        raise ValueError(f"not a number: {text!r}")
    return float(stripped)


def _table_numbers(body: str, rows: list[list[str]], header: list[str], delimiter: str,
                   source: str) -> np.ndarray:
    """The cells of a table as floats (rows x columns), every cell read by
    ``parse_number``'s rules; a cell that is not a number is named by row and
    column. A body of only digits, signs, points, exponents, spaces and
    delimiters holds nothing float() reads more loosely, and is converted at
    once."""
    if not rows:
        return np.zeros((0, len(header)))
    plain = re.compile(f"[0-9eE+\\-. \t\n{re.escape(delimiter)}]*")
    if plain.fullmatch(body):
        try:
            return np.array(rows, dtype=np.float64)
        except ValueError:
            pass                          # an empty cell or a stray sign: named below
    table = np.empty((len(rows), len(header)))
    for r, row in enumerate(rows):
        for c, cell in enumerate(row):
            try:
                table[r, c] = parse_number(cell)
            except ValueError:
                raise InputError(f"row {r + 1}, column {header[c]!r}: not a number: {_cut(cell)!r}", source) from None
    return table


def _csv_rows(body: str, delimiter: str, source: str) -> list[list[str]]:
    """The rows of a table body; the csv module's own errors (a field over its
    size limit, a NUL byte, a quote that is never closed) named by row."""
    reader = csv.reader(io.StringIO(body), delimiter=delimiter, strict=True)
    rows = []
    try:
        for row in reader:
            rows.append(row)
            if len(rows) > LIMITS.frames:
                check("frames", len(rows), "frames in the angle set", source)
    except csv.Error as err:
        reason = "a quote is opened and never closed" if "unexpected end of data" in str(err) else str(err)
        raise InputError(f"row {len(rows) + 1}: not a table row ({reason})", source) from None
    return rows


def _column_value(col: str, skeleton: Skeleton, source: str) -> int:
    """The pose-vector index a CSV column sets."""
    if skeleton.lookup(col) is not None:
        j = skeleton.lookup(col)
        count = skeleton.channels[j].count
        if count == 1:
            return int(skeleton.value_start[j])
        if count == 0:
            raise InputError(f"column {col!r}: joint {col!r} is fixed (it has no values)", source)
        raise InputError(f"column {col!r}: joint {col!r} has {count} values: name them "
                         f"{col}.0 ... {col}.{count - 1}", source)
    name, dot, suffix = col.rpartition(".")
    if not dot or skeleton.lookup(name) is None:
        if (name or col) in skeleton.ambiguous:
            raise InputError(f"column {col!r}: {skeleton.not_found(name or col)}", source)
        raise InputError(f"column {col!r}: unknown joint{did_you_mean(name or col, skeleton.names)}", source)
    j = skeleton.lookup(name)
    ch = skeleton.channels[j]
    names = ch.value_names()
    if suffix.isdigit() and int(suffix) < ch.count:
        k = int(suffix)
    elif suffix in names:
        k = names.index(suffix)
    else:
        hint = ", ".join(f"{name}.{i}" for i in range(ch.count)) or "none: the joint is fixed"
        raise InputError(f"column {col!r}: joint {name!r} has no value {suffix!r} (its columns: {hint})", source)
    return int(skeleton.value_start[j]) + k


def _joint_row(skeleton: Skeleton, j: int, numbers: Sequence[float], scale: float, source: str,
               where: str = "", texts: Sequence[str] | None = None):
    """Joint j's values in fk's units (radians for angles), checked: as many
    as the joint takes, every one finite. ``where`` leads the message
    ("frame 3: "); ``texts`` are the numbers as given, shown when one is not
    finite."""
    ch = skeleton.channels[j]
    if len(numbers) != ch.count:
        what = "is fixed (no values)" if ch.count == 0 else f"takes {ch.count} value{'s' if ch.count > 1 else ''} ({ch.describe()})"
        raise InputError(f"{where}joint {skeleton.names[j]!r} {what}, got {len(numbers)}", source)
    row = np.array(numbers, dtype=np.float64)
    if not np.all(np.isfinite(row)):
        k = int(np.argmax(~np.isfinite(row)))
        shown = _cut(texts[k]) if texts is not None else repr(float(row[k]))
        raise InputError(f"{where}joint {skeleton.names[j]!r}: {value_label(skeleton, j, k)} "
                         f"is not finite ({shown})", source)
    row[: ch.rotation_count] *= scale
    return row


def value_label(skeleton: Skeleton, j: int, k: int) -> str:
    """Value k (from 0) of joint j in a message: by its place counted from 1,
    of how many, and its name: ``value 2 of 3 (pitch)``."""
    ch = skeleton.channels[j]
    names = ch.value_names()
    name = f" ({names[k]})" if k < len(names) else ""
    return f"value {k + 1} of {ch.count}{name}"


def _cut(text: str, width: int = 40) -> str:
    """A value's text as given, cut to ``width`` characters (it may be huge)."""
    return text if len(text) <= width else text[: width - 3] + "..."


def _slice(skeleton: Skeleton, j: int) -> slice:
    s = int(skeleton.value_start[j])
    return slice(s, s + skeleton.channels[j].count)


def _value_owner(skeleton: Skeleton, v: int) -> tuple[str, int]:
    # The last joint starting at or before v owns it (fixed joints own none).
    j = int(np.searchsorted(skeleton.value_start, v, side="right") - 1)
    return skeleton.names[j], int(v - skeleton.value_start[j])


def _unit_scale(unit, source: str) -> float:
    if not isinstance(unit, str) or unit not in ANGLE_UNITS:
        raise InputError(f"unknown angle unit {unit!r} (use \"deg\" or \"rad\")", source)
    return ANGLE_UNITS[unit]


def _times(raw, n: int, source: str) -> np.ndarray | None:
    if raw is None:
        return None
    if not isinstance(raw, list) or len(raw) != n or not all(
            isinstance(t, (int, float)) and not isinstance(t, bool) for t in raw):
        raise InputError(f"\"times\" must be a list of {n} numbers, one per frame", source)
    times = np.array(raw, dtype=np.float64)
    if not np.all(np.isfinite(times)):
        raise InputError("\"times\" holds a non-finite number", source)
    return times
