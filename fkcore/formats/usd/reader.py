"""USD reader (UsdSkel): the stage's Skeletons become the skeleton.

usd-core reads the stage; every number fk reports is computed by fkcore
(UsdSkel's own queries are the tests' oracle, never used here).

* ``skeleton=`` picks a Skeleton prim by path; without it every Skeleton of
  the stage is read, as UsdSkel's BakeSkinning poses them all: one skeleton
  of their joints in stage order, each skeleton's roots a root of it.
* Joints come from the ``joints`` attribute (paths: a joint's parent is its
  path's parent). A joint's name is its full joint path (names alone are not
  unique in UsdSkel); with several skeletons, ``<Skeleton prim path>:<joint
  path>`` (``:`` is in no prim path), and its ``skeleton`` attribute (a
  table column) names the prim. The ``short_name`` column holds the last
  path element, and angle sets may use it (and, with several skeletons,
  the joint path) where it is unique on the stage.
* Rest local transforms are ``restTransforms``; ``bindTransforms`` (world
  space) are kept for skinning. The Skeleton prim's own world transform (its
  xform ops and its ancestors') is folded into the roots, so world space is
  the stage's world space.
* The SkelAnimation bound by ``skel:animationSource`` (on each Skeleton or
  an ancestor) becomes part of one ``Animation`` over time codes (each
  skeleton's roots carry its own world transform): its own joint order is
  mapped onto the skeleton's, joints it does not animate keep their rest
  transforms, and samples are read when first sampled (``samples``). Values between
  samples interpolate as the stage says: linearly (rotations by slerp) or
  held. USD quaternions (real, imaginary) become (w, x, y, z) here.
* Composition arcs (sublayers, references, payloads) and other assets must
  lie in the input's folder unless ``allow_external_assets``.
"""

from __future__ import annotations

import functools
import math
import os
import posixpath
import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ... import diagnostics, limits
from ...animation import Track
from ...arrays import sorted_unique
from ...errors import InputError, InputWarning
from ...files import checked_file
from ...scene import METERS_PER_UNIT, Scene
from ...skeleton import Channels, JointSpec, Skeleton
from .animation import UsdAnimation
from .samples import SampleReader, UsdTrack, time_samples
from .state import UsdSkeleton, UsdState

USD_CHANNELS = Channels(rotate="ypr")
# Scalar storage of USD value types: interpolated values are rounded to it.
_SCALAR_TYPES = {"float3": np.float32, "quatf": np.float32, "half3": np.float16, "quath": np.float16,
                 "double3": None, "quatd": None}


def read(path, *, skeleton=None, allow_external_assets: bool = False, usdskel_bindings: bool = False,
         **_options) -> Scene:
    source = str(path)
    # USD's own warnings go to descriptor 2; fk says what matters in one line.
    with diagnostics.library_output():
        stage = open_stage(path, source, allow_external_assets)
        try:
            return _read_stage(stage, skeleton, source, usdskel_bindings)
        except UnicodeDecodeError as err:       # a name or string of a binary layer that is not UTF-8
            raise InputError(f"holds a name or string that is not UTF-8 text ({_cut(err)}); USD's text is UTF-8",
                             source) from None


def open_stage(path, source: str, allow_external_assets: bool = False):
    """The composed stage of ``path``, after every layer it would read was
    checked (inside the input's folder unless allowed, a regular file within
    the size limit) and recorded as an input; or an InputError."""
    from pxr import Tf, Usd

    p = Path(path)
    checked_file(p, "the stage", source)
    # The checked layers stay open so that the stage composes from them,
    # not from files read again after the check.
    layers, files = _checked_layers(p, source, allow_external_assets)
    try:
        stage = Usd.Stage.Open(str(p), Usd.Stage.LoadAll)
    except Tf.ErrorException as err:
        raise InputError(f"not a USD file, or a broken one: {_tf_message(err)}", source) from None
    if stage is None:
        raise InputError("not a USD file", source)
    _check_used_layers(stage, files, source)
    del layers
    return stage


