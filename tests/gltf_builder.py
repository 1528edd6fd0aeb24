"""Build small glTF files in tests: every accessor layout the reader must decode."""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np

DTYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}


class Builder:
    def __init__(self):
        self.doc = {"asset": {"version": "2.0"}, "scenes": [{"nodes": []}], "scene": 0, "nodes": [],
                    "accessors": [], "bufferViews": [], "buffers": []}
        self.blob = bytearray()

    def _view(self, data: bytes, stride=None) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if stride:
            view["byteStride"] = stride
        self.blob += data
        self.doc["bufferViews"].append(view)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, values, component=5126, normalized=False, stride=None, sparse=None) -> int:
        """Store values (count, n); ``stride`` pads each element to that many bytes;
        ``sparse`` = (indices, values) stored as a sparse substitution over ``values``."""
        arr = np.asarray(values, dtype=np.float64)
        arr = arr.reshape(len(arr), -1)
        n = arr.shape[1]
        raw = np.asarray(arr, dtype=DTYPES[component])
        element = raw.itemsize * n
        if stride:
            data = b"".join(row.tobytes() + bytes(stride - element) for row in raw)
        else:
            data = raw.tobytes()
        acc = {"bufferView": self._view(data, stride), "componentType": component, "count": len(arr),
               "type": TYPES[n]}
        if normalized:
            acc["normalized"] = True
        if sparse is not None:
            idx, vals = sparse
            acc["sparse"] = {
                "count": len(idx),
                "indices": {"bufferView": self._view(np.asarray(idx, dtype="<u2").tobytes()), "componentType": 5123},
                "values": {"bufferView": self._view(np.asarray(vals, dtype=DTYPES[component]).tobytes())},
            }
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def node(self, parent=None, **fields) -> int:
        self.doc["nodes"].append(dict(fields))
        index = len(self.doc["nodes"]) - 1
        if parent is None:
            self.doc["scenes"][0]["nodes"].append(index)
        else:
            self.doc["nodes"][parent].setdefault("children", []).append(index)
        return index

    def animate(self, node, path, times, values, interpolation="LINEAR", component=5126, normalized=False):
        anims = self.doc.setdefault("animations", [{"name": "take", "channels": [], "samplers": []}])
        anim = anims[0]
        anim["samplers"].append({"input": self.accessor(np.asarray(times)[:, None]),
                                 "output": self.accessor(values, component, normalized),
                                 "interpolation": interpolation})
        anim["channels"].append({"sampler": len(anim["samplers"]) - 1, "target": {"node": node, "path": path}})

    def _finish(self, uri):
        doc = json.loads(json.dumps(self.doc))
        doc["buffers"] = [{"byteLength": len(self.blob)}]
        if uri is not None:
            doc["buffers"][0]["uri"] = uri
        return doc

    def write_gltf(self, path: Path, external_bin: str | None = None) -> Path:
        if external_bin:
            (path.parent / external_bin).write_bytes(bytes(self.blob))
            doc = self._finish(external_bin)
        else:
            doc = self._finish("data:application/octet-stream;base64," + base64.b64encode(bytes(self.blob)).decode())
        path.write_text(json.dumps(doc))
        return path

    def write_glb(self, path: Path) -> Path:
        body = json.dumps(self._finish(None)).encode()
        body += b" " * (-len(body) % 4)
        blob = bytes(self.blob) + bytes(-len(self.blob) % 4)
        total = 12 + 8 + len(body) + 8 + len(blob)
        path.write_bytes(struct.pack("<III", 0x46546C67, 2, total) + struct.pack("<II", len(body), 0x4E4F534A)
                         + body + struct.pack("<II", len(blob), 0x004E4942) + blob)
        return path
