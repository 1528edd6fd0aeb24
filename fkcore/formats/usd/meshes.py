"""USD meshes bound to the Skeletons read, as ``fkcore.meshes.Mesh``s.

UsdSkel's skinning, restated in fk's terms (row vectors): a skinned point
``p`` with geomBindTransform ``G`` lands at

    p_world = (p @ G) @ sum_k w_k inverse(bind_{j_k}) @ World_{j_k}

where ``bind`` are the skeleton's bindTransforms and ``World`` fk's joint
world matrices (which already hold the skeleton prim's world transform), so
a USD skinned mesh is a glTF-style part with ``inverse_bind =
inverse(bind)`` and its points moved by ``G`` once, at load.

Influences come from ``primvars:skel:jointIndices`` / ``jointWeights`` with
their elementSize, "vertex" or "constant" (rigid) interpolation, indexing
the mesh's own ``skel:joints`` order when it has one. Polygons are
triangulated as fans for formats that need triangles; USD output keeps the
polygons. Meshes without a skeleton binding follow their world transform.
Normals blend each joint's normal matrix, as UsdSkelSkinNormalsLBS does
(glTF's rule, the blended matrix's inverse transpose, differs where a point
has several joints); faceVarying and uniform normals become per-corner ones.
"""

from __future__ import annotations

import numpy as np

from ... import diagnostics, limits
from ...arrays import sorted_unique
from ...errors import InputError
from ...meshes import Mesh
from .reader import numeric_array, stage_prims
from .state import UsdMeshOrigin

# A matrix whose smallest singular value is this far below its largest has
# no inverse worth the name (a zero scale, a collapsed axis).
SINGULAR = 1e-12


def mesh_parts(scene) -> tuple[list[Mesh], list[str]]:
    # USD's warnings go to descriptor 2; fk's errors say what matters.
    with diagnostics.library_output():
        return _mesh_parts(scene)


def _mesh_parts(scene) -> tuple[list[Mesh], list[str]]:
    from pxr import Usd, UsdGeom, UsdSkel

    state = scene.state
    stage = state.stage
    sk = scene.skeleton
    source = scene.source
    parts, notes = [], []
    for prim in stage_prims(stage):
        if not prim.IsA(UsdGeom.Mesh):
            if prim.IsA(UsdGeom.Gprim) and prim.HasAPI(UsdSkel.BindingAPI):
                notes.append(f"{prim.GetTypeName()} {prim.GetPath()}: skipped (fk poses Mesh prims only)")
            continue
        binding = UsdSkel.BindingAPI(prim)
        bound = binding.GetInheritedSkeleton() if prim.HasAPI(UsdSkel.BindingAPI) else None
        mesh = UsdGeom.Mesh(prim)
        where = f"mesh {prim.GetPath()}"
        points = _array(_points_value(mesh, where, notes), 3, f"{where}: points", source)
        counts, indices = _faces(mesh, len(points), where, source)
        part = Mesh(name=str(prim.GetPath()), positions=points, faces=_fan_triangles(counts, indices),
                    polygons=(counts, indices), path=str(prim.GetPath()), origin=UsdMeshOrigin())
        normals, per_corner = _normals(mesh, counts, indices, len(points), where, source, notes)
        skeleton = state.skeleton_of(bound.GetPrim()) if bound else None
        if skeleton is not None:
            skel = state.skeletons[skeleton]
            if skel.bind is None:
                raise InputError(f"skeleton {skel.prim.GetPath()} has no bindTransforms to skin {prim.GetPath()}",
                                 source)
            part.origin.skeleton = skeleton
            geom_bind = _skin(part, binding, sk, skel, where, source, len(points))
            if normals is not None:
                normals = _move_normals(normals, geom_bind[:3, :3])
            method = str(binding.GetSkinningMethodAttr().Get() or "classicLinear")
            if method not in ("classicLinear", "dualQuaternion"):
                raise InputError(f"{where}: unknown skel:skinningMethod {method!r}", source)
            part.skinning_method = method
            part.normals_blend = "per_joint"     # as UsdSkel skins normals
            if binding.GetBlendShapesAttr().HasAuthoredValue():
                _blend_shapes(part, binding, prim, where, source, len(points), normals is not None and not per_corner)
        else:
            if bound:
                notes.append(f"{where}: bound to another skeleton; placed by its transform")
            # rigid: follows its own world transform, as a part of no joint
            to_world = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
            if not np.all(np.isfinite(to_world)):
                raise InputError(f"{where}: its world transform (xformOps of it or its ancestors) is not finite",
                                 source)
            if normals is not None:
                _check_invertible(to_world[None, :3, :3], lambda _: f"{where}: its world transform", source)
            part.positions = points @ to_world[:3, :3] + to_world[3, :3]
            if normals is not None:
                normals = _move_normals(normals, to_world[:3, :3])
        if per_corner:
            part.corner_normals, part.corner_points = normals, indices
        else:
            part.normals = normals
        parts.append(part)
    return parts, notes


