"""fk mesh on USD: skinned points against UsdSkel's SkinningQuery and OpenUSD's baked baselines."""

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel

import fkcore
from fkcore.formats.usd_meshes import mesh_parts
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
    """UsdSkel.SkinningQuery.ComputeSkinnedPoints, moved to world space."""
    stage = Usd.Stage.Open(str(path))
    cache = UsdSkel.Cache()
    skel_root = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Root))
    cache.Populate(UsdSkel.Root(skel_root), Usd.TraverseInstanceProxies())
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
    for part in parts:
        ours, _ = pose_part(part, world)
        prim = baked.GetPrimAtPath(part.name)
        for f, t in enumerate(times):
            m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(t))
            expected = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(t)) @ m[:3, :3] + m[3, :3]
            np.testing.assert_allclose(ours[f], expected, atol=1e-4 * max(1, np.abs(expected).max()))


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
        assert list(UsdGeom.Mesh(prim).GetFaceVertexCountsAttr().Get()) == list(part.extras["face_counts"])


def test_usd_to_glb_validates(tmp_path):
    out = tmp_path / "fig.glb"
    r = run_fk("mesh", SAMPLES / "usd" / "usdwg_RiggedFigure" / "RiggedFigure.usdz", "--time", "10", "-o", out)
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
