"""Visual geometry of URDF links: boxes, cylinders and spheres built, mesh
files (STL, OBJ, DAE, ...) read through trimesh, each placed by its
``<visual><origin>`` in its link's frame and rigidly attached to the link.

Mesh file names: ``package://NAME/REST`` is ``DIR/REST`` for ``--package-path
NAME=DIR``, else ``NAME/REST`` or ``REST`` inside the URDF's folder (the first
that exists); ``file://PATH`` and plain names are paths (relative ones from
the URDF's folder). Every path is resolved (``..`` and symlinks followed) and
must stay inside its folder (the package's, or the URDF's) unless
``--allow-external-assets``.
"""

from __future__ import annotations

from pathlib import Path
from urllib.parse import unquote

import numpy as np

from ...errors import InputError
from ...limits import check
from ...meshes import Mesh
from ...mesh_files import asset_path, read_mesh_file
from ...shapes import DEFAULT_SEGMENTS, box, frustum, require_storable, sphere
from .reader import shorten

MESH_SUFFIXES = (".stl", ".obj", ".dae", ".ply", ".glb", ".gltf")


def parts_for(scene, *, allow_external_assets: bool = False):
    """(parts, notes): one rigid Mesh per ``<visual>``, on its link's fk joint."""
    state = scene.state
    sk = scene.skeleton
    folder = Path(scene.source).resolve().parent
    parts, notes, numbers = [], [], 0
    counts = {}
    for visual in state.visuals:
        counts[visual.link] = counts.get(visual.link, 0) + 1
    seen = {}
    for visual in state.visuals:
        k = seen.get(visual.link, 0)
        seen[visual.link] = k + 1
        name = visual.link if counts[visual.link] == 1 else f"{visual.link}.{k}"
        where = f"line {visual.line}: link {shorten(repr(visual.link), 80)}: <visual>"
        positions, faces = _geometry(visual, folder, state.package_paths, allow_external_assets, where,
                                     scene.source)
        m = np.diag([*visual.scale, 1.0]) @ visual.origin
        with np.errstate(over="ignore", invalid="ignore"):
            positions = positions @ m[:3, :3] + m[3, :3]
        require_storable(positions, where, scene.source)
        numbers += positions.size
        check("elements", numbers, "the vertex numbers of the robot's visual geometry", scene.source)
        parts.append(Mesh(name=name, positions=positions, faces=faces, joint=sk.index[visual.link],
                          color=visual.color))
    if not state.visuals:
        notes.append("the robot has no <visual> geometry")
    return parts, notes


def _geometry(visual, folder, package_paths, allow_external, where, source):
    if visual.shape == "box":
        x, y, z = visual.size
        positions, faces = box(x, y, z)
        return positions - [0.0, 0.0, z / 2], faces
    if visual.shape == "cylinder":
        radius, length = visual.size
        positions, faces = frustum(radius, radius, length, 2 * DEFAULT_SEGMENTS)
        return positions - [0.0, 0.0, length / 2], faces
    if visual.shape == "sphere":
        return sphere(visual.size[0], 2 * DEFAULT_SEGMENTS)
    path, root = mesh_path(visual.filename, folder, package_paths, allow_external, where, source)
    return load_mesh(path, root, visual.filename, allow_external, where, source)


def mesh_path(filename: str, folder: Path, package_paths: dict, allow_external: bool, where: str, source: str):
    """(path, the folder it must stay in) of a ``<mesh filename>``."""
    shown = shorten(repr(filename), 200)
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        rest = unquote(rest)
        if not package or not rest:
            raise InputError(f"{where}: mesh {shown}: expected package://NAME/PATH", source)
        if package in package_paths:
            candidates, root = [package_paths[package] / rest], package_paths[package]
        else:
            candidates, root = [folder / package / rest, folder / rest], folder
        for candidate in candidates:
            if _exists(candidate):
                break
        else:
            hint = "" if package in package_paths else f" (give --package-path {shorten(package, 60)}=DIR)"
            place = "its package's folder" if package in package_paths else "the URDF's folder"
            raise InputError(f"{where}: mesh {shown} is not found in {place}{hint}", source)
    elif filename.startswith("file://"):
        candidate, root = Path(unquote(filename[len("file://"):])), folder
        candidate = candidate if candidate.is_absolute() else folder / candidate
    elif "://" in filename:
        raise InputError(f"{where}: mesh {shown}: fk reads package:// and file:// names and paths, "
                         "not URLs", source)
    else:
        candidate, root = folder / filename, folder
    path = asset_path(root, candidate, allow_external)
    if path is None:
        raise InputError(f"{where}: mesh {shown} is outside {'its package' if root != folder else 'the URDF'}"
                         "'s folder (--allow-external-assets to allow)", source)
    return path, root


def load_mesh(path: Path, root: Path, name: str, allow_external: bool, where: str, source: str):
    """Vertices and triangles of a mesh file, read through ``read_input``
    and trimesh (the files it references confined like the mesh)."""
    return read_mesh_file(path, root, allow_external, MESH_SUFFIXES, f"mesh {shorten(repr(name), 200)}",
                          "a URDF mesh file", where, source)


def _exists(path: Path) -> bool:
    """Whether ``path`` exists; False where it cannot even be looked up (a
    name too long, a loop of symlinks)."""
    try:
        return path.exists()
    except (OSError, ValueError):
        return False