def _points_value(mesh, where: str, notes: list):
    """The mesh's points as USD resolves them at the times posed: one time
    sample is the value at every time (over a default); of several (animated
    points, a baked cache), fk poses one set, the default or else the first
    sample, and says so."""
    attr = mesh.GetPointsAttr()
    samples = attr.GetTimeSamples()
    if not samples:
        return attr.Get()
    value = attr.Get() if len(samples) > 1 else None
    if value is None:
        value = attr.Get(samples[0])
        at = f"time {samples[0]:g}"
    else:
        at = "the default time"
    if len(samples) > 1:
        notes.append(f"{where}: points are animated ({len(samples)} time samples); "
                     f"fk poses them as authored at {at}")
    return value


def _array(value, width, what, source) -> np.ndarray:
    if value is None:
        raise InputError(f"{what} are missing", source)
    arr = numeric_array(value, (width,), what, source)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{what} hold non-finite numbers", source)
    return arr


def _integers(value, what, source) -> np.ndarray:
    """An int[] attribute's value as int64 ([] when unauthored)."""
    if value is None:
        return np.zeros(0, dtype=np.int64)
    arr = numeric_array(value, (), what, source, dtype=None)
    if arr.dtype.kind not in "iu":
        raise InputError(f"{what} are not whole numbers", source)
    return arr.astype(np.int64)


def _faces(mesh, n_points, where, source) -> tuple[np.ndarray, np.ndarray]:
    """faceVertexCounts and faceVertexIndices, checked against each other
    and the points: counts not negative, adding up to the indices, each
    index naming a point."""
    counts = _integers(mesh.GetFaceVertexCountsAttr().Get(), f"{where}: faceVertexCounts", source)
    indices = _integers(mesh.GetFaceVertexIndicesAttr().Get(), f"{where}: faceVertexIndices", source)
    if len(counts) and counts.min() < 0:
        face = int(np.argmax(counts < 0))
        raise InputError(f"{where}: faceVertexCounts[{face}] is {int(counts[face])}", source)
    if int(counts.sum()) != len(indices):
        raise InputError(f"{where}: faceVertexCounts add up to {int(counts.sum())} corners, "
                         f"faceVertexIndices hold {len(indices)}", source)
    if len(indices) and (indices.min() < 0 or indices.max() >= n_points):
        k = int(np.argmax((indices < 0) | (indices >= n_points)))
        raise InputError(f"{where}: faceVertexIndices[{k}] is {int(indices[k])}, not one of its {n_points} points",
                         source)
    return counts, indices


def _check_invertible(matrices: np.ndarray, name_of, source) -> None:
    """Refuse singular matrices (where fk must invert them), naming the first."""
    singular = np.linalg.svd(matrices, compute_uv=False)
    bad = ~(singular[:, -1] > singular[:, 0] * SINGULAR)
    if np.any(bad):
        raise InputError(f"{name_of(int(np.argmax(bad)))} is singular (it has no inverse)", source)


