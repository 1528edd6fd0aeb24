"""Mesh files read as geometry (JSON link meshes, URDF visuals): through
``fkcore.files.read_input`` (counted, limited) and trimesh, every file a mesh
references confined to the folder it may use."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from .errors import InputError
from .files import read_input, read_named_file
from .limits import check


def read_mesh_file(path: Path, folder: Path, allow_external: bool, suffixes: tuple, shown: str, what: str,
                   where: str, source: str):
    """Vertices and triangles of the mesh file at ``path`` (already confined
    to ``folder`` by ``asset_path``), called ``shown`` in messages: a suffix
    fk reads, a regular file, read through ``read_input`` (its size limit,
    the record of inputs; ``what`` names it there) and decoded by ``decode``."""
    if path.suffix.lower() not in suffixes:
        raise InputError(f"{where}: cannot read {shown} (fk reads {', '.join(suffixes)})", source)
    try:
        exists = path.exists()
    except (OSError, ValueError) as err:       # a name too long, a loop of symlinks
        raise InputError(f"{where}: {shown} cannot be looked up ({short(err)})", source) from None
    if not exists:
        raise InputError(f"{where}: {shown} does not exist", source)
    if not path.is_file():
        raise InputError(f"{where}: {shown} is not a regular file ({kind_of(path)})", source)
    try:
        data = read_input(path, what=what)
    except InputError as err:
        raise InputError(f"{where}: {shown}: {err.message}", source) from None
    return decode(data, path, folder, allow_external, shown, where, source)


def decode(data: bytes, path: Path, folder: Path, allow_external: bool, shown: str, where: str, source: str):
    """(vertices (V, 3), triangles (T, 3)) of a mesh file's bytes, read by
    trimesh as ``path``'s type; ``shown`` names it in messages ("mesh file 'a.obj'")."""
    import trimesh

    try:
        loaded = trimesh.load(io.BytesIO(data), file_type=path.suffix.lower()[1:], process=False, force="mesh",
                              resolver=confined_resolver(trimesh, path, folder, allow_external))
        positions = np.asarray(loaded.vertices, dtype=np.float64)
        faces = np.asarray(loaded.faces, dtype=np.int64).reshape(-1, 3)
        stated = getattr(loaded, "units", None) if path.suffix.lower() == ".dae" else None
    except Exception as err:  # trimesh (and pycollada) raise many kinds; all mean "unreadable"
        raise InputError(f"{where}: cannot read {shown}: {short(err)}", source) from None
    if stated:
        with np.errstate(over="ignore", invalid="ignore"):
            positions = positions * _meters_per_unit(trimesh, stated, shown, where, source)
    check("elements", positions.size + faces.size, f"{where}: the numbers of {shown}", source)
    if not len(positions) or not np.all(np.isfinite(positions)):
        raise InputError(f"{where}: {shown} has no usable vertices", source)
    if len(faces) and (faces.min() < 0 or faces.max() >= len(positions)):
        raise InputError(f"{where}: {shown} has faces whose corners are past its {len(positions)} vertices",
                         source)
    return positions, faces


def _meters_per_unit(trimesh, stated: str, shown: str, where: str, source: str) -> float:
    """Meters per unit of a COLLADA file's ``<asset><unit meter>`` (trimesh
    reads it as "0.01 * meters" and leaves the vertices in that unit). URDF
    lengths are meters, and ROS's tools (RViz, Gazebo) scale a DAE by its
    unit: a mesh exported in millimetres is 1,000 times too large otherwise."""
    try:
        scale = float(trimesh.units.unit_conversion(stated, "meters"))
    except Exception:          # trimesh's parse of the unit: any failure means "not a unit"
        raise InputError(f"{where}: {shown}: its <unit> ({short(stated, 60)!r}) is not a length", source) from None
    if not (math.isfinite(scale) and scale > 0):
        raise InputError(f"{where}: {shown}: its <unit meter> is {scale:g}, not a positive length", source)
    return scale


def kind_of(path: Path) -> str:
    """What a path that is not a regular file is, for a message."""
    import stat

    mode = path.stat().st_mode
    for test, what in ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return what
    return "not a file"


def asset_path(folder: Path, wanted: Path, allow_external: bool) -> Path | None:
    """``wanted`` resolved (symlinks followed), or None when it leaves ``folder``."""
    try:
        path = wanted.resolve()
    except (OSError, ValueError):        # a symlink loop, a NUL byte
        return None
    if not allow_external and folder not in path.parents:
        return None
    return path


def confined_resolver(trimesh, mesh_path: Path, folder: Path, allow_external: bool):
    """A trimesh resolver for the files a mesh file references: relative to
    the mesh, inside ``folder`` unless ``allow_external``, read with limits."""

    class Confined(trimesh.resolvers.FilePathResolver):
        def get(self, asset: str) -> bytes:
            path = asset_path(folder, Path(self.parent) / asset.strip(), allow_external)
            if path is None:
                raise ValueError(f"{asset!r} is outside the hierarchy's folder (--allow-external-assets to allow)")
            return read_named_file(path, what="a link mesh's asset")      # (a FIFO would wait)

    return Confined(str(mesh_path), allow_anywhere=True)


def short(err: Exception, width: int = 200) -> str:
    text = str(err) or type(err).__name__
    return text if len(text) <= width else text[: width - 3] + "..."
