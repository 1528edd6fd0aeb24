"""Writing USD stages: skeletons with their animation and meshes (UsdSkel),
and posed meshes.

``write``: a skeleton and its animation.

The stage holds ``/<Root>`` (a SkelRoot, the default prim) with a Skeleton
``Skel``: joints as paths of sanitised joint names (a name becomes the last
element of its path; characters USD does not allow in a path element become
``_``), ``restTransforms`` (double precision), ``bindTransforms`` (the rest
pose in world space), and, with several frames, a SkelAnimation ``Anim``
bound by ``skel:animationSource``: translations (float3), rotations (quatf)
and scales (half3, as the schema fixes them) at time codes ``codes``.
Rigid parts become Meshes bound to their joint with constant-interpolation
skinning, points in the joint's frame and the joint's bind transform as
geomBindTransform.

``write_meshes``: posed meshes, one Mesh prim each under its source's prim
path (else ``/fk/<name>``; parents become Xforms), points in world space,
identity transforms, the polygons as they were, normals where known, and
the input's upAxis and metersPerUnit. The first root prim is the stage's
defaultPrim.

``write_baked``: every frame of posed meshes in one stage, the Mesh prims
of ``write_meshes`` with their points, normals and extent sampled at each
frame's time code (a baked stage, as ``UsdSkel.BakeSkinning`` leaves one,
without the skeleton).

All write Mesh prims with ``define_mesh``.
"""

from __future__ import annotations

import re

import numpy as np

from ... import transforms
from ...errors import InputError
from ..base import FLOAT32_MAX, require_trs
from .stage import new_stage, prim_name, set_units, unique_prim_name


_VALID_ELEMENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


HALF_MAX = float(np.finfo(np.float16).max)      # 65504


def _require_fits(values: np.ndarray, limit: float, what: str, holder: str, skeleton, source: str) -> None:
    """Refuse animation values (frames, joints, 3) the schema's types cannot
    hold: numpy would write them as infinity, a stage fk itself refuses."""
    with np.errstate(invalid="ignore"):
        over = np.abs(values).max(axis=(0, 2), initial=0.0) > limit
    if np.any(over):
        joint = int(np.argmax(over))
        worst = float(values[:, joint].flat[int(np.argmax(np.abs(values[:, joint])))])
        raise InputError(f"joint {skeleton.names[joint]!r}: a {what} key {worst:g} is beyond a SkelAnimation's "
                         f"{holder}, at most {limit:.6g} in size", source)


def joint_elements(skeleton) -> list[str]:
    """The last path element of each joint's USD path, unique among its
    siblings. A name already valid as a USD path element keeps it; a name
    that is not ("a b", "a/b", "1st") is sanitised (its last "/" part,
    characters USD does not allow as ``_``, a leading digit after ``_``)
    and, if that clashes with a sibling (a kept name, or another sanitised
    one), takes the first free suffix ``_1``, ``_2``, ... So ``--set a_b=...``
    on the converted file still moves the joint that was called ``a_b``."""
    elements: list[str | None] = [None] * skeleton.n_joints
    groups: dict[int, list[int]] = {}
    for j, p in enumerate(skeleton.parents.tolist()):
        groups.setdefault(int(p), []).append(j)
    for kids in groups.values():
        used = {skeleton.names[j] for j in kids if _VALID_ELEMENT.fullmatch(skeleton.names[j])}
        for j in kids:
            name = skeleton.names[j]
            if _VALID_ELEMENT.fullmatch(name):
                elements[j] = name
                continue
            base = prim_name(name.rsplit("/", 1)[-1], "joint")
            candidate, k = base, 1
            while candidate in used:
                candidate, k = f"{base}_{k}", k + 1
            used.add(candidate)
            elements[j] = candidate
    return elements


