"""Link geometry of JSON hierarchies: primitives and mesh files per joint.

Each joint's ``geometry`` (one shape or a list) is built in the joint's own
frame and rigidly attached to it, so ``fk mesh`` moves it by the joint's world
matrix. The README's "Link geometry" section is the reference. In short:

* link shapes (cylinder, cone, capsule, box) run from the joint along
  ``direction`` (default: toward its first child) for ``length`` (default:
  the distance to that child, else 1), like the tutorial's
  ``D3DXCreateCylinder(0.1, 0.01, 1.0)`` moved half its length along +Z;
* a sphere sits at the joint; a mesh file (OBJ, PLY, STL, GLB) is placed by
  ``scale``, ``rotation`` (yaw, pitch, roll in the hierarchy's angle unit, or
  a quaternion w, x, y, z) and ``offset``;
* with no geometry anywhere in the file, every bone (joint to child) is drawn
  as the tutorial's tapered cylinder, radii 0.1 and 0.01 of its length.

Vertices are generated in a fixed order, so outputs compare vertex by vertex.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import transforms
from ...errors import InputError
from ...limits import check
from ...mesh_files import asset_path, read_mesh_file
from ...meshes import Mesh
from ...shapes import DEFAULT_SEGMENTS, align_z, bone_stand_ins, box, capsule, frustum, require_storable, sphere

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".glb", ".gltf")


def parts_for(scene, *, allow_external_assets: bool = False) -> list[Mesh]:
    """Mesh parts of a JSON hierarchy: its geometry, or default bones."""
    sk = scene.skeleton
    specs = scene.state.geometry
    angle_scale = scene.state.angle_scale
    folder = Path(scene.source).resolve().parent
    parts: list[Mesh] = []
    if not specs:
        return bone_stand_ins(sk, scene.source)
    numbers = 0                 # of all vertices made so far: a small file can ask for millions of shapes
    for name, shapes in specs.items():
        j = sk.index[name]
        for k, spec in enumerate(shapes):
            where = f"joint {name!r}: geometry {k}" if len(shapes) > 1 else f"joint {name!r}: geometry"
            with np.errstate(over="ignore", invalid="ignore"):     # an overflow is refused just below
                positions, faces = _shape(spec, sk, j, folder, angle_scale, allow_external_assets, where,
                                          scene.source)
            require_storable(positions, where, scene.source)
            numbers += positions.size
            check("elements", numbers, "the vertex numbers of the hierarchy's link geometry", scene.source)
            color = spec.get("color")
            color = None if color is None else tuple(color) + (1.0,) * (4 - len(color))   # RGB gets alpha 1
            parts.append(Mesh(name=name if len(shapes) == 1 else f"{name}.{k}", positions=positions,
                                  faces=faces, joint=j, color=color))
    return parts


def _shape(spec, sk, j, folder, angle_scale, allow_external, where, source):
    shape = spec["shape"]
    kids = sk.children[j]
    child_offset = sk.rest_local[kids[0], 3, :3] if kids else None
    direction = np.array(spec.get("direction", child_offset if child_offset is not None and np.any(child_offset)
                                  else (0.0, 0.0, 1.0)), dtype=np.float64)
    if not np.any(direction):
        raise InputError(f"{where}: direction [0, 0, 0] has no direction", source)
    default_length = float(np.linalg.norm(child_offset)) if child_offset is not None and np.any(child_offset) else 1.0
    length = float(spec.get("length", default_length))
    segments = int(spec.get("segments", DEFAULT_SEGMENTS))
    if shape in ("cylinder", "cone"):
        radius = float(spec.get("radius", 0.1 * length))
        tip = float(spec.get("tip_radius", radius if shape == "cylinder" else 0.0))
        positions, faces = frustum(radius, tip, length, segments)
    elif shape == "capsule":
        radius = float(spec.get("radius", 0.1 * length))
        if 2 * radius > length:
            raise InputError(f"{where}: a capsule of radius {radius:g} needs a length of at least {2 * radius:g}", source)
        positions, faces = capsule(radius, length, segments)
    elif shape == "box":
        size = spec.get("size", [0.2 * length, 0.2 * length])
        if len(size) != 2:
            raise InputError(f"{where}: a box takes size [width, depth] across its length", source)
        positions, faces = box(size[0], size[1], length)
    elif shape == "sphere":
        positions, faces = sphere(float(spec.get("radius", 0.1)), segments)
    else:
        if "file" not in spec:
            raise InputError(f"{where}: a mesh needs \"file\"", source)
        positions, faces = load_mesh_file(folder, spec["file"], allow_external, where, source)
    m = np.eye(4)
    scale = spec.get("scale", 1.0)
    m[:3, :3] = np.diag(np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,)))
    if "rotation" in spec:
        rot = np.asarray(spec["rotation"], dtype=np.float64)
        if rot.size == 4 and not 0.0 < np.linalg.norm(rot) < np.inf:
            raise InputError(f"{where}: rotation quaternion [w, x, y, z] has zero or too large a length", source)
        m = m @ (transforms.rotation_yaw_pitch_roll(*(rot * angle_scale)) if rot.size == 3
                 else transforms.matrix_from_quat_wxyz(rot))
    if shape not in ("sphere", "mesh"):
        m = m @ align_z(direction)
    m[3, :3] += np.asarray(spec.get("offset", (0.0, 0.0, 0.0)), dtype=np.float64)
    return positions @ m[:3, :3] + m[3, :3], faces


def load_mesh_file(folder: Path, name: str, allow_external: bool, where: str, source: str):
    """Vertices and triangles of a mesh file beside the hierarchy, in file order.

    The path is checked after resolving it (``..`` and symlinks included):
    it must lie in the hierarchy's folder unless ``allow_external``. The file
    is read through ``read_input`` (its size limit, the record of inputs) and
    handed to trimesh as bytes, with a resolver that reads the files it
    references (a .gltf's buffers, an .obj's materials) by the same rules.
    """
    path = asset_path(folder, folder / name, allow_external)
    if path is None:
        raise InputError(f"{where}: mesh file {name!r} is outside the hierarchy's folder "
                         "(--allow-external-assets to allow)", source)
    return read_mesh_file(path, folder, allow_external, MESH_SUFFIXES, f"mesh file {name!r}", "a link mesh file",
                          where, source)
