"""glTF meshes of the chosen scene as ``fkcore.meshes.Mesh``s.

Per primitive: POSITION, NORMAL, TEXCOORD_0, indices (triangles, strips and
fans become triangles), the material's baseColorFactor, every JOINTS_n /
WEIGHTS_n set (not only _0), morph targets with the node's (or mesh's)
default weights, and the skin's joints and inverseBindMatrices (identity
when absent). Points and lines are skipped, and said so.
"""

from __future__ import annotations

import re

import numpy as np

from ... import transforms
from ...animation import INTERPOLATIONS, Track
from ...limits import check
from ...meshes import Mesh
from ...skeleton import counted
from .container import QUANTIZATION, GltfFile
from .reader import channel_sampler, sampler_keys
from .state import GltfMeshOrigin

SET_NAME = re.compile(r"JOINTS_(\d+)")

TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN = 4, 5, 6
# glTF 2.0's primitive modes; any other value is not a primitive fk (or a viewer) can read
MODES = {0: "POINTS", 1: "LINES", 2: "LINE_LOOP", 3: "LINE_STRIP", 4: "TRIANGLES", 5: "TRIANGLE_STRIP",
         6: "TRIANGLE_FAN"}


def mesh_parts(scene) -> tuple[list[Mesh], list[str]]:
    """(parts, notes): every mesh primitive on a node of the scene."""
    gltf: GltfFile = scene.state.file
    joint_of_node = scene.state.joint_of_node
    parts, notes = [], []
    numbers = 0                 # of every part's vertices: one mesh may hang on thousands of nodes
    for node_index, joint in joint_of_node.items():
        node = gltf.obj("nodes", node_index)
        if not node.has("mesh"):
            continue
        mesh_index = node.index("mesh", "meshes")
        mesh = gltf.obj("meshes", mesh_index)
        skin = None
        if node.has("skin"):
            skin = _skin(gltf, node.index("skin", "skins"), joint_of_node)
        primitives = mesh.objs("primitives")
        for p, prim in enumerate(primitives):
            where = f"mesh {mesh_index}, primitive {p}"
            mode = prim.int("mode", TRIANGLES)
            if mode not in MODES:
                allowed = ", ".join(f"{k} {v}" for k, v in MODES.items())
                raise gltf.error(f"{prim.at('mode')} is {mode}, not a glTF primitive mode ({allowed})")
            if mode not in (TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN):
                notes.append(f"{where}: skipped (mode {mode}: points or lines, not triangles)")
                continue
            name = f"{scene.skeleton.names[joint]}" + (f".{p}" if len(primitives) > 1 else "")
            part = _primitive(gltf, prim, where, name, joint, skin, node, mesh)
            numbers += part.positions.size
            check("elements", numbers, "the vertex numbers of the scene's meshes", gltf.source)
            part.origin = GltfMeshOrigin(node=node_index, joint_node=joint, skin=None if skin is None else skin[0])
            parts.append(part)
    return parts, notes


def _skin(gltf: GltfFile, index: int, joint_of_node):
    skin = gltf.obj("skins", index)
    nodes = skin.indices("joints", "nodes")
    if not nodes:
        raise gltf.error(f"skin {index}: joints must be a non-empty list (at {skin.at('joints')})")
    if len(set(nodes)) != len(nodes):
        raise gltf.error(f"skin {index}: a node is listed twice in its joints (at {skin.at('joints')})")
    missing = [n for n in nodes if n not in joint_of_node]
    if missing:
        raise gltf.error(f"skin {index}: joint node {missing[0]} is not in the chosen scene")
    joints = np.array([joint_of_node[n] for n in nodes])
    if skin.has("inverseBindMatrices"):
        ibm = gltf.accessor(skin.raw("inverseBindMatrices"), skin.at("inverseBindMatrices"))
        if ibm.shape != (len(nodes), 4, 4) or ibm.dtype != np.float64:
            raise gltf.error(f"skin {index}: inverseBindMatrices must be {len(nodes)} float MAT4 values, "
                             f"got shape {ibm.shape}")
        _refuse_non_affine(gltf, ibm, index)
        ibm = transforms.exactly_affine(ibm)        # as written glTF must hold it
    else:
        ibm = np.broadcast_to(np.eye(4), (len(nodes), 4, 4))
    return index, joints, ibm


