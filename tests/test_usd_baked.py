"""fk mesh --animate of a skinned USD stage: one baked stage, against UsdSkel.BakeSkinning."""

import shutil

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

from tests.conftest import SAMPLES, run_fk

CESIUM = SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"


def skinned_stage(path, seed=0, n_joints=6, n_points=120, n_codes=12, start=3):
    """A SkelRoot with an animated skeleton (under a moved Xform), a skinned
    mesh with vertex normals (3 influences a point, one joint named twice)
    and an unbound mesh; upAxis Z, 0.01 m a unit, 24 codes a second."""
    rng = np.random.default_rng(seed)
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetStartTimeCode(start)
    stage.SetEndTimeCode(start + n_codes - 1)
    stage.SetTimeCodesPerSecond(24)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    world = UsdGeom.Xform.Define(stage, "/World")
    world.AddTranslateOp().Set(Gf.Vec3d(1, 2, 3))
    root = UsdSkel.Root.Define(stage, "/World/Char")
    skel = UsdSkel.Skeleton.Define(stage, "/World/Char/Skel")
    joints, parents = ["j0"], [-1]
    for i in range(1, n_joints):
        p = int(rng.integers(0, i))
        joints.append(f"{joints[p]}/j{i}")
        parents.append(p)
    offsets = rng.normal(size=(n_joints, 3))
    bind = np.zeros((n_joints, 3))
    for i, p in enumerate(parents):
        bind[i] = offsets[i] + (bind[p] if p >= 0 else 0)
    skel.CreateJointsAttr(joints)
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*o)) for o in offsets]))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*b)) for b in bind]))
    anim = UsdSkel.Animation.Define(stage, "/World/Char/Skel/Anim")
    anim.CreateJointsAttr(joints)
    for t in range(start, start + n_codes):
        anim.CreateTranslationsAttr().Set(Vt.Vec3fArray.FromNumpy(
            (offsets + 0.2 * rng.normal(size=offsets.shape)).astype(np.float32)), t)
        q = rng.normal(size=(n_joints, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        anim.CreateRotationsAttr().Set(Vt.QuatfArray.FromNumpy(q.astype(np.float32)), t)
        anim.CreateScalesAttr().Set(Vt.Vec3hArray.FromNumpy(rng.uniform(0.8, 1.2, (n_joints, 3)).astype(np.float16)), t)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    UsdSkel.BindingAPI.Apply(root.GetPrim()).CreateSkeletonRel().SetTargets([skel.GetPath()])

    mesh = UsdGeom.Mesh.Define(stage, "/World/Char/Body")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy((bind[rng.integers(0, n_joints, n_points)]
                                                   + 0.3 * rng.normal(size=(n_points, 3))).astype(np.float32)))
    n_tris = n_points // 3
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(n_tris, 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.arange(3 * n_tris, dtype=np.int32)))
    normals = rng.normal(size=(n_points, 3))
    mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy((normals / np.linalg.norm(normals, axis=1)[:, None]).astype(np.float32)))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    idx = rng.integers(0, n_joints, size=(n_points, 3))
    idx[0] = [1, 1, 2]                                    # a joint named twice adds its weights up
    w = rng.uniform(0.1, 1, size=(n_points, 3))
    w[1] = [1, 0, 0]                                      # a zero weight
    w /= w.sum(axis=1, keepdims=True)
    binding.CreateJointIndicesPrimvar(False, 3).Set(Vt.IntArray.FromNumpy(idx.astype(np.int32).ravel()))
    binding.CreateJointWeightsPrimvar(False, 3).Set(Vt.FloatArray.FromNumpy(w.astype(np.float32).ravel()))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0.5, -0.25, 0)))

    prop = UsdGeom.Mesh.Define(stage, "/World/Prop")          # not bound: placed by its transform
    prop.AddTranslateOp().Set(Gf.Vec3d(0, 0, 5))
    prop.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    prop.CreateFaceVertexCountsAttr([3])
    prop.CreateFaceVertexIndicesAttr([0, 1, 2])
    stage.GetRootLayer().Save()
    return path