def _normals(mesh, counts, indices, n_points, where, source, notes):
    """(normals, per corner?): per point, or per face corner for faceVarying
    and uniform (a face's normal on each of its corners) ones; primvars:normals
    wins over normals, as UsdGeom says. (None, False) when there are none or
    they do not fit their interpolation (with a note)."""
    from pxr import UsdGeom

    primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("normals")
    if primvar and primvar.HasAuthoredValue():
        value, interp = primvar.ComputeFlattened(), str(primvar.GetInterpolation())
    else:
        attr = mesh.GetNormalsAttr()
        value, interp = (attr.Get() if attr else None), str(mesh.GetNormalsInterpolation())
    if not value:
        return None, False
    normals = _array(value, 3, f"{where}: normals", source)
    n = len(normals)
    if interp in ("vertex", "varying") and n == n_points:
        return normals, False
    if interp == "constant" and n == 1:
        return np.repeat(normals, n_points, axis=0), False
    if interp == "faceVarying" and n == len(indices):
        return normals, True
    if interp == "uniform" and n == len(counts):
        return np.repeat(normals, counts, axis=0), True
    notes.append(f"{where}: normals skipped ({n} of them do not fit {interp} interpolation)")
    return None, False


def _skin(part: Mesh, binding, sk, skel, where, source, n_points) -> np.ndarray:
    """Bind ``part`` to the joints of ``skel`` (a UsdSkeleton) in the scene's
    skeleton ``sk``; returns its geomBindTransform."""
    indices_pv = binding.GetJointIndicesPrimvar()
    weights_pv = binding.GetJointWeightsPrimvar()
    if not indices_pv or not weights_pv or not indices_pv.HasValue() or not weights_pv.HasValue():
        raise InputError(f"{where}: bound to the skeleton without primvars:skel:jointIndices/jointWeights", source)
    size = indices_pv.GetElementSize()
    if size < 1:
        raise InputError(f"{where}: primvars:skel:jointIndices has elementSize {size}; it must be at least 1", source)
    if weights_pv.GetElementSize() != size:
        raise InputError(f"{where}: jointIndices and jointWeights have different element sizes", source)
    idx = _integers(indices_pv.Get(), f"{where}: primvars:skel:jointIndices", source)
    w = numeric_array(weights_pv.Get(), (), f"{where}: primvars:skel:jointWeights", source)
    interpolation = indices_pv.GetInterpolation()
    if weights_pv.GetInterpolation() != interpolation or interpolation not in ("constant", "vertex"):
        raise InputError(f"{where}: jointIndices ({interpolation}) and jointWeights "
                         f"({weights_pv.GetInterpolation()}) must both be vertex or constant", source)
    rigid = interpolation == "constant"
    expected = size if rigid else size * n_points
    limits.check("elements", size * n_points, f"{where}: joint influences (points x elementSize)", source)
    if len(idx) != expected or len(w) != expected:
        raise InputError(f"{where}: {len(idx)} joint indices and {len(w)} weights; "
                         f"expected {expected} ({'constant' if rigid else 'vertex'}, elementSize {size})", source)
    idx, w = idx.reshape(-1, size), w.reshape(-1, size)
    if rigid:
        idx, w = np.repeat(idx, n_points, axis=0), np.repeat(w, n_points, axis=0)
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise InputError(f"{where}: joint weights must be finite and non-negative", source)
    mesh_joints = binding.GetJointsAttr().Get()
    if mesh_joints:
        names = [str(j) for j in mesh_joints]
        unknown = next((j for j in names if skel.index(j) is None), None)
        if unknown is not None:
            raise InputError(f"{where}: skel:joints names {unknown!r}, not a joint of the skeleton", source)
        order = np.array([skel.index(j) for j in names])
    else:
        order = np.arange(skel.first, skel.first + len(skel.joints))
    # As UsdSkel does, any index out of range is an error, even at weight 0.
    outside = (idx < 0) | (idx >= len(order))
    if np.any(outside):
        value = int(idx.reshape(-1)[np.argmax(outside.reshape(-1))])
        problem = "is negative" if value < 0 else f"is past the {len(order)} joints it may use"
        raise InputError(f"{where}: joint index {value} {problem}", source)
    geom_bind = _geom_bind(binding, where, source)
    bind_used = skel.bind[order - skel.first]
    _check_invertible(bind_used, lambda k: f"{where}: bindTransforms[{int(order[k])}] (joint "
                                           f"{sk.names[int(order[k])]!r})", source)
    part.positions = part.positions @ geom_bind[:3, :3] + geom_bind[3, :3]
    part.skin_joints = order
    part.inverse_bind = np.linalg.inv(bind_used)
    part.influences = np.where(w != 0, idx, 0)
    part.weights = w
    return geom_bind


