"""glTF 2.0 containers and accessors: the small decoding layer under the reader.

Reads ``.gltf`` (JSON with external ``.bin`` files or ``data:`` URIs) and
``.glb`` (binary container), and decodes accessors of every component type,
normalized integers, ``byteStride`` and sparse substitution, per the
specification's "Binary Data Storage" and "Accessors" sections.

Every value of the document is hostile until checked: the JSON passes
``fkcore.jsontext`` (depth, Unicode, numbers), and readers take values
through ``Obj``, one typed accessor per kind ("expected a non-negative
integer at accessors[3].count, got 'abc'"). Counts are checked against what
the file holds (an accessor within its bufferView, a bufferView within its
buffer, a buffer against its bytes) and against ``fkcore.limits`` before
anything is allocated.

External files are resolved against the input's folder and refused when the
URI escapes it (``..``, absolute paths, other schemes) unless
``allow_external_uris``; they are read through ``fkcore.files.read_input``
with its size limit.
"""

from __future__ import annotations

import base64
import contextlib
import io
import math
import struct
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from ... import jsontext
from ...errors import InputError
from ...files import read_input, read_named_file
from ...limits import check
from ...skeleton import counted

GLB_MAGIC = 0x46546C67          # "glTF"
CHUNK_JSON = 0x4E4F534A         # "JSON"
CHUNK_BIN = 0x004E4942          # "BIN\0"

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
SPARSE_INDEX_TYPES = (5121, 5123, 5125)

# Extensions (README: "glTF extensions and USD cases"). fk computes geometry:
# joints, poses, skinned and morphed vertices. A file that *requires* an
# extension is read only when fk decodes it or when the extension changes
# nothing fk computes (materials, textures, lights, metadata); any other
# required extension is refused by name. Extensions a file only *uses* are
# ignored (the file must then make sense without them).
DRACO = "KHR_draco_mesh_compression"
MESHOPT = "EXT_meshopt_compression"
QUANTIZATION = "KHR_mesh_quantization"
DECODED_EXTENSIONS = {QUANTIZATION, DRACO, MESHOPT}
APPEARANCE_EXTENSIONS = {"KHR_texture_transform", "KHR_texture_basisu", "EXT_texture_webp", "EXT_texture_avif",
                         "KHR_lights_punctual", "KHR_xmp_json_ld", "KHR_materials_variants",
                         "EXT_lights_image_based"}
# Why some required extensions are refused (the rest: "fk does not read it").
REFUSED_BECAUSE = {
    "EXT_mesh_gpu_instancing": "meshes drawn once per instance, which fk does not expand",
    "KHR_animation_pointer": "animations of properties other than node transforms",
}
_MISSING = object()
# Singular names of the top-level arrays, for messages ("accessor 3: ...").
_SINGULAR = {"accessors": "accessor", "bufferViews": "bufferView", "buffers": "buffer", "nodes": "node",
             "meshes": "mesh", "skins": "skin", "scenes": "scene", "animations": "animation",
             "materials": "material"}


def singular(key: str) -> str:
    """One item of the top-level array ``key``: "meshes" -> "mesh"."""
    return _SINGULAR.get(key, key[:-1] if key.endswith("s") else key)