def _read_stage(stage, wanted, source: str, usdskel_bindings: bool = False) -> Scene:
    from pxr import UsdGeom

    prims = _choose_skeletons(stage, wanted, source)
    reads = []
    for prim in prims:
        # among several, a Skeleton without joints is left out (a warning)
        read = _read_skeleton(prim, source, allow_empty=len(prims) > 1)
        if read is not None:
            reads.append(read)
    if not reads:
        raise InputError(f"has {len(prims)} skeletons ({', '.join(str(p.GetPath()) for p in prims)}), none with joints",
                         source)
    several = len(reads) > 1
    meters_per_unit = _positive_number(UsdGeom.GetStageMetersPerUnit(stage), "metersPerUnit", source)
    codes_per_second = _positive_number(stage.GetTimeCodesPerSecond(), "timeCodesPerSecond", source)
    sk, skeletons = _merged_skeleton(reads, several, source)
    animations, default_times = [], None
    animation = _stage_animation(stage, reads, skeletons, source, usdskel_bindings)
    if animation is not None:
        animations.append(animation)
        if stage.HasAuthoredTimeCodeRange():
            default_times = _time_code_range(stage, source)
        else:
            default_times = sorted_unique(np.concatenate([tr.times for tr in animation.tracks])) if animation.tracks else None
    up = str(UsdGeom.GetStageUpAxis(stage)).lower()
    if up not in ("y", "z"):
        raise InputError(f"upAxis is {up!r}; UsdGeom allows Y or Z", source)
    return Scene(skeleton=sk, source=source, format="usd", name=None if several else str(reads[0].prim.GetPath()),
                 length_unit=_length_unit(meters_per_unit), up_axis=up,
                 animations=animations, default_times=default_times, times_per_second=codes_per_second,
                 meters_per_unit=meters_per_unit,
                 state=UsdState(stage=stage, skeletons=skeletons, time_codes_per_second=codes_per_second))


@dataclass
class _SkeletonRead:
    """One Skeleton prim's joints and transforms, checked, in its own order."""

    prim: object
    joints: list
    parents: list                  # indices in joints, -1 for roots
    rest: np.ndarray               # restTransforms (J, 4, 4)
    bind: np.ndarray | None        # bindTransforms (J, 4, 4)
    skel_to_world: np.ndarray      # the prim's world transform at the default time


def _read_skeleton(skel_prim, source: str, allow_empty: bool = False) -> _SkeletonRead | None:
    """A Skeleton prim's joints; one without joints is an error, or (with
    ``allow_empty``, when the stage has others) left out with a warning."""
    import warnings

    from pxr import Usd, UsdGeom, UsdSkel

    skel = UsdSkel.Skeleton(skel_prim)
    where = f"skeleton {skel_prim.GetPath()}"
    joints = _tokens(skel.GetJointsAttr(), f"{where}: joints", source)
    if not joints:
        if allow_empty:
            warnings.warn(InputWarning(f"{where} has no joints: left out", source), stacklevel=3)
            return None
        raise InputError(f"{where} has no joints", source)
    limits.check("elements", len(joints), f"{where}: joints", source)
    parents = _joint_parents(joints, where, source)
    rest = _matrices(skel.GetRestTransformsAttr().Get(), len(joints), f"{where}: restTransforms", source)
    bind_attr = skel.GetBindTransformsAttr().Get()
    bind = _matrices(bind_attr, len(joints), f"{where}: bindTransforms", source) if bind_attr else None
    time = Usd.TimeCode.Default()
    skel_to_world = np.array(UsdGeom.Xformable(skel_prim).ComputeLocalToWorldTransform(time), dtype=np.float64)
    if not np.all(np.isfinite(skel_to_world)):
        raise InputError(f"{where}: its world transform (xformOps of it or its ancestors) is not finite", source)
    return _SkeletonRead(skel_prim, joints, parents, rest, bind, skel_to_world)