def _geom_bind(binding, where, source) -> np.ndarray:
    """primvars:skel:geomBindTransform (identity when unauthored): finite and
    invertible (normals move by its inverse transpose)."""
    value = binding.GetGeomBindTransformAttr().Get()
    if value is None:
        return np.eye(4)
    what = f"{where}: primvars:skel:geomBindTransform"
    matrix = numeric_array([value], (4, 4), what, source)
    if not np.all(np.isfinite(matrix)):
        raise InputError(f"{what} holds non-finite numbers", source)
    _check_invertible(matrix[:, :3, :3], lambda _: what, source)
    return matrix[0]


def _move_normals(normals, a3):
    moved = normals @ np.linalg.inv(a3).T
    length = np.linalg.norm(moved, axis=1, keepdims=True)
    return moved / np.where(length > 0, length, 1.0)      # a zero normal stays zero, not NaN


def _fan_triangles(counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Polygons as triangle fans (v0, v_i, v_{i+1}), vectorised."""
    if not len(counts):
        return np.zeros((0, 3), dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    tris_per = np.maximum(counts - 2, 0)
    face = np.repeat(np.arange(len(counts)), tris_per)
    k = np.arange(tris_per.sum()) - np.repeat(np.cumsum(tris_per) - tris_per, tris_per)
    first = starts[face]
    return np.stack([indices[first], indices[first + k + 1], indices[first + k + 2]], axis=1)


def skel_to_world(scene, times, skeleton: int = 0) -> np.ndarray:
    """A skeleton's prim's local-to-world matrix at each time, (F, 4, 4)
    (``skeleton``: its index among the skeletons read)."""
    if not scene.animations and times is not None:
        # posed at rest: the roots hold the default time's transform
        return np.broadcast_to(scene.state.skeletons[skeleton].skel_to_world, (len(times), 4, 4))
    return scene.state.skeletons[skeleton].world_at(times)


def mesh_space(scene, part: Mesh, times) -> np.ndarray | None:
    """(F, 4, 4): the world transform of the skeleton that skins ``part``
    (UsdSkel skins in the skeleton's space), or None for a part no skeleton skins."""
    skeleton = part.origin.skeleton if isinstance(part.origin, UsdMeshOrigin) else None
    return None if skeleton is None else skel_to_world(scene, times, skeleton)


def _blend_shapes(part: Mesh, binding, prim, where, source, n_points, has_normals):
    """The mesh's blend shapes as morph targets, one per non-null sub-shape
    (primary and inbetweens), and the table to weigh them by."""
    from pxr import UsdSkel

    names = [str(n) for n in binding.GetBlendShapesAttr().Get() or []]
    targets = binding.GetBlendShapeTargetsRel().GetTargets()
    if len(targets) != len(names):
        raise InputError(f"{where}: {len(names)} skel:blendShapes but {len(targets)} skel:blendShapeTargets", source)
    if len(set(names)) != len(names):
        raise InputError(f"{where}: skel:blendShapes names a blend shape twice", source)
    offsets, normal_offsets, table = [], [], []
    for name, target in zip(names, targets):
        shape = UsdSkel.BlendShape(prim.GetStage().GetPrimAtPath(target))
        if not shape:
            raise InputError(f"{where}: blend shape target {target} is not a BlendShape", source)
        what = f"blend shape {target}"
        indices = _integers(shape.GetPointIndicesAttr().Get(), f"{what}: pointIndices", source)
        if len(indices) == 0:
            indices = np.arange(n_points)
        elif np.any(indices < 0) or np.any(indices >= n_points):
            raise InputError(f"{where}: {what} has a point index past its {n_points} points", source)
        elif len(sorted_unique(indices)) != len(indices):
            raise InputError(f"{where}: {what} names a point twice in pointIndices", source)
        inbetweens = shape.GetInbetweens()
        # every sub-shape is a dense (points, 3) array: count them first
        limits.check("elements", n_points * (len(offsets) + 1 + len(inbetweens)),
                     f"{where}: blend shape points (points x sub-shapes)", source)

        def dense(value, kind):
            arr = np.zeros((n_points, 3))
            if value is not None and len(value):
                data = _array(value, 3, f"{where}: {what} {kind}", source)
                if len(data) != len(indices):
                    raise InputError(f"{where}: {what} has {len(data)} {kind} for {len(indices)} points", source)
                arr[indices] = data
            return arr

        subs = [(1.0, dense(shape.GetOffsetsAttr().Get(), "offsets"),
                 dense(shape.GetNormalOffsetsAttr().Get(), "normalOffsets"))]
        for inbetween in inbetweens:
            weight = float(inbetween.GetWeight())
            label = f"inbetween {inbetween.GetAttr().GetName()}"
            if not np.isfinite(weight) or weight in (0.0, 1.0):
                raise InputError(f"{where}: {what}: {label} has weight {weight:g} "
                                 "(it must be finite, and not 0 or 1)", source)
            subs.append((weight, dense(inbetween.GetOffsets(), f"{label} offsets"),
                         dense(inbetween.GetNormalOffsets(), f"{label} normal offsets")))
        if len({w for w, _, _ in subs}) != len(subs):
            raise InputError(f"{where}: {what} has two inbetweens at one weight", source)
        subs.sort(key=lambda sub: sub[0])        # by weight; the rest shape at 0 is implicit
        first = len(offsets)
        for _, off, noff in subs:
            offsets.append(off)
            normal_offsets.append(noff)
        table.append((name, np.array([w for w, _, _ in subs]), first))
    part.morph_positions = np.stack(offsets)
    part.morph_normals = np.stack(normal_offsets) if has_normals else None
    part.morph_weights = np.zeros(len(offsets))
    part.origin.blend_shapes = table


def sub_shape_weights(table, blend_weights: np.ndarray, n_sub: int) -> np.ndarray:
    """Weights of every sub-shape, (F, n_sub), from blend-shape weights (F, B).

    UsdSkel's rule: between the two sub-shapes that bound the weight (the
    rest shape sits at 0, the primary at 1, inbetweens at their weights)
    interpolate linearly; outside them extrapolate from the nearest pair.
    """
    out = np.zeros((blend_weights.shape[0], n_sub))
    for b, (_, positions, first) in enumerate(table):
        entries = sorted([(0.0, None)] + [(float(w), first + i) for i, w in enumerate(positions)],
                         key=lambda e: e[0])
        grid = np.array([e[0] for e in entries])
        w = blend_weights[:, b]
        lower = np.clip(np.searchsorted(grid, w, side="right") - 1, 0, len(grid) - 2)
        upper = lower + 1
        delta = grid[upper] - grid[lower]
        alpha = np.where(delta > 1e-6, (w - grid[lower]) / np.where(delta > 1e-6, delta, 1.0), 0.0)
        for g, (_, sub) in enumerate(entries):
            if sub is not None:
                out[:, sub] += np.where(lower == g, 1.0 - alpha, 0.0) + np.where(upper == g, alpha, 0.0)
    return out


def blend_shape_weights(scene, part: Mesh, times) -> np.ndarray | None:
    """Sub-shape weights (F, n_sub) of a part at ``times`` from the bound
    SkelAnimation's blendShapeWeights; None when the part has no blend shapes."""
    table = part.origin.blend_shapes if isinstance(part.origin, UsdMeshOrigin) else None
    if not table:
        return None
    n = 1 if times is None else len(times)
    weights = np.zeros((n, len(table)))
    skeleton = part.origin.skeleton
    tracks = scene.state.skeletons[skeleton].blend_shape_tracks if skeleton is not None else {}
    for b, (name, _, _) in enumerate(table):
        if name in tracks and times is not None:
            weights[:, b] = tracks[name].sample(np.asarray(times, dtype=np.float64))[:, 0]
    return sub_shape_weights(table, weights, len(part.morph_positions))