def _refuse_non_affine(gltf: GltfFile, ibm: np.ndarray, index: int) -> None:
    """glTF requires affine inverse bind matrices (the validator refuses
    others): a zero matrix skinned nothing, was copied into written glTF and
    had no inverse for USD's bindTransforms. (Row-vector layout: the last
    column holds the matrix's last row.)"""
    bad = transforms.not_affine(ibm)
    if np.any(bad):
        raise gltf.error(f"skin {index}: inverseBindMatrices[{int(np.argmax(bad))}] is not affine "
                         "(its last row must be 0, 0, 0, 1)")


def _primitive(gltf: GltfFile, prim, where: str, name: str, joint: int, skin, node, mesh):
    attrs = _Attributes(gltf, prim, where)
    if not attrs.has("POSITION"):
        raise gltf.error(f"{where}: no POSITION attribute")
    positions = _float_attr(gltf, attrs, "POSITION", 3, f"{where}: POSITION")
    n = len(positions)
    normals = _float_attr(gltf, attrs, "NORMAL", 3, f"{where}: NORMAL", n) if attrs.has("NORMAL") else None
    uvs = _float_attr(gltf, attrs, "TEXCOORD_0", 2, f"{where}: TEXCOORD_0", n) if attrs.has("TEXCOORD_0") else None
    mode = prim.int("mode", TRIANGLES)
    if attrs.draco is not None:
        indices = attrs.draco["indices"]
        if indices.max() >= n:
            raise gltf.error(f"{where}: index {int(indices.max())} is past the {n} vertices")
    elif prim.has("indices"):
        indices = gltf.accessor(prim.raw("indices"), prim.at("indices"))
        if indices.dtype != np.int64 or indices.shape[1:] != (1,):
            raise gltf.error(f"{where}: indices must be an integer SCALAR accessor")
        indices = indices[:, 0]
        if len(indices) and (indices.min() < 0 or indices.max() >= n):
            raise gltf.error(f"{where}: index {int(indices.max())} is past the {n} vertices")
    else:
        indices = np.arange(n)
    if mode != TRIANGLES:       # a strip or fan of k indices makes k - 2 triangles
        check("elements", 3 * max(0, len(indices) - 2), f"{where}: the corners of its triangles", gltf.source)
    faces = _triangles(indices, mode)
    part = Mesh(name=name, positions=positions, faces=faces, normals=normals, uvs=uvs,
                    color=_base_color(gltf, prim))
    if skin is None:
        part.joint = joint
    else:
        _, skin_joints, ibm = skin
        influences, weights = _influences(gltf, attrs, where, n, len(skin_joints))
        part.skin_joints, part.inverse_bind = skin_joints, np.asarray(ibm, dtype=np.float64)
        part.influences, part.weights = influences, weights
    targets = prim.objs("targets")
    if targets:
        # Every target is a full copy of the vertices: bound them all together.
        check("elements", len(targets) * n * 3 * (2 if normals is not None else 1),
              f"{where}: the numbers of its {len(targets):,} morph targets", gltf.source)
        part.morph_positions = np.stack([
            _float_attr(gltf, t, "POSITION", 3, f"{where}: target {i} POSITION", n) if t.has("POSITION")
            else np.zeros((n, 3)) for i, t in enumerate(targets)])
        if normals is not None:
            part.morph_normals = np.stack([
                _float_attr(gltf, t, "NORMAL", 3, f"{where}: target {i} NORMAL", n) if t.has("NORMAL")
                else np.zeros((n, 3)) for i, t in enumerate(targets)])
        holder = node if node.has("weights") else mesh
        defaults = holder.numbers("weights", None, [0.0] * len(targets))
        if len(defaults) != len(targets):
            raise gltf.error(f"{where}: {len(defaults)} default weights for {len(targets)} morph targets "
                             f"(at {holder.at('weights')})")
        part.morph_weights = defaults
    return part


