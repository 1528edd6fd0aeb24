"""glTF meshes of the chosen scene as ``fkcore.meshes.MeshPart``s.

Per primitive: POSITION, NORMAL, TEXCOORD_0, indices (triangles, strips and
fans become triangles), the material's baseColorFactor, every JOINTS_n /
WEIGHTS_n set (not only _0), morph targets with the node's (or mesh's)
default weights, and the skin's joints and inverseBindMatrices (identity
when absent). Points and lines are skipped, and said so.
"""

from __future__ import annotations

import numpy as np

from ..animation import INTERPOLATIONS, Track
from ..meshes import MeshPart
from .gltf_container import GltfFile

TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN = 4, 5, 6


def mesh_parts(scene) -> tuple[list[MeshPart], list[str]]:
    """(parts, notes): every mesh primitive on a node of the scene."""
    gltf: GltfFile = scene.metadata["gltf"]
    joint_of_node = scene.metadata["joint_of_node"]
    parts, notes = [], []
    for node_index, joint in joint_of_node.items():
        node = gltf.item("nodes", node_index)
        if "mesh" not in node:
            continue
        mesh = gltf.item("meshes", node["mesh"], f"node {node_index}: mesh")
        skin = None
        if "skin" in node:
            skin = _skin(gltf, node["skin"], joint_of_node, f"node {node_index}")
        for p, prim in enumerate(mesh.get("primitives", [])):
            where = f"mesh {node['mesh']}, primitive {p}"
            mode = prim.get("mode", TRIANGLES)
            if mode not in (TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN):
                notes.append(f"{where}: skipped (mode {mode}: points or lines, not triangles)")
                continue
            name = f"{scene.skeleton.names[joint]}" + (f".{p}" if len(mesh.get("primitives", [])) > 1 else "")
            part = _primitive(gltf, prim, where, name, joint, skin, node, mesh)
            part.extras["node"] = node_index
            part.extras["joint_node"] = joint          # the joint whose node holds it
            parts.append(part)
    return parts, notes


def _skin(gltf: GltfFile, index, joint_of_node, where):
    skin = gltf.item("skins", index, f"{where}: skin")
    nodes = skin.get("joints")
    if not isinstance(nodes, list) or not nodes:
        raise gltf.error(f"skin {index}: joints must be a non-empty list")
    missing = [n for n in nodes if n not in joint_of_node]
    if missing:
        raise gltf.error(f"skin {index}: joint node {missing[0]} is not in the chosen scene")
    joints = np.array([joint_of_node[n] for n in nodes])
    if "inverseBindMatrices" in skin:
        ibm = gltf.accessor(skin["inverseBindMatrices"])
        if ibm.shape != (len(nodes), 4, 4):
            raise gltf.error(f"skin {index}: inverseBindMatrices must be {len(nodes)} MAT4 values, got shape {ibm.shape}")
    else:
        ibm = np.broadcast_to(np.eye(4), (len(nodes), 4, 4))
    return index, joints, ibm


def _primitive(gltf: GltfFile, prim: dict, where: str, name: str, joint: int, skin, node: dict, mesh: dict):
    attrs = prim.get("attributes", {})
    if "POSITION" not in attrs:
        raise gltf.error(f"{where}: no POSITION attribute")
    positions = _float_attr(gltf, attrs["POSITION"], 3, f"{where}: POSITION")
    n = len(positions)
    normals = _float_attr(gltf, attrs["NORMAL"], 3, f"{where}: NORMAL", n) if "NORMAL" in attrs else None
    uvs = _float_attr(gltf, attrs["TEXCOORD_0"], 2, f"{where}: TEXCOORD_0", n) if "TEXCOORD_0" in attrs else None
    if "indices" in prim:
        indices = gltf.accessor(prim["indices"])
        if indices.dtype != np.int64 or indices.shape[1:] != (1,):
            raise gltf.error(f"{where}: indices must be an integer SCALAR accessor")
        indices = indices[:, 0]
        if len(indices) and (indices.min() < 0 or indices.max() >= n):
            raise gltf.error(f"{where}: index {int(indices.max())} is past the {n} vertices")
    else:
        indices = np.arange(n)
    faces = _triangles(indices, prim.get("mode", TRIANGLES))
    part = MeshPart(name=name, positions=positions, faces=faces, normals=normals, uvs=uvs,
                    color=_base_color(gltf, prim))
    if skin is None:
        part.joint = joint
    else:
        skin_index, skin_joints, ibm = skin
        influences, weights = _influences(gltf, attrs, where, n, len(skin_joints))
        part.skin_joints, part.inverse_bind = skin_joints, np.asarray(ibm, dtype=np.float64)
        part.influences, part.weights = influences, weights
        part.extras["skin"] = skin_index
    targets = prim.get("targets", [])
    if targets:
        part.morph_positions = np.stack([
            _float_attr(gltf, t["POSITION"], 3, f"{where}: target {i} POSITION", n) if "POSITION" in t
            else np.zeros((n, 3)) for i, t in enumerate(targets)])
        if normals is not None:
            part.morph_normals = np.stack([
                _float_attr(gltf, t["NORMAL"], 3, f"{where}: target {i} NORMAL", n) if "NORMAL" in t
                else np.zeros((n, 3)) for i, t in enumerate(targets)])
        defaults = node.get("weights", mesh.get("weights", [0.0] * len(targets)))
        if len(defaults) != len(targets):
            raise gltf.error(f"{where}: {len(defaults)} default weights for {len(targets)} morph targets")
        part.morph_weights = np.array(defaults, dtype=np.float64)
    return part


