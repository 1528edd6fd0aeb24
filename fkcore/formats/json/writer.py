"""Writing fk's JSON hierarchy format (and an angle set beside it).

A JSON source keeps everything: channels, limits, geometry, units. Other
sources (glTF, USD) become joints with ``rotate: "ypr"`` (as fk reads them)
and rest transforms split into ``offset``, ``rest_rotation`` (a quaternion
w, x, y, z) and ``rest_scale``. Every written document validates against the
shipped schema.
"""

from __future__ import annotations

import json
import math

import numpy as np

from ...errors import InputError
from ..base import require_trs
from .state import JsonState


def hierarchy_doc(scene) -> dict:
    sk = scene.skeleton
    t, q, s = require_trs(sk.rest_local, scene.source, "fk's JSON (offset, rest_rotation, rest_scale)")
    state = scene.state if isinstance(scene.state, JsonState) else JsonState()    # other formats: no geometry, degrees
    geometry, angle_scale = state.geometry, state.angle_scale
    doc = {"format": "fk-hierarchy", "version": 1}
    if scene.name:
        doc["name"] = str(scene.name)
    if scene.length_unit:
        doc["length_unit"] = scene.length_unit
    doc["angle_unit"] = "deg" if abs(angle_scale - math.pi / 180.0) < 1e-15 else "rad"
    doc["up"] = scene.up_axis if scene.up_axis in ("x", "y", "z") else "y"
    joints = []
    for j, name in enumerate(sk.names):
        joint = {"name": name, "parent": sk.names[sk.parents[j]] if sk.parents[j] >= 0 else None,
                 "offset": _numbers(t[j])}
        if not np.allclose(q[j], [1, 0, 0, 0], atol=1e-15, rtol=0):
            joint["rest_rotation"] = _numbers(q[j])
        if not np.allclose(s[j], 1.0, atol=1e-15, rtol=0):
            joint["rest_scale"] = _numbers(s[j])
        ch = sk.channels[j]
        if ch.rotate is not None:
            joint["rotate"] = list(ch.rotate) if isinstance(ch.rotate, tuple) else ch.rotate
        if ch.translate is not None:
            joint["translate"] = list(ch.translate) if isinstance(ch.translate, tuple) else ch.translate
        start = int(sk.value_start[j])
        lim = sk.limits[start:start + ch.count]
        if ch.count and np.all(np.isfinite(lim)):
            scale = np.where(np.arange(ch.count) < ch.rotation_count, 1.0 / angle_scale, 1.0)
            joint["limits"] = [_numbers(pair * sc) for pair, sc in zip(lim, scale)]
        if name in geometry:
            joint["geometry"] = geometry[name] if len(geometry[name]) > 1 else geometry[name][0]
        joints.append(joint)
    doc["joints"] = joints
    return doc


def angles_doc(skeleton, values: np.ndarray, times=None) -> dict:
    """An angle set (degrees) holding ``values`` (F, V) in fk's units."""
    frames = []
    for row in values:
        frame = {}
        for j, name in enumerate(skeleton.names):
            ch = skeleton.channels[j]
            if not ch.count:
                continue
            start = int(skeleton.value_start[j])
            vals = row[start:start + ch.count].copy()
            vals[: ch.rotation_count] = np.degrees(vals[: ch.rotation_count])
            if np.any(vals):
                frame[name] = _numbers(vals) if ch.count > 1 else float(vals[0]) + 0.0
        frames.append(frame)
    doc = {"units": "deg", "frames": frames}
    if times is not None:
        doc["times"] = [float(v) for v in times]
    return doc


def write(target: str, export) -> None:
    """The hierarchy to ``target`` and, for frames from an angle set, the
    angle set beside it (``angles_path``): both or neither. JSON holds link
    geometry and channel values, not meshes or transform keys."""
    from ...output import all_or_nothing, open_output
    from .reader import parse

    scene = export.scene
    if export.meshes and not isinstance(scene.state, JsonState):
        export.note("JSON holds its own link geometry only: this file's meshes are left out")
    if export.local_frames is not None and ((not isinstance(scene.state, JsonState) and not export.angle_set)
                                            or export.poses.base_local):
        raise InputError("JSON cannot hold this animation (no translation or scale keys per joint); "
                         "convert to glTF or USD instead", scene.source)
    doc = hierarchy_doc(scene)
    parse(doc, target)             # what we write must read back: schema and joint checks
    with all_or_nothing():
        with open_output(target) as out:
            out.write(encode(doc))
        if export.angle_set:
            with open_output(angles_path(target)) as out:
                out.write(encode(angles_doc(scene.skeleton, export.poses.values)))


def angles_path(target: str) -> str:
    """Where a JSON hierarchy's angle set goes: beside it, as NAME.angles.json."""
    from pathlib import Path

    return str(Path(target).with_suffix("")) + ".angles.json"


def encode(doc: dict) -> bytes:
    return (json.dumps(doc, indent=1) + "\n").encode()


def _numbers(values) -> list:
    out = [float(v) + 0.0 for v in np.asarray(values).ravel()]
    if not all(math.isfinite(v) for v in out):
        raise InputError("a transform holds a non-finite number")
    return out