class _Attributes:
    """A primitive's attributes (or a morph target's), decoded from its
    accessors or, for a Draco-compressed primitive, from its Draco data."""

    def __init__(self, gltf: GltfFile, prim, where: str):
        self.gltf, self.obj = gltf, prim.obj("attributes")
        self.data, self.at, self.has = self.obj.data, self.obj.at, self.obj.has
        self.draco = gltf.draco_primitive(prim, where)

    def accessor(self, key: str) -> np.ndarray:
        if self.draco is not None and key in self.draco:
            return self.draco[key]
        return self.gltf.accessor(self.obj.raw(key), self.obj.at(key))


def _float_attr(gltf, attrs, key, width, what, count=None) -> np.ndarray:
    data = attrs.accessor(key) if isinstance(attrs, _Attributes) else gltf.accessor(attrs.raw(key), attrs.at(key))
    if data.dtype == np.int64 and QUANTIZATION in gltf.extensions_used:
        # KHR_mesh_quantization: plain (not normalized) integer positions,
        # normals, texture coordinates and morph offsets are their values
        data = data.astype(np.float64)
    if data.dtype != np.float64 or data.shape[1:] != (width,):
        raise gltf.error(f"{what}: must be a float VEC{width} accessor")
    if count is not None and len(data) != count:
        raise gltf.error(f"{what}: {len(data)} values for {count} vertices")
    return data