class Obj:
    """One JSON object of the document and its place (``accessors[3]``), with
    typed reads that refuse a wrong value naming that place.

    ``label`` names the object for other messages ("accessor 3").
    """

    __slots__ = ("gltf", "data", "place", "label")

    def __init__(self, gltf: "GltfFile", data: dict, place: str, label: str | None = None):
        self.gltf, self.data, self.place, self.label = gltf, data, place, label or place

    def at(self, key) -> str:
        if isinstance(key, int):
            return f"{self.place}[{key}]"
        return f"{self.place}.{key}" if self.place else str(key)

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default=None):
        return self.data.get(key, default)

    def _value(self, key, default, what):
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            raise self.gltf.error(f"{self.label}: {key} is missing (expected {what} at {self.at(key)})")
        return default

    def expected(self, what: str, key, value) -> InputError:
        return self.gltf.error(f"expected {what} at {self.at(key)}, got {jsontext.shown(value)}")

    def int(self, key: str, default=_MISSING, *, minimum: int = 0) -> int:
        """A whole number (not a bool, not 2.0) of at least ``minimum``."""
        what = "a non-negative integer" if minimum == 0 else f"an integer of at least {minimum}"
        value = self._value(key, default, what)
        if value is default and default is not _MISSING:
            return value
        if not is_int(value) or value < minimum:
            raise self.expected(what, key, value)
        return value

    def index(self, key: str, collection: str, default=_MISSING) -> int:
        """An index into the document's top-level array ``collection``."""
        value = self._value(key, default, f"an index into {collection}")
        if value is default and default is not _MISSING:
            return value
        return self.gltf.index_into(collection, value, self.at(key))

    def indices(self, key: str, collection: str, default=()) -> list[int]:
        """A list of indices into ``collection`` (places are formatted only for
        the first bad one: a list may hold a million)."""
        values = self.list(key, default)
        size = len(self.gltf.items(collection))
        for i, v in enumerate(values):
            if not is_int(v) or not 0 <= v < size:
                self.gltf.index_into(collection, v, f"{self.at(key)}[{i}]")
        return values

    def bool(self, key: str, default: bool) -> bool:
        value = self._value(key, default, "true or false")
        if not isinstance(value, bool):
            raise self.expected("true or false", key, value)
        return value

    def str(self, key: str, default=None):
        value = self._value(key, default, "a string")
        if value is default:
            return value
        if not isinstance(value, str):
            raise self.expected("a string", key, value)
        return value

    def choice(self, key: str, choices, default=_MISSING):
        """One of ``choices`` (compared only when the value is hashable)."""
        value = self._value(key, default, f"one of {', '.join(map(repr, choices))}")
        if value is default and default is not _MISSING:
            return value
        if isinstance(value, (list, dict, bool, float)) or value not in choices:
            raise self.gltf.error(f"{self.label}: unknown {key} {jsontext.shown(value)} at {self.at(key)} "
                                  f"(expected one of {', '.join(map(repr, choices))})")
        return value

    def list(self, key: str, default=()) -> list:
        value = self._value(key, list(default) if default is not _MISSING else default, "a list")
        if not isinstance(value, list):
            raise self.expected("a list", key, value)
        return value

    def obj(self, key: str, default=_MISSING) -> "Obj | None":
        value = self._value(key, default, "an object")
        if value is default and default is not _MISSING:
            return value
        if not isinstance(value, dict):
            raise self.expected("an object", key, value)
        return Obj(self.gltf, value, self.at(key), f"{self.label}: {key}")

    def objs(self, key: str) -> list["Obj"]:
        """The objects of the list at ``key`` (none when absent)."""
        out = []
        for i, value in enumerate(self.list(key)):
            if not isinstance(value, dict):
                raise self.gltf.error(f"expected an object at {self.at(key)}[{i}], got {jsontext.shown(value)}")
            out.append(Obj(self.gltf, value, f"{self.at(key)}[{i}]", f"{self.label}, {key} {i}"))
        return out

    def numbers(self, key: str, n: int | None, default=_MISSING) -> np.ndarray:
        """``n`` (any number when None) finite numbers as float64."""
        value = self._value(key, default, f"{n} numbers")
        if not isinstance(value, list) or (n is not None and len(value) != n) or not all(map(is_number, value)):
            count = f"{n} numbers" if n is not None else "a list of numbers"
            raise self.gltf.error(f"{self.label}: {key} must be {count} (at {self.at(key)}, "
                                  f"got {jsontext.shown(value)})")
        return np.array(value, dtype=np.float64)


# glTF 2.0, 3.6.1.1: a buffer's data: URI MUST be of one of these media types
BUFFER_MEDIA_TYPES = ("application/octet-stream", "application/gltf-buffer")


