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
    """Read the hierarchy in ``path`` into a ``Scene``."""
    read, _ = reader_for(path)
    return read(path, **options)
