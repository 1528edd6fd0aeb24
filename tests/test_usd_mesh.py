"""fk mesh on USD: skinned points against UsdSkel's SkinningQuery and OpenUSD's baked baselines."""

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel

import fkcore
from fkcore.formats.usd.meshes import mesh_parts
from fkcore.meshes import pose_part
from fkcore.sampling import animation_poses
from tests.conftest import SAMPLES, run_fk, validate_gltf

OPENUSD = SAMPLES / "usd" / "openusd"
LBS = OPENUSD / "testUsdSkelBakeSkinning" / "lbs.usda"
BAKED = OPENUSD / "testUsdSkelBakeSkinning" / "baseline" / "lbs.baked.usda"
SKINNED = [LBS, OPENUSD / "testUsdImagingGLSkelSkinning" / "test_lbs.usda",
           OPENUSD / "testUsdImagingGLUsdSkel" / "arm.usda", OPENUSD / "usdSkel_doxygen" / "skinnedArm.usda",
           SAMPLES / "usd" / "usdwg_RiggedSimple" / "RiggedSimple.usdz",
           SAMPLES / "usd" / "usdwg_RiggedFigure" / "RiggedFigure.usdz"]


def usd_validation_errors(stage):
    """Errors of every registered UsdValidation validator: what usdchecker runs
    (usd-core 26 replaced UsdUtils.ComplianceChecker with this framework)."""
    from pxr import UsdValidation

    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    assert len(validators) > 10
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return [e.GetMessage() for e in errors if e.GetType() == UsdValidation.ValidationErrorType.Error]


def test_the_validator_finds_errors_where_there_are_some():
    assert usd_validation_errors(Usd.Stage.Open(str(LBS)))   # lbs.usda states no metersPerUnit


def usdskel_points(path, mesh_path, skel_path, t):
    """UsdSkel.SkinningQuery.ComputeSkinnedPoints at time ``t``, moved to
    world space (every SkelRoot of the stage populated)."""
    stage = Usd.Stage.Open(str(path))
    cache = UsdSkel.Cache()
    for prim in stage.Traverse():
        if prim.IsA(UsdSkel.Root):
            cache.Populate(UsdSkel.Root(prim), Usd.TraverseInstanceProxies())
    skel_query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath(skel_path)))
    skin_query = cache.GetSkinningQuery(stage.GetPrimAtPath(mesh_path))
    points = UsdGeom.Mesh(stage.GetPrimAtPath(mesh_path)).GetPointsAttr().Get(t)
    assert skin_query.ComputeSkinnedPoints(skel_query.ComputeSkinningTransforms(t), points, t)
    to_world = np.array(UsdGeom.Xformable(stage.GetPrimAtPath(skel_path)).ComputeLocalToWorldTransform(t))
    return np.array(points) @ to_world[:3, :3] + to_world[3, :3]


