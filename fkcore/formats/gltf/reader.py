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

from ... import jsontext, transforms
from ...animation import INTERPOLATIONS, Animation, Track
from ...scene import Scene
from ...skeleton import Channels, JointSpec, Skeleton, counted, did_you_mean
from .container import GltfFile
from .state import GltfState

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
        node = gltf.obj("nodes", node_index)
        local, trs = _rest_local(node)
        components[node_index] = trs
        has_matrix_of[node_index] = node.has("matrix")
        parent = parent_of.get(node_index)
        specs.append(JointSpec(name=names[node_index], parent=None if parent is None else names[parent],
                               rest_local=local, channels=GLTF_CHANNELS, attributes={"node": node_index}))
    skeleton = Skeleton.from_joints(specs, gltf.source)
    nodes_in_order = list(skeleton.attributes["node"])
    joint_of_node = {node: j for j, node in enumerate(nodes_in_order)}
    rest_trs = tuple(np.array([components[n][k] for n in nodes_in_order]) for k in range(3))
    has_matrix = [has_matrix_of[n] for n in nodes_in_order]
    animations = [_animation(gltf, a, joint_of_node, has_matrix, rest_trs, skeleton.names)
                  for a in range(len(gltf.items("animations")))]
    return Scene(skeleton=skeleton, source=gltf.source, format="gltf",
                 name=gltf.obj("scenes", scene_index).str("name") if scene_index is not None else None,
                 length_unit="m", up_axis="y", animations=animations,
                 state=GltfState(file=gltf, scene_index=scene_index, joint_of_node=joint_of_node))


def _scene_index(gltf: GltfFile, wanted) -> int | None:
    scenes = gltf.objs("scenes")
    if wanted is None:
        return gltf.root.index("scene", "scenes", 0 if scenes else None)
    if isinstance(wanted, str) and not wanted.isdecimal():
        names = [s.str("name") for s in scenes]
        if wanted not in names:
            raise gltf.error(f"no scene named {wanted!r}{did_you_mean(wanted, [n for n in names if n])}")
        return names.index(wanted)
    return gltf.index_into("scenes", int(wanted), "--scene")


def node_parents(gltf: GltfFile) -> dict[int, int]:
    """Each node's parent, over every node of the file: the node graph must be
    a forest (no node with two parents, no cycle), whichever scene is read."""
    parent_of: dict[int, int] = {}
    for index, node in enumerate(gltf.objs("nodes")):
        for child in node.indices("children", "nodes"):
            if child == index:
                raise gltf.error(f"node {index} is reached twice: it lists itself among its children")
            if child in parent_of:
                raise gltf.error(f"node {child} is reached twice (parents {parent_of[child]} and {index}): "
                                 "the node hierarchy has a cycle or a shared child")
            parent_of[child] = index
    _refuse_cycles(gltf, parent_of)
    return parent_of


def _refuse_cycles(gltf: GltfFile, parent_of: dict[int, int]) -> None:
    """With one parent per node, a cycle is a chain of parents that loops."""
    done: set[int] = set()
    for start in parent_of:
        chain, node = [], start
        on_chain: set[int] = set()
        while node in parent_of and node not in done:
            if node in on_chain:
                loop = chain[chain.index(node):] + [node]
                raise gltf.error(f"node {node} is reached twice: the node hierarchy has a cycle "
                                 f"({' -> '.join(map(str, reversed(loop)))})")
            on_chain.add(node)
            chain.append(node)
            node = parent_of[node]
        done.update(chain)


def _scene_nodes(gltf: GltfFile, scene_index: int | None) -> tuple[list[int], dict[int, int]]:
    """Nodes of the scene in depth-first order, and each node's parent."""
    all_parents = node_parents(gltf)
    n_nodes = len(gltf.items("nodes"))
    if scene_index is None:
        # No scenes at all: every node that is nobody's child is a root.
        roots = [i for i in range(n_nodes) if i not in all_parents]
    else:
        scene = gltf.obj("scenes", scene_index)
        roots = scene.indices("nodes", "nodes")
        for r in roots:
            if r in all_parents:
                raise gltf.error(f"{scene.at('nodes')}: node {r} is reached twice: it is a root of the scene "
                                 f"and a child of node {all_parents[r]}")
        if len(set(roots)) != len(roots):
            raise gltf.error(f"{scene.at('nodes')}: a node is reached twice: it is listed twice")
    if not roots:
        raise gltf.error("the scene has no nodes")
    order: list[int] = []
    parent_of: dict[int, int] = {}
    pending = [(r, None) for r in reversed(roots)]
    while pending:
        node_index, parent = pending.pop()
        order.append(node_index)
        if parent is not None:
            parent_of[node_index] = parent
        kids = gltf.obj("nodes", node_index).indices("children", "nodes")
        pending.extend((k, node_index) for k in reversed(kids))
    return order, parent_of


