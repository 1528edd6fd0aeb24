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

import io
import math
from pathlib import Path

import numpy as np

from ... import transforms
from ...errors import InputError
from ...files import read_input
from ...limits import check
from ...meshes import Mesh

# Mesh files store vertices as 32-bit floats (glTF, STL, USD points): link
# geometry must fit in them.
FLOAT32_MAX = float(np.finfo(np.float32).max)

DEFAULT_SEGMENTS = 16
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
            _require_storable(positions, where, scene.source)
            numbers += positions.size
            check("elements", numbers, "the vertex numbers of the hierarchy's link geometry", scene.source)
            color = spec.get("color")
            color = None if color is None else tuple(color) + (1.0,) * (4 - len(color))   # RGB gets alpha 1
            parts.append(Mesh(name=name if len(shapes) == 1 else f"{name}.{k}", positions=positions,
                                  faces=faces, joint=j, color=color))
    return parts


def bone_stand_ins(sk, source: str) -> list[Mesh]:
    """Every bone (joint to child) as the tutorial's tapered cylinder, radii
    0.1 and 0.01 of its length, rigid on its joint: what a hierarchy with no
    geometry of its own (JSON without any, BVH) is drawn as."""
    parts = []
    for j in range(sk.n_joints):
        for child in sk.children[j]:
            offset = sk.rest_local[child, 3, :3]
            length = float(np.linalg.norm(offset))
            if length == 0.0:
                continue
            positions, faces = frustum(0.1 * length, 0.01 * length, length, DEFAULT_SEGMENTS)
            positions = positions @ _align_z(offset)[:3, :3]
            parts.append(Mesh(name=f"{sk.names[j]}->{sk.names[child]}", positions=positions, faces=faces, joint=j))
    if not parts:
        raise InputError("has no bones of any length to draw, and no geometry", source)
    return parts


def _require_storable(positions: np.ndarray, where: str, source: str) -> None:
    """Generated vertices must be finite and fit in a 32-bit float (a radius
    of 1e308, a zero quaternion or a huge scale must not reach a file as inf)."""
    if not np.all(np.isfinite(positions)):
        raise InputError(f"{where}: its vertices are not finite (its sizes, scale or rotation overflow "
                         "or are degenerate)", source)
    largest = float(np.abs(positions).max()) if positions.size else 0.0
    if largest > FLOAT32_MAX:
        raise InputError(f"{where}: its vertices reach {largest:g}, beyond what mesh files store "
                         f"(32-bit floats, up to {FLOAT32_MAX:.3g})", source)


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
        m = m @ _align_z(direction)
    m[3, :3] += np.asarray(spec.get("offset", (0.0, 0.0, 0.0)), dtype=np.float64)
    return positions @ m[:3, :3] + m[3, :3], faces