def joint_tokens(skeleton, source: str | None = None) -> list[str]:
    """USD joint paths for the skeleton's joints (``root/arm/hand``), unique
    among siblings (see ``joint_elements``). UsdSkel spells every joint by
    its whole path, so a long chain's tokens grow with the square of its
    length: their total characters are counted against the element limit
    before any is built."""
    from ... import limits

    elements = joint_elements(skeleton)
    lengths = [0] * skeleton.n_joints
    for j, p in enumerate(skeleton.parents.tolist()):
        lengths[j] = len(elements[j]) + (lengths[p] + 1 if p >= 0 else 0)
    limits.check("elements", sum(lengths), "characters of joint paths (UsdSkel names each joint by its "
                 "whole path)", source)
    tokens: list[str] = []
    for j, p in enumerate(skeleton.parents.tolist()):
        tokens.append(f"{tokens[p]}/{elements[j]}" if p >= 0 else elements[j])
    return tokens


def write(path: str, skeleton, *, world_rest: np.ndarray, local_frames: np.ndarray | None = None,
          codes=None, fps: float = 30.0, up_axis: str = "y", meters_per_unit: float = 1.0,
          parts=(), root_name: str = "Root", source: str = "", suffix: str | None = None,
          pose: np.ndarray | None = None) -> None:
    from pxr import Gf, UsdSkel, Vt

    tokens = joint_tokens(skeleton, source)           # refused here, before any stage, if too long
    with new_stage(path, suffix) as stage:
        set_units(stage, up_axis, meters_per_unit)
        root_name = prim_name(root_name, "Root")
        root = UsdSkel.Root.Define(stage, f"/{root_name}")
        stage.SetDefaultPrim(root.GetPrim())
        skel = UsdSkel.Skeleton.Define(stage, f"/{root_name}/Skel")
        skel.CreateJointsAttr(Vt.TokenArray(tokens))
        # one posed frame is the skeleton's rest; bindTransforms stay the bind pose, so skins show it
        rest = skeleton.rest_local if pose is None else pose
        skel.CreateRestTransformsAttr(Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(rest)))
        bind = _bind_transforms(skeleton, world_rest, parts, source)
        skel.CreateBindTransformsAttr(Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(bind)))
        binding = UsdSkel.BindingAPI.Apply(root.GetPrim())
        binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
        if local_frames is not None and len(local_frames) > 1:
            codes = np.arange(len(local_frames), dtype=np.float64) if codes is None else np.asarray(codes, float)
            anim = UsdSkel.Animation.Define(stage, skel.GetPath().AppendChild("Anim"))
            anim.CreateJointsAttr(Vt.TokenArray(tokens))
            t, q, s = require_trs(local_frames, source, "a SkelAnimation (translations, rotations, scales)")
            _require_fits(t, FLOAT32_MAX, "translation", "float3 translations (32-bit floats)", skeleton, source)
            _require_fits(s, HALF_MAX, "scale", "half3 scales (half precision)", skeleton, source)
            translations, rotations, scales = (anim.CreateTranslationsAttr(), anim.CreateRotationsAttr(),
                                               anim.CreateScalesAttr())
            for f, code in enumerate(codes):
                translations.Set(Vt.Vec3fArray.FromNumpy(t[f].astype(np.float32)), float(code))
                # Vt quaternion arrays hold (i, j, k, real): reorder from (w, x, y, z).
                rotations.Set(Vt.QuatfArray.FromNumpy(np.ascontiguousarray(transforms.xyzw_from_wxyz(q[f]),
                                                                           np.float32)), float(code))
                scales.Set(Vt.Vec3hArray.FromNumpy(np.ascontiguousarray(s[f], np.float16)), float(code))
            UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
            stage.SetStartTimeCode(float(codes[0]))
            stage.SetEndTimeCode(float(codes[-1]))
            stage.SetTimeCodesPerSecond(float(fps))
        taken = {"Skel"}                 # the skeleton's own prim, beside the meshes
        for k, part in enumerate(parts):
            name = unique_prim_name(part.name.rsplit("/", 1)[-1], taken, f"mesh{k}")
            mesh = define_mesh(stage, f"/{root_name}/{name}", part)
            points = np.asarray(part.positions, dtype=np.float32)
            if part.skinned:
                rest_world = points
                mb = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
                size = part.influences.shape[1]
                mb.CreateJointIndicesPrimvar(False, size).Set(
                    Vt.IntArray.FromNumpy(np.asarray(part.skin_joints)[part.influences].astype(np.int32).reshape(-1)))
                mb.CreateJointWeightsPrimvar(False, size).Set(
                    Vt.FloatArray.FromNumpy(np.asarray(part.weights, dtype=np.float32).reshape(-1)))
                if part.skinning_method == "dualQuaternion":
                    mb.CreateSkinningMethodAttr().Set("dualQuaternion")
            elif part.joint is None:                        # static: already in world space
                rest_world = points
            else:                                           # rigid: constant skinning onto its joint
                rest_world = points @ bind[part.joint][:3, :3].astype(np.float32) + bind[part.joint][3, :3]
                mb = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
                mb.CreateJointIndicesPrimvar(True, 1).Set(Vt.IntArray([int(part.joint)]))
                mb.CreateJointWeightsPrimvar(True, 1).Set(Vt.FloatArray([1.0]))
                mb.CreateGeomBindTransformAttr(Gf.Matrix4d(*bind[part.joint].ravel().tolist()))
            _require_rest_extent(rest_world, part.name, source)
            _set_extent(mesh, rest_world)


