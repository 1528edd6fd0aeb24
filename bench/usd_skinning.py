"""fk skinning a UsdSkel stage at every time code, beside UsdSkel.BakeSkinning.

The stage: a Skeleton of 60 joints animated at 1,000 time codes, and one
Mesh of 10,000 points (triangles, vertex normals) bound to it with 4
influences a point. fk's side is its library path for every frame's posed
points and normals (open the stage, read the mesh, sample, forward, skin);
UsdSkel's is ``UsdSkel.BakeSkinning`` over the SkelRoot's time range on a
fresh copy of the stage (opened, baked in memory, not saved).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

N_JOINTS, N_POINTS, N_INFLUENCES, N_CODES = 60, 10_000, 4, 1000


def build_stage(path: str, n_joints: int = N_JOINTS, n_points: int = N_POINTS, n_codes: int = N_CODES,
                influences: int = N_INFLUENCES, seed: int = 0) -> str:
    """A skinned, animated UsdSkel stage at ``path`` (time codes 1..n_codes)."""
    from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

    rng = np.random.default_rng(seed)
    stage = Usd.Stage.CreateNew(path)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(n_codes)
    stage.SetTimeCodesPerSecond(24)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    root = UsdSkel.Root.Define(stage, "/R")
    stage.SetDefaultPrim(root.GetPrim())
    skel = UsdSkel.Skeleton.Define(stage, "/R/S")
    joints, parents = ["j0"], [-1]
    for i in range(1, n_joints):
        p = int(rng.integers(max(0, i - 3), i))
        joints.append(joints[p] + f"/j{i}")
        parents.append(p)
    skel.CreateJointsAttr(joints)
    offsets = rng.normal(size=(n_joints, 3))
    rest = [Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*o)) for o in offsets]
    world = np.zeros((n_joints, 3))
    for i, p in enumerate(parents):
        world[i] = offsets[i] + (world[p] if p >= 0 else 0)
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray(rest))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*w)) for w in world]))
    anim = UsdSkel.Animation.Define(stage, "/R/S/A")
    anim.CreateJointsAttr(joints)
    translations, rotations, scales = anim.CreateTranslationsAttr(), anim.CreateRotationsAttr(), anim.CreateScalesAttr()
    for t in range(1, n_codes + 1):
        translations.Set(Vt.Vec3fArray.FromNumpy((offsets + 0.1 * rng.normal(size=(n_joints, 3))).astype(np.float32)), t)
        q = rng.normal(size=(n_joints, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        rotations.Set(Vt.QuatfArray.FromNumpy(q.astype(np.float32)), t)
        scales.Set(Vt.Vec3hArray.FromNumpy(np.ones((n_joints, 3), np.float16)), t)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    UsdSkel.BindingAPI.Apply(root.GetPrim()).CreateSkeletonRel().SetTargets([skel.GetPath()])

    mesh = UsdGeom.Mesh.Define(stage, "/R/M")
    centres = world[rng.integers(0, n_joints, n_points)]
    points = (centres + 0.3 * rng.normal(size=(n_points, 3))).astype(np.float32)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
    n_tris = n_points // 3 * 2
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(n_tris, 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(rng.integers(0, n_points, 3 * n_tris).astype(np.int32)))
    normals = rng.normal(size=(n_points, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(normals.astype(np.float32)))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    idx = np.stack([rng.choice(n_joints, influences, replace=False) for _ in range(n_points)])
    w = rng.uniform(0.05, 1, size=(n_points, influences))
    w /= w.sum(axis=1, keepdims=True)
    binding.CreateJointIndicesPrimvar(False, influences).Set(Vt.IntArray.FromNumpy(idx.astype(np.int32).ravel()))
    binding.CreateJointWeightsPrimvar(False, influences).Set(Vt.FloatArray.FromNumpy(w.astype(np.float32).ravel()))
    stage.GetRootLayer().Save()
    return path


def fk_posed(path: str):
    """fk's library path: every time code's posed points and normals, per part."""
    import fkcore
    from fkcore import posing

    scene = fkcore.load(path)
    parts, _ = posing.mesh_parts(scene)
    from fkcore.sampling import animation_poses

    poses = animation_poses(scene, None, None, None)
    world = fkcore.forward(scene.skeleton, poses)
    return posing.pose_meshes(scene, parts, poses, world)


def usdskel_bake(path: str, scratch: str):
    """UsdSkel.BakeSkinning of a fresh copy of the stage, in memory."""
    from pxr import Gf, Usd, UsdSkel

    copy = str(Path(scratch) / "copy.usdc")
    shutil.copyfile(path, copy)
    stage = Usd.Stage.Open(copy)
    root = UsdSkel.Root(stage.GetPrimAtPath("/R"))
    assert UsdSkel.BakeSkinning(root, Gf.Interval(stage.GetStartTimeCode(), stage.GetEndTimeCode()))
    return stage


def bench_usd_skinning(repeats: int, quick: bool = False) -> None:
    """fk's posed points and normals at every time code beside UsdSkel.BakeSkinning,
    timed in turn; median and min-max of the per-round ratio."""
    import tempfile

    import report
    from timing import in_turn, speedup, spread

    n_codes = 200 if quick else N_CODES
    with tempfile.TemporaryDirectory() as tmp:
        path = build_stage(str(Path(tmp) / "skinned.usdc"), n_codes=n_codes)
        ours, theirs = in_turn([lambda: fk_posed(path), lambda: usdskel_bake(path, tmp)], repeats)
    print(f"\nUSD skinning, {N_JOINTS} joints, {N_POINTS:,} points x {N_INFLUENCES} influences, "
          f"{n_codes:,} time codes (points and normals):")
    print(f"  fk (open, read, pose, skin) {spread(ours, 1, 2)} s, UsdSkel.BakeSkinning {spread(theirs, 1, 2)} s: "
          f"fk {speedup(ours, theirs)} as fast")
    report.add(f"USD skinning, {N_JOINTS} joints, {N_POINTS:,} points, {n_codes:,} time codes: open, pose, skin",
               spread(ours, 1, 2) + " s", "UsdSkel.BakeSkinning " + spread(theirs, 1, 2) + " s",
               speedup(ours, theirs), "at least BakeSkinning's speed")
