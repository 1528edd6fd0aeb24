"""File formats, registered by extension in one table.

Each entry names a module and the function in it; modules are imported only
when a file of theirs is read, so reading JSON never imports pxr, trimesh or
OpenImageIO.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from ..errors import InputError

# extension -> (module, function, format name)
READERS: dict[str, tuple[str, str, str]] = {
    ".json": ("fkcore.formats.json_hierarchy", "read", "json"),
    ".gltf": ("fkcore.formats.gltf", "read", "gltf"),
    ".glb": ("fkcore.formats.gltf", "read", "gltf"),
    ".usd": ("fkcore.formats.usd", "read", "usd"),
    ".usda": ("fkcore.formats.usd", "read", "usd"),
    ".usdc": ("fkcore.formats.usd", "read", "usd"),
    ".usdz": ("fkcore.formats.usd", "read", "usd"),
}


def reader_for(path) -> tuple[object, str]:
    """The reading function for ``path``'s extension, and the format's name."""
    suffix = Path(str(path)).suffix.lower()
    if Path(str(path)).is_dir():
        raise InputError("is a folder, not a hierarchy file", str(path))
    try:
        module_name, function, name = READERS[suffix]
    except KeyError:
        known = ", ".join(sorted(READERS))
        what = f"'{suffix}'" if suffix else "a file with no extension"
        raise InputError(f"cannot read {what} (fk reads: {known})", str(path)) from None
    return getattr(importlib.import_module(module_name), function), name


def describe(scene) -> dict:
    """Format-specific sections for ``fk info`` (empty when the format has none)."""
    for module_name, _, name in READERS.values():
        if name == scene.format:
            fn = getattr(importlib.import_module(module_name), "describe", None)
            return fn(scene) if fn else {}
    return {}


def load(path, **options):
    """Read the hierarchy in ``path`` into a ``Scene``.

    ``path`` is a file (its extension picks the reader) or ``"-"``: stdin,
    its format sniffed from the content (or named by ``input_format``).
    Options, each for the formats that take it:

    - ``scene`` (glTF): the scene's index or name (default: the file's scene)
    - ``allow_external_uris`` (glTF): let buffer URIs leave the file's folder
    - ``skeleton`` (USD): the Skeleton prim's path, when the stage has several
    - ``allow_external_assets`` (USD layers, JSON link mesh files): let them
      leave the file's folder
    - ``input_format`` (stdin): ``"json"``, ``"gltf"``, ``"glb"``, ``"usda"``,
      ``"usdc"`` or ``"usdz"``
    """
    if str(path) == "-":
        return _load_stdin(options)
    options.pop("input_format", None)
    read, _ = reader_for(path)
    return read(path, **options)


# what a hierarchy on stdin is, from its first bytes
INPUT_FORMATS = {"json": ".json", "gltf": ".gltf", "glb": ".glb", "usda": ".usda", "usdc": ".usdc", "usdz": ".usdz"}


def sniff(data: bytes) -> str | None:
    """The format of a hierarchy from its content, or None."""
    head = data[:4096].lstrip()
    if data.startswith(b"glTF"):
        return "glb"
    if data.startswith(b"PXR-USDC"):
        return "usdc"
    if data.startswith(b"PK\x03\x04"):
        return "usdz"
    if head.startswith(b"#usda"):
        return "usda"
    if head.startswith(b"{"):
        return "gltf" if _top_level_keys(data) & {"asset", "accessors", "nodes"} else "json"
    if head.startswith(b"HIERARCHY"):
        return "bvh"
    if head.startswith(b"<?xml") or head.startswith(b"<robot"):
        return "urdf"
    return None


def _top_level_keys(data: bytes) -> set:
    """The keys of a JSON object (empty when it is not one, or not JSON: the
    reader then says what is wrong)."""
    import json

    try:
        doc = json.loads(data)
    except (ValueError, RecursionError):
        return set()
    return set(doc) if isinstance(doc, dict) else set()


def _load_stdin(options):
    """A hierarchy read from stdin: kept in a private folder while fk runs
    (the readers and USD want a file), named <stdin> in every message."""
    import atexit
    import shutil
    import tempfile

    from ..files import read_input
    from ..output import PENDING

    wanted = options.pop("input_format", None)
    data = read_input("-", what="a joint hierarchy")
    fmt = wanted or sniff(data)
    if fmt in ("bvh", "urdf"):
        raise InputError(f"looks like {fmt.upper()}, which fk does not read yet", "<stdin>")
    if fmt not in INPUT_FORMATS:
        raise InputError("cannot tell the format of the hierarchy on stdin; name it with --input-format "
                         f"({', '.join(INPUT_FORMATS)})", "<stdin>")
    folder = tempfile.mkdtemp(prefix="fk-stdin-")
    PENDING.add(folder)
    atexit.register(shutil.rmtree, folder, True)
    path = f"{folder}/stdin{INPUT_FORMATS[fmt]}"
    with open(path, "wb") as stream:
        stream.write(data)
    read, _ = reader_for(path)
    try:
        scene = read(path, **options)
    except InputError as err:
        err.message = err.message.replace(path, "<stdin>").replace(folder, "<stdin's folder>")
        if err.source in (None, path):
            err.source = "<stdin>"
        raise
    scene.source = "<stdin>"
    return scene
