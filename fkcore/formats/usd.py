"""USD reader (UsdSkel): one Skeleton of the stage becomes the skeleton.

usd-core reads the stage; every number fk reports is computed by fkcore
(UsdSkel's own queries are the tests' oracle, never used here).

* ``skeleton=`` picks a Skeleton prim by path; a stage with several needs it.
* Joints come from the ``joints`` attribute (paths: a joint's parent is its
  path's parent). A joint's name is its full joint path (names alone are not
  unique in UsdSkel); the table's ``short_name`` column holds the last path
  element, and angle sets may use it where it is unique.
* Rest local transforms are ``restTransforms``; ``bindTransforms`` (world
  space) are kept for skinning. The Skeleton prim's own world transform (its
  xform ops and its ancestors') is folded into the roots, so world space is
  the stage's world space.
* The SkelAnimation bound by ``skel:animationSource`` (on the Skeleton or an
  ancestor) becomes an ``Animation`` over time codes: its own joint order is
  mapped onto the skeleton's, joints it does not animate keep their rest
  transforms, and all samples are read once into arrays. Values between
  samples interpolate as the stage says: linearly (rotations by slerp) or
  held. USD quaternions (real, imaginary) become (w, x, y, z) here.
* Composition arcs (sublayers, references, payloads) and other assets must
  lie in the input's folder unless ``allow_external_assets``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..animation import Animation, Track
from ..errors import InputError
from ..scene import Scene
from ..skeleton import Channels, JointSpec, Skeleton

USD_CHANNELS = Channels(rotate="ypr")
# Scalar storage of USD value types: interpolated values are rounded to it.
_SCALAR_TYPES = {"float3": np.float32, "quatf": np.float32, "half3": np.float16, "quath": np.float16,
                 "double3": None, "quatd": None}
SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def read(path, *, skeleton=None, allow_external_assets: bool = False, **_options) -> Scene:
    from pxr import Tf, Usd, UsdGeom, UsdSkel

    source = str(path)
    p = Path(path)
    if not p.is_file():
        raise InputError("no such file" if not p.exists() else "is not a file", source)
    _check_dependencies(p, source, allow_external_assets)
    try:
        stage = Usd.Stage.Open(str(p), Usd.Stage.LoadAll)
    except Tf.ErrorException as err:
        raise InputError(f"not a USD file, or a broken one: {_first_line(err)}", source) from None
    if stage is None:
        raise InputError("not a USD file", source)
    skel_prim = _choose_skeleton(stage, skeleton, source)
    skel = UsdSkel.Skeleton(skel_prim)
    where = f"skeleton {skel_prim.GetPath()}"
    joints = [str(j) for j in (skel.GetJointsAttr().Get() or [])]
    if not joints:
        raise InputError(f"{where} has no joints", source)
    parents = _joint_parents(joints, where, source)
    rest = _matrices(skel.GetRestTransformsAttr().Get(), len(joints), f"{where}: restTransforms", source)
    bind_attr = skel.GetBindTransformsAttr().Get()
    bind = _matrices(bind_attr, len(joints), f"{where}: bindTransforms", source) if bind_attr else None
    time = Usd.TimeCode.Default()
    skel_to_world = np.array(UsdGeom.Xformable(skel_prim).ComputeLocalToWorldTransform(time), dtype=np.float64)
    short = [j.rsplit("/", 1)[-1] for j in joints]
    specs = []
    for i, joint in enumerate(joints):
        local = rest[i] @ skel_to_world if parents[i] < 0 else rest[i]
        specs.append(JointSpec(name=joint, parent=None if parents[i] < 0 else joints[parents[i]],
                               rest_local=local, channels=USD_CHANNELS, attributes={"short_name": short[i]}))
    sk = Skeleton.from_joints(specs, source)
    counts = {}
    for name in short:
        counts[name] = counts.get(name, 0) + 1
    sk.aliases = {name: sk.index[joints[i]] for i, name in enumerate(short) if counts[name] == 1 and name not in sk.index}
    animations, default_times, blend_tracks = [], None, {}
    anim_prim = _animation_source(skel_prim)
    if anim_prim is not None:
        blend_tracks = _blend_shape_tracks(stage, anim_prim, source)
        animation = _animation(stage, anim_prim, skel_prim, joints, rest, parents, skel_to_world, source)
        animations.append(animation)
        start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
        if stage.HasAuthoredTimeCodeRange():
            default_times = np.arange(start, end + 0.5)
        else:
            default_times = np.unique(np.concatenate([tr.times for tr in animation.tracks])) if animation.tracks else None
    up = UsdGeom.GetStageUpAxis(stage)
    return Scene(skeleton=sk, source=source, format="usd", name=str(skel_prim.GetPath()),
                 length_unit=_length_unit(UsdGeom.GetStageMetersPerUnit(stage)), up_axis=str(up).lower(),
                 animations=animations, default_times=default_times,
                 metadata={"stage": stage, "skeleton_prim": skel_prim, "bind": bind,
                           "meters_per_unit": UsdGeom.GetStageMetersPerUnit(stage),
                           "blend_shape_tracks": blend_tracks,
                           "skel_to_world": skel_to_world, "time_codes_per_second": stage.GetTimeCodesPerSecond()})


def _first_line(err) -> str:
    text = str(err).strip().splitlines()
    return text[-1].strip(" -") if text else "unreadable"


def _check_dependencies(path: Path, source: str, allow_external: bool) -> None:
    """Refuse composition arcs (sublayers, references, payloads) to layers
    outside the input's folder unless allowed; checked layer by layer before
    the stage composes, so nothing outside is read."""
    if allow_external or path.suffix.lower() == ".usdz":
        return
    from pxr import Sdf, Tf

    folder = path.resolve().parent
    pending, seen = [str(path)], set()
    while pending:
        layer_path = pending.pop()
        if layer_path in seen:
            continue
        seen.add(layer_path)
        try:
            layer = Sdf.Layer.FindOrOpen(layer_path)
        except Tf.ErrorException as err:
            raise InputError(f"not a USD file, or a broken one: {_first_line(err)}", source) from None
        if layer is None:
            raise InputError(f"refers to {layer_path!r}, which cannot be opened", source)
        for dep in layer.GetCompositionAssetDependencies():
            if not dep or not layer.realPath:
                continue
            resolved = Path(Sdf.ComputeAssetPathRelativeToLayer(layer, dep)).resolve()
            if folder != resolved.parent and folder not in resolved.parents:
                raise InputError(f"refers to {dep!r}, outside the input's folder "
                                 "(--allow-external-assets to allow)", source)
            if not resolved.exists():
                raise InputError(f"refers to {dep!r}, which does not exist", source)
            pending.append(str(resolved))


def _choose_skeleton(stage, wanted, source):
    from pxr import Sdf, UsdSkel

    skeletons = [p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)]
    if wanted is not None:
        prim = stage.GetPrimAtPath(Sdf.Path(str(wanted))) if Sdf.Path.IsValidPathString(str(wanted)) else None
        if not prim or not prim.IsA(UsdSkel.Skeleton):
            listed = ", ".join(str(p.GetPath()) for p in skeletons) or "none"
            raise InputError(f"no Skeleton at {wanted!r} (skeletons: {listed})", source)
        return prim
    if not skeletons:
        raise InputError("has no UsdSkel Skeleton", source)
    if len(skeletons) > 1:
        listed = ", ".join(str(p.GetPath()) for p in skeletons)
        raise InputError(f"has {len(skeletons)} skeletons ({listed}): pick one with --skeleton", source)
    return skeletons[0]


def _joint_parents(joints: list[str], where: str, source: str) -> list[int]:
    index = {}
    parents = []
    for i, joint in enumerate(joints):
        if joint in index:
            raise InputError(f"{where}: joint {joint!r} is listed twice", source)
        parent = joint.rsplit("/", 1)[0] if "/" in joint else None
        if parent is not None and parent not in index:
            if parent in joints:
                raise InputError(f"{where}: joint {joint!r} comes before its parent {parent!r}", source)
            raise InputError(f"{where}: joint {joint!r} has no parent joint {parent!r}", source)
        index[joint] = i
        parents.append(-1 if parent is None else index[parent])
    return parents


def _matrices(value, count: int, what: str, source: str) -> np.ndarray:
    if value is None:
        raise InputError(f"{what} is missing", source)
    arr = np.array(value, dtype=np.float64)
    if arr.shape != (count, 4, 4):
        raise InputError(f"{what} holds {len(value)} matrices for {count} joints", source)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{what} holds non-finite numbers", source)
    return arr


def _animation_source(skel_prim):
    from pxr import UsdSkel

    prim = skel_prim
    while prim and not prim.IsPseudoRoot():
        if prim.HasAPI(UsdSkel.BindingAPI) or prim.HasRelationship("skel:animationSource"):
            rel = prim.GetRelationship("skel:animationSource")
            if rel and rel.GetTargets():
                target = prim.GetStage().GetPrimAtPath(rel.GetTargets()[0])
                if target and target.IsA(UsdSkel.Animation):
                    return target
        prim = prim.GetParent()
    return None


def _animation(stage, prim, skel_prim, joints, rest, parents, skel_to_world, source) -> Animation:
    from pxr import Usd, UsdSkel

    anim = UsdSkel.Animation(prim)
    where = f"animation {prim.GetPath()}"
    anim_joints = [str(j) for j in (anim.GetJointsAttr().Get() or [])]
    index = {j: i for i, j in enumerate(joints)}
    unknown = [j for j in anim_joints if j not in index]
    if unknown:
        raise InputError(f"{where}: joint {unknown[0]!r} is not in the skeleton", source)
    targets = [index[j] for j in anim_joints]
    held = stage.GetInterpolationType() == Usd.InterpolationTypeHeld
    interpolation = "STEP" if held else "LINEAR"
    tracks = []
    for path, attr, width in (("translation", anim.GetTranslationsAttr(), 3),
                              ("rotation", anim.GetRotationsAttr(), 4),
                              ("scale", anim.GetScalesAttr(), 3)):
        if not attr or not attr.HasAuthoredValue():
            continue
        samples = attr.GetTimeSamples()
        times = np.array(samples if samples else [0.0], dtype=np.float64)
        # An AttributeQuery resolves the attribute once, not at every Get
        # (a third faster over a thousand samples); the samples are viewed
        # as they are stored and converted to float64 in one pass.
        query = Usd.AttributeQuery(attr)
        values = [query.Get(t) for t in samples] if samples else [attr.Get()]
        arrays = [np.asarray(v) for v in values]
        if any(a.shape != (len(anim_joints), width) for a in arrays):
            t, a = next((t, a) for t, a in zip(times, arrays) if a.shape != (len(anim_joints), width))
            raise InputError(f"{where}: {path}s at time {t:g} hold {len(a) if a.ndim else 0} values for "
                             f"{len(anim_joints)} joints", source)
        data = np.stack(arrays).astype(np.float64)             # (K, n_anim, width)
        if path == "rotation":
            data = data[..., [3, 0, 1, 2]]   # Vt quaternion arrays convert as (i, j, k, real)
        if not np.all(np.isfinite(data)):
            raise InputError(f"{where}: {path}s hold non-finite numbers", source)
        storage = _SCALAR_TYPES.get(str(attr.GetTypeName()).removesuffix("[]"))
        # One track for all the animation's joints: sampled in one pass.
        tracks.append(Track(np.array(targets), path, times, data, interpolation if len(times) > 1 else "STEP",
                            normalize=False, value_dtype=storage))
    animation = Animation(prim.GetName(), tracks, _rest_components(rest))
    # Roots carry the skeleton prim's world transform, which may itself be
    # animated (see read()).
    animation.rest_local = rest
    animation.roots = [j for j, p in enumerate(parents) if p < 0]
    animation.roots_to_world = _to_world_sampler(skel_prim, skel_to_world)
    return animation


def _blend_shape_tracks(stage, prim, source) -> dict:
    """{blend shape name: Track of its weight} from a SkelAnimation."""
    from pxr import Usd, UsdSkel

    anim = UsdSkel.Animation(prim)
    names = [str(n) for n in anim.GetBlendShapesAttr().Get() or []]
    attr = anim.GetBlendShapeWeightsAttr()
    if not names or not attr or not attr.HasAuthoredValue():
        return {}
    samples = attr.GetTimeSamples()
    times = np.array(samples if samples else [0.0], dtype=np.float64)
    values = np.array([np.array(attr.Get(t) if samples else attr.Get(), dtype=np.float64) for t in
                       (samples or [None])])
    if values.ndim != 2 or values.shape[1] != len(names):
        raise InputError(f"animation {prim.GetPath()}: blendShapeWeights do not hold one weight per blend shape",
                         source)
    held = stage.GetInterpolationType() == Usd.InterpolationTypeHeld
    kind = "STEP" if held or len(times) == 1 else "LINEAR"
    return {name: Track(-1, "weights", times, values[:, [b]], kind, value_dtype=np.float32)
            for b, name in enumerate(names)}


def _to_world_sampler(skel_prim, at_default: np.ndarray):
    """times -> (F, 4, 4): the skeleton prim's local-to-world matrix; None
    when that is the identity at every time (nothing to fold into the roots)."""
    from pxr import UsdGeom

    varying = False
    prim = skel_prim
    while prim and not prim.IsPseudoRoot():
        xformable = UsdGeom.Xformable(prim)
        if xformable and xformable.TransformMightBeTimeVarying():
            varying = True
            break
        prim = prim.GetParent()
    if not varying and np.array_equal(at_default, np.eye(4)):
        return None
    xformable = UsdGeom.Xformable(skel_prim)

    def sample(times):
        if not varying:
            return np.broadcast_to(at_default, (len(times), 4, 4))
        return np.array([np.array(xformable.ComputeLocalToWorldTransform(float(t))) for t in times])

    return sample


def _rest_components(rest: np.ndarray):
    """Translation, rotation (w, x, y, z) and scale of each rest transform,
    for the components an animation leaves unanimated."""
    from .. import transforms

    t = rest[:, 3, :3].copy()
    s = np.linalg.norm(rest[:, :3, :3], axis=2)
    q = transforms.quat_wxyz_from_matrix(rest)
    return t, q, s


def _length_unit(meters_per_unit: float) -> str:
    named = {1.0: "m", 0.01: "cm", 0.001: "mm", 0.0254: "in", 0.3048: "ft"}
    for value, name in named.items():
        if abs(meters_per_unit - value) < 1e-12:
            return name
    return f"{meters_per_unit:g} m"


def describe(scene: Scene) -> dict:
    """What ``fk info`` reports for a stage: skeletons, animation, skinned meshes."""
    from pxr import UsdGeom, UsdSkel

    stage = scene.metadata["stage"]
    chosen = scene.metadata["skeleton_prim"]
    skeletons = []
    for prim in stage.Traverse():
        if prim.IsA(UsdSkel.Skeleton):
            skeletons.append({"path": str(prim.GetPath()), "joints": len(UsdSkel.Skeleton(prim).GetJointsAttr().Get() or []),
                              "chosen": prim == chosen})
    animations = []
    anim_prim = _animation_source(chosen)
    if anim_prim is not None:
        anim = UsdSkel.Animation(anim_prim)
        channels = [name for name, attr in (("translations", anim.GetTranslationsAttr()),
                                            ("rotations", anim.GetRotationsAttr()),
                                            ("scales", anim.GetScalesAttr()),
                                            ("blendShapeWeights", anim.GetBlendShapeWeightsAttr()))
                    if attr and attr.HasAuthoredValue()]
        a = scene.animations[0]
        animations.append({"path": str(anim_prim.GetPath()), "joints": len(anim.GetJointsAttr().Get() or []),
                           "channels": channels, "start": a.start, "end": a.end})
    meshes = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh) or not prim.HasAPI(UsdSkel.BindingAPI):
            continue
        binding = UsdSkel.BindingAPI(prim)
        skel = binding.GetInheritedSkeleton()
        indices = binding.GetJointIndicesPrimvar()
        meshes.append({
            "path": str(prim.GetPath()),
            "skeleton": str(skel.GetPrim().GetPath()) if skel else None,
            "points": len(UsdGeom.Mesh(prim).GetPointsAttr().Get() or []),
            "influences_per_point": indices.GetElementSize() if indices else 0,
            "interpolation": str(indices.GetInterpolation()) if indices else None,
            "skinning_method": str(binding.GetSkinningMethodAttr().Get() or "classicLinear"),
            "blend_shapes": len(binding.GetBlendShapesAttr().Get() or []),
        })
    return {"skeletons": skeletons, "skel_animations": animations, "skinned_meshes": meshes,
            "time_codes_per_second": scene.metadata["time_codes_per_second"]}
