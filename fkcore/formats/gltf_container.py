"""glTF 2.0 containers and accessors: the small decoding layer under the reader.

Reads ``.gltf`` (JSON with external ``.bin`` files or ``data:`` URIs) and
``.glb`` (binary container), and decodes accessors of every component type,
normalized integers, ``byteStride`` and sparse substitution, per the
specification's "Binary Data Storage" and "Accessors" sections. Every read is
bounds-checked; a problem is an ``InputError`` naming the object
("accessor 3: ...").

External files are resolved against the input's folder and refused when the
URI escapes it (``..``, absolute paths, other schemes) unless
``allow_external_uris``.
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from ..errors import InputError
from ..files import read_input

GLB_MAGIC = 0x46546C67          # "glTF"
CHUNK_JSON = 0x4E4F534A         # "JSON"
CHUNK_BIN = 0x004E4942          # "BIN\0"
MAX_FILE_BYTES = 2 << 30        # refuse larger inputs before reading them

COMPONENT_TYPES = {
    5120: np.dtype("<i1"), 5121: np.dtype("<u1"), 5122: np.dtype("<i2"),
    5123: np.dtype("<u2"), 5125: np.dtype("<u4"), 5126: np.dtype("<f4"),
}
# Divisors of normalized integers (spec 3.11): signed ones clamp at -1.
NORMALIZE = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}
TYPE_SHAPES = {
    "SCALAR": (1,), "VEC2": (2,), "VEC3": (3,), "VEC4": (4,),
    "MAT2": (2, 2), "MAT3": (3, 3), "MAT4": (4, 4),
}


class GltfFile:
    """A parsed glTF document with its buffers, able to decode accessors."""

    def __init__(self, path, *, allow_external_uris: bool = False):
        self.path = Path(path)
        self.source = str(path)
        self.allow_external_uris = allow_external_uris
        data = read_input(self.path, max_bytes=MAX_FILE_BYTES, what="a glTF file")
        self._glb_bin: bytes | None = None
        if data[:4] == b"glTF":
            text = self._split_glb(data)
        elif self.path.suffix.lower() == ".glb":
            raise self.error("not a GLB file (the first 4 bytes are not 'glTF')")
        else:
            text = data
        try:
            self.doc = json.loads(text.decode("utf-8-sig"), parse_constant=_reject_constant)
        except UnicodeDecodeError:
            raise self.error("not glTF: the JSON is not UTF-8 text") from None
        except json.JSONDecodeError as err:
            raise self.error(f"not glTF: invalid JSON ({err.msg}, line {err.lineno}, column {err.colno})") from None
        except InputError as err:
            raise err.with_source(self.source)
        if not isinstance(self.doc, dict) or not isinstance(self.doc.get("asset"), dict):
            raise self.error("not glTF: no \"asset\" object")
        version = str(self.doc["asset"].get("version", ""))
        if not version.startswith("2."):
            raise self.error(f"glTF version {version or '?'} is not supported (fk reads glTF 2.0)")
        self._buffers: dict[int, bytes] = {}
        self._accessors: dict[int, np.ndarray] = {}
        # Refuse escaping or missing buffer files up front, whether or not
        # this run reads them: the same file must not pass one command and
        # fail another.
        for index, buf in enumerate(self.items("buffers")):
            uri = buf.get("uri") if isinstance(buf, dict) else None
            if isinstance(uri, str) and not uri.startswith("data:"):
                target = self._external_path(uri, f"buffer {index}")
                if not target.is_file():
                    raise self.error(f"buffer {index}: missing file {uri!r}")

    # -- errors ---------------------------------------------------------------
    def error(self, message: str) -> InputError:
        return InputError(message, self.source)

    # -- JSON access ----------------------------------------------------------
    def items(self, key: str) -> list:
        value = self.doc.get(key, [])
        if not isinstance(value, list):
            raise self.error(f"\"{key}\" must be a list")
        return value

    def item(self, key: str, index, what: str | None = None) -> dict:
        items = self.items(key)
        if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(items):
            raise self.error(f"{what or key}: index {index!r} is out of range ({len(items)} {key})")
        obj = items[index]
        if not isinstance(obj, dict):
            raise self.error(f"{key}[{index}] is not an object")
        return obj

    # -- GLB ------------------------------------------------------------------
    def _split_glb(self, data: bytes) -> bytes:
        if len(data) < 12:
            raise self.error("truncated GLB: shorter than its 12-byte header")
        magic, version, length = struct.unpack_from("<III", data, 0)
        if magic != GLB_MAGIC:
            raise self.error("not a GLB file (bad magic)")
        if version != 2:
            raise self.error(f"GLB container version {version} is not supported (fk reads version 2)")
        if length > len(data):
            raise self.error(f"truncated GLB: the header says {length} bytes, the file has {len(data)}")
        offset, chunks = 12, []
        while offset < length:
            if offset + 8 > length:
                raise self.error(f"truncated GLB: chunk header at byte {offset} runs past the end")
            chunk_length, chunk_type = struct.unpack_from("<II", data, offset)
            start, end = offset + 8, offset + 8 + chunk_length
            if end > length:
                raise self.error(f"GLB chunk at byte {offset} is {chunk_length} bytes long, past the end of the file")
            chunks.append((chunk_type, data[start:end]))
            offset = end
        if not chunks or chunks[0][0] != CHUNK_JSON:
            raise self.error("GLB: the first chunk is not JSON")
        for chunk_type, payload in chunks[1:]:
            if chunk_type == CHUNK_BIN:
                if self._glb_bin is not None:
                    raise self.error("GLB: more than one BIN chunk")
                self._glb_bin = payload
        return chunks[0][1]

    # -- buffers ----------------------------------------------------------------
    def buffer(self, index: int) -> bytes:
        if index in self._buffers:
            return self._buffers[index]
        buf = self.item("buffers", index, "buffer")
        length = buf.get("byteLength")
        if not isinstance(length, int) or length < 1:
            raise self.error(f"buffer {index}: byteLength must be a positive integer")
        uri = buf.get("uri")
        if uri is None:
            if index != 0 or self._glb_bin is None:
                raise self.error(f"buffer {index} has no uri (only buffer 0 of a .glb may use the BIN chunk)")
            data = self._glb_bin
        elif not isinstance(uri, str):
            raise self.error(f"buffer {index}: uri must be a string")
        else:
            data = self.resolve_uri(uri, f"buffer {index}")
        if len(data) < length:
            raise self.error(f"buffer {index} holds {len(data)} bytes, less than its byteLength {length}")
        self._buffers[index] = data[:length]
        return self._buffers[index]

    def resolve_uri(self, uri: str, what: str) -> bytes:
        if uri.startswith("data:"):
            header, comma, payload = uri.partition(",")
            if not comma or not header.endswith(";base64"):
                raise self.error(f"{what}: only base64 data: URIs are supported")
            try:
                return base64.b64decode(payload, validate=True)
            except ValueError:
                raise self.error(f"{what}: the data: URI is not valid base64") from None
        target = self._external_path(uri, what)
        try:
            if target.stat().st_size > MAX_FILE_BYTES:
                raise self.error(f"{what}: {uri!r} is larger than {MAX_FILE_BYTES >> 20} MiB")
            return target.read_bytes()
        except FileNotFoundError:
            raise self.error(f"{what}: missing file {uri!r}") from None
        except OSError as err:
            raise self.error(f"{what}: cannot read {uri!r}: {err.strerror}") from None

    def _external_path(self, uri: str, what: str) -> Path:
        """The file a relative URI names, refused when it leaves the input's folder."""
        if ":" in uri.split("/")[0] or uri.startswith(("/", "\\")):
            if not self.allow_external_uris:
                raise self.error(f"{what}: uri {uri!r} is absolute or has a scheme; "
                                 "fk reads only files beside the input (--allow-external-uris to allow)")
        folder = self.path.resolve().parent
        target = (folder / unquote(uri)).resolve()
        if not self.allow_external_uris and folder not in target.parents:
            raise self.error(f"{what}: uri {uri!r} escapes the input's folder (--allow-external-uris to allow)")
        return target

    def buffer_view(self, index: int, what: str) -> tuple[bytes, int, int, int | None]:
        """(buffer bytes, view start, view length, byteStride or None)."""
        view = self.item("bufferViews", index, what)
        buf = self.buffer(_int(view.get("buffer"), f"bufferView {index}: buffer", self))
        offset = _int(view.get("byteOffset", 0), f"bufferView {index}: byteOffset", self)
        length = _int(view.get("byteLength"), f"bufferView {index}: byteLength", self)
        stride = view.get("byteStride")
        if stride is not None:
            stride = _int(stride, f"bufferView {index}: byteStride", self)
            if not 4 <= stride <= 252 or stride % 4:
                raise self.error(f"bufferView {index}: byteStride {stride} must be a multiple of 4 in 4..252")
        if offset + length > len(buf):
            raise self.error(f"bufferView {index}: bytes {offset}..{offset + length} lie outside its buffer "
                             f"({len(buf)} bytes)")
        return buf, offset, length, stride

    # -- accessors ---------------------------------------------------------------
    def accessor(self, index: int) -> np.ndarray:
        """Decoded accessor: float64 for floats and normalized integers, else
        the integer type widened to int64; shape (count,) + element shape."""
        if index not in self._accessors:
            self._accessors[index] = self._decode(index)
        return self._accessors[index]

    def _decode(self, index: int) -> np.ndarray:
        acc = self.item("accessors", index, "accessor")
        what = f"accessor {index}"
        ctype = acc.get("componentType")
        if ctype not in COMPONENT_TYPES:
            raise self.error(f"{what}: unknown componentType {ctype!r}")
        kind = acc.get("type")
        if kind not in TYPE_SHAPES:
            raise self.error(f"{what}: unknown type {kind!r}")
        count = _int(acc.get("count"), f"{what}: count", self)
        if count < 1:
            raise self.error(f"{what}: count must be at least 1")
        normalized = bool(acc.get("normalized", False))
        if normalized and ctype in (5125, 5126):
            raise self.error(f"{what}: normalized is only for byte and short components")
        shape = TYPE_SHAPES[kind]
        dtype = COMPONENT_TYPES[ctype]
        if "bufferView" in acc:
            raw = self._read_elements(acc, index, dtype, shape, count)
        else:
            raw = np.zeros((count,) + shape, dtype=dtype)   # all zeros, then sparse
        if "sparse" in acc:
            raw = self._apply_sparse(acc["sparse"], raw, index, dtype, shape, count)
        if ctype == 5126:
            out = raw.astype(np.float64)
        elif normalized:
            out = raw.astype(np.float64) / NORMALIZE[ctype]
            if ctype in (5120, 5122):
                out = np.maximum(out, -1.0)
        else:
            out = raw.astype(np.int64)
        if out.dtype == np.float64 and not np.all(np.isfinite(out)):
            raise self.error(f"{what}: holds NaN or infinite numbers")
        return out

    def _read_elements(self, acc: dict, index: int, dtype, shape, count) -> np.ndarray:
        what = f"accessor {index}"
        buf, view_start, view_length, stride = self.buffer_view(acc["bufferView"], what)
        offset = _int(acc.get("byteOffset", 0), f"{what}: byteOffset", self)
        size = dtype.itemsize
        # Matrix columns start on 4-byte boundaries (spec: "Data Alignment").
        if len(shape) == 2 and shape[0] * size % 4:
            column_stride = (shape[0] * size + 3) // 4 * 4
        else:
            column_stride = shape[0] * size if len(shape) == 2 else None
        element = (column_stride * shape[1]) if column_stride else size * int(np.prod(shape))
        if stride is not None and stride < element:
            raise self.error(f"{what}: byteStride {stride} of its bufferView is smaller than one element ({element} bytes)")
        stride = stride or element
        if offset % size:
            raise self.error(f"{what}: byteOffset {offset} is not a multiple of the component size {size}")
        end = offset + stride * (count - 1) + element
        if end > view_length:
            raise self.error(f"{what}: {count} elements need {end} bytes; its bufferView has {view_length}")
        base = np.frombuffer(buf, dtype=np.uint8, count=view_length, offset=view_start)
        if len(shape) == 2:
            n_rows, n_cols = shape
            out = np.empty((count, n_cols, n_rows), dtype=dtype)   # columns, as stored
            for c in range(n_cols):
                start = offset + c * column_stride
                out[:, c, :] = np.lib.stride_tricks.as_strided(
                    base[start:].view(np.uint8), shape=(count, n_rows * size), strides=(stride, 1)
                ).copy().view(dtype).reshape(count, n_rows)
            # glTF matrices are column-major for column vectors; read as
            # stored (column after column) they are our row-vector matrices.
            return out
        n = int(np.prod(shape))
        rows = np.lib.stride_tricks.as_strided(base[offset:], shape=(count, n * size), strides=(stride, 1))
        return rows.copy().view(dtype).reshape((count,) + shape)

    def _apply_sparse(self, sparse, raw, index, dtype, shape, count) -> np.ndarray:
        what = f"accessor {index}: sparse"
        if not isinstance(sparse, dict):
            raise self.error(f"{what} must be an object")
        n = _int(sparse.get("count"), f"{what}.count", self)
        ind, val = sparse.get("indices"), sparse.get("values")
        if not isinstance(ind, dict) or not isinstance(val, dict):
            raise self.error(f"{what} needs indices and values")
        itype = ind.get("componentType")
        if itype not in (5121, 5123, 5125):
            raise self.error(f"{what}.indices: componentType must be 5121, 5123 or 5125")
        idx = self._plain_block(ind, COMPONENT_TYPES[itype], (), n, f"{what}.indices").astype(np.int64)
        if np.any(idx >= count):
            raise self.error(f"{what}.indices: index {int(idx.max())} is past the accessor's count {count}")
        if np.any(np.diff(idx) <= 0):
            raise self.error(f"{what}.indices must be strictly increasing")
        values = self._plain_block(val, dtype, shape, n, f"{what}.values")
        out = raw.copy()
        out[idx] = values
        return out

    def _plain_block(self, ref: dict, dtype, shape, count, what) -> np.ndarray:
        buf, view_start, view_length, _ = self.buffer_view(ref.get("bufferView"), what)
        offset = _int(ref.get("byteOffset", 0), f"{what}.byteOffset", self)
        n = count * int(np.prod(shape or (1,)))
        if offset + n * dtype.itemsize > view_length:
            raise self.error(f"{what}: {count} elements run past the end of the bufferView")
        return np.frombuffer(buf, dtype=dtype, count=n, offset=view_start + offset).reshape((count,) + shape)


def _int(value, what: str, gltf: GltfFile) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise gltf.error(f"{what} must be a non-negative integer, got {value!r}")
    return value


def _reject_constant(name: str):
    raise InputError(f"{name} is not a number (JSON has no {name})")
