"""glTF 2.0 (``.gltf``, ``.glb``): the container and its checks
(``container``), the node tree as a skeleton (``reader``), meshes, skins and
morph targets (``meshes``), and the one glTF writer (``writer``) for
skeletons, animations and meshes, posed or not."""

from __future__ import annotations

from ..base import FormatBase, json_keys

# top-level keys only a glTF document has (fk's own JSON has none of them)
GLTF_KEYS = {"asset", "accessors", "nodes"}


class GltfFormat(FormatBase):
    name = "gltf"
    samples_in_seconds = True

    def sniff(self, data: bytes) -> str | None:
        if data.startswith(b"glTF"):
            return ".glb"
        if data[:4096].lstrip().startswith(b"{") and json_keys(data) & GLTF_KEYS:
            return ".gltf"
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
        """The animation's morph weight tracks sampled at ``times`` for the
        meshes with morph targets (the others: None, their defaults)."""
        out = [None] * len(meshes)
        if times is None or not scene.animations:
            return out
        from ...sampling import pick_animation
        from .meshes import morph_weight_tracks

        tracks = morph_weight_tracks(scene, scene.animations.index(pick_animation(scene, animation)))
        for k, mesh in enumerate(meshes):
            if mesh.morph_positions is not None and mesh.origin.node in tracks:
                out[k] = tracks[mesh.origin.node].sample(times)
        return out

    def bone_joints(self, scene) -> set[int] | None:
        """The joints of the scene's skins (None without skins: every node is
        one); a node that only places a skin (a scene root, an armature, the
        skinned mesh's own node) is not."""
        joint_of_node = scene.state.joint_of_node
        nodes = {n for skin in scene.state.file.objs("skins") for n in skin.indices("joints", "nodes")}
        joints = {joint_of_node[n] for n in nodes if n in joint_of_node}
        return joints or None

    def write(self, target: str, export) -> None:
        from ...output import open_output
        from .writer import encode

        data = encode(export.skeleton, local_frames=export.local_frames, times=export.times,
                      parts=export.meshes, binary=export.suffix == ".glb", source=export.source, pose=export.pose)
        with open_output(target) as out:
            out.write(data)

    def write_meshes(self, target: str, meshes: list, export) -> None:
        from ...output import open_output
        from .writer import encode_meshes

        data = encode_meshes(meshes, binary=export.suffix == ".glb", source=export.source)
        with open_output(target) as out:
            out.write(data)


FORMAT = GltfFormat()
