"""OBJ, PLY and STL: posed meshes written with trimesh (fk reads none of
them as hierarchies; JSON link geometry loads them as shapes)."""

from __future__ import annotations

from ..base import FormatBase


class MeshFiles(FormatBase):
    name = "meshfiles"

    def write_meshes(self, target: str, meshes: list, export) -> None:
        from ...output import open_output
        from .trimesh_writer import encode

        data = encode(meshes, export.suffix.lstrip("."))
        with open_output(target) as out:
            out.write(data)


FORMAT = MeshFiles()
