"""An independent glTF evaluator for tests: nothing shared with fkcore.

Written from the glTF 2.0 specification as plainly as possible: accessors
read element by element with ``struct``, animation sampled one time at a time
with scalar formulas, node world matrices as products of column-vector
``T * R * S`` matrices up the parent chain. Slow and obvious on purpose.
"""

from __future__ import annotations

import base64
import json
import math
import struct
from pathlib import Path

import numpy as np

FORMATS = {5120: "b", 5121: "B", 5122: "h", 5123: "H", 5125: "I", 5126: "f"}
SIZES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
COUNTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
NORM = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}


class Reference:
    def __init__(self, path):
        path = Path(path)
        data = path.read_bytes()
        self.bin = None
        if data[:4] == b"glTF":
            json_len = struct.unpack_from("<I", data, 12)[0]
            self.doc = json.loads(data[20:20 + json_len])
            rest = 20 + json_len
            if rest < len(data):
                bin_len = struct.unpack_from("<I", data, rest)[0]
                self.bin = data[rest + 8:rest + 8 + bin_len]
        else:
            self.doc = json.loads(data)
        self.folder = path.parent
        self.buffers = [self._buffer(b) for b in self.doc.get("buffers", [])]

    def _buffer(self, b):
        uri = b.get("uri")
        if uri is None:
            return self.bin
        if uri.startswith("data:"):
            return base64.b64decode(uri.split(",", 1)[1])
        return (self.folder / uri).read_bytes()

    def accessor(self, index):
        acc = self.doc["accessors"][index]
        ct, n, count = acc["componentType"], COUNTS[acc["type"]], acc["count"]
        out = [[0.0] * n for _ in range(count)]
        if "bufferView" in acc:
            view = self.doc["bufferViews"][acc["bufferView"]]
            buf = self.buffers[view["buffer"]]
            stride = view.get("byteStride", SIZES[ct] * n)
            start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
            for i in range(count):
                for k in range(n):
                    out[i][k] = struct.unpack_from("<" + FORMATS[ct], buf, start + i * stride + k * SIZES[ct])[0]
        if "sparse" in acc:
            sp = acc["sparse"]
            iv = self.doc["bufferViews"][sp["indices"]["bufferView"]]
            vv = self.doc["bufferViews"][sp["values"]["bufferView"]]
            ict = sp["indices"]["componentType"]
            for s in range(sp["count"]):
                i = struct.unpack_from("<" + FORMATS[ict], self.buffers[iv["buffer"]],
                                       iv.get("byteOffset", 0) + sp["indices"].get("byteOffset", 0) + s * SIZES[ict])[0]
                for k in range(n):
                    out[i][k] = struct.unpack_from("<" + FORMATS[ct], self.buffers[vv["buffer"]],
                                                   vv.get("byteOffset", 0) + sp["values"].get("byteOffset", 0)
                                                   + (s * n + k) * SIZES[ct])[0]
        if acc.get("normalized"):
            out = [[max(v / NORM[ct], -1.0) for v in row] for row in out]
        return out

    # -- animation --------------------------------------------------------------
    def sample(self, animation, node, path, t):
        for ch in self.doc["animations"][animation]["channels"]:
            if ch["target"]["node"] == node and ch["target"]["path"] == path:
                s = self.doc["animations"][animation]["samplers"][ch["sampler"]]
                return _interpolate([r[0] for r in self.accessor(s["input"])], self.accessor(s["output"]),
                                    s.get("interpolation", "LINEAR"), path, t)
        return None

    def local(self, node_index, animation=None, t=None):
        node = self.doc["nodes"][node_index]
        if "matrix" in node:
            return np.array(node["matrix"], dtype=float).reshape(4, 4).T     # column-vector form
        tr = node.get("translation", [0, 0, 0])
        ro = node.get("rotation", [0, 0, 0, 1])
        sc = node.get("scale", [1, 1, 1])
        if animation is not None:
            tr = self.sample(animation, node_index, "translation", t) or tr
            ro = self.sample(animation, node_index, "rotation", t) or ro
            sc = self.sample(animation, node_index, "scale", t) or sc
        x, y, z, w = np.array(ro) / np.linalg.norm(ro)
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        m = np.eye(4)
        m[:3, :3] = r @ np.diag(sc)
        m[:3, 3] = tr
        return m

    def world(self, node_index, animation=None, t=None):
        """Column-vector world matrix of a node."""
        parents = {c: i for i, n in enumerate(self.doc["nodes"]) for c in n.get("children", [])}
        m = self.local(node_index, animation, t)
        while node_index in parents:
            node_index = parents[node_index]
            m = self.local(node_index, animation, t) @ m
        return m


