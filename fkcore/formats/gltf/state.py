"""What a glTF scene keeps for its later steps (meshes, morphs, ``fk info``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class GltfState:
    file: object                 # the GltfFile read (its JSON and buffers)
    scene_index: int | None      # the scene read, None for a file without scenes
    joint_of_node: dict          # glTF node index -> joint index


@dataclass
class GltfMeshOrigin:
    node: int                    # the node holding the mesh
    joint_node: int              # the joint of that node (a written file puts the mesh back there)
    skin: int | None = None      # the node's skin