def write_meshes(path: str, meshes, *, up_axis: str = "y", meters_per_unit: float = 1.0,
                 suffix: str | None = None) -> None:
    """Posed meshes to ``path`` (``suffix`` says which USD file type for a
    path without one, such as ``-``)."""
    from pxr import Sdf, UsdGeom

    with new_stage(path, suffix) as stage:
        set_units(stage, up_axis, meters_per_unit)
        taken: set = set()               # under /fk: meshes from sources without prim paths
        for mesh in meshes:
            prim_path = Sdf.Path(mesh.path or "/fk/" + unique_prim_name(mesh.name, taken))
            for ancestor in reversed(prim_path.GetParentPath().GetPrefixes()):
                if not stage.GetPrimAtPath(ancestor):
                    UsdGeom.Xform.Define(stage, ancestor)
            _set_extent(define_mesh(stage, prim_path, mesh), mesh.positions)
        roots = list(stage.GetPseudoRoot().GetChildren())
        if roots:
            stage.SetDefaultPrim(roots[0])


def write_baked(path: str, meshes, posed, *, codes, time_codes_per_second: float, up_axis: str = "y",
                meters_per_unit: float = 1.0, suffix: str | None = None) -> None:
    """Every frame of posed meshes in one stage: each mesh's Mesh prim as
    ``write_meshes`` makes it, its points, normals and extent sampled at
    ``codes`` (frame f at ``codes[f]``; the defaults are frame 0's), the
    stage's start and end time codes the first and last of them."""
    from pxr import Sdf, UsdGeom, Vt

    with new_stage(path, suffix) as stage:
        set_units(stage, up_axis, meters_per_unit)
        stage.SetTimeCodesPerSecond(float(time_codes_per_second))
        stage.SetStartTimeCode(float(codes[0]))
        stage.SetEndTimeCode(float(codes[-1]))
        taken: set = set()
        for mesh, (positions, normals) in zip(meshes, posed):
            prim_path = Sdf.Path(mesh.path or "/fk/" + unique_prim_name(mesh.name, taken))
            for ancestor in reversed(prim_path.GetParentPath().GetPrefixes()):
                if not stage.GetPrimAtPath(ancestor):
                    UsdGeom.Xform.Define(stage, ancestor)
            prim = define_mesh(stage, prim_path, mesh.posed(positions[0], None if normals is None else normals[0]))
            points, extent = prim.GetPointsAttr(), prim.CreateExtentAttr()
            frames = np.asarray(positions, dtype=np.float32)
            low, high = frames.min(axis=1), frames.max(axis=1)             # (F, 3) each
            extent.Set(Vt.Vec3fArray.FromNumpy(np.stack([low[0], high[0]])))
            normal_attr = prim.GetNormalsAttr() if normals is not None and prim.GetNormalsAttr().HasAuthoredValue() \
                else None
            for f, code in enumerate(codes.tolist()):
                points.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(frames[f])), code)
                extent.Set(Vt.Vec3fArray.FromNumpy(np.stack([low[f], high[f]])), code)
                if normal_attr is not None:
                    normal_attr.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(normals[f], dtype=np.float32)), code)
        roots = list(stage.GetPseudoRoot().GetChildren())
        if roots:
            stage.SetDefaultPrim(roots[0])