def _merged_skeleton(reads: list, several: bool, source: str) -> tuple[Skeleton, list]:
    """One Skeleton of every skeleton read, joints in stage order; with
    several, a joint's name is ``<Skeleton prim path>:<joint path>`` and its
    ``skeleton`` attribute names the prim. Returns it and the UsdSkeletons."""
    specs, skeletons, first = [], [], 0
    for read in reads:
        prefix = f"{read.prim.GetPath()}:" if several else ""
        names = [prefix + j for j in read.joints]
        for i, joint in enumerate(read.joints):
            root = read.parents[i] < 0
            attributes = {"short_name": joint.rsplit("/", 1)[-1]}
            if several:
                attributes["skeleton"] = str(read.prim.GetPath())
            specs.append(JointSpec(name=names[i], parent=None if root else names[read.parents[i]],
                                   rest_local=read.rest[i] @ read.skel_to_world if root else read.rest[i],
                                   channels=USD_CHANNELS, attributes=attributes))
        skeletons.append(UsdSkeleton(prim=read.prim, joints=read.joints, first=first, bind=read.bind,
                                     skel_to_world=read.skel_to_world,
                                     to_world=_to_world_sampler(read.prim, read.skel_to_world, source)))
        first += len(read.joints)
    limits.check("elements", len(specs), "joints of all skeletons", source)
    sk = Skeleton.from_joints(specs, source)
    # Short names (the last path element), and with several skeletons joint
    # paths, name a joint too where they are unique on the stage.
    def nicknames(joint):
        short = joint.rsplit("/", 1)[-1]
        return {short, joint} if several else {short}

    counts = Counter(name for read in reads for joint in read.joints for name in nicknames(joint))
    aliases, ambiguous = {}, {}
    for read, skel in zip(reads, skeletons):
        for i, joint in enumerate(read.joints):
            for name in sorted(nicknames(joint)):
                if name in sk.index:
                    continue
                if counts[name] == 1:
                    aliases[name] = skel.first + i
                else:
                    ambiguous.setdefault(name, []).append(skel.first + i)
    sk.aliases = aliases
    sk.ambiguous = {name: tuple(joints) for name, joints in ambiguous.items()}
    return sk, skeletons


def _stage_animation(stage, reads, skeletons, source, usdskel_bindings) -> UsdAnimation | None:
    """Every skeleton's SkelAnimation as one animation of the merged
    skeleton (None when none has one); each skeleton's UsdSkeleton records
    its animation prim, span and how to read its blend shape weights (when
    a mesh needs them)."""
    tracks, names = [], []
    for read, skel in zip(reads, skeletons):
        anim_prim = _animation_source(read.prim, source, usdskel_bindings)
        if anim_prim is None:
            continue
        skel.animation_prim = anim_prim
        skel.read_blend_shapes = functools.partial(_blend_shape_tracks, stage, anim_prim, source)
        own = _animation_tracks(stage, anim_prim, read.joints, source, skel.first, str(read.prim.GetPath()))
        if own:
            skel.animation_span = (float(min(tr.times[0] for tr in own)), float(max(tr.times[-1] for tr in own)))
        else:
            skel.animation_span = (0.0, 0.0)
        tracks += own
        names.append(anim_prim.GetName())
    if not names:
        return None
    roots = [(skel, [skel.first + j for j, p in enumerate(read.parents) if p < 0]) for read, skel in zip(reads, skeletons)]
    rest = np.concatenate([read.rest for read in reads])
    return UsdAnimation(", ".join(names), tracks, rest,
                        [(joints, skel.to_world) for skel, joints in roots if skel.to_world is not None])


