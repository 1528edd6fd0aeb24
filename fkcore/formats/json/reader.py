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

from ... import jsontext, transforms
from ...errors import InputError
from ...files import read_input
from ...scene import Scene
from ...skeleton import Channels, JointSpec, Skeleton, counted
from .state import JsonState

SCHEMA_FILE = "hierarchy-v1.json"
# A hierarchy is a small text file; refuse anything absurdly large up front.
MAX_BYTES = 64 << 20


@lru_cache(maxsize=1)
def schema() -> dict:
    """The JSON Schema of the format, as shipped in the package."""
    return json.loads((Path(__file__).resolve().parents[2] / "schemas" / SCHEMA_FILE).read_text("utf-8"))


def _validator():
    # The schema compiled ahead of time (validator_code.py writes it): a
    # module import is cached bytecode, where compiling it here took ~20 ms.
    from .schema_validator import validate

    return validate


@lru_cache(maxsize=1)
def _shape_validator():
    """One geometry shape's schema alone: the joint's ``geometry`` is one
    shape or a list of them (a oneOf), whose own failure says only that
    neither form matched; this finds the key that is wrong."""
    import fastjsonschema

    whole = schema()
    # the same $schema and $id as the whole schema: its "#/definitions/..." resolve within it
    alone = {key: whole[key] for key in ("$schema", "$id", "definitions") if key in whole}
    return fastjsonschema.compile({**alone, "$ref": "#/definitions/geometry"})


def read(path, **_options) -> Scene:
    source = str(path)
    data = read_input(path, max_bytes=MAX_BYTES, what="a joint hierarchy")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        raise InputError(f"not UTF-8 text (line {line}, byte {err.start}); not a JSON hierarchy", source) from None
    doc = jsontext.parse(text, source, object_pairs_hook=jsontext.no_duplicate_keys)
    return parse(doc, source)


def parse(doc, source: str = "<hierarchy>") -> Scene:
    """Build a Scene from an already-parsed JSON document."""
    # Numbers are checked below, where a message can say which value of
    # which joint; the walk refuses what no later step could handle.
    jsontext.check_values(doc, source, place=lambda path: _place(doc, path), finite=False)
    try:
        _validator()(doc)
    except ValueError as err:
        import fastjsonschema      # only for a document that fails (see validator_code.py)

        if not isinstance(err, fastjsonschema.JsonSchemaValueException):
            raise
        raise InputError(_other_document(doc) or _schema_message(err, doc), source) from None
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
                 state=JsonState(geometry=geometry, angle_scale=angle_scale))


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
            fail(f"limits has {counted(len(pairs), 'pair')}; the joint has {counted(channels.count, 'value')} "
                 f"({channels.describe()})")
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
    if not np.any(axis):
        fail(f"{key} axis {_json_shown(value)} has no direction")
    # divided by its largest component first: [1e308, 1e308, 0] and
    # [1e-320, 0, 0] are directions too, though their squares are not doubles
    return tuple(float(v) for v in transforms.unit_vectors(axis))


_JOINT_PATH = re.compile(r"^data\.joints\[(\d+)\]")

# What a key may hold, for messages about values that match no allowed form.
_FORMS = {
    "rotate": "x, y, z, ypr, an axis order such as xyz, or an axis [ax, ay, az]",
    "translate": "x, y, z, up to three distinct letters such as xyz, or an axis [ax, ay, az]",
}


def _other_document(doc) -> str | None:
    """What ``doc`` is, when it is plainly an angle set or a joint table given
    as the hierarchy (no ``joints``); None otherwise."""
    if not isinstance(doc, dict):
        return None
    if doc.get("format") == "fk-table":
        return "this is a joint table (what fk pose writes), not a joint hierarchy"
    if "joints" in doc:
        return None

    def numbers(value) -> bool:
        return (isinstance(value, (int, float)) and not isinstance(value, bool)) or (
            isinstance(value, list) and bool(value) and all(numbers(v) for v in value))

    # (an angle set's own keys besides its joints: as poses.read_angles takes them)
    values = {k: v for k, v in doc.items() if k not in ("units", "times", "format", "version")}
    if isinstance(doc.get("frames"), list) or (values and all(numbers(v) for v in values.values())):
        return "this is an angle set, not a joint hierarchy (give the hierarchy first, and this with -a)"
    return None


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
    if err.rule == "oneOf" and key == "geometry" and field == key:
        return _geometry_message(err.value, subject)
    return _rule_message(err, where, subject)