def define_mesh(stage, path, mesh):
    """A Mesh prim at ``path`` holding ``mesh``'s points, faces (its polygons
    as authored, else its triangles) and normals: per vertex, or its corner
    normals as faceVarying; no subdivision."""
    from pxr import UsdGeom, Vt

    prim = UsdGeom.Mesh.Define(stage, path)
    counts, indices = mesh.face_lists()
    prim.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(mesh.positions, dtype=np.float32)))
    prim.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.asarray(counts, dtype=np.int32)))
    prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.asarray(indices, dtype=np.int32)))
    prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    if mesh.normals is not None:
        prim.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(mesh.normals, dtype=np.float32)))
        prim.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    elif mesh.corner_normals is not None and len(mesh.corner_normals) == len(indices):
        prim.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(mesh.corner_normals, dtype=np.float32)))
        prim.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying)
    return prim


def _require_rest_extent(rest_world: np.ndarray, name: str, source: str) -> None:
    """A rigid part's points sit in its joint's frame, but its extent is in
    world space, in float3: far from the origin it would be written as inf."""
    with np.errstate(invalid="ignore", over="ignore"):
        fits = np.isfinite(rest_world).all() and np.abs(rest_world).max(initial=0.0) <= FLOAT32_MAX
    if not fits:
        raise InputError(f"mesh {name!r}: its rest points in world space (the extent USD stores) are not finite "
                         "or overflow 32-bit floats", source)


def _set_extent(mesh, points) -> None:
    from pxr import Gf, Vt

    points = np.asarray(points, dtype=np.float32)
    mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, points.min(0))), Gf.Vec3f(*map(float, points.max(0)))]))


def _bind_pose(ibm: np.ndarray, name: str, source: str) -> np.ndarray:
    """A joint's bindTransform, the inverse of its inverse bind matrix:
    refused naming the joint when it has none (a collapsed axis skins in
    glTF, but USD stores the inverse), not a LinAlgError."""
    from .meshes import SINGULAR

    singular = np.linalg.svd(ibm, compute_uv=False)
    if not singular[-1] > singular[0] * SINGULAR:
        raise InputError(f"joint {name!r}: its inverse bind matrix is singular, so USD's bindTransforms "
                         "(its inverse) cannot hold it", source)
    return np.linalg.inv(ibm)


def _bind_transforms(skeleton, world_rest, parts, source) -> np.ndarray:
    """The skeleton's bindTransforms: the skinned parts' bind poses (the
    inverses of their inverse bind matrices) where they have one, else the
    rest pose. Parts that disagree about a joint cannot share one skeleton."""
    from ...errors import InputError

    bind = np.array(world_rest, dtype=np.float64)
    claimed: dict[int, np.ndarray] = {}
    for part in parts:
        if not part.skinned:
            continue
        for joint, ibm in zip(np.asarray(part.skin_joints).tolist(), part.inverse_bind):
            pose = _bind_pose(ibm, skeleton.names[joint], source)
            if joint in claimed and not np.allclose(claimed[joint], pose, atol=1e-6 * max(1, np.abs(pose).max())):
                raise InputError(f"two skinned meshes bind joint {skeleton.names[joint]!r} in different poses; "
                                 "one USD skeleton cannot hold both", source)
            claimed[joint] = pose
            bind[joint] = pose
    return bind
