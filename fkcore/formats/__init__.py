"""File formats: one package each (``fkcore/formats/<name>/``), registered
in the one table below.

Every list of suffixes fk shows or checks (what ``fk`` reads, what ``fk
convert`` and ``fk mesh`` write, what may go to a terminal) derives from
``REGISTRY``. A package is imported only when a file of its format is read
or written, so reading JSON never imports pxr, trimesh or OpenImageIO.
Adding a format: its package with a ``FORMAT`` (see ``base.Format``) and
one line here.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError


@dataclass(frozen=True)
class Entry:
    name: str                      # the scene's format name ("gltf")
    label: str                     # how help texts name it
    reads: tuple = ()              # suffixes of hierarchies it reads
    hierarchies: tuple = ()        # suffixes it writes a skeleton with its animation to (fk convert)
    animations: tuple = ()         # ... and with rigid meshes animated (fk mesh --animate)
    meshes: tuple = ()             # suffixes it writes posed meshes to (fk mesh)
    text: tuple = ()               # suffixes written as text (fine on a terminal)

    @property
    def module(self) -> str:
        return f"{__name__}.{self.name}"


REGISTRY: tuple[Entry, ...] = (
    Entry("json", "fk's JSON hierarchy", reads=(".json",), hierarchies=(".json",), text=(".json",)),
    Entry("gltf", "glTF 2.0", reads=(".gltf", ".glb"), hierarchies=(".gltf", ".glb"), animations=(".glb", ".gltf"),
          meshes=(".glb", ".gltf"), text=(".gltf",)),
    Entry("meshfiles", "OBJ, PLY, STL (trimesh)", meshes=(".obj", ".ply", ".stl"), text=(".obj",)),
    Entry("usd", "USD", reads=(".usd", ".usda", ".usdc", ".usdz"), hierarchies=(".usda", ".usdc", ".usdz"),
          animations=(".usda", ".usdc", ".usdz"), meshes=(".usda", ".usdc", ".usdz"), text=(".usda",)),
    Entry("urdf", "URDF", reads=(".urdf",)),
    Entry("bvh", "Biovision Hierarchy", reads=(".bvh",), hierarchies=(".bvh",), text=(".bvh",)),
)

# what a hierarchy on stdin may be named as (--input-format): every suffix
# read, less USD's generic .usd (the content says .usda or .usdc)
INPUT_FORMATS = {s.lstrip("."): s for e in REGISTRY for s in e.reads if s != ".usd"}


def suffixes(role: str) -> tuple[str, ...]:
    """Every suffix of a role ("reads", "hierarchies", "animations",
    "meshes", "text"), in registry order."""
    return tuple(s for e in REGISTRY for s in getattr(e, role))


def names(role: str) -> str:
    """The suffixes of a role for help texts: "glb, gltf, obj, ..."."""
    return ", ".join(s.lstrip(".") for s in suffixes(role))


def entry_for(suffix: str, role: str) -> Entry | None:
    suffix = suffix.lower()
    return next((e for e in REGISTRY if suffix in getattr(e, role)), None)


def get(name: str):
    """The ``Format`` object of a format name (a scene's ``format``)."""
    entry = next((e for e in REGISTRY if e.name == name), None)
    if entry is None:
        raise KeyError(name)
    return importlib.import_module(entry.module).FORMAT


def of(scene):
    """The ``Format`` a scene was read by."""
    return get(scene.format)


def writer_for(suffix: str, role: str):
    """The ``Format`` writing ``suffix`` for a role ("hierarchies",
    "animations", "meshes"), or None when no format does."""
    entry = entry_for(suffix, role)
    return None if entry is None else importlib.import_module(entry.module).FORMAT


def reader_for(path):
    """The ``Format`` reading ``path``'s extension; InputError for a folder
    or a suffix no format reads."""
    suffix = Path(str(path)).suffix.lower()
    if Path(str(path)).is_dir():
        raise InputError("is a folder, not a hierarchy file", str(path))
    entry = entry_for(suffix, "reads")
    if entry is None:
        known = ", ".join(sorted(suffixes("reads")))
        what = f"'{suffix}'" if suffix else "a file with no extension"
        raise InputError(f"cannot read {what} (fk reads: {known})", str(path))
    return importlib.import_module(entry.module).FORMAT


def write_meshes(target: str, meshes: list, export) -> None:
    """Posed meshes to ``target`` in the format of ``export.suffix``, whole or
    not at all. Every mesh file stores 32-bit floats: a vertex beyond their
    range is refused, naming the mesh, before anything is written."""
    from .base import require_float32

    for mesh in meshes:
        require_float32(mesh.positions, f"mesh {mesh.name!r}: its posed vertices")
    writer_for(export.suffix, "meshes").write_meshes(target, meshes, export)


def describe(scene) -> dict:
    """Format-specific sections for ``fk info`` (empty when the format has none)."""
    return of(scene).describe(scene)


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
    - ``package_path`` (URDF): ``NAME=DIR`` items, where ``package://NAME/``
      mesh files are
    - ``input_format`` (stdin): one of ``INPUT_FORMATS`` (``"json"``,
      ``"gltf"``, ``"glb"``, ``"usda"``, ...)
    """
    if str(path) == "-":
        return _load_stdin(options)
    options.pop("input_format", None)
    return reader_for(path).read(path, **options)


def sniff(data: bytes) -> str | None:
    """The format of a hierarchy from its content (an ``INPUT_FORMATS``
    name), or None. A UTF-8 byte order mark is looked past, as the readers
    of JSON, glTF and URDF files read past it."""
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    for entry in REGISTRY:
        if entry.reads:
            suffix = importlib.import_module(entry.module).FORMAT.sniff(data)
            if suffix:
                return suffix.lstrip(".")
    return None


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
    if fmt not in INPUT_FORMATS:
        raise InputError("cannot tell the format of the hierarchy on stdin; name it with --input-format "
                         f"({', '.join(INPUT_FORMATS)})", "<stdin>")
    folder = tempfile.mkdtemp(prefix="fk-stdin-")
    PENDING.add(folder)
    atexit.register(shutil.rmtree, folder, True)
    path = f"{folder}/stdin{INPUT_FORMATS[fmt]}"
    with open(path, "wb") as stream:
        stream.write(data)
    try:
        scene = reader_for(path).read(path, **options)
    except InputError as err:
        err.message = err.message.replace(path, "<stdin>").replace(folder, "<stdin's folder>")
        if err.source in (None, path):
            err.source = "<stdin>"
        raise
    scene.source = "<stdin>"
    return scene