def _align_z(direction) -> np.ndarray:
    """Row-vector rotation (4x4) taking +Z onto ``direction``."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    s, c = np.linalg.norm(axis), float(z @ d)
    if s < 1e-12:
        return np.eye(4) if c > 0 else transforms.rotation_x(math.pi)
    return transforms.rotation_axis(axis, math.atan2(s, c))


def frustum(r0: float, r1: float, length: float, segments: int):
    """A tapered cylinder along +Z from z = 0 (radius r0) to z = length
    (radius r1), capped, faces wound outward; a zero radius ends in an apex."""
    if r0 <= 0.0 and r1 <= 0.0:
        raise ValueError("a frustum needs a radius above zero at one end at least")
    a = np.arange(segments) * (2 * math.pi / segments)
    ring = np.stack([np.cos(a), np.sin(a), np.zeros(segments)], axis=1)
    k = np.arange(segments)
    n = (k + 1) % segments
    if r0 > 0.0 and r1 > 0.0:
        verts = np.concatenate([ring * r0, ring * r1 + [0, 0, length], [[0, 0, 0], [0, 0, length]]])
        b, t, cb, ct = k, k + segments, 2 * segments, 2 * segments + 1
        faces = np.concatenate([np.stack([b, n, n + segments], 1), np.stack([b, n + segments, t], 1),
                                np.stack([np.full(segments, cb), n, b], 1),
                                np.stack([np.full(segments, ct), t, n + segments], 1)])
    elif r1 <= 0.0:                       # a cone: apex at the far end
        verts = np.concatenate([ring * r0, [[0, 0, length], [0, 0, 0]]])
        apex, cb = segments, segments + 1
        faces = np.concatenate([np.stack([k, n, np.full(segments, apex)], 1),
                                np.stack([np.full(segments, cb), n, k], 1)])
    else:                                 # apex at the joint
        verts = np.concatenate([[[0, 0, 0]], ring * r1 + [0, 0, length], [[0, 0, length]]])
        apex, ct = 0, segments + 1
        faces = np.concatenate([np.stack([np.full(segments, apex), n + 1, k + 1], 1),
                                np.stack([np.full(segments, ct), k + 1, n + 1], 1)])
    return np.asarray(verts, dtype=np.float64), faces.astype(np.int64)


def sphere(radius: float, segments: int):
    """A UV sphere centred at the origin."""
    rings = max(2, segments // 2)
    verts = [[0.0, 0.0, -radius]]
    for i in range(1, rings):
        phi = -math.pi / 2 + math.pi * i / rings
        for k in range(segments):
            a = 2 * math.pi * k / segments
            verts.append([radius * math.cos(phi) * math.cos(a), radius * math.cos(phi) * math.sin(a),
                          radius * math.sin(phi)])
    verts.append([0.0, 0.0, radius])
    top = len(verts) - 1
    faces = []
    for k in range(segments):
        faces.append([0, 1 + (k + 1) % segments, 1 + k])
    for i in range(rings - 2):
        base = 1 + i * segments
        for k in range(segments):
            a, b = base + k, base + (k + 1) % segments
            faces += [[a, b, b + segments], [a, b + segments, a + segments]]
    last = 1 + (rings - 2) * segments
    for k in range(segments):
        faces.append([last + k, last + (k + 1) % segments, top])
    return np.array(verts), np.array(faces, dtype=np.int64)


def capsule(radius: float, length: float, segments: int):
    """A capsule along +Z spanning z = 0 .. length (hemispheres included)."""
    positions, faces = sphere(radius, segments if segments % 2 == 0 else segments + 1)
    upper = positions[:, 2] > 1e-12 * radius
    positions = positions.copy()
    positions[:, 2] += radius
    positions[upper, 2] += length - 2 * radius
    return positions, faces


def box(width: float, depth: float, length: float):
    """A box of width x depth across, along +Z from 0 to length."""
    x, y = width / 2, depth / 2
    verts = np.array([[-x, -y, 0], [x, -y, 0], [x, y, 0], [-x, y, 0],
                      [-x, -y, length], [x, -y, length], [x, y, length], [-x, y, length]], dtype=np.float64)
    faces = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                      [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]], dtype=np.int64)
    return verts, faces


def load_mesh_file(folder: Path, name: str, allow_external: bool, where: str, source: str):
    """Vertices and triangles of a mesh file beside the hierarchy, in file order.

    The path is checked after resolving it (``..`` and symlinks included):
    it must lie in the hierarchy's folder unless ``allow_external``. The file
    is read through ``read_input`` (its size limit, the record of inputs) and
    handed to trimesh as bytes, with a resolver that reads the files it
    references (a .gltf's buffers, an .obj's materials) by the same rules.
    """
    path = _asset_path(folder, folder / name, allow_external)
    if path is None:
        raise InputError(f"{where}: mesh file {name!r} is outside the hierarchy's folder "
                         "(--allow-external-assets to allow)", source)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise InputError(f"{where}: cannot read mesh file {name!r} (fk reads {', '.join(MESH_SUFFIXES)})", source)
    if not path.exists():
        raise InputError(f"{where}: mesh file {name!r} does not exist", source)
    if not path.is_file():
        raise InputError(f"{where}: mesh file {name!r} is not a regular file ({_kind_of(path)})", source)
    try:
        data = read_input(path, what="a link mesh file")
    except InputError as err:
        raise InputError(f"{where}: mesh file {name!r}: {err.message}", source) from None
    import trimesh

    try:
        loaded = trimesh.load(io.BytesIO(data), file_type=path.suffix.lower()[1:], process=False, force="mesh",
                              resolver=_confined_resolver(trimesh, path, folder, allow_external))
        positions = np.asarray(loaded.vertices, dtype=np.float64)
        faces = np.asarray(loaded.faces, dtype=np.int64).reshape(-1, 3)
    except Exception as err:  # trimesh raises many kinds; all mean "unreadable"
        raise InputError(f"{where}: cannot read mesh file {name!r}: {_short(err)}", source) from None
    check("elements", positions.size + faces.size, f"{where}: the numbers of mesh file {name!r}", source)
    if not len(positions) or not np.all(np.isfinite(positions)):
        raise InputError(f"{where}: mesh file {name!r} has no usable vertices", source)
    if len(faces) and (faces.min() < 0 or faces.max() >= len(positions)):
        raise InputError(f"{where}: mesh file {name!r} has faces whose corners are past its "
                         f"{len(positions)} vertices", source)
    return positions, faces


def _kind_of(path: Path) -> str:
    """What a path that is not a regular file is, for a message."""
    import stat

    mode = path.stat().st_mode
    for test, what in ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return what
    return "not a file"


def _asset_path(folder: Path, wanted: Path, allow_external: bool) -> Path | None:
    """``wanted`` resolved (symlinks followed), or None when it leaves ``folder``."""
    try:
        path = wanted.resolve()
    except (OSError, ValueError):        # a symlink loop, a NUL byte
        return None
    if not allow_external and folder not in path.parents:
        return None
    return path


def _confined_resolver(trimesh, mesh_path: Path, folder: Path, allow_external: bool):
    """A trimesh resolver for the files a mesh file references: relative to
    the mesh, inside ``folder`` unless ``allow_external``, read with limits."""

    class Confined(trimesh.resolvers.FilePathResolver):
        def get(self, asset: str) -> bytes:
            path = _asset_path(folder, Path(self.parent) / asset.strip(), allow_external)
            if path is None:
                raise ValueError(f"{asset!r} is outside the hierarchy's folder (--allow-external-assets to allow)")
            return read_input(path, what="a link mesh's asset")

    return Confined(str(mesh_path), allow_anywhere=True)


def _short(err: Exception, width: int = 200) -> str:
    text = str(err) or type(err).__name__
    return text if len(text) <= width else text[: width - 3] + "..."