def _joint_names(gltf: GltfFile, order: list[int]) -> dict[int, str]:
    raw = {i: gltf.obj("nodes", i).str("name") for i in order}
    counts: dict[str, int] = {}
    for name in raw.values():
        if name:
            counts[name] = counts.get(name, 0) + 1
    names: dict[int, str] = {}
    taken = {n for n, c in counts.items() if c == 1}
    for i in order:
        name = raw[i]
        if name and counts[name] == 1:
            names[i] = name
            continue
        candidate = f"{name or 'node'}#{i}"
        while candidate in taken:
            candidate += f"#{i}"
        taken.add(candidate)
        names[i] = candidate
    return names


def _rest_local(node):
    what = node.label
    if node.has("matrix"):
        local = node.numbers("matrix", 16).reshape(4, 4)   # column-major for column vectors = row-major for row vectors
        if transforms.not_affine(local):
            raise node.gltf.error(f"{what}: matrix is not affine (its last row must be 0, 0, 0, 1)")
        local = transforms.exactly_affine(local)
        trs = transforms.decompose_trs(local)
        if not all(np.all(np.isfinite(c)) for c in trs):
            raise node.gltf.error(f"{what}: matrix is too large to take apart into translation, rotation, scale")
        return local, trs
    t = node.numbers("translation", 3, [0, 0, 0])
    xyzw = node.numbers("rotation", 4, [0, 0, 0, 1])
    s = node.numbers("scale", 3, [1, 1, 1])
    with np.errstate(over="ignore"):
        norm = np.linalg.norm(xyzw)
    if not np.isfinite(norm) or norm < 1e-6:
        raise node.gltf.error(f"{what}: rotation quaternion has {'zero' if norm < 1e-6 else 'too large a'} length")
    # glTF stores quaternions (x, y, z, w); fk's order is (w, x, y, z).
    q = transforms.wxyz_from_xyzw(xyzw) / norm
    return transforms.compose_trs(t, q, s), (t, q, s)


def _animation(gltf: GltfFile, index: int, joint_of_node: dict, has_matrix: list, rest_trs,
               joint_names) -> Animation:
    anim = gltf.obj("animations", index)
    what = anim.label
    samplers = anim.objs("samplers")
    tracks = []
    targeted: dict[tuple, int] = {}
    for c, channel in enumerate(anim.objs("channels")):
        where = f"{what}, channel {c}"
        target = channel.obj("target")
        path = target.raw("path")
        if not isinstance(path, str) or path not in (*PATH_SIZES, "weights"):
            raise gltf.error(f"{where}: unknown target path {jsontext.shown(path)} at {target.at('path')}")
        node = target.index("node", "nodes", None)
        # glTF allows one channel per (node, path): duplicates would only
        # multiply the sampling work (a small file of 100,000 channels)
        if node is not None and targeted.setdefault((node, path), c) != c:
            raise gltf.error(f"{where}: node {node} {path} is already animated by channel {targeted[(node, path)]}")
        if path == "weights":
            continue  # morph weights: not joints (fk info reports them)
        if node is None or node not in joint_of_node:
            continue  # a node of another scene (or of an extension)
        joint = joint_of_node[node]
        if has_matrix[joint]:
            raise gltf.error(f"{where}: node {node} has a matrix, and glTF forbids animating such nodes")
        sampler_index, sampler = channel_sampler(channel, samplers, where)
        times, values = sampler_keys(gltf, sampler, f"{what}, sampler {sampler_index}")
        n = PATH_SIZES[path]
        interpolation = sampler.choice("interpolation", INTERPOLATIONS, "LINEAR")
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
            _refuse_zero_rotation_keys(gltf, values[:, 1] if per_key == 3 else values,
                                       f"{what}, sampler {sampler_index}")
            values = transforms.wxyz_from_xyzw(values)
        label = f"{what}, sampler {sampler_index}: the {interpolation} {path} of joint {joint_names[joint]!r}"
        tracks.append(Track(joint, path, times, values, interpolation, label=label))
    name = anim.raw("name")
    return Animation(name if isinstance(name, str) else f"animation{index}", tracks, rest_trs)