def _interpolate(times, values, interpolation, path, t):
    n = len(times)
    cubic = interpolation == "CUBICSPLINE"
    point = (lambda k: values[3 * k + 1]) if cubic else (lambda k: values[k])
    if t <= times[0]:
        return list(point(0))
    if t >= times[-1]:
        return list(point(n - 1))
    k = max(i for i in range(n) if times[i] <= t)
    t0, t1 = times[k], times[k + 1]
    s = (t - t0) / (t1 - t0)
    v0, v1 = point(k), point(k + 1)
    if interpolation == "STEP":
        return list(v0)
    if cubic:
        dt = t1 - t0
        b0, a1 = values[3 * k + 2], values[3 * (k + 1)]
        out = [(2 * s**3 - 3 * s**2 + 1) * v0[i] + dt * (s**3 - 2 * s**2 + s) * b0[i]
               + (-2 * s**3 + 3 * s**2) * v1[i] + dt * (s**3 - s**2) * a1[i] for i in range(len(v0))]
        if path == "rotation":
            norm = math.sqrt(sum(v * v for v in out))
            out = [v / norm for v in out]
        return out
    if path == "rotation":
        q0 = np.array(v0) / np.linalg.norm(v0)
        q1 = np.array(v1) / np.linalg.norm(v1)
        d = float(q0 @ q1)
        if d < 0:
            q1, d = -q1, -d
        if d > 0.9999999:
            q = q0 + s * (q1 - q0)
        else:
            th = math.acos(d)
            q = (math.sin((1 - s) * th) * q0 + math.sin(s * th) * q1) / math.sin(th)
        return list(q / np.linalg.norm(q))
    return [a + s * (b - a) for a, b in zip(v0, v1)]


def skinned_vertices(ref: Reference, node_index: int, animation, t, primitive=0):
    """Spec formula, independently: v' = sum_k w_k (W_{j_k} IBM_{j_k}) v (column vectors).

    Returns (positions (V, 3), normals (V, 3) or None) in world space.
    """
    node = ref.doc["nodes"][node_index]
    prim = ref.doc["meshes"][node["mesh"]]["primitives"][primitive]
    attrs = prim["attributes"]
    pos = np.array(ref.accessor(attrs["POSITION"]))
    nor = np.array(ref.accessor(attrs["NORMAL"])) if "NORMAL" in attrs else None
    if "targets" in prim:
        weights = node.get("weights", ref.doc["meshes"][node["mesh"]].get("weights"))
        anim_w = _morph_sample(ref, animation, node_index, t) if animation is not None else None
        weights = anim_w if anim_w is not None else weights
        for w, target in zip(weights, prim["targets"]):
            pos = pos + w * np.array(ref.accessor(target["POSITION"]))
    if "skin" not in node:
        m = ref.world(node_index, animation, t)
        p = (m[:3, :3] @ pos.T).T + m[:3, 3]
        n = None if nor is None else (np.linalg.inv(m[:3, :3]).T @ nor.T).T
        return p, None if n is None else n / np.linalg.norm(n, axis=1, keepdims=True)
    skin = ref.doc["skins"][node["skin"]]
    ibms = ref.accessor(skin["inverseBindMatrices"]) if "inverseBindMatrices" in skin else None
    mats = []
    for i, joint_node in enumerate(skin["joints"]):
        ibm = np.eye(4) if ibms is None else np.array(ibms[i]).reshape(4, 4).T
        mats.append(ref.world(joint_node, animation, t) @ ibm)
    sets = sorted(int(k.split("_")[1]) for k in attrs if k.startswith("JOINTS_"))
    joints = np.concatenate([np.array(ref.accessor(attrs[f"JOINTS_{s}"])) for s in sets], axis=1)
    weights = np.concatenate([np.array(ref.accessor(attrs[f"WEIGHTS_{s}"])) for s in sets], axis=1)
    out_p, out_n = np.zeros_like(pos), None if nor is None else np.zeros_like(nor)
    for v in range(len(pos)):
        m = sum(weights[v, k] * mats[int(joints[v, k])] for k in range(joints.shape[1]) if weights[v, k] != 0)
        out_p[v] = (m @ np.append(pos[v], 1.0))[:3]
        if nor is not None:
            n = np.linalg.inv(m[:3, :3]).T @ nor[v]
            out_n[v] = n / np.linalg.norm(n)
    return out_p, out_n


def _morph_sample(ref, animation, node_index, t):
    for ch in ref.doc["animations"][animation]["channels"]:
        if ch["target"]["node"] == node_index and ch["target"]["path"] == "weights":
            s = ref.doc["animations"][animation]["samplers"][ch["sampler"]]
            times = [r[0] for r in ref.accessor(s["input"])]
            flat = [r[0] for r in ref.accessor(s["output"])]
            m = len(flat) // len(times)
            values = [flat[i * m:(i + 1) * m] for i in range(len(times))]
            return _interpolate(times, values, s.get("interpolation", "LINEAR"), "weights", t)
    return None