def _geometry_message(value, subject: str) -> str:
    """What is wrong with a joint's ``geometry`` (one shape or a list),
    naming the shape's key and what it may hold."""
    import fastjsonschema

    if isinstance(value, list) and not value:
        return f"{subject} is an empty list (give one shape, or a list of shapes)"
    shapes = list(enumerate(value)) if isinstance(value, list) else [(None, value)]
    for index, shape in shapes:
        here = subject if index is None else f"{subject}[{index}]"
        if not isinstance(shape, dict):
            return f"{here} must be a shape object ({{\"shape\": \"box\", ...}}); got {_json_shown(shape)}"
        try:
            _shape_validator()(shape)
        except fastjsonschema.JsonSchemaValueException as inner:
            name = inner.name or "data"
            field = name[len("data"):].lstrip(".")
            if inner.rule == "additionalProperties" and isinstance(inner.value, dict):
                allowed = set(schema()["definitions"]["geometry"]["properties"])
                extra = sorted(set(inner.value) - allowed)
                shown = ", ".join(map(repr, extra[:5])) + (f" and {len(extra) - 5:,} more" if len(extra) > 5 else "")
                return f"{here}: unknown key{'s' if len(extra) > 1 else ''} {shown} " \
                       f"(known: {', '.join(sorted(allowed))})"
            return _rule_message(inner, name, f"{here}.{field}" if field else here)
    return f"{subject} must be one shape object or a list of them; got {_json_shown(value)}"


def _range_text(definition) -> str | None:
    """What a numeric schema allows, in words: 'a whole number from 3 to
    256', 'a number above 0', 'a number from 0 to 1'; None when it is not
    a plain number."""
    if not isinstance(definition, dict) or definition.get("type") not in ("number", "integer"):
        return None
    noun = "a whole number" if definition["type"] == "integer" else "a number"
    low = ("from", definition["minimum"]) if "minimum" in definition else \
        ("above", definition["exclusiveMinimum"]) if "exclusiveMinimum" in definition else None
    high = ("to", definition["maximum"]) if "maximum" in definition else \
        ("below", definition["exclusiveMaximum"]) if "exclusiveMaximum" in definition else None
    if low and high:
        if low[0] == "from" and high[0] == "to":
            return f"{noun} from {low[1]:g} to {high[1]:g}"
        return f"{noun} {low[0]} {low[1]:g} and {high[0]} {high[1]:g}"
    if low:
        return f"{noun} of at least {low[1]:g}" if low[0] == "from" else f"{noun} above {low[1]:g}"
    if high:
        return f"{noun} of at most {high[1]:g}" if high[0] == "to" else f"{noun} below {high[1]:g}"
    return noun


_SCALE_FORMS = "a number above 0, or [sx, sy, sz]"


def _item_count_text(definition) -> str:
    """How many items a schema's array takes, in words ("exactly 3 items",
    "3 or 4 items: [yaw, pitch, roll] ..., or a quaternion [w, x, y, z]"),
    with the forms its description names."""
    low, high = definition.get("minItems"), definition.get("maxItems")
    if low is not None and low == high:
        text = f"exactly {counted(low, 'item')}"
    elif low is not None and high is not None:
        text = f"{low} {'or' if high == low + 1 else 'to'} {high} items"
    elif low is not None:
        text = f"at least {counted(low, 'item')}"
    else:
        text = f"at most {counted(high, 'item')}"
    forms = definition.get("description", "")
    if forms and len(forms) <= 100 and forms.startswith("["):      # the forms themselves, not a story
        text += f": {forms.rstrip('.')}"
    return text


def _rule_message(err, where: str, subject: str) -> str:
    """A schema failure of one value (at ``where``, fastjsonschema's name)
    in the user's words, led by ``subject``."""
    ranged = _range_text(err.definition)
    bounded = isinstance(err.definition, dict) and any(
        k in err.definition for k in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"))
    if err.rule in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum", "type") and ranged and bounded:
        return f"{subject} must be {ranged}; got {_json_shown(err.value)}"
    if err.rule == "oneOf" and subject.endswith(".scale"):
        return f"{subject} must be {_SCALE_FORMS}; got {_json_shown(err.value)}"
    if err.rule in ("minItems", "maxItems") and isinstance(err.value, list):
        return f"{subject} has {counted(len(err.value), 'item')}; it must have {_item_count_text(err.definition)}"
    if err.rule == "minLength" and isinstance(err.value, str):
        least = err.definition.get("minLength", 1)
        return f"{subject} must not be empty" if least == 1 else f"{subject} must have at least {least} characters"
    if err.rule == "const":
        return f"{subject} must be {json.dumps(err.rule_definition)}; got {_json_shown(err.value)}"
    if err.rule == "enum":
        return f"{subject} must be one of {', '.join(map(json.dumps, err.rule_definition))}; got {_json_shown(err.value)}"
    if err.rule == "required" and isinstance(err.value, dict):
        missing = [key for key in err.rule_definition if key not in err.value]
        if missing:
            return f"{subject} has no {' or '.join(map(json.dumps, missing))} key (it must have one)"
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
