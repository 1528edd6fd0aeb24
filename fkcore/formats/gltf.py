"""glTF 2.0 reader: the nodes of one scene become the skeleton.

* Every node of the chosen scene (``scene=`` index or name; default the
  file's ``scene``, else scene 0) becomes a joint, parents first in the
  order of a depth-first walk from the scene's root nodes.
* Joint names are node names. A node without a name is ``node#<index>``; a
  name used by several nodes of the scene becomes ``<name>#<index>`` on each
  of them. The glTF node index is kept as the table's ``node`` column.
* Rest local transform: the node's ``matrix`` (its 16 numbers, read row by
  row, are already our row-vector matrix), or ``T * R * S`` (column vectors),
  which is ``S @ R @ T`` in our row vectors. Quaternions arrive (x, y, z, w)
  and are turned into (w, x, y, z) here, and only here.
* Every joint takes angle sets as ``rotate: "ypr"`` (yaw, pitch, roll in the
  node's rest-oriented frame), so zero angles give the file's static pose.
* Animations become ``fkcore.animation.Animation``s over the same joints.
"""

from __future__ import annotations

import numpy as np

from .. import transforms
from ..animation import INTERPOLATIONS, Animation, Track, matrix_from_trs
from ..scene import Scene
from ..skeleton import Channels, JointSpec, Skeleton, did_you_mean
from .gltf_container import GltfFile

GLTF_CHANNELS = Channels(rotate="ypr")
PATH_SIZES = {"translation": 3, "rotation": 4, "scale": 3}


def read(path, *, scene=None, allow_external_uris: bool = False, **_options) -> Scene:
    gltf = GltfFile(path, allow_external_uris=allow_external_uris)
    scene_index = _scene_index(gltf, scene)
    order, parent_of = _scene_nodes(gltf, scene_index)
    names = _joint_names(gltf, order)
    specs, components = [], {}
    has_matrix_of = {}
    # Joints follow the file's node order wherever parents already come first
    # (as JSON hierarchies follow theirs), so a written file reads back alike.
    for node_index in sorted(order):
        node = gltf.item("nodes", node_index, "node")
        local, trs = _rest_local(gltf, node, node_index)
        components[node_index] = trs
        has_matrix_of[node_index] = "matrix" in node
        parent = parent_of.get(node_index)
        specs.append(JointSpec(name=names[node_index], parent=None if parent is None else names[parent],
                               rest_local=local, channels=GLTF_CHANNELS, attributes={"node": node_index}))
    skeleton = Skeleton.from_joints(specs, gltf.source)
    nodes_in_order = list(skeleton.attributes["node"])
    joint_of_node = {node: j for j, node in enumerate(nodes_in_order)}
    rest_trs = tuple(np.array([components[n][k] for n in nodes_in_order]) for k in range(3))
    has_matrix = [has_matrix_of[n] for n in nodes_in_order]
    animations = [_animation(gltf, a, joint_of_node, has_matrix, rest_trs) for a in range(len(gltf.items("animations")))]
    return Scene(skeleton=skeleton, source=gltf.source, format="gltf",
                 name=gltf.item("scenes", scene_index).get("name") if gltf.items("scenes") else None,
                 length_unit="m", up_axis="y", animations=animations,
                 metadata={"gltf": gltf, "scene_index": scene_index, "joint_of_node": joint_of_node})


def _scene_index(gltf: GltfFile, wanted) -> int | None:
    scenes = gltf.items("scenes")
    if wanted is None:
        default = gltf.doc.get("scene", 0 if scenes else None)
        if default is None:
            return None
        gltf.item("scenes", default, "scene")
        return default
    if isinstance(wanted, str) and not wanted.isdigit():
        names = [s.get("name") for s in scenes]
        if wanted not in names:
            raise gltf.error(f"no scene named {wanted!r}{did_you_mean(wanted, [n for n in names if n])}")
        return names.index(wanted)
    index = int(wanted)
    gltf.item("scenes", index, "--scene")
    return index