def _triangles(indices: np.ndarray, mode: int) -> np.ndarray:
    if mode == TRIANGLES:
        return indices[: len(indices) // 3 * 3].reshape(-1, 3)
    if len(indices) < 3:
        return np.zeros((0, 3), dtype=np.int64)
    k = np.arange(len(indices) - 2)
    if mode == TRIANGLE_STRIP:
        # every other triangle flips its winding to keep the orientation
        even = k % 2 == 0
        a = indices[k]
        b = np.where(even, indices[k + 1], indices[k + 2])
        c = np.where(even, indices[k + 2], indices[k + 1])
        return np.stack([a, b, c], axis=1)
    return np.stack([np.full_like(k, indices[0]), indices[k + 1], indices[k + 2]], axis=1)


def _influences(gltf, attrs, where, n_vertices, n_joints):
    sets = []
    for key in attrs.data:
        if key.startswith("JOINTS_"):
            match = SET_NAME.fullmatch(key)
            if not match:
                raise gltf.error(f"{where}: attribute {key!r} is not JOINTS_<n> (at {attrs.at(key)})")
            sets.append(int(match.group(1)))
    sets.sort()
    if not sets:
        raise gltf.error(f"{where}: a skinned primitive needs JOINTS_0 and WEIGHTS_0")
    # Every set adds 4 influences per vertex, and posing blends each of them.
    check("elements", n_vertices * 4 * len(sets), f"{where}: its skin influences", gltf.source)
    idx, w = [], []
    for s in sets:
        if not attrs.has(f"WEIGHTS_{s}"):
            raise gltf.error(f"{where}: JOINTS_{s} has no WEIGHTS_{s}")
        j = attrs.accessor(f"JOINTS_{s}")
        weights = attrs.accessor(f"WEIGHTS_{s}")
        if j.dtype != np.int64 or j.shape[1:] != (4,):
            raise gltf.error(f"{where}: JOINTS_{s} must be an unsigned byte or short VEC4 accessor")
        if weights.dtype != np.float64 or weights.shape[1:] != (4,):
            raise gltf.error(f"{where}: WEIGHTS_{s} must be a float or normalized VEC4 accessor")
        if len(j) != n_vertices or len(weights) != n_vertices:
            raise gltf.error(f"{where}: JOINTS_{s}/WEIGHTS_{s} do not have one value per vertex")
        idx.append(j)
        w.append(weights)
    influences, weights = np.concatenate(idx, axis=1), np.concatenate(w, axis=1)
    if attrs.draco is not None and any(f"WEIGHTS_{s}" in attrs.draco for s in sets):
        # Draco quantizes weights, so their sums drift from 1 (by 1e-4 at its
        # default 12 bits); the spec wants 1, and a glTF fk writes from them
        # must pass the validator: scale each vertex's weights back to 1.
        total = weights.sum(axis=1, keepdims=True)
        weights = np.divide(weights, total, out=weights.copy(), where=total > 0)
    used = weights != 0
    if np.any(influences[used] >= n_joints) or np.any(influences < 0):
        bad = int(influences[used].max())
        raise gltf.error(f"{where}: joint index {bad} is past the skin's {counted(n_joints, 'joint')}")
    if np.any(weights < 0):
        raise gltf.error(f"{where}: negative skin weight")
    # an index with weight 0 may be anything; point it at joint 0 so it is safe
    return np.where(used, influences, 0), weights


def _base_color(gltf: GltfFile, prim):
    if not prim.has("material"):
        return None
    material = gltf.obj("materials", prim.raw("material"), prim.at("material"))
    pbr = material.obj("pbrMetallicRoughness", None)
    if pbr is None or not pbr.has("baseColorFactor"):
        return None
    color = pbr.numbers("baseColorFactor", 4)
    if np.any((color < 0) | (color > 1)):        # glTF 2.0: each in [0, 1]; writers could not store more
        raise gltf.error(f"{pbr.label}: baseColorFactor must be 4 numbers from 0 to 1 (at "
                         f"{pbr.at('baseColorFactor')}, got {', '.join(f'{v:g}' for v in color)})")
    return tuple(float(v) for v in color)


def morph_weight_tracks(scene, animation_index: int) -> dict[int, Track]:
    """{node index: Track of morph weights} of one animation, one weight per
    morph target of the node's mesh."""
    gltf: GltfFile = scene.state.file
    anim = gltf.obj("animations", animation_index)
    samplers = anim.objs("samplers")
    tracks = {}
    for c, channel in enumerate(anim.objs("channels")):
        target = channel.obj("target")
        node = target.index("node", "nodes", None)
        if target.raw("path") != "weights" or node is None:
            continue
        where = f"{anim.label}, channel {c}"
        sampler_index, sampler = channel_sampler(channel, samplers, where)
        what = f"{anim.label}, sampler {sampler_index}"
        interpolation = sampler.choice("interpolation", INTERPOLATIONS, "LINEAR")
        times, values = sampler_keys(gltf, sampler, what)
        if values.dtype != np.float64 or values.shape[1:] != (1,):
            raise gltf.error(f"{what}: weights output must be a float (or normalized) SCALAR accessor")
        per_key = 3 if interpolation == "CUBICSPLINE" else 1
        count = _morph_target_count(gltf, node)
        if len(values) != per_key * len(times) * count:
            raise gltf.error(f"{what}: {len(values)} weights for {len(times)} key times and the "
                             f"{count} morph targets of node {node} ({interpolation} needs {per_key} per key)")
        values = values.reshape((len(times), 3, count) if per_key == 3 else (len(times), count))
        tracks[node] = Track(-1, "weights", times, values, interpolation)
    return tracks


def _morph_target_count(gltf: GltfFile, node_index: int) -> int:
    """How many morph targets the mesh of a node has (every primitive has as many)."""
    node = gltf.obj("nodes", node_index)
    if not node.has("mesh"):
        raise gltf.error(f"node {node_index}: its morph weights are animated, but it has no mesh")
    counts = {len(p.list("targets")) for p in gltf.obj("meshes", node.raw("mesh"), node.at("mesh")).objs("primitives")}
    if len(counts) != 1:
        raise gltf.error(f"{node.label}: the primitives of its mesh have different numbers of morph targets")
    return counts.pop()
