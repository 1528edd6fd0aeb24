"""What a file format gives the rest of fk: the ``Format`` interface, the
requests writers take, and the checks several formats share.

A format package (``fkcore/formats/<name>/``) exposes ``FORMAT``, an object
with the methods below; ``FormatBase`` supplies what a format without
meshes, morphs or writers answers. Nothing outside a format's package
looks inside a scene's ``state`` (the format's own typed record).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..errors import InputError


@dataclass
class SceneExport:
    """What ``fk convert`` and ``fk mesh --animate`` write: a skeleton, its
    animation and the meshes that travel with it."""

    scene: object                       # the Scene read (formats keep their own state on it)
    suffix: str                         # the file type written: ".glb", ".usda", ...
    local_frames: np.ndarray | None = None   # (F, J, 4, 4), several frames: an animation
    pose: np.ndarray | None = None      # (J, 4, 4): one frame's local transforms, shown instead of the rest
    times: np.ndarray | None = None     # (F,) seconds of each frame
    fps: float = 30.0
    meshes: list = field(default_factory=list)   # fkcore.meshes.Mesh, rigid or skinned
    poses: object = None                # the Poses posed (formats holding angle sets write them)
    angle_set: bool = False             # the frames came from an angle set given to fk
    name: str = "Root"                  # a name for the file's root, if it needs one
    rotation_order: str | None = None   # Euler order for formats storing Euler angles (BVH: --bvh-order)
    note: object = lambda text: None    # called with a note on what the file cannot hold

    @property
    def skeleton(self):
        return self.scene.skeleton

    @property
    def source(self) -> str:
        return self.scene.source


@dataclass
class MeshExport:
    """What ``fk mesh`` writes per frame (posed, static meshes in world
    space), or, baked, every frame into one file."""

    suffix: str
    up_axis: str = "y"
    meters_per_unit: float = 1.0
    source: str = ""
    scene: object = None                # the Scene read (baked: formats keep their own timing on it)
    times: np.ndarray | None = None     # baked: the poses' times (F,), or None
    fps: float = 30.0                   # baked: frames a second where the times are not the file's own


class Format(Protocol):
    """One file format: what fk reads from it and writes to it."""

    name: str
    # its animations are timed in seconds with no frames of their own:
    # converting samples them at --fps
    samples_in_seconds: bool
    # its meshes form one body: fk mesh merges them unless --split
    merges_meshes: bool
    # write_baked writes every frame's posed meshes into one file (fk mesh --animate)
    bakes_meshes: bool

    def sniff(self, data: bytes) -> str | None:
        """The suffix of this format that ``data`` (a file's first bytes) has, or None."""

    def read(self, path: str, **options):
        """The file's ``Scene`` (options: see ``fkcore.formats.load``)."""

    def describe(self, scene) -> dict:
        """Format-specific sections for ``fk info``."""

    def mesh_parts(self, scene, *, allow_external_assets: bool = False, stand_ins: bool = True):
        """(meshes, notes): the scene's meshes (``fkcore.meshes.Mesh``) and
        notes on what was left out; ``stand_ins``: a format that can draw its
        bones when it has no meshes does so."""

    def morph_weights(self, scene, meshes, times, animation=None) -> list:
        """Per mesh: animated morph (blend shape) weights (F, M), or None for its defaults."""

    def scene_space(self, scene, times) -> np.ndarray | None:
        """(F, 4, 4) taking skinned points into the scene's world space, or None."""

    def mesh_space(self, scene, mesh, times) -> np.ndarray | None:
        """(F, 4, 4) taking one mesh's skinned points into the scene's world
        space (a scene of several skeletons skins each mesh in its own
        skeleton's space), or None."""

    def default_poses(self, scene, times, fps):
        """The poses the file holds as values of the skeleton's channels (a
        BVH's MOTION), at ``times`` or ``fps`` when asked (else all its
        frames), as ``Poses`` with times; None when it holds none (it then
        poses at rest, or samples its animations)."""

    def bone_joints(self, scene) -> set[int] | None:
        """The joints that bones join (a glTF skin's joints, not the nodes that
        only place them), or None: every joint is one."""

    def files_written(self, target: str, export: SceneExport) -> list[str]:
        """Every file ``write`` makes for ``target``."""

    def write(self, target: str, export: SceneExport) -> None:
        """Write the skeleton, its animation and meshes to ``target``."""

    def write_meshes(self, target: str, meshes: list, export: MeshExport) -> None:
        """Write posed meshes (one frame) to ``target``."""

    def write_baked(self, target: str, meshes: list, posed: list, export: MeshExport) -> None:
        """Write every frame of posed meshes to one file (a format whose
        ``bakes_meshes`` is true): ``meshes`` as read, ``posed`` per mesh
        (positions (F, V, 3), normals or None) as ``fkcore.posing.pose_meshes`` gives."""


class FormatBase:
    """Defaults for a format: no meshes, no morphs, already in world space,
    no writers."""

    name = ""
    samples_in_seconds = False
    merges_meshes = False
    bakes_meshes = False           # write_baked: every frame's posed meshes in one file

    def sniff(self, data: bytes) -> str | None:
        return None

    def read(self, path: str, **options):
        raise InputError(f"fk does not read {self.name} files", str(path))

    def describe(self, scene) -> dict:
        return {}

    def mesh_parts(self, scene, *, allow_external_assets: bool = False, stand_ins: bool = True):
        return [], []

    def morph_weights(self, scene, meshes, times, animation=None) -> list:
        return [None] * len(meshes)

    def scene_space(self, scene, times):
        return None

    def mesh_space(self, scene, mesh, times):
        return self.scene_space(scene, times)

    def default_poses(self, scene, times, fps):
        return None

    def bone_joints(self, scene) -> set[int] | None:
        return None

    def files_written(self, target: str, export: SceneExport) -> list[str]:
        return [target]

    def write(self, target: str, export: SceneExport) -> None:
        raise InputError(f"fk does not write {self.name} files", target)

    def write_meshes(self, target: str, meshes: list, export: MeshExport) -> None:
        raise InputError(f"fk does not write meshes as {self.name}", target)

    def write_baked(self, target: str, meshes: list, posed: list, export: MeshExport) -> None:
        raise InputError(f"fk does not write baked meshes as {self.name}", target)


@functools.lru_cache(maxsize=1)         # two formats sniff the same bytes
def json_keys(data: bytes) -> frozenset:
    """The top-level keys of a JSON object (empty when it is not one, or not
    JSON: the reader then says what is wrong)."""
    import json

    try:
        doc = json.loads(data)
    except (ValueError, RecursionError):
        return frozenset()
    return frozenset(doc) if isinstance(doc, dict) else frozenset()


def require_trs(matrices, source: str, holder: str = "glTF TRS") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``transforms.decompose_trs`` of joint transforms a file stores as
    translation, rotation and scale (``holder`` names what stores them);
    InputError for shear, mirrors, zero scale or overflow, which no TRS can hold."""
    from ..transforms import decompose_trs, trs_problem

    problem = trs_problem(matrices)
    if problem == "overflow":
        raise InputError("a joint transform's scale is too large for a double (its rows' lengths overflow)", source)
    if problem == "zero scale":
        raise InputError(f"a joint transform has zero scale, which {holder} cannot hold", source)
    if problem == "shear":
        raise InputError(f"a joint transform has shear or a mirror, which {holder} cannot hold", source)
    return decompose_trs(matrices)


FLOAT32_MAX = float(np.finfo(np.float32).max)


def require_float32(values: np.ndarray, what: str) -> None:
    """InputError unless every value is finite and fits a 32-bit float (the
    floats every mesh file stores)."""
    with np.errstate(invalid="ignore"):
        fits = np.isfinite(values).all() and np.abs(values).max(initial=0.0) <= FLOAT32_MAX
    if not fits:
        raise InputError(f"{what} are not finite or overflow the 32-bit floats meshes are written in")