def _scene_nodes(gltf: GltfFile, scene_index: int | None) -> tuple[list[int], dict[int, int]]:
    """Nodes of the scene in depth-first order, and each node's parent."""
    nodes = gltf.items("nodes")
    if scene_index is None:
        # No scenes at all: every node that is nobody's child is a root.
        children = {c for n in nodes if isinstance(n, dict) for c in n.get("children", [])}
        roots = [i for i in range(len(nodes)) if i not in children]
    else:
        roots = gltf.item("scenes", scene_index, "scene").get("nodes", [])
    if not roots:
        raise gltf.error("the scene has no nodes")
    order: list[int] = []
    parent_of: dict[int, int] = {}
    seen: set[int] = set()
    pending = [(r, None) for r in reversed(roots)]
    while pending:
        node_index, parent = pending.pop()
        node = gltf.item("nodes", node_index, f"node {parent}" if parent is not None else "scene")
        if node_index in seen:
            other = parent_of.get(node_index)
            raise gltf.error(f"node {node_index} is reached twice (parents {other} and {parent}): "
                             "the node hierarchy has a cycle or a shared child")
        seen.add(node_index)
        order.append(node_index)
        if parent is not None:
            parent_of[node_index] = parent
        kids = node.get("children", [])
        if not isinstance(kids, list):
            raise gltf.error(f"node {node_index}: children must be a list")
        pending.extend((k, node_index) for k in reversed(kids))
    return order, parent_of


def _joint_names(gltf: GltfFile, order: list[int]) -> dict[int, str]:
    raw = {i: gltf.item("nodes", i).get("name") for i in order}
    counts: dict[str, int] = {}
    for name in raw.values():
        if isinstance(name, str) and name:
            counts[name] = counts.get(name, 0) + 1
    names: dict[int, str] = {}
    taken = {n for n, c in counts.items() if c == 1}
    for i in order:
        name = raw[i]
        if isinstance(name, str) and name and counts[name] == 1:
            names[i] = name
            continue
        candidate = f"{name if isinstance(name, str) and name else 'node'}#{i}"
        while candidate in taken:
            candidate += f"#{i}"
        taken.add(candidate)
        names[i] = candidate
    return names


def _rest_local(gltf: GltfFile, node: dict, index: int):
    what = f"node {index}"
    if "matrix" in node:
        m = _numbers(gltf, node["matrix"], 16, f"{what}: matrix")
        local = m.reshape(4, 4)   # column-major for column vectors = row-major for row vectors
        if not np.allclose(local[:, 3], [0, 0, 0, 1], atol=1e-6):
            raise gltf.error(f"{what}: matrix is not affine (its last row must be 0, 0, 0, 1)")
        local[:, 3] = (0, 0, 0, 1)
        return local, (local[3, :3].copy(), transforms.quat_wxyz_from_matrix(local), np.linalg.norm(local[:3, :3], axis=1))
    t = _numbers(gltf, node.get("translation", [0, 0, 0]), 3, f"{what}: translation")
    xyzw = _numbers(gltf, node.get("rotation", [0, 0, 0, 1]), 4, f"{what}: rotation")
    s = _numbers(gltf, node.get("scale", [1, 1, 1]), 3, f"{what}: scale")
    norm = np.linalg.norm(xyzw)
    if norm < 1e-6:
        raise gltf.error(f"{what}: rotation quaternion has zero length")
    # glTF stores quaternions (x, y, z, w); fk's order is (w, x, y, z).
    q = np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]]) / norm
    return matrix_from_trs(t, q, s), (t, q, s)


