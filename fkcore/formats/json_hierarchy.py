"""fk's own JSON hierarchy format, version 1.

The shipped JSON Schema (``fkcore/schemas/hierarchy-v1.json``) checks the
shape of the document; this module checks what a schema cannot (names,
parents, cycles, finite numbers, limits that fit the channels) and builds the
Skeleton. The README's "JSON hierarchy format" section documents every key.
"""

from __future__ import annotations

import json
import math
import re
from functools import lru_cache
from pathlib import Path

import numpy as np

from .. import jsontext, transforms
from ..errors import InputError
from ..files import read_input
from ..scene import Scene
from ..skeleton import Channels, JointSpec, Skeleton

SCHEMA_FILE = "hierarchy-v1.json"
# A hierarchy is a small text file; refuse anything absurdly large up front.
MAX_BYTES = 64 << 20


@lru_cache(maxsize=1)
def schema() -> dict:
    """The JSON Schema of the format, as shipped in the package."""
    return json.loads((Path(__file__).resolve().parent.parent / "schemas" / SCHEMA_FILE).read_text("utf-8"))


@lru_cache(maxsize=1)
def _validator():
    import fastjsonschema  # compiled once per process, only when JSON is read

    return fastjsonschema.compile(schema())


def read(path, **_options) -> Scene:
    source = str(path)
    data = read_input(path, max_bytes=MAX_BYTES, what="a joint hierarchy")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        raise InputError(f"not UTF-8 text (line {line}, byte {err.start}); not a JSON hierarchy", source) from None
    doc = jsontext.parse(text, source, object_pairs_hook=_no_duplicate_keys)
    return parse(doc, source)


def parse(doc, source: str = "<hierarchy>") -> Scene:
    """Build a Scene from an already-parsed JSON document."""
    import fastjsonschema

    # Numbers are checked below, where a message can say which value of
    # which joint; the walk refuses what no later step could handle.
    jsontext.check_values(doc, source, place=lambda path: _place(doc, path), finite=False)
    try:
        _validator()(doc)
    except fastjsonschema.JsonSchemaValueException as err:
        raise InputError(_schema_message(err, doc), source) from None
    angle_scale = math.pi / 180.0 if doc.get("angle_unit", "deg") == "deg" else 1.0
    specs = [_joint(j, angle_scale, source) for j in doc["joints"]]
    skeleton = Skeleton.from_joints(specs, source)
    geometry = {}
    for raw in doc["joints"]:
        if "geometry" in raw:
            shapes = raw["geometry"] if isinstance(raw["geometry"], list) else [raw["geometry"]]
            for shape in shapes:
                _check_numbers(shape, f"joint {raw['name']!r}: geometry", source)
            geometry[raw["name"]] = shapes
    return Scene(skeleton=skeleton, source=source, format="json", name=doc.get("name"),
                 length_unit=doc.get("length_unit"), up_axis=doc.get("up", "y"),
                 metadata={"geometry": geometry, "angle_scale": angle_scale})


def _place(doc, path) -> str:
    """A JSON path in the user's words: ``joint 'a': offset[1]``."""
    if len(path) >= 2 and path[0] == "joints" and isinstance(path[1], int):
        try:
            name = doc["joints"][path[1]]["name"]
        except (KeyError, TypeError, IndexError):
            name = None
        label = f"joint {name!r}" if _printable_name(name) else f"joint {path[1]}"
        rest = jsontext.path_text(path[2:]) if len(path) > 2 else ""
        return f"{label}: {rest}" if rest else label
    return f"hierarchy: {jsontext.path_text(path)}" if path else "hierarchy"


def _check_numbers(value, where: str, source: str) -> None:
    """Refuse non-finite numbers (1e400 parses as infinity) anywhere in ``value``."""
    items = value.values() if isinstance(value, dict) else value if isinstance(value, list) else [value]
    for item in items:
        if isinstance(item, (dict, list)):
            _check_numbers(item, where, source)
        elif isinstance(item, float) and not math.isfinite(item):
            raise InputError(f"{where} holds a non-finite number", source)


