"""The one glTF 2.0 writer (.gltf, .glb): skeletons with their animation and
meshes (``encode``, for fk convert and fk mesh --animate), and posed meshes
(``encode_meshes``, for fk mesh).

* Every joint becomes a node (same name, same hierarchy) with its rest
  transform as translation, rotation and scale; quaternions go out as glTF's
  (x, y, z, w), converted here and only here.
* Frames become one animation named "fk": LINEAR translation, rotation and
  scale keys of each joint's local transform at the given times, for every
  joint whose local transform changes.
* Rigid parts (mesh geometry in a joint's frame) are primitives of their
  joint's own node's mesh, so animating the skeleton animates them.
* Posed meshes: one root node each, vertices in world space, in their order.
* Normals are written only when every one is of unit length (a collapsed
  scale leaves zero normals, which glTF does not allow).

Local matrices must be translation, rotation and positive scale (no shear),
which fk's skeletons always are; anything else is an error.
"""

from __future__ import annotations

import base64
import json
import struct

import numpy as np

from ... import transforms
from ...errors import InputError
from ..base import FLOAT32_MAX, require_trs
from .state import GltfMeshOrigin

FLOAT, UINT32 = 5126, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


UINT16 = 5123


def _check_float32(values, what: str, source: str) -> None:
    """Refuse values a 32-bit float cannot hold (they would become infinity)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size and np.max(np.abs(values)) > FLOAT32_MAX:
        worst = float(values.flat[int(np.argmax(np.abs(values)))])
        raise InputError(f"{what} {worst:g} is beyond glTF's 32-bit floats (at most {FLOAT32_MAX:.3g} in size); "
                         "convert to USD, which holds doubles", source)


class _Buffer:
    def __init__(self, doc, source: str = ""):
        self.doc = doc
        self.blob = bytearray()
        self.source = source

    def add(self, array: np.ndarray, component: int, kind: str, target=None, minmax=False, what="a value") -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        if component == FLOAT:
            _check_float32(array, what, self.source)
        data = np.ascontiguousarray(array, dtype=np.float32 if component == FLOAT else np.uint32)
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": data.nbytes}
        if target:
            view["target"] = target
        self.blob += data.tobytes()
        self.doc["bufferViews"].append(view)
        acc = {"bufferView": len(self.doc["bufferViews"]) - 1, "componentType": component,
               "count": int(data.shape[0]), "type": kind}
        if minmax:
            flat = data.reshape(data.shape[0], -1)
            acc["min"] = [float(v) for v in flat.min(axis=0)]
            acc["max"] = [float(v) for v in flat.max(axis=0)]
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def add_joints(self, indices: np.ndarray) -> int:
        """A JOINTS_n accessor: unsigned shorts, four per vertex."""
        while len(self.blob) % 4:
            self.blob.append(0)
        data = np.ascontiguousarray(indices, dtype="<u2")
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": data.nbytes,
                                        "target": ARRAY_BUFFER})
        self.blob += data.tobytes()
        self.doc["accessors"].append({"bufferView": len(self.doc["bufferViews"]) - 1, "componentType": UINT16,
                                      "count": int(data.shape[0]), "type": "VEC4"})
        return len(self.doc["accessors"]) - 1


def encode(skeleton, *, local_frames: np.ndarray | None = None, times: np.ndarray | None = None,
           parts=(), binary: bool = True, source: str = "", pose: np.ndarray | None = None) -> bytes:
    """The glTF bytes (GLB when ``binary``) of a skeleton, optional animation
    (``local_frames`` (F, J, 4, 4) at ``times`` (F,) seconds) and rigid parts;
    ``pose`` (J, 4, 4), one posed frame, gives the nodes' transforms instead
    of the rest (skins keep their inverse bind matrices, so they show it)."""
    doc = {"asset": {"version": "2.0", "generator": "fk"}, "scene": 0,
           "scenes": [{"nodes": [int(r) for r in skeleton.roots]}], "nodes": [],
           "bufferViews": [], "accessors": [], "buffers": []}
    buf = _Buffer(doc, source)
    t, q, s = require_trs(skeleton.rest_local if pose is None else pose, source)
    for j, name in enumerate(skeleton.names):
        _check_float32(t[j], f"joint {name!r}: its rest translation", source)
        _check_float32(s[j], f"joint {name!r}: its rest scale", source)
        node = {"name": name}
        if np.any(t[j]):
            node["translation"] = [float(v) for v in t[j]]
        if not np.allclose(q[j], [1, 0, 0, 0], atol=0, rtol=0):
            node["rotation"] = [float(v) for v in transforms.xyzw_from_wxyz(q[j])]
        if np.any(s[j] != 1.0):
            node["scale"] = [float(v) for v in s[j]]
        if skeleton.children[j]:
            node["children"] = [int(c) for c in skeleton.children[j]]
        doc["nodes"].append(node)
    if parts:
        _meshes(doc, buf, parts)
    if local_frames is not None and len(local_frames) > 1:
        _animation(doc, buf, local_frames, np.asarray(times, dtype=np.float64), (t, q, s), source)
    return _finish(doc, buf, binary)


def _finish(doc, buf, binary: bool) -> bytes:
    """The document with its buffer: GLB, or glTF with the buffer embedded."""
    if not doc.get("materials", True):
        del doc["materials"]
    doc["buffers"].append({"byteLength": len(buf.blob)})
    if not doc["accessors"]:
        del doc["accessors"], doc["bufferViews"], doc["buffers"]
    if binary:
        return _glb(doc, bytes(buf.blob))
    if buf.blob:
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(bytes(buf.blob)).decode()
    return json.dumps(doc, indent=1).encode()


def encode_meshes(meshes, *, binary: bool = True, source: str = "") -> bytes:
    """The glTF bytes of posed meshes: one root node per mesh (its name),
    identity transforms, vertices in world space, in their own order."""
    doc = {"asset": {"version": "2.0", "generator": "fk"}, "scene": 0,
           "scenes": [{"nodes": list(range(len(meshes)))}], "nodes": [], "meshes": [], "materials": [],
           "bufferViews": [], "accessors": [], "buffers": []}
    buf = _Buffer(doc, source)
    for k, mesh in enumerate(meshes):
        doc["nodes"].append({"name": mesh.name, "mesh": k})
        doc["meshes"].append({"name": mesh.name, "primitives": [_primitive(doc, buf, mesh)]})
    return _finish(doc, buf, binary)


def _meshes(doc, buf, parts) -> None:
    """Meshes on the skeleton's own nodes, so that reading the file back gives
    the same joints: rigid parts as primitives of their joint's node's mesh;
    each skinned part on a node of its own (its source node when it names one,
    else any joint node without a mesh: glTF ignores a skinned node's
    transform); static parts, which no node could carry, on new root nodes."""
    doc["meshes"], doc["materials"] = [], []
    n_joints = len(doc["nodes"])
    holders: dict[int, list] = {}
    free = list(range(n_joints))
    for part in parts:
        if not part.skinned and part.joint is not None:
            holders.setdefault(part.joint, []).append(part)
    taken = set(holders)
    for part in parts:
        if not part.skinned:
            continue
        preferred = part.origin.joint_node if isinstance(part.origin, GltfMeshOrigin) else None
        if preferred is None or preferred in taken:
            preferred = next((j for j in free if j not in taken), None)
        if preferred is None:
            doc["nodes"].append({"name": f"{part.name} (mesh)"})
            doc["scenes"][0]["nodes"].append(len(doc["nodes"]) - 1)
            preferred = len(doc["nodes"]) - 1
        taken.add(preferred)
        holders[preferred] = [part]
    for part in parts:
        if part.joint is None and not part.skinned:
            doc["nodes"].append({"name": f"{part.name} (mesh)"})
            doc["scenes"][0]["nodes"].append(len(doc["nodes"]) - 1)
            holders[len(doc["nodes"]) - 1] = [part]
    for node_index, group in holders.items():
        primitives = [_primitive(doc, buf, part) for part in group]
        doc["meshes"].append({"name": group[0].name if len(group) == 1 else doc["nodes"][node_index]["name"],
                              "primitives": primitives})
        doc["nodes"][node_index]["mesh"] = len(doc["meshes"]) - 1
        if group[0].skinned:
            part = group[0]
            doc.setdefault("skins", []).append({
                "joints": [int(j) for j in part.skin_joints],
                "inverseBindMatrices": buf.add(_affine_ibms(part, buf.source).reshape(-1, 16), FLOAT, "MAT4",
                                               what=f"mesh {part.name!r}: an inverse bind matrix value"),
            })
            doc["nodes"][node_index]["skin"] = len(doc["skins"]) - 1


def _primitive(doc, buf, part) -> dict:
    attributes = {"POSITION": buf.add(part.positions, FLOAT, "VEC3", ARRAY_BUFFER, minmax=True,
                                      what=f"mesh {part.name!r}: a vertex coordinate")}
    if _unit_normals(part.normals):      # glTF holds normals per vertex only: corner normals stay out
        attributes["NORMAL"] = buf.add(part.normals, FLOAT, "VEC3", ARRAY_BUFFER)
    if part.uvs is not None:
        attributes["TEXCOORD_0"] = buf.add(part.uvs, FLOAT, "VEC2", ARRAY_BUFFER)
    if part.skinned:
        pad = -part.influences.shape[1] % 4
        influences = np.pad(part.influences, ((0, 0), (0, pad)))
        weights = np.pad(_unit_weight_sums(part, buf.source), ((0, 0), (0, pad)))
        for k in range(influences.shape[1] // 4):
            attributes[f"JOINTS_{k}"] = buf.add_joints(influences[:, 4 * k:4 * k + 4])
            attributes[f"WEIGHTS_{k}"] = buf.add(weights[:, 4 * k:4 * k + 4], FLOAT, "VEC4", ARRAY_BUFFER)
    prim = {"attributes": attributes,
            "indices": buf.add(np.asarray(part.faces).reshape(-1), UINT32, "SCALAR", ELEMENT_ARRAY_BUFFER)}
    if part.color is not None:
        doc["materials"].append({"pbrMetallicRoughness": {"baseColorFactor": [float(c) for c in part.color]}})
        prim["material"] = len(doc["materials"]) - 1
    return prim


def _affine_ibms(part, source: str) -> np.ndarray:
    """A skin's inverse bind matrices as glTF must hold them: affine, their
    last row exactly 0, 0, 0, 1 (the validator's ACCESSOR_INVALID_IBM). A USD
    bindTransform that is not affine has no such inverse."""
    bad = transforms.not_affine(part.inverse_bind)
    if np.any(bad):
        raise InputError(f"mesh {part.name!r}: inverse bind matrix {int(np.argmax(bad))} is not affine "
                         "(its last row must be 0, 0, 0, 1), which glTF cannot hold", source)
    return transforms.exactly_affine(part.inverse_bind)


# Weight sums this close to 1 are rounding (an exporter's floats, or weights
# quantised to 8 bits: up to 4 x 0.5/255 off, which many files are): rescaled
# for glTF, moving skinned points by as little; further off, they were meant
# as they are and glTF cannot hold them.
WEIGHT_SUM_DRIFT = 1e-2


def _unit_weight_sums(part, source: str) -> np.ndarray:
    """A skinned part's weights as glTF must hold them: each vertex's sum to
    1 as the validator adds them (32-bit floats, set by set per component,
    within 2e-7 per non-zero weight). fk skins USD points with their weights
    as authored, so sums further from 1 than rounding are refused, not
    rescaled (the posed points would change)."""
    weights = np.asarray(part.weights, dtype=np.float64)
    sums = weights.sum(axis=1)
    bad = ~(np.abs(sums - 1.0) <= WEIGHT_SUM_DRIFT)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise InputError(f"mesh {part.name!r}: the joint weights of vertex {k} sum to {float(sums[k]):g}, and glTF "
                         "requires each vertex's to sum to 1 (convert to USD, which holds them as they are)", source)
    if np.all(_validator_sums_ok(weights.astype(np.float32))):
        return weights
    return weights / sums[:, None]


def _validator_sums_ok(weights: np.ndarray) -> np.ndarray:
    """Per vertex, whether the Khronos validator finds its float32 weights
    normalised (ACCESSOR_WEIGHTS_NON_NORMALIZED), adding them in its order."""
    pad = -weights.shape[1] % 4
    padded = np.pad(weights, ((0, 0), (0, pad)))
    sets = padded.shape[1] // 4
    total = np.zeros(len(weights), dtype=np.float32)
    for component in range(4):
        for k in range(sets):
            total = (total + padded[:, 4 * k + component]).astype(np.float32)
    return np.abs(total.astype(np.float64) - 1.0) <= 2e-7 * np.count_nonzero(padded, axis=1)


def _unit_normals(normals) -> bool:
    if normals is None:
        return False
    with np.errstate(invalid="ignore"):
        return bool(np.all(np.abs(np.linalg.norm(normals, axis=1) - 1.0) < 1e-4))


def _require_distinct_float32_times(times: np.ndarray, source: str) -> None:
    """glTF key times must increase strictly as stored, in 32-bit floats: a
    frame rate of 1e300 (a BVH Frame Time of 1e-300) puts frames 0 and 1 at
    one float time, a file the validator refuses."""
    with np.errstate(over="ignore"):
        stored = np.asarray(times, dtype=np.float32)
    same = ~(np.diff(stored) > 0)
    if np.any(same):
        k = int(np.argmax(same))
        raise InputError(f"key times {float(times[k]):g} and {float(times[k + 1]):g} s are one time as glTF's "
                         "32-bit floats (a slower --fps keeps them apart; USD holds time codes as doubles)", source)


def _animation(doc, buf, local_frames, times, rest, source):
    t, q, s = require_trs(local_frames, source)                   # (F, J, ...)
    rest_t, rest_q, rest_s = rest
    # Keep consecutive keys on one hemisphere so LINEAR keys read naturally:
    # each key's sign is the product of the sign changes before it.
    if len(q) > 1:
        turns = np.where(np.sum(q[1:] * q[:-1], axis=-1) < 0, -1.0, 1.0)      # (F - 1, J)
        q[1:] *= np.cumprod(turns, axis=0)[..., None]
    key_times = buf.add(times[:, None], FLOAT, "SCALAR", minmax=True, what="a key time")   # (refuses beyond float32)
    _require_distinct_float32_times(times, source)
    channels, samplers = [], []
    for j in range(local_frames.shape[1]):
        for path, values, at_rest, kind in (
                ("translation", t[:, j], rest_t[j], "VEC3"),
                ("rotation", transforms.xyzw_from_wxyz(q[:, j]), transforms.xyzw_from_wxyz(rest_q[j]), "VEC4"),
                ("scale", s[:, j], rest_s[j], "VEC3")):
            same = np.all(values == at_rest) or (path == "rotation" and np.all(values == -at_rest))
            if same:
                continue                                          # the node's rest value holds throughout
            name = doc["nodes"][j]["name"]
            output = buf.add(values, FLOAT, kind, what=f"joint {name!r}: an animated {path} value")
            samplers.append({"input": key_times, "output": output, "interpolation": "LINEAR"})
            channels.append({"sampler": len(samplers) - 1, "target": {"node": j, "path": path}})
    if channels:
        doc["animations"] = [{"name": "fk", "channels": channels, "samplers": samplers}]


def _glb(doc: dict, blob: bytes) -> bytes:
    if not blob and "buffers" in doc:
        del doc["buffers"]
    if blob:
        doc["buffers"] = [{"byteLength": len(blob)}]
    body = json.dumps(doc, separators=(",", ":")).encode()
    body += b" " * (-len(body) % 4)
    out = struct.pack("<II", len(body), 0x4E4F534A) + body
    if blob:
        blob += bytes(-len(blob) % 4)
        out += struct.pack("<II", len(blob), 0x004E4942) + blob
    return struct.pack("<III", 0x46546C67, 2, 12 + len(out)) + out