def usdskel_baked(path, scratch):
    """UsdSkel.BakeSkinning of a copy of the stage over its time range."""
    copy = scratch / ("copy" + path.suffix)
    shutil.copyfile(path, copy)
    stage = Usd.Stage.Open(str(copy))
    root = UsdSkel.Root(stage.GetPrimAtPath("/World/Char"))
    assert UsdSkel.BakeSkinning(root, Gf.Interval(stage.GetStartTimeCode(), stage.GetEndTimeCode()))
    return stage


def world_points(prim, t, attr="points"):
    mesh = UsdGeom.Mesh(prim)
    m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(t))
    if attr == "points":
        return np.array(mesh.GetPointsAttr().Get(t)) @ m[:3, :3] + m[3, :3]
    normals = np.array(mesh.GetNormalsAttr().Get(t)) @ np.linalg.inv(m[:3, :3]).T
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


@pytest.mark.parametrize("ext", ["usda", "usdc", "usdz"])
def test_animate_writes_one_baked_stage_equal_to_usdskel_bake(tmp_path, ext):
    source = skinned_stage(tmp_path / "char.usda")
    out = tmp_path / f"baked.{ext}"
    r = run_fk("mesh", source, "--animate", "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    assert f"wrote {out}: 12 frames baked, 2 parts".encode() in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["baked." + ext, "char.usda"]   # one file
    ours = Usd.Stage.Open(str(out))
    theirs = usdskel_baked(source, tmp_path)
    # the input's timing and units
    assert (ours.GetStartTimeCode(), ours.GetEndTimeCode(), ours.GetTimeCodesPerSecond()) == (3.0, 14.0, 24.0)
    assert UsdGeom.GetStageUpAxis(ours) == "Z" and UsdGeom.GetStageMetersPerUnit(ours) == 0.01
    body = ours.GetPrimAtPath("/World/Char/Body")
    assert body.IsA(UsdGeom.Mesh) and not body.HasAPI(UsdSkel.BindingAPI)
    points, normals = UsdGeom.Mesh(body).GetPointsAttr(), UsdGeom.Mesh(body).GetNormalsAttr()
    assert points.GetTimeSamples() == normals.GetTimeSamples() == [float(t) for t in range(3, 15)]
    extents = UsdGeom.Mesh(body).GetExtentAttr()
    for t in range(3, 15):
        expected = world_points(theirs.GetPrimAtPath("/World/Char/Body"), t)
        got = np.array(points.Get(t))
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-5 * np.abs(expected).max())
        np.testing.assert_allclose(np.array(normals.Get(t)), world_points(theirs.GetPrimAtPath("/World/Char/Body"), t,
                                                                          "normals"), atol=1e-5)
        np.testing.assert_array_equal(np.array(extents.Get(t)), [got.min(0), got.max(0)])
    # identity transforms, the unbound mesh where its transform puts it, at every code
    assert UsdGeom.Xformable(body).ComputeLocalToWorldTransform(5) == Gf.Matrix4d(1)
    prop = UsdGeom.Mesh(ours.GetPrimAtPath("/World/Prop"))
    np.testing.assert_allclose(np.array(prop.GetPointsAttr().Get(9)), [[1, 2, 8], [2, 2, 8], [1, 3, 8]])
    assert not any(ours.GetPrimAtPath(p).IsValid() for p in ("/World/Char/Skel", "/World/Char/Skel/Anim"))


