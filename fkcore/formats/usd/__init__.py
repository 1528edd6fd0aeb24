"""USD (``.usd``, ``.usda``, ``.usdc``, ``.usdz``) through UsdSkel: the
stage and its Skeletons (``reader``, which also checks every layer before
USD composes it; ``animation``, their SkelAnimations as one), bound meshes
and blend shapes (``meshes``), and stages written whole (``stage``,
``writer``)."""

from __future__ import annotations

import numpy as np

from ..base import FormatBase


class UsdFormat(FormatBase):
    name = "usd"
    bakes_meshes = True

    def sniff(self, data: bytes) -> str | None:
        if data.startswith(b"PXR-USDC"):
            return ".usdc"
        if data.startswith(b"PK\x03\x04"):
            return ".usdz"
        if data[:4096].lstrip().startswith(b"#usda"):
            return ".usda"
        return None

    def read(self, path, **options):
        from .reader import read

        return read(path, **options)

    def describe(self, scene) -> dict:
        from .reader import describe

        return describe(scene)

    def mesh_parts(self, scene, *, allow_external_assets: bool = False, stand_ins: bool = True):
        from .meshes import mesh_parts

        return mesh_parts(scene)

    def morph_weights(self, scene, meshes, times, animation=None) -> list:
        from .meshes import blend_shape_weights

        return [blend_shape_weights(scene, mesh, times) for mesh in meshes]

    def scene_space(self, scene, times) -> np.ndarray:
        """The (first) skeleton prim's world transform at ``times``: UsdSkel
        skins in the skeleton's space."""
        from .meshes import skel_to_world

        return skel_to_world(scene, times)

    def mesh_space(self, scene, mesh, times) -> np.ndarray | None:
        """The world transform at ``times`` of the skeleton that skins ``mesh``."""
        from .meshes import mesh_space

        return mesh_space(scene, mesh, times)

    def write(self, target: str, export) -> None:
        import fkcore

        from .writer import write

        scene = export.scene
        codes, per_second = _own_codes(export), export.fps
        if codes is not None:
            per_second = scene.times_per_second
        write(target, scene.skeleton, world_rest=fkcore.forward(scene.skeleton)[0], local_frames=export.local_frames,
              codes=codes, fps=per_second, up_axis=scene.up_axis, meters_per_unit=scene.meters_per_unit, parts=export.meshes,
              root_name=export.name, source=scene.source, suffix=export.suffix, pose=export.pose)

    def write_meshes(self, target: str, meshes: list, export) -> None:
        from .writer import write_meshes

        write_meshes(target, meshes, up_axis=export.up_axis, meters_per_unit=export.meters_per_unit,
                     suffix=export.suffix)

    def write_baked(self, target: str, meshes: list, posed: list, export) -> None:
        """One stage, points (and normals) sampled at every frame's time code:
        a USD scene's own codes and timeCodesPerSecond, else frame k at code
        k, ``export.fps`` codes a second."""
        from .state import UsdState
        from .writer import write_baked

        scene = export.scene
        if scene is not None and isinstance(scene.state, UsdState) and export.times is not None:
            codes, per_second = np.asarray(export.times, float), scene.state.time_codes_per_second
        else:
            codes, per_second = np.arange(len(posed[0][0]), dtype=np.float64), export.fps
        write_baked(target, meshes, posed, codes=codes, time_codes_per_second=per_second, up_axis=export.up_axis,
                    meters_per_unit=export.meters_per_unit, suffix=export.suffix)


def _own_codes(export):
    """A USD source's frames at their own time codes (rising), which the
    stage written keeps with its timeCodesPerSecond, as a baked stage does;
    None for other frames (written at code k, ``export.fps`` codes a second)."""
    from .state import UsdState

    times = None if export.poses is None else export.poses.times
    frames = export.local_frames
    if not isinstance(export.scene.state, UsdState) or times is None or frames is None or len(times) != len(frames):
        return None
    times = np.asarray(times, dtype=np.float64)
    return times if np.all(np.diff(times) > 0) else None


FORMAT = UsdFormat()


def open_stage(path, source: str, allow_external_assets: bool = False):
    """The composed stage of ``path``, every layer checked first (see ``reader.open_stage``)."""
    from .reader import open_stage as checked_stage

    return checked_stage(path, source, allow_external_assets)


def numeric_array(value, tail: tuple, what: str, source: str, dtype=np.float64) -> np.ndarray:
    """A USD array value as checked numbers (see ``reader.numeric_array``)."""
    from .reader import numeric_array as checked

    return checked(value, tail, what, source, dtype)
