"""URDF robots (``.urdf``): links and joints read into a Skeleton, one fk
joint per link (``reader``), their visual geometry posed (``meshes``)."""

from __future__ import annotations

from ..base import FormatBase


class UrdfFormat(FormatBase):
    name = "urdf"
    merges_meshes = True          # its links form one body

    def sniff(self, data: bytes) -> str | None:
        head = data[:4096].lstrip()
        if head.startswith(b"\xef\xbb\xbf"):
            head = head[3:].lstrip()
        if not (head.startswith(b"<?xml") or head.startswith(b"<robot")):
            return None
        import re

        # the first element after the declaration, comments and a doctype
        body = re.sub(rb"<\?.*?\?>|<!--.*?-->", b"", head, flags=re.S).lstrip()
        if re.match(rb"<!DOCTYPE\s+robot[\s\[>]", body):      # its DTD (the reader refuses entities)
            return ".urdf"
        body = re.sub(rb"^<!DOCTYPE[^\[>]*(\[.*?\])?\s*>", b"", body, flags=re.S).lstrip()
        return ".urdf" if re.match(rb"<robot[\s>/]", body) else None

    def read(self, path, **options):
        from .reader import read

        return read(path, **options)

    def describe(self, scene) -> dict:
        from .reader import describe

        return describe(scene)

    def mesh_parts(self, scene, *, allow_external_assets: bool = False, stand_ins: bool = True):
        from .meshes import parts_for

        return parts_for(scene, allow_external_assets=allow_external_assets or scene.state.allow_external_assets)


FORMAT = UrdfFormat()