def _check_buffer_media_type(media: str, error, what: str) -> None:
    """Refuse a buffer's data: URI of another media type (an image/png one
    is a texture's bytes, not the buffer's; the validator refuses it too)."""
    if media not in BUFFER_MEDIA_TYPES:
        raise error(f"{what}: the data: URI's media type {jsontext.shown(media)} is not "
                    f"{' or '.join(BUFFER_MEDIA_TYPES)}")


def is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


class GltfFile:
    """A parsed glTF document with its buffers, able to decode accessors."""

    def __init__(self, path, *, allow_external_uris: bool = False):
        self.path = Path(path)
        self.source = str(path)
        self.allow_external_uris = allow_external_uris
        data = read_input(self.path, what="a glTF file")
        self._glb_bin: bytes | None = None
        if data[:4] == b"glTF":
            text = self._split_glb(data)
        elif self.path.suffix.lower() == ".glb":
            raise self.error("not a GLB file (the first 4 bytes are not 'glTF')")
        else:
            text = data
        try:
            decoded = text.decode("utf-8-sig")
        except UnicodeDecodeError as err:
            raise self.error(f"not glTF: the JSON is not UTF-8 text (byte {err.start})") from None
        try:
            self.doc = jsontext.loads(decoded, self.source)
        except InputError as err:
            if err.message.startswith("invalid JSON"):
                raise self.error(f"not glTF: {err.message}") from None
            raise
        if not isinstance(self.doc, dict) or not isinstance(self.doc.get("asset"), dict):
            raise self.error("not glTF: no \"asset\" object")
        self.root = Obj(self, self.doc, "", "glTF")
        version = self.root.obj("asset").raw("version", "")
        if not isinstance(version, str) or not version.startswith("2."):
            raise self.error(f"glTF version {version or '?'} is not supported (fk reads glTF 2.0)")
        self._buffers: dict[int, bytes] = {}
        self._accessors: dict[int, np.ndarray] = {}
        self.extensions_used = self._extension_names("extensionsUsed")
        self._refuse_required_extensions()
        # accessors whose data a Draco-compressed primitive holds: never zeros
        self._draco_accessors = self._draco_accessor_places()
        self._draco: dict[int, dict] = {}
        self._meshopt_views: dict[int, bytes] = {}
        # Refuse escaping or missing buffer files up front, whether or not
        # this run reads them: the same file must not pass one command and
        # fail another.
        for index in range(len(self.items("buffers"))):
            buf = self.obj("buffers", index)
            uri = buf.str("uri")
            buf.int("byteLength", minimum=1)
            if uri is not None and not uri.startswith("data:"):
                target = self._external_path(uri, f"buffer {index}")
                if not target.is_file():
                    raise self.error(f"buffer {index}: missing file {uri!r}")

    # -- extensions -------------------------------------------------------------
    def _extension_names(self, key: str) -> list[str]:
        names = self.root.list(key)
        for i, name in enumerate(names):
            if not isinstance(name, str):
                raise self.error(f"expected an extension name at {key}[{i}], got {jsontext.shown(name)}")
        return names

    def _refuse_required_extensions(self) -> None:
        unread = [name for name in self._extension_names("extensionsRequired")
                  if name not in DECODED_EXTENSIONS and name not in APPEARANCE_EXTENSIONS
                  and not name.startswith("KHR_materials_")]
        if unread:
            named = ", ".join(f"{name} ({REFUSED_BECAUSE.get(name, 'an extension fk does not read')})"
                              for name in unread)
            noun = "extension" if len(unread) == 1 else "extensions"
            raise self.error(f"requires the glTF {noun} {named}")

    def _draco_accessor_places(self) -> dict[int, str]:
        """{accessor index: the Draco primitive that holds its data}."""
        places: dict[int, str] = {}
        if DRACO not in self.extensions_used:
            return places
        for m, mesh in enumerate(self.objs("meshes")):
            for p, prim in enumerate(mesh.objs("primitives")):
                ext = prim.obj("extensions", None)
                if ext is None or not ext.has(DRACO):
                    continue
                attrs = prim.obj("attributes", None)
                refs = [attrs.raw(k) for k in (attrs.data if attrs is not None else ())]
                refs.append(prim.raw("indices"))
                for ref in refs:
                    if is_int(ref):
                        places.setdefault(ref, f"mesh {m}, primitive {p}")
        return places

    def draco_primitive(self, prim: Obj, where: str) -> dict | None:
        """The decoded data of a Draco-compressed primitive, as
        {attribute name or "indices": array} (indices as triangles' corners),
        or None when the primitive is not compressed. Each array is converted
        as its accessor says (float64, normalized or int64) and has the
        accessor's count."""
        ext = prim.obj("extensions", None)
        draco = ext.obj(DRACO, None) if ext is not None else None
        if draco is None:
            return None
        key = id(prim.data)     # the document keeps prim.data alive, so its id stays its own
        if key in self._draco:
            return self._draco[key]
        if prim.list("targets"):
            raise self.error(f"{where}: morph targets of a {DRACO} primitive are not supported")
        mode = prim.int("mode", 4)
        if mode != 4:
            raise self.error(f"{where}: a {DRACO} primitive must be TRIANGLES (mode 4), not mode {mode}")
        buf, start, length, _ = self.buffer_view(draco.raw("bufferView"), draco.at("bufferView"))
        attrs = prim.obj("attributes")
        ids = draco.obj("attributes")
        wanted = {}
        for name in ids.data:
            uid = ids.int(name)
            if not attrs.has(name):
                raise self.error(f"{where}: {DRACO} names attribute {name!r}, which the primitive does not have")
            index = self.index_into("accessors", attrs.raw(name), attrs.at(name))
            wanted[name] = (uid, index)
        for name, (_, index) in wanted.items():
            acc = self.obj("accessors", index)
            count = acc.int("count", minimum=1)
            check("elements", count * int(np.prod(TYPE_SHAPES[acc.choice("type", tuple(TYPE_SHAPES))])),
                  f"{acc.label}: the numbers of its {count:,} elements", self.source)
        try:
            import DracoPy
        except (ImportError, OSError):
            raise self.error(f"{where}: reading {DRACO} needs the DracoPy package "
                             "(pip install DracoPy)") from None
        try:
            decoded = DracoPy.decode(bytes(buf[start:start + length]))
        except Exception as err:       # DracoPy raises plain Exceptions for corrupt data
            raise self.error(f"{where}: its {DRACO} data cannot be decoded ({err})") from None
        faces = getattr(decoded, "faces", None)
        if faces is None or len(faces) == 0:
            raise self.error(f"{where}: its {DRACO} data is a point cloud, not triangles")
        out = {}
        for name, (uid, index) in wanted.items():
            acc = self.obj("accessors", index)
            attribute = decoded.get_attribute_by_unique_id(uid)
            if attribute is None:
                raise self.error(f"{where}: its {DRACO} data has no attribute {uid} (for {name})")
            out[name] = self._draco_values(acc, np.asarray(attribute["data"]), where, name)
        corners = np.asarray(faces).reshape(-1).astype(np.int64)
        if prim.has("indices"):
            count = self.accessor_count(prim.raw("indices"), prim.at("indices"))
            if count != len(corners):
                raise self.error(f"{where}: its indices accessor counts {count:,}, its {DRACO} data "
                                 f"holds {len(corners):,} triangle corners")
        n = len(decoded.points)
        if len(corners) and (corners.min() < 0 or corners.max() >= n):
            raise self.error(f"{where}: its {DRACO} data has a triangle corner past its {n:,} points")
        out["indices"] = corners
        self._draco[key] = out
        return out

    def _draco_values(self, acc: Obj, data: np.ndarray, where: str, name: str) -> np.ndarray:
        ctype = acc.choice("componentType", tuple(COMPONENT_TYPES))
        shape = TYPE_SHAPES[acc.choice("type", tuple(TYPE_SHAPES))]
        count = acc.int("count", minimum=1)
        normalized = acc.bool("normalized", False)
        if data.ndim == 1:
            data = data.reshape(-1, 1)
        if data.shape != (count, int(np.prod(shape))):
            raise self.error(f"{where}: {name}: its {DRACO} data has shape {data.shape}, its accessor "
                             f"{count:,} {'x'.join(map(str, shape))} values")
        data = data.reshape((count,) + shape)
        if ctype == 5126:
            out = data.astype(np.float64)
            if not np.all(np.isfinite(out)):
                raise self.error(f"{where}: {name}: holds NaN or infinite numbers")
            return out
        if np.issubdtype(data.dtype, np.floating):
            raise self.error(f"{where}: {name}: its {DRACO} data is float, its accessor integer")
        if normalized:
            out = data.astype(np.float64) / NORMALIZE[ctype]
            return np.maximum(out, -1.0) if ctype in (5120, 5122) else out
        return data.astype(np.int64)

    # -- errors ---------------------------------------------------------------
    def error(self, message: str) -> InputError:
        return InputError(message, self.source)

    # -- JSON access ----------------------------------------------------------
    def items(self, key: str) -> list:
        """The top-level array ``key`` (empty when absent)."""
        value = self.doc.get(key, [])
        if not isinstance(value, list):
            raise self.error(f"expected a list at {key}, got {jsontext.shown(value)}")
        return value

    def index_into(self, key: str, index, place: str) -> int:
        """``index``, checked as an index into the top-level array ``key``."""
        items = self.items(key)
        if not is_int(index):
            raise self.error(f"expected an index into {key} at {place}, got {jsontext.shown(index)}")
        if not 0 <= index < len(items):
            raise self.error(f"{place}: index {index} is out of range (the file has "
                             f"{counted(len(items), singular(key), key)})")
        return index

    def obj(self, key: str, index, place: str | None = None) -> Obj:
        """Object ``index`` of the top-level array ``key``, as an Obj; ``place``
        names where the index came from (for an index out of range)."""
        index = self.index_into(key, index, place or f"{key}[{jsontext.shown(index)}]")
        value = self.items(key)[index]
        if not isinstance(value, dict):
            raise self.error(f"expected an object at {key}[{index}], got {jsontext.shown(value)}")
        return Obj(self, value, f"{key}[{index}]", f"{singular(key)} {index}")

    def objs(self, key: str) -> list[Obj]:
        """Every object of the top-level array ``key``."""
        return [self.obj(key, i) for i in range(len(self.items(key)))]

    def item(self, key: str, index, what: str | None = None) -> dict:
        return self.obj(key, index, what).data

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
            if chunk_type == CHUNK_JSON:
                raise self.error("GLB: more than one JSON chunk")
            if chunk_type == CHUNK_BIN:
                if self._glb_bin is not None:
                    raise self.error("GLB: more than one BIN chunk")
                self._glb_bin = payload
        return chunks[0][1]

    # -- buffers ----------------------------------------------------------------
    def buffer(self, index: int) -> bytes:
        if index in self._buffers:
            return self._buffers[index]
        buf = self.obj("buffers", index)
        length = buf.int("byteLength", minimum=1)
        uri = buf.str("uri")
        if uri is None:
            ext = buf.obj("extensions", None)
            meshopt = ext.obj(MESHOPT, None) if ext is not None else None
            if meshopt is not None and meshopt.raw("fallback") is True:
                raise self.error(f"buffer {index} is the {MESHOPT} fallback buffer and holds no data, "
                                 "but a bufferView without the extension reads it")
            if index != 0 or self._glb_bin is None:
                raise self.error(f"buffer {index} has no uri (only buffer 0 of a .glb may use the BIN chunk)")
            data = self._glb_bin
        else:
            data = self.resolve_uri(uri, f"buffer {index}")
        if len(data) < length:
            raise self.error(f"buffer {index} holds {len(data)} bytes, less than its byteLength {length}")
        self._buffers[index] = data[:length]
        return self._buffers[index]

    def _holds_data(self, index: int) -> bool:
        """Whether buffer ``index`` has bytes of its own (a uri, or the BIN
        chunk for buffer 0 of a .glb): a meshopt fallback buffer has none."""
        buf = self.obj("buffers", index)
        return buf.has("uri") or (index == 0 and self._glb_bin is not None)

    def _decode_meshopt(self, ext: Obj, length: int, what: str) -> bytes:
        """The bytes of a bufferView compressed with EXT_meshopt_compression
        (decoded by the meshoptimizer package, imported only here)."""
        what = f"{what}: {MESHOPT}"
        source_index = ext.index("buffer", "buffers")
        if not self._holds_data(source_index):
            raise self.error(f"{what}: its compressed data is in buffer {source_index}, which holds no data")
        source = self.buffer(source_index)
        offset = ext.int("byteOffset", 0)
        size = ext.int("byteLength", minimum=1)
        stride = ext.int("byteStride", minimum=1)
        count = ext.int("count", minimum=1)
        mode = ext.choice("mode", ("ATTRIBUTES", "TRIANGLES", "INDICES"))
        kind = ext.choice("filter", ("NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL"), "NONE")
        if offset + size > len(source):
            raise self.error(f"{what}: bytes {offset}..{offset + size} lie outside buffer {source_index} "
                             f"({len(source)} bytes)")
        if mode == "ATTRIBUTES" and (stride % 4 or stride > 256):
            raise self.error(f"{what}: byteStride {stride} must be a multiple of 4 up to 256 for ATTRIBUTES")
        if mode != "ATTRIBUTES" and stride not in (2, 4):
            raise self.error(f"{what}: byteStride {stride} must be 2 or 4 for {mode}")
        if mode == "TRIANGLES" and count % 3:
            raise self.error(f"{what}: count {count} is not a multiple of 3 for TRIANGLES")
        allowed = {"NONE": (), "OCTAHEDRAL": (4, 8), "QUATERNION": (8,), "EXPONENTIAL": ()}
        if kind != "NONE" and mode != "ATTRIBUTES":
            raise self.error(f"{what}: filter {kind} is only for ATTRIBUTES")
        if allowed[kind] and stride not in allowed[kind]:
            raise self.error(f"{what}: byteStride {stride} does not suit filter {kind}")
        if count * stride != length:
            raise self.error(f"{what}: {count:,} elements of {stride} bytes are not the bufferView's "
                             f"{length:,} bytes")
        check("elements", length // 4, f"{what}: the 4-byte words of its decoded data", self.source)
        try:
            # a broken install prints to stdout before it raises: keep stdout fk's
            with contextlib.redirect_stdout(io.StringIO()):
                import meshoptimizer
        except (ImportError, OSError):
            raise self.error(f"{what}: reading it needs the meshoptimizer package (pip install meshoptimizer)") from None
        data = np.frombuffer(source, dtype=np.uint8, count=size, offset=offset)
        try:
            if mode == "ATTRIBUTES":
                out = meshoptimizer.decode_vertex_buffer(count, stride, data).view(np.uint8).reshape(-1)
            else:
                decode = (meshoptimizer.decode_index_buffer if mode == "TRIANGLES"
                          else meshoptimizer.decode_index_sequence)
                # decoded as 4-byte indices (the stream does not depend on
                # the width; the wrapper's output array is 4-byte), then narrowed
                out = decode(count, 4, data).astype(np.uint16 if stride == 2 else np.uint32).view(np.uint8)
            if kind != "NONE":
                out = {"OCTAHEDRAL": meshoptimizer.decode_filter_oct, "QUATERNION": meshoptimizer.decode_filter_quat,
                       "EXPONENTIAL": meshoptimizer.decode_filter_exp}[kind](out, count, stride)
        except (RuntimeError, ValueError) as err:
            raise self.error(f"{what}: its data cannot be decoded ({err})") from None
        if out.nbytes != length:
            raise self.error(f"{what}: decoded {out.nbytes:,} bytes, the bufferView has {length:,}")
        return out.tobytes()

    def resolve_uri(self, uri: str, what: str) -> bytes:
        if uri.startswith("data:"):
            header, comma, payload = uri.partition(",")
            if not comma or not header.endswith(";base64"):
                raise self.error(f"{what}: only base64 data: URIs are supported")
            _check_buffer_media_type(header[len("data:"):-len(";base64")], self.error, what)
            try:
                return base64.b64decode(payload, validate=True)
            except ValueError:
                raise self.error(f"{what}: the data: URI is not valid base64") from None
        target = self._external_path(uri, what)
        try:
            return read_named_file(target, what="a glTF buffer")     # (checked a regular file, as it is opened)
        except InputError as err:
            raise self.error(f"{what}: {jsontext.shown(uri)}: {err.message}") from None

    def _external_path(self, uri: str, what: str) -> Path:
        """The file a relative URI names, refused when it leaves the input's folder."""
        if ":" in uri.split("/")[0] or uri.startswith(("/", "\\")):
            if not self.allow_external_uris:
                raise self.error(f"{what}: uri {jsontext.shown(uri)} is absolute or has a scheme; "
                                 "fk reads only files beside the input (--allow-external-uris to allow)")
        folder = self.path.resolve().parent
        try:
            target = (folder / unquote(uri)).resolve()
        except (OSError, ValueError) as err:          # a NUL byte, a symlink loop
            raise self.error(f"{what}: uri {jsontext.shown(uri)} names no usable file ({err})") from None
        if not self.allow_external_uris and folder not in target.parents:
            raise self.error(f"{what}: uri {jsontext.shown(uri)} escapes the input's folder "
                             "(--allow-external-uris to allow)")
        return target

    def buffer_view(self, index, place: str) -> tuple[bytes, int, int, int | None]:
        """(buffer bytes, view start, view length, byteStride or None) of the
        bufferView ``index`` (taken from ``place``)."""
        view = self.obj("bufferViews", index, place)
        what = view.label
        buffer_index = view.index("buffer", "buffers")
        offset = view.int("byteOffset", 0)
        length = view.int("byteLength", minimum=1)
        stride = view.int("byteStride", None, minimum=4)
        if stride is not None and (stride > 252 or stride % 4):
            raise self.error(f"{what}: byteStride {stride} must be a multiple of 4 in 4..252")
        ext = view.obj("extensions", None)
        meshopt = ext.obj(MESHOPT, None) if ext is not None and MESHOPT in self.extensions_used else None
        if meshopt is not None and not self._holds_data(buffer_index):
            # meshopt-compressed, and its fallback buffer holds nothing: decode
            # (a fallback with data is read as it is, as any plain view)
            view_index = self.index_into("bufferViews", index, place)
            if view_index not in self._meshopt_views:
                self._meshopt_views[view_index] = self._decode_meshopt(meshopt, length, what)
            return self._meshopt_views[view_index], 0, length, stride
        buf = self.buffer(buffer_index)
        if offset + length > len(buf):
            raise self.error(f"{what}: bytes {offset}..{offset + length} lie outside its buffer "
                             f"({len(buf)} bytes)")
        return buf, offset, length, stride

    # -- accessors ---------------------------------------------------------------
    def accessor(self, index, place: str | None = None) -> np.ndarray:
        """Decoded accessor: float64 for floats and normalized integers, else
        the integer type widened to int64; shape (count,) + element shape.
        ``place`` names where the index came from."""
        index = self.index_into("accessors", index, place or "an accessor index")
        if index not in self._accessors:
            self._accessors[index] = self._decode(index)
        return self._accessors[index]

    def accessor_count(self, index, place: str) -> int:
        """An accessor's stated count, checked, without decoding it."""
        return self.obj("accessors", index, place).int("count", minimum=1)

    def _decode(self, index: int) -> np.ndarray:
        acc = self.obj("accessors", index)
        ctype = acc.choice("componentType", tuple(COMPONENT_TYPES))
        kind = acc.choice("type", tuple(TYPE_SHAPES))
        count = acc.int("count", minimum=1)
        shape = TYPE_SHAPES[kind]
        check("elements", count * int(np.prod(shape)), f"{acc.label}: the numbers in its {count:,} {kind} elements",
              self.source)
        normalized = acc.bool("normalized", False)
        if normalized and ctype in (5125, 5126):
            raise self.error(f"{acc.label}: normalized is only for byte and short components")
        dtype = COMPONENT_TYPES[ctype]
        if acc.has("bufferView"):
            out = self._converted(self._read_elements(acc, dtype, shape, count), ctype, normalized, acc.label)
        elif index in self._draco_accessors:
            raise self.error(f"{acc.label}: its data is in the {DRACO} data of {self._draco_accessors[index]}, "
                             "and it is used where fk reads only plain accessors")
        else:
            # All zeros (then sparse): calloc'd, so untouched pages cost nothing.
            out = np.zeros((count,) + shape, dtype=np.float64 if ctype == 5126 or normalized else np.int64)
        sparse = acc.obj("sparse", None)
        if sparse is not None:
            self._apply_sparse(sparse, out, dtype, shape, count, ctype, normalized)
        return out

    def _converted(self, raw: np.ndarray, ctype: int, normalized: bool, label: str) -> np.ndarray:
        if ctype == 5126:
            out = raw.astype(np.float64)
            if not np.all(np.isfinite(out)):
                raise self.error(f"{label}: holds NaN or infinite numbers")
            return out
        if normalized:
            out = raw.astype(np.float64) / NORMALIZE[ctype]
            return np.maximum(out, -1.0) if ctype in (5120, 5122) else out
        return raw.astype(np.int64)

    def _read_elements(self, acc: Obj, dtype, shape, count) -> np.ndarray:
        what = acc.label
        buf, view_start, view_length, stride = self.buffer_view(acc.raw("bufferView"), acc.at("bufferView"))
        offset = acc.int("byteOffset", 0)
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

    def _apply_sparse(self, sparse: Obj, out: np.ndarray, dtype, shape, count, ctype, normalized) -> None:
        """Substitute the sparse values into ``out`` (already converted), in place."""
        what = sparse.label
        n = sparse.int("count", minimum=1)
        if n > count:
            raise self.error(f"{what}: count {n} is more than the accessor's {count} elements")
        ind, val = sparse.obj("indices"), sparse.obj("values")
        itype = ind.choice("componentType", SPARSE_INDEX_TYPES)
        idx = self._plain_block(ind, COMPONENT_TYPES[itype], (), n, f"{what}.indices").astype(np.int64)
        if np.any(idx >= count):
            raise self.error(f"{what}.indices: index {int(idx.max())} is past the accessor's count {count}")
        if np.any(np.diff(idx) <= 0):
            raise self.error(f"{what}.indices must be strictly increasing")
        values = self._plain_block(val, dtype, shape, n, f"{what}.values")
        out[idx] = self._converted(values, ctype, normalized, f"{what}.values")

    def _plain_block(self, ref: Obj, dtype, shape, count, what) -> np.ndarray:
        buf, view_start, view_length, _ = self.buffer_view(ref.raw("bufferView"), ref.at("bufferView"))
        offset = ref.int("byteOffset", 0)
        n = count * int(np.prod(shape or (1,)))
        if offset + n * dtype.itemsize > view_length:
            raise self.error(f"{what}: {count} elements run past the end of the bufferView")
        return np.frombuffer(buf, dtype=dtype, count=n, offset=view_start + offset).reshape((count,) + shape)
