"""Writing posed meshes with trimesh: glTF/GLB, OBJ, PLY, STL.

Each posed part becomes one trimesh mesh built with ``process=False``, so
its vertex count and order are exactly the input primitive's and outputs can
be compared vertex by vertex. glTF keeps one node per part (identity
transforms, vertices in world space) with normals, UVs and the base colour;
OBJ, PLY and STL hold the parts one after another in a single mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FORMATS = {".glb": "glb", ".gltf": "gltf", ".obj": "obj", ".ply": "ply", ".stl": "stl",
           ".usda": "usd", ".usdc": "usd", ".usdz": "usd"}


@dataclass
class PosedPart:
    name: str
    positions: np.ndarray          # (V, 3) world space
    faces: np.ndarray              # (T, 3)
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    color: tuple | None = None     # RGBA 0..1
    path: str | None = None        # USD prim path (default: /fk/<name>)
    face_counts: np.ndarray | None = None    # polygons, for USD (default: the triangles)
    face_indices: np.ndarray | None = None
    normals_per_corner: bool = False         # normals are one per face corner (USD faceVarying)


FLOAT32_MAX = float(np.finfo(np.float32).max)


def require_float32(values: np.ndarray, what: str) -> None:
    """InputError unless every value is finite and fits a 32-bit float."""
    from .errors import InputError

    with np.errstate(invalid="ignore"):
        fits = np.isfinite(values).all() and np.abs(values).max(initial=0.0) <= FLOAT32_MAX
    if not fits:
        raise InputError(f"{what} are not finite or overflow the 32-bit floats meshes are written in")


def to_trimesh(part: PosedPart):
    import trimesh
    from trimesh.visual import TextureVisuals
    from trimesh.visual.material import PBRMaterial

    visual = None
    if part.uvs is not None or part.color is not None:
        material = PBRMaterial(baseColorFactor=None if part.color is None
                               else [int(round(255 * c)) for c in part.color])
        visual = TextureVisuals(uv=part.uvs, material=material)
    # trimesh keeps normals per vertex only; corner normals stay out
    vertex_normals = None if part.normals_per_corner else part.normals
    return trimesh.Trimesh(vertices=part.positions, faces=part.faces, vertex_normals=vertex_normals,
                           visual=visual, process=False, validate=False)


def merge_parts(parts: list[PosedPart], name: str) -> PosedPart:
    """One part holding all the parts' vertices one after another (in order),
    with faces renumbered; normals and UVs kept when every part has them
    (normals: of one kind, all per vertex or all per face corner)."""
    offsets = np.cumsum([0] + [len(p.positions) for p in parts[:-1]])
    counts = [p.face_counts if p.face_counts is not None else np.full(len(p.faces), 3) for p in parts]
    indices = [(p.face_indices if p.face_indices is not None else np.asarray(p.faces).reshape(-1)) + o
               for p, o in zip(parts, offsets)]

    def joined(attr):
        values = [getattr(p, attr) for p in parts]
        return None if any(v is None for v in values) else np.concatenate(values)

    per_corner = {p.normals_per_corner for p in parts}
    return PosedPart(name=name, positions=np.concatenate([p.positions for p in parts]),
                     faces=np.concatenate([np.asarray(p.faces) + o for p, o in zip(parts, offsets)]),
                     normals=joined("normals") if len(per_corner) == 1 else None, uvs=joined("uvs"),
                     color=parts[0].color if all(p.color == parts[0].color for p in parts) else None,
                     path=None, face_counts=np.concatenate(counts), face_indices=np.concatenate(indices),
                     normals_per_corner=per_corner == {True})


def write(target: str, parts: list[PosedPart], fmt: str, **usd_options) -> None:
    """Write the posed parts to ``target``, whole or not at all (USD: give
    ``suffix`` when ``target`` has none, as ``-`` has not). Every format
    stores 32-bit floats: a vertex beyond their range is refused, naming the
    part, before anything is written."""
    for part in parts:
        require_float32(part.positions, f"mesh {part.name!r}: its posed vertices")
    from .output import open_output

    if fmt == "usd":
        from .formats.usd_writer import write_usd

        for part in parts:
            if part.path is None:
                part.path = "/fk/" + "".join(c if c.isalnum() or c == "_" else "_" for c in part.name)
            if part.face_counts is None:
                part.face_counts = np.full(len(part.faces), 3)
                part.face_indices = np.asarray(part.faces).reshape(-1)
        write_usd(target, parts, **usd_options)
        return
    data = encode(parts, fmt)
    with open_output(target) as out:
        out.write(data)


def encode(parts: list[PosedPart], fmt: str) -> bytes:
    """The file's bytes in ``fmt`` ("glb", "gltf", "obj", "ply", "stl")."""
    import trimesh

    meshes = [to_trimesh(p) for p in parts]
    if fmt in ("glb", "gltf"):
        scene = trimesh.Scene()
        for part, mesh in zip(parts, meshes):
            scene.add_geometry(mesh, node_name=part.name, geom_name=part.name)
        if fmt == "glb":
            return scene.export(file_type="glb")
        from trimesh.exchange.gltf import export_gltf

        return export_gltf(scene, embed_buffers=True)["model.gltf"]
    merged = meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)
    data = merged.export(file_type=fmt)
    return data.encode() if isinstance(data, str) else data