def _refuse_zero_rotation_keys(gltf: GltfFile, keys: np.ndarray, what: str) -> None:
    """A zero quaternion is no rotation (a node's is refused the same way):
    sampling it ended in an internal error where it is normalised."""
    zero = ~np.any(keys != 0, axis=1)
    if np.any(zero):
        raise gltf.error(f"{what}: rotation key {int(np.argmax(zero))} has zero length")


def channel_sampler(channel, samplers: list, where: str):
    """(index, sampler Obj) a channel names, checked against its animation's samplers."""
    sampler_index = channel.int("sampler")
    if sampler_index >= len(samplers):
        raise channel.gltf.error(f"{where}: sampler {sampler_index} is out of range ({counted(len(samplers), 'sampler')})")
    return sampler_index, samplers[sampler_index]


def sampler_keys(gltf: GltfFile, sampler, what: str) -> tuple[np.ndarray, np.ndarray]:
    """A sampler's key times (strictly increasing float SCALARs) and its
    output accessor, decoded."""
    times = gltf.accessor(sampler.raw("input"), sampler.at("input"))
    values = gltf.accessor(sampler.raw("output"), sampler.at("output"))
    if times.ndim != 2 or times.shape[1] != 1 or times.dtype != np.float64:
        raise gltf.error(f"{what}: input must be a float SCALAR accessor")
    times = times[:, 0]
    if np.any(np.diff(times) <= 0):
        raise gltf.error(f"{what}: input times must increase strictly")
    return times, values


def animation_weights_targets(gltf: GltfFile) -> int:
    """How many channels animate morph weights (not applied to joints)."""
    return sum(1 for a in gltf.objs("animations") for c in a.objs("channels")
               if c.obj("target").raw("path") == "weights")


def describe(scene: Scene) -> dict:
    """What ``fk info`` reports beyond the joint tree: scenes, skins, meshes, animations."""
    gltf: GltfFile = scene.state.file
    joint_of_node = scene.state.joint_of_node
    names = scene.skeleton.names
    scenes = [{"index": i, "name": s.str("name"), "root_nodes": s.indices("nodes", "nodes"),
               "chosen": i == scene.state.scene_index} for i, s in enumerate(gltf.objs("scenes"))]
    skins = []
    for i, skin in enumerate(gltf.objs("skins")):
        joints = skin.indices("joints", "nodes")
        root = skin.index("skeleton", "nodes", None)
        skins.append({"index": i, "name": skin.str("name"), "joints": len(joints),
                      "root": names[joint_of_node[root]] if root in joint_of_node else root,
                      "inverse_bind_matrices": skin.has("inverseBindMatrices")})
    users: dict[int, list] = {}
    for n, node in enumerate(gltf.objs("nodes")):
        if node.has("mesh"):
            users.setdefault(node.index("mesh", "meshes"), []).append((n, node.index("skin", "skins", None)))
    meshes = []
    for i, mesh in enumerate(gltf.objs("meshes")):
        prims = []
        for p in mesh.objs("primitives"):
            attrs = p.obj("attributes", None)
            pos = attrs.raw("POSITION") if attrs is not None else None
            count = gltf.accessor_count(pos, attrs.at("POSITION")) if pos is not None else 0
            sets = sorted(k for k in attrs.data if k.startswith("JOINTS_")) if attrs is not None else []
            prims.append({"vertices": count, "mode": p.int("mode", 4), "joint_sets": len(sets),
                          "morph_targets": len(p.list("targets"))})
        nodes = users.get(i, [])
        meshes.append({"index": i, "name": mesh.str("name"), "primitives": prims,
                       "skinned": any(s is not None for _, s in nodes),
                       "nodes": [names[joint_of_node[n]] for n, _ in nodes if n in joint_of_node]})
    animations = [{"index": i, "name": a.name, "channels": len(a.tracks), "start": a.start, "end": a.end,
                   "duration": a.duration, "joints": len(a.joints())} for i, a in enumerate(scene.animations)]
    weights = animation_weights_targets(gltf)
    out = {"scenes": scenes, "skins": skins, "meshes": meshes, "animations": animations}
    if weights:
        out["ignored"] = [f"{counted(weights, 'animation channel')} of morph target weights (fk poses joints only)"]
    return out