def test_baked_stage_at_chosen_times_keeps_those_codes(tmp_path):
    source = skinned_stage(tmp_path / "char.usdc")
    out = tmp_path / "some.usda"
    r = run_fk("mesh", source, "--animate", "--time", "4,6,7", "-o", out, "-q")
    assert r.returncode == 0 and r.stderr == b"", r.stderr.decode()
    ours = Usd.Stage.Open(str(out))
    theirs = usdskel_baked(source, tmp_path)
    assert (ours.GetStartTimeCode(), ours.GetEndTimeCode()) == (4.0, 7.0)
    points = UsdGeom.Mesh(ours.GetPrimAtPath("/World/Char/Body")).GetPointsAttr()
    assert points.GetTimeSamples() == [4.0, 6.0, 7.0]
    for t in (4, 6, 7):
        expected = world_points(theirs.GetPrimAtPath("/World/Char/Body"), t)
        np.testing.assert_allclose(np.array(points.Get(t)), expected, atol=1e-5 * np.abs(expected).max())


def test_a_skinned_gltf_bakes_into_usd_at_frame_codes(tmp_path):
    import fkcore
    from fkcore import posing

    out = tmp_path / "man.usdc"
    r = run_fk("mesh", CESIUM, "--animate", "--fps", "10", "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    stage = Usd.Stage.Open(str(out))
    scene = fkcore.load(CESIUM)
    parts, _ = posing.mesh_parts(scene)
    from fkcore.sampling import animation_poses

    poses = animation_poses(scene, None, None, 10.0)
    posed = posing.pose_meshes(scene, parts, poses, fkcore.forward(scene.skeleton, poses))
    assert stage.GetTimeCodesPerSecond() == 10.0 and stage.GetEndTimeCode() == poses.n_frames - 1
    (mesh,) = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    attr = UsdGeom.Mesh(mesh).GetPointsAttr()
    assert len(attr.GetTimeSamples()) == poses.n_frames
    for f in (0, 7, poses.n_frames - 1):
        np.testing.assert_array_equal(np.array(attr.Get(f)), posed[0][0][f].astype(np.float32))


def test_animate_of_skinned_meshes_into_gltf_is_still_refused(tmp_path):
    source = skinned_stage(tmp_path / "char.usda")
    r = run_fk("mesh", source, "--animate", "-o", tmp_path / "x.glb")
    assert r.returncode == 2
    line = r.stderr.decode()
    assert line.count("\n") == 1 and "skinned or static meshes" in line and "usda" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["char.usda"]


def test_a_failed_bake_leaves_no_file_and_keeps_an_old_one(tmp_path):
    source = skinned_stage(tmp_path / "char.usda")
    out = tmp_path / "baked.usda"
    out.write_text("old")
    # 1e30 scales overflow the float32 points every mesh file holds
    stage = Usd.Stage.Open(str(source))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/World/Char/Skel/Anim"))
    scales = np.array(anim.GetScalesAttr().Get(5))
    anim.GetTranslationsAttr().Set(Vt.Vec3fArray.FromNumpy(np.full((len(scales), 3), 3e38, np.float32)), 5)
    stage.GetRootLayer().Save()
    r = run_fk("mesh", source, "--animate", "-o", out)
    assert r.returncode == 2 and r.stderr.decode().count("\n") == 1, r.stderr.decode()
    assert "Traceback" not in r.stderr.decode()
    assert out.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["baked.usda", "char.usda"]


def test_merge_bakes_every_part_into_one_mesh(tmp_path):
    source = skinned_stage(tmp_path / "char.usda")
    split, merged = tmp_path / "split.usdc", tmp_path / "merged.usdc"
    assert run_fk("mesh", source, "--animate", "-o", split, "-q").returncode == 0
    assert run_fk("mesh", source, "--animate", "--merge", "-o", merged, "-q").returncode == 0
    apart, whole = Usd.Stage.Open(str(split)), Usd.Stage.Open(str(merged))
    (mesh,) = [UsdGeom.Mesh(p) for p in whole.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert len(mesh.GetPointsAttr().GetTimeSamples()) == 12
    for t in (3, 8, 14):
        parts = [np.array(UsdGeom.Mesh(apart.GetPrimAtPath(p)).GetPointsAttr().Get(t))
                 for p in ("/World/Char/Body", "/World/Prop")]
        np.testing.assert_array_equal(np.array(mesh.GetPointsAttr().Get(t)), np.concatenate(parts))