def _numbers(gltf: GltfFile, value, n: int, what: str) -> np.ndarray:
    if (not isinstance(value, list) or len(value) != n
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise gltf.error(f"{what} must be {n} numbers")
    arr = np.array(value, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise gltf.error(f"{what} holds a non-finite number")
    return arr


def _animation(gltf: GltfFile, index: int, joint_of_node: dict, has_matrix: list, rest_trs) -> Animation:
    anim = gltf.item("animations", index, "animation")
    what = f"animation {index}"
    samplers = anim.get("samplers", [])
    tracks = []
    for c, channel in enumerate(anim.get("channels", [])):
        where = f"{what}, channel {c}"
        target = channel.get("target", {}) if isinstance(channel, dict) else {}
        path = target.get("path")
        node = target.get("node")
        if path == "weights" or path not in PATH_SIZES:
            if path not in ("weights",) and path is not None:
                raise gltf.error(f"{where}: unknown target path {path!r}")
            continue  # morph weights: not joints (fk info reports them)
        if node not in joint_of_node:
            if not isinstance(node, int):
                raise gltf.error(f"{where}: target node {node!r} is not a node index")
            continue  # a node of another scene
        joint = joint_of_node[node]
        if has_matrix[joint]:
            raise gltf.error(f"{where}: node {node} has a matrix, and glTF forbids animating such nodes")
        sampler_index = channel.get("sampler")
        if not isinstance(sampler_index, int) or not 0 <= sampler_index < len(samplers):
            raise gltf.error(f"{where}: sampler {sampler_index!r} is out of range")
        sampler = samplers[sampler_index]
        interpolation = sampler.get("interpolation", "LINEAR")
        if interpolation not in INTERPOLATIONS:
            raise gltf.error(f"{what}, sampler {sampler_index}: unknown interpolation {interpolation!r}")
        times = gltf.accessor(sampler.get("input"))
        values = gltf.accessor(sampler.get("output"))
        if times.ndim != 2 or times.shape[1] != 1 or times.dtype != np.float64:
            raise gltf.error(f"{what}, sampler {sampler_index}: input must be a float SCALAR accessor")
        times = times[:, 0]
        if np.any(np.diff(times) <= 0):
            raise gltf.error(f"{what}, sampler {sampler_index}: input times must increase strictly")
        n = PATH_SIZES[path]
        if values.ndim != 2 or values.shape[1] != n or values.dtype != np.float64:
            raise gltf.error(f"{what}, sampler {sampler_index}: {path} output must be a float "
                             f"(or normalized) VEC{n} accessor")
        per_key = 3 if interpolation == "CUBICSPLINE" else 1
        if len(values) != per_key * len(times):
            raise gltf.error(f"{what}, sampler {sampler_index}: {len(values)} output values for "
                             f"{len(times)} key times ({interpolation} needs {per_key} per key)")
        if per_key == 3:
            values = values.reshape(len(times), 3, n)
        if path == "rotation":
            values = values[..., [3, 0, 1, 2]]   # (x, y, z, w) -> (w, x, y, z)
        tracks.append(Track(joint, path, times, values, interpolation))
    name = anim.get("name") if isinstance(anim.get("name"), str) else f"animation{index}"
    return Animation(name, tracks, rest_trs)


def animation_weights_targets(gltf: GltfFile) -> int:
    """How many channels animate morph weights (not applied to joints)."""
    return sum(1 for a in gltf.items("animations") for c in a.get("channels", [])
               if isinstance(c, dict) and c.get("target", {}).get("path") == "weights")



def describe(scene: Scene) -> dict:
    """What ``fk info`` reports beyond the joint tree: scenes, skins, meshes, animations."""
    gltf: GltfFile = scene.metadata["gltf"]
    joint_of_node = scene.metadata["joint_of_node"]
    names = scene.skeleton.names
    scenes = [{"index": i, "name": s.get("name"), "root_nodes": s.get("nodes", []),
               "chosen": i == scene.metadata["scene_index"]} for i, s in enumerate(gltf.items("scenes"))]
    skins = []
    for i, skin in enumerate(gltf.items("skins")):
        joints = skin.get("joints", [])
        root = skin.get("skeleton")
        skins.append({"index": i, "name": skin.get("name"), "joints": len(joints),
                      "root": names[joint_of_node[root]] if root in joint_of_node else root,
                      "inverse_bind_matrices": "inverseBindMatrices" in skin})
    users: dict[int, list] = {}
    for n, node in enumerate(gltf.items("nodes")):
        if isinstance(node, dict) and "mesh" in node:
            users.setdefault(node["mesh"], []).append((n, node.get("skin")))
    meshes = []
    for i, mesh in enumerate(gltf.items("meshes")):
        prims = []
        for p in mesh.get("primitives", []):
            attrs = p.get("attributes", {})
            pos = attrs.get("POSITION")
            count = gltf.item("accessors", pos, "POSITION").get("count") if pos is not None else 0
            sets = sorted(k for k in attrs if k.startswith("JOINTS_"))
            prims.append({"vertices": count, "mode": p.get("mode", 4), "joint_sets": len(sets),
                          "morph_targets": len(p.get("targets", []))})
        nodes = users.get(i, [])
        meshes.append({"index": i, "name": mesh.get("name"), "primitives": prims,
                       "skinned": any(s is not None for _, s in nodes),
                       "nodes": [names[joint_of_node[n]] for n, _ in nodes if n in joint_of_node]})
    animations = [{"index": i, "name": a.name, "channels": len(a.tracks), "start": a.start, "end": a.end,
                   "duration": a.duration, "joints": len(a.joints())} for i, a in enumerate(scene.animations)]
    weights = animation_weights_targets(gltf)
    out = {"scenes": scenes, "skins": skins, "meshes": meshes, "animations": animations}
    if weights:
        out["ignored"] = [f"{weights} animation channel(s) of morph target weights (fk poses joints only)"]
    return out
