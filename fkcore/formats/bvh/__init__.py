"""BVH (Biovision Hierarchy, ``.bvh``): a skeleton of OFFSETs and CHANNELS
with its MOTION, read (``reader``) as a hierarchy whose motion is its
default angle set, and written (``writer``) from any skeleton and its
frames."""

from __future__ import annotations

from ..base import FormatBase


class BvhFormat(FormatBase):
    name = "bvh"
    merges_meshes = True          # its stand-in bones form one body

    def sniff(self, data: bytes) -> str | None:
        return ".bvh" if data[:4096].lstrip().startswith(b"HIERARCHY") else None

    def read(self, path, **options):
        from .reader import read

        return read(path)

    def describe(self, scene) -> dict:
        state = scene.state
        return {"bvh": {"frames": int(state.frames.shape[0]), "frame_time": state.frame_time,
                        "channels": sum(len(c) for c in state.channels.values()),
                        "end_sites": list(state.end_sites)}}

    def mesh_parts(self, scene, *, allow_external_assets: bool = False, stand_ins: bool = True):
        """No geometry of its own: its bones as the tutorial's tapered cylinders (``stand_ins``)."""
        if not stand_ins:
            return [], []
        from ...shapes import bone_stand_ins

        return bone_stand_ins(scene.skeleton, scene.source), []

    def default_poses(self, scene, times, fps):
        from .reader import motion_poses

        return motion_poses(scene, times, fps)

    def write(self, target: str, export) -> None:
        from .writer import write

        write(target, export)


FORMAT = BvhFormat()