def _joint(raw: dict, angle_scale: float, source: str) -> JointSpec:
    name = raw["name"]

    def fail(message: str):
        raise InputError(f"joint {name!r}: {message}", source)

    offset = np.array(raw.get("offset", [0.0, 0.0, 0.0]), dtype=np.float64)
    if not np.all(np.isfinite(offset)):
        fail("offset holds a non-finite number")
    channels = Channels(rotate=_rotation_spec(raw.get("rotate"), fail),
                        translate=_translation_spec(raw.get("translate"), fail))
    rest = transforms.translation(offset)
    if "rest_rotation" in raw:
        rr = np.array(raw["rest_rotation"], dtype=np.float64)
        if not np.all(np.isfinite(rr)):
            fail("rest_rotation holds a non-finite number")
        if rr.size == 3:
            rot = transforms.rotation_yaw_pitch_roll(*(rr * angle_scale))
        else:
            if not np.any(rr):
                fail("rest_rotation quaternion [w, x, y, z] has zero length")
            rot = transforms.matrix_from_quat_wxyz(rr)
        rest = rot @ rest  # rotate in the joint's frame, then offset in the parent's
    if "rest_scale" in raw:
        factors = np.array(raw["rest_scale"], dtype=np.float64)
        if not np.all(np.isfinite(factors)):
            fail("rest_scale holds a non-finite number")
        rest = transforms.scaling(factors) @ rest
    limits = None
    if "limits" in raw:
        pairs = raw["limits"]
        if len(pairs) != channels.count:
            fail(f"limits has {len(pairs)} pair(s); the joint has {channels.count} value(s) ({channels.describe()})")
        limits = []
        for k, (lo, hi) in enumerate(pairs):
            if not (math.isfinite(lo) and math.isfinite(hi)):
                fail(f"limits[{k}] holds a non-finite number")
            if lo > hi:
                fail(f"limits[{k}] has min {lo:g} above max {hi:g}")
            scale = angle_scale if k < channels.rotation_count else 1.0
            limits.append((lo * scale, hi * scale))
    return JointSpec(name=name, parent=raw.get("parent"), rest_local=rest, channels=channels,
                     limits=tuple(limits) if limits is not None else None)


def _rotation_spec(value, fail):
    if value is None:
        return None
    if isinstance(value, str):
        if value != "ypr" and re.search(r"(.)\1", value):
            fail(f"rotate {value!r} turns twice in a row about the same axis")
        return value
    return _unit_axis(value, "rotate", fail)


def _translation_spec(value, fail):
    if value is None:
        return None
    if isinstance(value, str):
        if len(set(value)) != len(value):
            fail(f"translate {value!r} names an axis twice")
        return value
    return _unit_axis(value, "translate", fail)


def _unit_axis(value, key, fail) -> tuple[float, float, float]:
    axis = np.array(value, dtype=np.float64)
    if not np.all(np.isfinite(axis)):
        fail(f"{key} axis holds a non-finite number")
    norm = float(np.linalg.norm(axis))
    if norm == 0.0:
        fail(f"{key} axis [0, 0, 0] has no direction")
    return tuple(float(v) for v in axis / norm)


def _no_duplicate_keys(pairs):
    obj = {}
    for key, value in pairs:
        if key in obj:
            raise InputError(f"key {key!r} appears twice in one object")
        obj[key] = value
    return obj


_JOINT_PATH = re.compile(r"^data\.joints\[(\d+)\]")

# What a key may hold, for messages about values that match no allowed form.
_FORMS = {
    "rotate": "x, y, z, ypr, an axis order such as xyz, or an axis [ax, ay, az]",
    "translate": "x, y, z, up to three distinct letters such as xyz, or an axis [ax, ay, az]",
}


def _schema_message(err, doc) -> str:
    """Say what is wrong in the user's words, naming the joint where there is one."""
    where = err.name or "data"
    match = _JOINT_PATH.match(where)
    if match:
        index = int(match.group(1))
        try:
            name = doc["joints"][index]["name"]
        except (KeyError, TypeError, IndexError):
            name = None
        label = f"joint {name!r}" if _printable_name(name) else f"joint {index}"
        field = where[match.end():].lstrip(".")
    else:
        label, field = "hierarchy", where[len("data"):].lstrip(".")
    subject = f"{label}: {field}" if field else label
    key = field.split("[")[0]
    if err.rule == "additionalProperties" and isinstance(err.value, dict):
        allowed = set(_properties_at(match is not None))
        extra = sorted(set(err.value) - allowed)
        shown = ", ".join(map(repr, extra[:5])) + (f" and {len(extra) - 5:,} more" if len(extra) > 5 else "")
        return f"{subject}: unknown key{'s' if len(extra) > 1 else ''} {shown} " \
               f"(known: {', '.join(sorted(allowed))})"
    if err.rule == "oneOf" and key in _FORMS:
        return f"{subject} must be {_FORMS[key]}; got {_json_shown(err.value)}"
    if err.rule in ("minItems", "maxItems") and isinstance(err.value, list):
        return f"{subject} has {len(err.value)} item(s); it must {err.message.split(' must ', 1)[1]}"
    if err.rule == "const":
        return f"{subject} must be {json.dumps(err.rule_definition)}; got {_json_shown(err.value)}"
    if err.rule == "enum":
        return f"{subject} must be one of {', '.join(map(json.dumps, err.rule_definition))}; got {_json_shown(err.value)}"
    return err.message.replace(where, subject, 1)


def _printable_name(name) -> bool:
    """Whether a joint's name can label it in a message (else its index does)."""
    return isinstance(name, str) and len(name) <= 200 and jsontext.is_unicode(name)


def _json_shown(value, width: int = 60) -> str:
    """``value`` as JSON, cut to ``width`` characters (a hostile value may be huge)."""
    text = json.dumps(value) if not isinstance(value, (list, dict)) or len(value) <= 16 else \
        f"a {'list' if isinstance(value, list) else 'object'} of {len(value):,} items"
    return text if len(text) <= width else text[: width - 3] + "..."


def _properties_at(in_joint: bool) -> list[str]:
    s = schema()
    return list((s["definitions"]["joint"] if in_joint else s)["properties"])
