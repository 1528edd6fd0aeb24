"""fk's own JSON hierarchy format (``.json``): joints with channels, limits
and link geometry; read (``reader``), drawn (``links``) and written back
(``writer``)."""

from __future__ import annotations

from ..base import FormatBase, json_keys


class JsonFormat(FormatBase):
    name = "json"
    merges_meshes = True          # its links form one body

    def sniff(self, data: bytes) -> str | None:
        if not data[:4096].lstrip().startswith(b"{"):
            return None
        from ..gltf import GLTF_KEYS

        return None if json_keys(data) & GLTF_KEYS else ".json"

    def read(self, path, **options):
        from .reader import read

        return read(path, **options)

    def mesh_parts(self, scene, *, allow_external_assets: bool = False, stand_ins: bool = True):
        """Its link geometry; with none, its bones as the tutorial's tapered
        cylinders (``stand_ins``), or nothing."""
        import numpy as np

        if not scene.state.geometry and not stand_ins:
            return [], []
        from .links import parts_for

        with np.errstate(over="ignore", invalid="ignore"):     # an overflow is reported by the caller, once
            return parts_for(scene, allow_external_assets=allow_external_assets), []

    def files_written(self, target: str, export) -> list[str]:
        """The hierarchy, and with an angle set, NAME.angles.json beside it
        (so stdout cannot take both)."""
        from .writer import angles_path

        if not export.angle_set:
            return [target]
        if target == "-":
            from ...errors import InputError

            raise InputError("a JSON hierarchy's angle set is written beside it as NAME.angles.json: give -o FILE "
                             "(or write the animation to stdout as --to glb or usda)", "-o")
        return [target, angles_path(target)]

    def write(self, target: str, export) -> None:
        from .writer import write

        write(target, export)


FORMAT = JsonFormat()


def parse(doc, source: str = "<hierarchy>"):
    """A Scene from an already-parsed JSON hierarchy document."""
    from .reader import parse as parse_doc

    return parse_doc(doc, source)


def schema() -> dict:
    """The shipped JSON Schema of hierarchies."""
    from .reader import schema as shipped

    return shipped()