@pytest.mark.parametrize("path", SKINNED, ids=lambda p: p.name)
def test_skinned_points_agree_with_usdskel(path):
    scene = fkcore.load(path)
    parts, _ = mesh_parts(scene)
    skinned = [p for p in parts if p.skinned]
    assert skinned
    codes = list(scene.default_times) if scene.default_times is not None else [1.0]
    times = codes[:: max(1, len(codes) // 6)] + [codes[0] + 0.5]
    world = fkcore.forward(scene.skeleton, animation_poses(scene, None, times, None) if scene.animations else None)
    if world.shape[0] == 1:
        world = np.repeat(world, len(times), axis=0)
    for part in skinned:
        ours, _ = pose_part(part, world)
        for f, t in enumerate(times):
            theirs = usdskel_points(path, part.name, scene.name, t)
            scale = max(1.0, float(np.abs(theirs).max()))
            np.testing.assert_allclose(ours[f], theirs, atol=1e-4 * scale, rtol=0)


def test_lbs_matches_openusd_baked_baseline():
    scene = fkcore.load(LBS)
    parts, notes = mesh_parts(scene)
    assert any("BasisCurves /Root/Curves: skipped" in n for n in notes)
    times = [1.0, 5.0, 12.0, 30.0]
    world = fkcore.forward(scene.skeleton, animation_poses(scene, None, times, None))
    baked = Usd.Stage.Open(str(BAKED))
    kinds = set()
    for part in parts:
        ours, our_normals = pose_part(part, world)
        prim = baked.GetPrimAtPath(part.name)
        mesh = UsdGeom.Mesh(prim)
        for f, t in enumerate(times):
            m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(t))
            expected = np.array(mesh.GetPointsAttr().Get(t)) @ m[:3, :3] + m[3, :3]
            np.testing.assert_allclose(ours[f], expected, atol=1e-4 * max(1, np.abs(expected).max()))
            # the baked normals (vertex or faceVarying), moved to world space like ours
            baked_normals = mesh.GetNormalsAttr().Get(t)
            if baked_normals is None:
                assert our_normals is None
                continue
            normals = np.array(baked_normals) @ np.linalg.inv(m[:3, :3]).T
            normals /= np.linalg.norm(normals, axis=1, keepdims=True)
            np.testing.assert_allclose(our_normals[f], normals, atol=1e-4)
            kinds.add(str(mesh.GetNormalsInterpolation()))
        assert (part.corner_normals is not None) == (mesh.GetNormalsInterpolation() == "faceVarying")
    assert kinds == {"vertex", "faceVarying"}


@pytest.mark.parametrize("ext", ["usda", "usdc", "usdz"])
def test_written_usd_is_compliant_and_holds_the_points(tmp_path, ext):
    out = tmp_path / f"posed.{ext}"
    r = run_fk("mesh", LBS, "--time", "12", "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    assert b"BasisCurves /Root/Curves: skipped" in r.stderr
    stage = Usd.Stage.Open(str(out))
    assert usd_validation_errors(stage) == []
    assert UsdGeom.GetStageUpAxis(stage) == "Y" and UsdGeom.GetStageMetersPerUnit(stage) == 0.01
    scene = fkcore.load(LBS)
    parts, _ = mesh_parts(scene)
    world = fkcore.forward(scene.skeleton, animation_poses(scene, None, [12.0], None))
    for part in parts:
        prim = stage.GetPrimAtPath(part.name)
        assert prim and UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(0) == UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(0).SetIdentity()
        got = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get())
        ours, _ = pose_part(part, world)
        np.testing.assert_allclose(got, ours[0].astype(np.float32), atol=0)
        assert list(UsdGeom.Mesh(prim).GetFaceVertexCountsAttr().Get()) == list(part.polygons[0])
        # normals of the kind the input has: per point, or per face corner (faceVarying)
        mesh = UsdGeom.Mesh(prim)
        _, normals = pose_part(part, world)
        if normals is None:
            assert not mesh.GetNormalsAttr().HasAuthoredValue()
            continue
        np.testing.assert_allclose(np.array(mesh.GetNormalsAttr().Get()), normals[0].astype(np.float32), atol=0)
        expected = "faceVarying" if part.corner_normals is not None else "vertex"
        assert mesh.GetNormalsInterpolation() == expected


@pytest.mark.parametrize("source", [SAMPLES / "usd" / "usdwg_RiggedFigure" / "RiggedFigure.usdz", LBS],
                         ids=["RiggedFigure", "lbs (faceVarying normals)"])
def test_usd_to_glb_validates(tmp_path, source):
    out = tmp_path / "fig.glb"
    r = run_fk("mesh", source, "--time", "10", "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    assert validate_gltf(out)[0]["numErrors"] == 0


def test_bad_joint_indices_and_weights(tmp_path):
    text = LBS.read_text()
    bad = tmp_path / "bad.usda"
    bad.write_text(text.replace("int[] primvars:skel:jointIndices = [0, 1, 2, 0,", "int[] primvars:skel:jointIndices = [0, 1, 7, 0,", 1))
    r = run_fk("mesh", bad, "--time", "1", "-o", tmp_path / "x.usda")
    assert r.returncode == 2 and b"mesh /Root/Mesh: joint index 7 is past the 3 joints it may use" in r.stderr
    assert not (tmp_path / "x.usda").exists()
    bad.write_text(text.replace("float[] primvars:skel:jointWeights = [1, 0, 0,", "float[] primvars:skel:jointWeights = [-1, 0, 0,", 1))
    r = run_fk("mesh", bad, "--time", "1", "-o", tmp_path / "x.usda")
    assert r.returncode == 2 and b"joint weights must be finite and non-negative" in r.stderr


def dqs_stage(path, seed, scale=False):
    """A random skinned stage whose mesh uses dual-quaternion skinning."""
    from pxr import Gf, Vt

    from tests.test_usd import add_skinned_mesh, make_stage

    make_stage(path, seed)
    stage = Usd.Stage.Open(str(path))
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/World/Char/Skel"))
    n = len(skel.GetJointsAttr().Get())
    if not scale:   # rigid joints: scales of 1 everywhere
        anim = UsdSkel.Animation(stage.GetPrimAtPath("/World/Char/Skel/Anim"))
        k = len(anim.GetJointsAttr().Get())
        for t in anim.GetScalesAttr().GetTimeSamples():
            anim.GetScalesAttr().Set(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * k), t)
        rest = [Gf.Matrix4d(m) for m in skel.GetRestTransformsAttr().Get()]
        for m in rest:
            m.Orthonormalize()
        skel.GetRestTransformsAttr().Set(Vt.Matrix4dArray(rest))
    rng = np.random.default_rng(seed)
    add_skinned_mesh(stage, "/World/Char/Mesh", skel, n, 10, 3, rng, "dualQuaternion")
    UsdSkel.BindingAPI.Apply(stage.GetPrimAtPath("/World/Char")).CreateSkeletonRel().SetTargets([skel.GetPath()])
    stage.GetRootLayer().Save()
    return path


@pytest.mark.parametrize("seed, scale", [(1, False), (2, False), (3, True), (4, True)])
def test_dual_quaternion_skinning_agrees_with_usdskel(tmp_path, seed, scale):
    from fkcore.formats.usd.meshes import skel_to_world

    path = dqs_stage(tmp_path / f"dqs{seed}.usda", seed, scale)
    scene = fkcore.load(path)
    parts, _ = mesh_parts(scene)
    (part,) = [p for p in parts if p.skinned]
    assert part.skinning_method == "dualQuaternion"
    times = [1.0, 2.0, 3.3, 4.0, 6.0]
    world = fkcore.forward(scene.skeleton, animation_poses(scene, None, times, None))
    ours, _ = pose_part(part, world, None, skel_to_world(scene, times))
    for f, t in enumerate(times):
        theirs = usdskel_points(path, "/World/Char/Mesh", "/World/Char/Skel", t)
        np.testing.assert_allclose(ours[f], theirs, atol=1e-4 * max(1, np.abs(theirs).max()), rtol=0)


def blend_stage(path, seed):
    """A skinned stage with blend shapes (one sparse, one with inbetweens), animated weights."""
    from pxr import Gf, Vt

    dqs_stage(path, seed)
    stage = Usd.Stage.Open(str(path))
    mesh = stage.GetPrimAtPath("/World/Char/Mesh")
    binding = UsdSkel.BindingAPI(mesh)
    binding.CreateSkinningMethodAttr().Set("classicLinear")
    rng = np.random.default_rng(seed)
    smile = UsdSkel.BlendShape.Define(stage, "/World/Char/Mesh/smile")
    smile.CreateOffsetsAttr(Vt.Vec3fArray([Gf.Vec3f(*v) for v in rng.normal(size=(5, 3)) * 0.3]))
    smile.CreatePointIndicesAttr(Vt.IntArray([1, 4, 7, 20, 29]))
    frown = UsdSkel.BlendShape.Define(stage, "/World/Char/Mesh/frown")
    frown.CreateOffsetsAttr(Vt.Vec3fArray([Gf.Vec3f(*v) for v in rng.normal(size=(30, 3)) * 0.2]))
    for name, weight in (("half", 0.5), ("neg", -0.4)):
        inb = frown.CreateInbetween(name)
        inb.SetWeight(weight)
        inb.SetOffsets(Vt.Vec3fArray([Gf.Vec3f(*v) for v in rng.normal(size=(30, 3)) * 0.2]))
    binding.CreateBlendShapesAttr(["smile", "frown"])
    binding.CreateBlendShapeTargetsRel().SetTargets([smile.GetPath(), frown.GetPath()])
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/World/Char/Skel/Anim"))
    anim.CreateBlendShapesAttr(["frown", "smile"])          # another order than the mesh's
    for t, w in ((1, (0.0, 0.2)), (2, (0.3, 1.0)), (3, (1.4, -0.5)), (4, (-0.7, 0.5))):
        anim.CreateBlendShapeWeightsAttr().Set(Vt.FloatArray(list(w)), t)
    stage.GetRootLayer().Save()
    return path


def test_blend_shapes_with_inbetweens_agree_with_usdskel_bake(tmp_path):
    path = blend_stage(tmp_path / "blend.usda", 7)
    times = [1.0, 1.5, 2.0, 2.25, 3.0, 3.6, 4.0]
    out = tmp_path / "posed_{frame}.usda"
    r = run_fk("mesh", path, "--time", ",".join(map(str, times)), "-o", out, "-q")
    assert r.returncode == 0, r.stderr.decode()
    # oracle: UsdSkel.BakeSkinning on the same stage, moved to world space
    stage = Usd.Stage.Open(str(path))
    assert UsdSkel.BakeSkinning(UsdSkel.Root(stage.GetPrimAtPath("/World/Char")),
                                Gf_interval(times[0], times[-1]))
    mesh = stage.GetPrimAtPath("/World/Char/Mesh")
    for f, t in enumerate(times):
        m = np.array(UsdGeom.Xformable(mesh).ComputeLocalToWorldTransform(t))
        expected = np.array(UsdGeom.Mesh(mesh).GetPointsAttr().Get(t)) @ m[:3, :3] + m[3, :3]
        written = Usd.Stage.Open(str(tmp_path / f"posed_{f}.usda"))
        got = np.array(UsdGeom.Mesh(written.GetPrimAtPath("/World/Char/Mesh")).GetPointsAttr().Get())
        if t != int(t):
            continue          # BakeSkinning keys integer time codes only
        np.testing.assert_allclose(got, expected, atol=1e-4 * max(1, np.abs(expected).max()))


def Gf_interval(a, b):
    from pxr import Gf

    return Gf.Interval(a, b)


def test_uniform_primvar_normals_win_and_spread_over_corners(tmp_path):
    """primvars:normals (indexed, uniform) over the plain normals attribute,
    as UsdGeom says; a face's normal goes to each of its corners, moved by the
    mesh's own transform (an unskinned mesh)."""
    from pxr import Gf, Sdf, Vt

    path = tmp_path / "quad.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdSkel.Root.Define(stage, "/R")
    skel = UsdSkel.Skeleton.Define(stage, "/R/S")
    skel.CreateJointsAttr(["a"])
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1)]))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1)]))
    mesh = UsdGeom.Mesh.Define(stage, "/R/M")
    mesh.AddRotateZOp().Set(90.0)
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)])
    mesh.CreateFaceVertexCountsAttr([4, 3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3, 1, 4, 5])
    mesh.CreateNormalsAttr([(9, 9, 9)] * 6)                       # vertex normals that must lose
    primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray,
                                                      UsdGeom.Tokens.uniform)
    primvar.Set([(1, 0, 0), (0, 0, 1)])
    primvar.SetIndices(Vt.IntArray([1, 0]))                      # face 0: +z, face 1: +x
    stage.GetRootLayer().Save()
    out = tmp_path / "posed.usda"
    r = run_fk("mesh", path, "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    posed = Usd.Stage.Open(str(out))
    written = UsdGeom.Mesh(posed.GetPrimAtPath("/R/M"))
    assert written.GetNormalsInterpolation() == "faceVarying"
    # rotated 90 degrees about z: +z stays, +x turns to +y
    np.testing.assert_allclose(np.array(written.GetNormalsAttr().Get()),
                               [(0, 0, 1)] * 4 + [(0, 1, 0)] * 3, atol=1e-6)