def _positive_number(value, what: str, source: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{what} is {value:g}; it must be a positive number", source)
    return value


def _time_code_range(stage, source: str) -> np.ndarray:
    """Every time code from the stage's start to its end, checked against
    the frame limit before it is allocated (an end of 1e7 is a small file)."""
    start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    if not (math.isfinite(start) and math.isfinite(end)):
        raise InputError(f"startTimeCode {start:g} and endTimeCode {end:g} must be finite", source)
    if end < start:
        raise InputError(f"endTimeCode {end:g} is before startTimeCode {start:g}", source)
    span = end - start                   # inf from -1e308 to 1e308: over any limit
    if not math.isfinite(span):
        raise InputError(f"time codes {start:g} to {end:g}: more than fk's limit of {limits.LIMITS.frames:,} frames "
                         f"({limits.OPTIONS['frames']} raises it)", source)
    count = math.floor(span + 0.5) + 1
    limits.check("frames", count, f"time codes {start:g} to {end:g}", source)
    return start + np.arange(count, dtype=np.float64)


# -- which files a stage reads ---------------------------------------------------------

def _checked_layers(path: Path, source: str, allow_external: bool) -> tuple[list, set]:
    """Open every layer the stage will read, one by one before it composes,
    and check each asset path it names: sublayers, references and payloads
    (in variants too) and value clips, in any container (usda, usdc, usdz,
    packages nested in packages). Returns the open layers and the files
    checked (resolved paths)."""
    from pxr import Sdf

    folder = path.resolve().parent
    layers, files, seen = [], set(), set()
    pending = [str(path)]
    while pending:
        identifier = pending.pop()
        if identifier in seen:
            continue
        seen.add(identifier)
        layer = _open_layer(identifier, source)
        layers.append(layer)
        files.add(_layer_file(layer.realPath or identifier))
        for dep, opens in _asset_paths(layer):
            anchored = Sdf.ComputeAssetPathRelativeToLayer(layer, dep)
            target = _check_asset(anchored, dep, folder, source, allow_external, must_exist=opens is not None)
            files.add(target)
            if opens:
                pending.append(anchored)
    return layers, files


def _tf_message(err) -> str:
    """``diagnostics.tf_error_message``, or what can be said when USD's
    message itself cannot be read (it quotes bytes that are not UTF-8)."""
    try:
        return diagnostics.tf_error_message(err)
    except UnicodeDecodeError:
        return "it holds text that is not UTF-8 (USD's text is UTF-8)"


def _cut(err: UnicodeDecodeError) -> str:
    return f"byte {err.object[err.start:err.start + 1]!r}" if isinstance(err.object, bytes) else "a byte"


def _check_text_layer(identifier: str, source: str) -> None:
    """A .usda layer on disk must be UTF-8 text: a byte that is not (in a
    comment, a doc string, a joint token) is refused naming the layer, its
    line and column. USD itself fails with a message Python cannot decode."""
    path = Path(identifier)
    try:
        if not path.is_file():
            return                       # a layer inside a package, or an anonymous one
        with open(path, "rb") as stream:
            if stream.read(5) != b"#usda":
                return
            data = b"#usda" + stream.read()
    except OSError:
        return                           # USD says what is wrong with it
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        column = err.start - (data.rfind(b"\n", 0, err.start) + 1) + 1
        layer = "" if _same_file(path, source) else f"layer {identifier!r}: "
        raise InputError(f"{layer}not UTF-8 text at line {line}, column {column} (byte {err.start}: "
                         f"{data[err.start:err.start + 1]!r}); USD text layers are UTF-8", source) from None


def _same_file(path: Path, source: str) -> bool:
    try:
        return path.resolve() == Path(source).resolve()
    except (OSError, ValueError):
        return False


def _open_layer(identifier: str, source: str):
    from pxr import Sdf, Tf

    _check_text_layer(identifier, source)
    try:
        layer = Sdf.Layer.FindOrOpen(identifier)
    except Tf.ErrorException as err:
        raise InputError(f"not a USD file, or a broken one: {_tf_message(err)}", source) from None
    if layer is None:
        raise InputError(f"refers to {identifier!r}, which cannot be opened as a USD layer", source)
    return layer


def _asset_paths(layer):
    """(asset path, opens?) for every path in ``layer`` that makes USD read
    a file: composition arcs (opens: True, walked in turn), value clips'
    assets and manifests (True: opened when values are read), and clip
    templates (None: only their folder is known)."""
    from pxr import Sdf

    for dep in layer.GetCompositionAssetDependencies():
        if dep:
            yield dep, True
    specs = []
    layer.Traverse(Sdf.Path.absoluteRootPath,
                   lambda p: specs.append(p) if p.IsPrimPath() or p.IsPrimVariantSelectionPath() else None)
    for spec_path in specs:
        spec = layer.GetPrimAtPath(spec_path)
        if spec is None:
            continue
        if spec.HasInfo("clips"):
            for clip_set in (spec.GetInfo("clips") or {}).values():
                yield from _clip_asset_paths(clip_set)


def _clip_asset_paths(clip_set):
    if not isinstance(clip_set, dict):
        return
    for asset in clip_set.get("assetPaths") or []:
        path = getattr(asset, "path", str(asset))
        if path:
            yield path, True
    manifest = clip_set.get("manifestAssetPath")
    if manifest is not None and getattr(manifest, "path", str(manifest)):
        yield getattr(manifest, "path", str(manifest)), True
    template = clip_set.get("templateAssetPath")
    if template:
        yield str(template), None


def _layer_file(identifier: str) -> str:
    """The file on disk behind a layer identifier (a package's own file for
    ``pkg.usdz[inner.usda]``)."""
    from pxr import Ar, Sdf

    path, _ = Sdf.Layer.SplitIdentifier(identifier)
    while Ar.IsPackageRelativePath(path):
        path, _ = Ar.SplitPackageRelativePathOuter(path)
    return str(Path(path).resolve())


def _check_asset(anchored: str, authored: str, folder: Path, source: str, allow_external: bool,
                 must_exist: bool) -> str:
    """The resolved file ``anchored`` names, if fk may let USD read it: inside
    ``folder`` (symlinks followed) unless allowed, inside its package for
    package paths, a regular file within the size limit. Else InputError."""
    from pxr import Ar, Sdf

    path, _ = Sdf.Layer.SplitIdentifier(anchored)
    while Ar.IsPackageRelativePath(path):
        path, inner = Ar.SplitPackageRelativePathOuter(path)
        _check_inside_package(inner, authored, source)
    if not os.path.isabs(path):
        raise InputError(f"refers to {authored!r}, which is not a file path fk can check", source)
    resolved = Path(path).resolve()
    if not allow_external and folder != resolved.parent and folder not in resolved.parents:
        raise InputError(f"refers to {authored!r}, outside the input's folder "
                         "(--allow-external-assets to allow)", source)
    if not must_exist:
        return str(resolved)
    if not resolved.exists():
        raise InputError(f"refers to {authored!r}, which does not exist", source)
    if not resolved.is_file():
        raise InputError(f"refers to {authored!r}, which is not a regular file", source)
    checked_file(resolved, f"layer {authored!r}", source)
    return str(resolved)


def _check_inside_package(inner: str, authored: str, source: str) -> None:
    """Each level of a package-relative path stays inside its package."""
    from pxr import Ar

    while inner:
        head, rest = (Ar.SplitPackageRelativePathOuter(inner) if Ar.IsPackageRelativePath(inner) else (inner, ""))
        normal = posixpath.normpath(head.replace("\\", "/"))
        if head.startswith("/") or normal == ".." or normal.startswith("../"):
            raise InputError(f"refers to {authored!r}, outside its package", source)
        inner = rest


def _check_used_layers(stage, files: set, source: str) -> None:
    """Every layer the composed stage uses was checked above (a second
    look: an arc the walk missed is refused, not used)."""
    for layer in stage.GetUsedLayers():
        if layer.anonymous or not layer.realPath:
            continue
        if _layer_file(layer.realPath) not in files:
            raise InputError(f"uses layer {layer.identifier!r}, which fk did not check", source)


def _choose_skeletons(stage, wanted, source) -> list:
    """The Skeleton prims to read: the one at ``wanted``, else every one of the stage, in stage order."""
    from pxr import Sdf, UsdSkel

    skeletons = [p for p in stage_prims(stage) if p.IsA(UsdSkel.Skeleton)]
    if wanted is not None:
        prim = stage.GetPrimAtPath(Sdf.Path(str(wanted))) if Sdf.Path.IsValidPathString(str(wanted)) else None
        if not prim or not prim.IsA(UsdSkel.Skeleton):
            listed = ", ".join(str(p.GetPath()) for p in skeletons) or "none"
            raise InputError(f"no Skeleton at {wanted!r} (skeletons: {listed})", source)
        return [prim]
    if not skeletons:
        raise InputError("has no UsdSkel Skeleton", source)
    return skeletons


def stage_prims(stage):
    """Every prim of the stage in stage order, inside instances too (their
    instance proxies): UsdSkel poses and skins what instances hold, as the
    prims outside them."""
    from pxr import Usd

    return stage.Traverse(Usd.TraverseInstanceProxies())


def _tokens(attr, what: str, source: str) -> list[str]:
    """A token[] attribute's value as strings ([] when unauthored)."""
    try:
        value = attr.Get() if attr else None
    except UnicodeDecodeError as err:
        raise InputError(f"{what} holds a token that is not UTF-8 text ({_cut(err)})", source) from None
    if value is None:
        return []
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or not all(isinstance(v, str) for v in value):
        stack = attr.GetPropertyStack()        # the authored type, where the schema's differs
        authored = str(stack[0].typeName) if stack else type(value).__name__
        raise InputError(f"{what} is {authored}, not token[]", source)
    return [str(v) for v in value]


def _joint_parents(joints: list[str], where: str, source: str) -> list[int]:
    index = {}
    parents = []
    for i, joint in enumerate(joints):
        _check_joint_path(joint, where, source)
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


_PLAIN_JOINT_PATH = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(?:/[A-Za-z_][A-Za-z0-9_]*)*")


def _check_joint_path(joint: str, where: str, source: str) -> None:
    """UsdSkel joints are relative prim paths, written in normal form:
    ``A/B``, never ``/A``, ``A//B``, ``A/../B``, ``A/`` or ``A.x``."""
    if _PLAIN_JOINT_PATH.fullmatch(joint):      # ASCII identifiers joined by "/": valid, no need to ask Sdf
        return
    from pxr import Sdf

    ok = bool(joint) and Sdf.Path.IsValidPathString(joint)
    if ok:
        path = Sdf.Path(joint)
        ok = path.IsPrimPath() and not path.IsAbsolutePath() and str(path) == joint and ".." not in joint.split("/")
    if not ok:
        raise InputError(f"{where}: joint {joint!r} is not a relative prim path (such as 'Hips/Spine')", source)


def _matrices(value, count: int, what: str, source: str) -> np.ndarray:
    if value is None:
        raise InputError(f"{what} is missing", source)
    arr = numeric_array(value, (4, 4), what, source)
    if len(arr) != count:
        raise InputError(f"{what} holds {len(arr)} matrices for {count} joints", source)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{what} holds non-finite numbers", source)
    return arr


def numeric_array(value, tail: tuple, what: str, source: str, dtype=np.float64) -> np.ndarray:
    """``value`` (a Vt array) as an array of shape (n, *tail), or an
    InputError when it holds something else (strings, other widths, a
    single value where an array belongs)."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.dtype.kind not in "fiu" or arr.ndim != 1 + len(tail) or arr.shape[1:] != tuple(tail):
        shape = "x".join(map(str, tail)) if tail else "single"
        raise InputError(f"{what} is not an array of {shape} numbers", source)
    limits.check("elements", arr.shape[0], what, source)
    return arr if dtype is None else arr.astype(dtype, copy=False)


def _animation_source(skel_prim, source: str, bound_only: bool = False):
    """The SkelAnimation that ``skel:animationSource`` binds to the Skeleton
    or its nearest ancestor that names one.

    UsdSkel honours the relationship only on a prim with SkelBindingAPI
    applied, and stops at the first such prim that authors it: a target
    that is not a SkelAnimation, or no target, leaves the skeleton at rest
    (an ancestor's animation is not used). fk also honours a SkelAnimation
    named without the API (the file's author named an animation; older
    exporters leave the API out) and warns that UsdSkel shows the rest
    pose; ``bound_only`` follows UsdSkel instead."""
    import warnings

    from pxr import UsdSkel

    prim = skel_prim
    while prim and not prim.IsPseudoRoot():
        rel = prim.GetRelationship("skel:animationSource")
        bound = prim.HasAPI(UsdSkel.BindingAPI)
        if rel and rel.HasAuthoredTargets():
            targets = rel.GetTargets()
            target = prim.GetStage().GetPrimAtPath(targets[0]) if targets else None
            is_animation = bool(target) and target.IsA(UsdSkel.Animation)
            if bound:
                if is_animation:
                    return target
                if targets:
                    warnings.warn(InputWarning(
                        f"{prim.GetPath()}: skel:animationSource names {targets[0]}, which is not a SkelAnimation: "
                        f"skeleton {skel_prim.GetPath()} stays at rest, as in UsdSkel", source), stacklevel=2)
                return None
            if is_animation and not bound_only:
                warnings.warn(InputWarning(
                    f"{prim.GetPath()} names the animation {target.GetPath()} by skel:animationSource "
                    "without SkelBindingAPI applied: UsdSkel ignores it and shows the rest pose; "
                    "fk poses the animation (--usdskel-bindings to do as UsdSkel)", source), stacklevel=2)
                return target
        prim = prim.GetParent()
    return None


def _animation_tracks(stage, prim, joints, source, first: int = 0, skeleton_path: str = "") -> list[Track]:
    """The tracks of a SkelAnimation whose skeleton's ``joints`` are the
    scene's joints from index ``first`` on."""
    import warnings

    from pxr import Usd, UsdSkel

    anim = UsdSkel.Animation(prim)
    where = f"animation {prim.GetPath()}"
    anim_joints = _tokens(anim.GetJointsAttr(), f"{where}: joints", source)
    index = {j: i for i, j in enumerate(joints)}
    if len(set(anim_joints)) != len(anim_joints):
        twice = next(j for k, j in enumerate(anim_joints) if j in anim_joints[:k])
        raise InputError(f"{where}: joint {twice!r} is listed twice", source)
    # As UsdSkel maps an animation onto a skeleton: the joints both have
    # (one animation may drive skeletons of different joint sets).
    shared = [k for k, j in enumerate(anim_joints) if j in index]
    unknown = [j for j in anim_joints if j not in index]
    if unknown:
        more = f" and {len(unknown) - 1} more" if len(unknown) > 1 else ""
        warnings.warn(InputWarning(f"{where}: joint {unknown[0]!r}{more} not in skeleton {skeleton_path}: ignored, "
                                   "as UsdSkel ignores them", source), stacklevel=3)
        if not shared:
            return []
    targets = [first + index[anim_joints[k]] for k in shared]
    held = stage.GetInterpolationType() == Usd.InterpolationTypeHeld
    interpolation = "STEP" if held else "LINEAR"
    tracks = []
    for path, attr, width in (("translation", anim.GetTranslationsAttr(), 3),
                              ("rotation", anim.GetRotationsAttr(), 4),
                              ("scale", anim.GetScalesAttr(), 3)):
        if not attr or not attr.HasAuthoredValue():
            continue
        what = f"{where}: {path}s"
        times, samples = _sample_times(attr, len(anim_joints) * width, what, source)
        read = SampleReader(attr, samples, len(anim_joints), width, what, source, rotation=path == "rotation",
                            columns=None if len(shared) == len(anim_joints) else shared)
        storage = _SCALAR_TYPES.get(str(attr.GetTypeName()).removesuffix("[]"))
        # One track for all the animation's joints: sampled in one pass; its
        # values are read when it is first sampled.
        track = UsdTrack(np.array(targets), path, times, read, interpolation if len(times) > 1 else "STEP",
                         value_dtype=storage)
        track.read_now_if_small()
        tracks.append(track)
    return tracks


def _sample_times(attr, per_sample: int, what: str, source: str) -> tuple[np.ndarray, list]:
    """(times, the attribute's time samples) of an animated attribute, its
    count checked against the frame and element limits before any value is
    read; times [0] for a default value alone."""
    samples = time_samples(attr)
    limits.check("frames", len(samples), f"{what}: time samples", source)
    limits.check("elements", len(samples) * per_sample, f"{what}: values in all time samples", source)
    times = np.array(samples if samples else [0.0], dtype=np.float64)
    if not np.all(np.isfinite(times)):
        raise InputError(f"{what} have a time sample at a non-finite time", source)
    with np.errstate(over="ignore"):
        if not np.isfinite(times[-1] - times[0]):       # values between them would be NaN
            raise InputError(f"{what} have time samples from {times[0]:g} to {times[-1]:g}, "
                             "farther apart than a number holds", source)
    same = np.flatnonzero(np.diff(times) <= 0)
    if len(same):             # a layer offset's scale or shift maps them together: no value between them
        k = int(same[0])
        raise InputError(f"{what}: time samples {k} and {k + 1} fall at one time, {times[k]:g} "
                         "(a layer offset maps them together)", source)
    return times, samples


def _blend_shape_tracks(stage, prim, source) -> dict:
    """{blend shape name: Track of its weight} from a SkelAnimation."""
    from pxr import Usd, UsdSkel

    anim = UsdSkel.Animation(prim)
    where = f"animation {prim.GetPath()}"
    names = _tokens(anim.GetBlendShapesAttr(), f"{where}: blendShapes", source)
    attr = anim.GetBlendShapeWeightsAttr()
    if not names or not attr or not attr.HasAuthoredValue():
        return {}
    if len(set(names)) != len(names):
        raise InputError(f"{where}: blendShapes names a blend shape twice", source)
    what = f"{where}: blendShapeWeights"
    times, samples = _sample_times(attr, len(names), what, source)
    rows = []
    for t, value in zip(times, [attr.Get(t) for t in samples] if samples else [attr.Get()]):
        row = numeric_array(value if value is not None else [], (), f"{what} at time {t:g}", source)
        if len(row) != len(names):
            raise InputError(f"{what} at time {t:g} hold {len(row)} weights for {len(names)} blend shapes", source)
        rows.append(row)
    values = np.stack(rows)
    if not np.all(np.isfinite(values)):
        raise InputError(f"{what} hold non-finite numbers", source)
    held = stage.GetInterpolationType() == Usd.InterpolationTypeHeld
    kind = "STEP" if held or len(times) == 1 else "LINEAR"
    return {name: Track(-1, "weights", times, values[:, [b]], kind, value_dtype=np.float32)
            for b, name in enumerate(names)}


def _to_world_sampler(skel_prim, at_default: np.ndarray, source: str = ""):
    """times -> (F, 4, 4): the skeleton prim's local-to-world matrix; None
    when that is the identity at every time (nothing to fold into the roots)."""
    from pxr import UsdGeom

    varying = False
    prim = skel_prim
    while prim and not prim.IsPseudoRoot():
        xformable = UsdGeom.Xformable(prim)
        # (one time sample does not vary, but it is not the default value
        # either: USD resolves it at every time)
        if xformable and (xformable.TransformMightBeTimeVarying() or xformable.GetTimeSamples()):
            varying = True
            break
        prim = prim.GetParent()
    if not varying and np.array_equal(at_default, np.eye(4)):
        return None
    xformable = UsdGeom.Xformable(skel_prim)

    def sample(times):
        if not varying:
            return np.broadcast_to(at_default, (len(times), 4, 4))
        matrices = np.array([np.array(xformable.ComputeLocalToWorldTransform(float(t))) for t in times])
        bad = ~np.all(np.isfinite(matrices), axis=(1, 2))
        if np.any(bad):
            raise InputError(f"skeleton {skel_prim.GetPath()}: its world transform (xformOps of it or its ancestors) "
                             f"is not finite at time {times[int(np.argmax(bad))]:g}", source)
        return matrices

    return sample


def _length_unit(meters_per_unit: float) -> str:
    for name, value in METERS_PER_UNIT.items():
        if abs(meters_per_unit - value) < 1e-12:
            return name
    return f"{meters_per_unit:g} m"


def _array_length(attr) -> int:
    """How many elements an array attribute holds; 0 when it is unauthored
    or holds no array (UsdSkel reads nothing from it). ``fk info`` describes
    prims fk did not read (a skeleton --skeleton left out), never checked."""
    value = attr.Get() if attr else None
    if value is None or isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        return 0
    return len(value)


def describe(scene: Scene) -> dict:
    """What ``fk info`` reports for a stage: skeletons, animations, skinned meshes."""
    from pxr import UsdGeom, UsdSkel

    state = scene.state
    stage = state.stage
    skeletons = []
    for prim in stage_prims(stage):
        if prim.IsA(UsdSkel.Skeleton):
            skeletons.append({"path": str(prim.GetPath()), "joints": _array_length(UsdSkel.Skeleton(prim).GetJointsAttr()),
                              "chosen": state.skeleton_of(prim) is not None})
    animations = []
    for skel in state.skeletons:
        if skel.animation_prim is None:
            continue
        anim = UsdSkel.Animation(skel.animation_prim)
        channels = [name for name, attr in (("translations", anim.GetTranslationsAttr()),
                                            ("rotations", anim.GetRotationsAttr()),
                                            ("scales", anim.GetScalesAttr()),
                                            ("blendShapeWeights", anim.GetBlendShapeWeightsAttr()))
                    if attr and attr.HasAuthoredValue()]
        start, end = skel.animation_span
        animations.append({"path": str(skel.animation_prim.GetPath()), "joints": _array_length(anim.GetJointsAttr()),
                           "channels": channels, "start": start, "end": end})
    meshes = []
    for prim in stage_prims(stage):
        if not prim.IsA(UsdGeom.Mesh) or not prim.HasAPI(UsdSkel.BindingAPI):
            continue
        binding = UsdSkel.BindingAPI(prim)
        skel = binding.GetInheritedSkeleton()
        indices = binding.GetJointIndicesPrimvar()
        meshes.append({
            "path": str(prim.GetPath()),
            "skeleton": str(skel.GetPrim().GetPath()) if skel else None,
            "points": _array_length(UsdGeom.Mesh(prim).GetPointsAttr()),
            "influences_per_point": indices.GetElementSize() if indices else 0,
            "interpolation": str(indices.GetInterpolation()) if indices else None,
            "skinning_method": str(binding.GetSkinningMethodAttr().Get() or "classicLinear"),
            "blend_shapes": _array_length(binding.GetBlendShapesAttr()),
        })
    return {"skeletons": skeletons, "skel_animations": animations, "skinned_meshes": meshes,
            "time_codes_per_second": state.time_codes_per_second}
