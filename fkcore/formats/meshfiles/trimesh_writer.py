"""Posed meshes as OBJ, PLY or STL bytes, with trimesh.

Each mesh becomes one trimesh mesh built with ``process=False``, so its
vertex count and order are exactly the input's and outputs compare vertex by
vertex; the meshes go one after another into a single mesh.
"""

from __future__ import annotations


def to_trimesh(mesh, normals: bool = True):
    import trimesh
    from trimesh.visual import TextureVisuals
    from trimesh.visual.material import PBRMaterial

    visual = None
    if mesh.uvs is not None or mesh.color is not None:
        material = PBRMaterial(baseColorFactor=None if mesh.color is None
                               else [int(round(255 * c)) for c in mesh.color])
        visual = TextureVisuals(uv=mesh.uvs, material=material)
    # trimesh keeps normals per vertex only: corner normals stay out
    return trimesh.Trimesh(vertices=mesh.positions, faces=mesh.faces, vertex_normals=mesh.normals if normals else None,
                           visual=visual, process=False, validate=False)


def encode(meshes, file_type: str) -> bytes:
    """The file's bytes as ``file_type`` ("obj", "ply", "stl")."""
    import trimesh

    # normals only when every mesh has them: joining meshes with and without
    # makes trimesh compute the missing ones (and log a traceback doing so)
    normals = all(m.normals is not None for m in meshes)
    parts = [to_trimesh(m, normals) for m in meshes]
    merged = parts[0] if len(parts) == 1 else trimesh.util.concatenate(parts)
    data = merged.export(file_type=file_type)
    return data.encode() if isinstance(data, str) else data