def _float_attr(gltf, index, width, what, count=None) -> np.ndarray:
    data = gltf.accessor(index)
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
    sets = sorted(int(k.split("_")[1]) for k in attrs if k.startswith("JOINTS_"))
    if not sets:
        raise gltf.error(f"{where}: a skinned primitive needs JOINTS_0 and WEIGHTS_0")
    idx, w = [], []
    for s in sets:
        if f"WEIGHTS_{s}" not in attrs:
            raise gltf.error(f"{where}: JOINTS_{s} has no WEIGHTS_{s}")
        j = gltf.accessor(attrs[f"JOINTS_{s}"])
        weights = gltf.accessor(attrs[f"WEIGHTS_{s}"])
        if j.dtype != np.int64 or j.shape[1:] != (4,):
            raise gltf.error(f"{where}: JOINTS_{s} must be an unsigned byte or short VEC4 accessor")
        if weights.dtype != np.float64 or weights.shape[1:] != (4,):
            raise gltf.error(f"{where}: WEIGHTS_{s} must be a float or normalized VEC4 accessor")
        if len(j) != n_vertices or len(weights) != n_vertices:
            raise gltf.error(f"{where}: JOINTS_{s}/WEIGHTS_{s} do not have one value per vertex")
        idx.append(j)
        w.append(weights)
    influences, weights = np.concatenate(idx, axis=1), np.concatenate(w, axis=1)
    used = weights != 0
    if np.any(influences[used] >= n_joints) or np.any(influences < 0):
        bad = int(influences[used].max())
        raise gltf.error(f"{where}: joint index {bad} is past the skin's {n_joints} joints")
    if np.any(weights < 0):
        raise gltf.error(f"{where}: negative skin weight")
    # an index with weight 0 may be anything; point it at joint 0 so it is safe
    return np.where(used, influences, 0), weights


def _base_color(gltf: GltfFile, prim: dict):
    if "material" not in prim:
        return None
    material = gltf.item("materials", prim["material"], "material")
    factor = material.get("pbrMetallicRoughness", {}).get("baseColorFactor")
    return tuple(float(v) for v in factor) if isinstance(factor, list) and len(factor) == 4 else None


def morph_weight_tracks(scene, animation_index: int) -> dict[int, Track]:
    """{node index: Track of morph weights} of one animation."""
    gltf: GltfFile = scene.metadata["gltf"]
    anim = gltf.item("animations", animation_index, "animation")
    tracks = {}
    for channel in anim.get("channels", []):
        target = channel.get("target", {})
        if target.get("path") != "weights" or target.get("node") is None:
            continue
        sampler = anim["samplers"][channel["sampler"]]
        interpolation = sampler.get("interpolation", "LINEAR")
        if interpolation not in INTERPOLATIONS:
            raise gltf.error(f"animation {animation_index}: unknown interpolation {interpolation!r}")
        times = gltf.accessor(sampler["input"])[:, 0]
        values = gltf.accessor(sampler["output"]).astype(np.float64).reshape(-1)
        per_key = 3 if interpolation == "CUBICSPLINE" else 1
        count = len(values) // (per_key * len(times))
        values = values.reshape((len(times), 3, count) if per_key == 3 else (len(times), count))
        tracks[target["node"]] = Track(-1, "weights", times, values, interpolation)
    return tracks
