"""USD (UsdSkel) in: fk's joint transforms against UsdSkel's own SkeletonQuery."""

import json

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

import fkcore
from fkcore.errors import InputError
from fkcore.sampling import animation_poses
from tests.conftest import SAMPLES, run_fk, table_positions

USD_FILES = sorted(p for p in (SAMPLES / "usd").rglob("*") if p.suffix in (".usda", ".usdc", ".usdz"))


def skeleton_paths(path):
    """[(prim path, has joints)] of every Skeleton on the stage."""
    stage = Usd.Stage.Open(str(path))
    return [(str(p.GetPath()), bool(UsdSkel.Skeleton(p).GetJointsAttr().Get()))
            for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)]


def usdskel_world(path, skel_path, times):
    """UsdSkel's ComputeJointWorldTransforms at each time: (F, J, 4, 4)."""
    stage = Usd.Stage.Open(str(path))
    query = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath(skel_path)))
    return np.array([np.array(query.ComputeJointWorldTransforms(UsdGeom.XformCache(t), False)) for t in times])


def compare(path, skel_path, rest_tol=1e-9, anim_tol=1e-6):
    scene = fkcore.load(path, skeleton=skel_path)
    if scene.default_times is None:
        times, poses, tol = [Usd.TimeCode.Default()], None, rest_tol
    else:
        codes = list(scene.default_times)
        # samples, between samples, before the start and past the end
        times = codes + [c + 0.37 for c in codes[:5]] + [codes[0] - 3.0, codes[-1] + 7.5]
        poses, tol = animation_poses(scene, None, times, None), anim_tol
    ours = fkcore.forward(scene.skeleton, poses)
    theirs = usdskel_world(path, skel_path, times)
    size = max(1.0, float(np.abs(theirs[..., 3, :3]).max()))
    np.testing.assert_allclose(ours, theirs, atol=tol * size, rtol=0)
    return scene


def test_usd_samples_are_bundled():
    assert len(USD_FILES) >= 10


@pytest.mark.parametrize("path", USD_FILES, ids=lambda p: p.name)
def test_every_usd_sample_agrees_with_usdskel(path):
    checked = 0
    for skel_path, has_joints in skeleton_paths(path):
        if not has_joints:
            with pytest.raises(InputError, match="has no joints"):
                fkcore.load(path, skeleton=skel_path)
            continue
        compare(path, skel_path)
        checked += 1
    if "jointInfluences" not in path.name and "populate" not in path.name and "clean" not in str(path):
        assert checked >= 1


# -- generated stages ----------------------------------------------------------------

def add_skinned_mesh(stage, path, skel, n_joints, n_triangles, influences, rng, method, lowest_weight=0.0):
    """A Mesh at ``path`` of ``n_triangles`` separate random triangles,
    bound to ``skel`` with ``influences`` random joints a point (weights
    from ``lowest_weight`` up, normalised), skinned by ``method``."""
    from pxr import Gf, UsdGeom, Vt

    n_points = 3 * n_triangles
    mesh = UsdGeom.Mesh.Define(stage, path)
    points = rng.normal(size=(n_points, 3))
    mesh.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*p) for p in points]))
    mesh.CreateFaceVertexCountsAttr([3] * n_triangles)
    mesh.CreateFaceVertexIndicesAttr(list(range(n_points)))
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    idx = rng.integers(0, n_joints, size=(n_points, influences))
    w = rng.uniform(lowest_weight, 1, size=(n_points, influences))
    w /= w.sum(axis=1, keepdims=True)
    binding.CreateJointIndicesPrimvar(False, influences).Set(Vt.IntArray([int(i) for i in idx.ravel()]))
    binding.CreateJointWeightsPrimvar(False, influences).Set(Vt.FloatArray([float(x) for x in w.ravel()]))
    binding.CreateSkinningMethodAttr().Set(method)
    return mesh


def random_matrix(rng, scale=True):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    m = Gf.Matrix4d().SetRotate(Gf.Quatd(*q))
    if scale:
        m = Gf.Matrix4d().SetScale(Gf.Vec3d(*rng.uniform(0.5, 1.5, 3))) * m
    m.SetTranslateOnly(Gf.Vec3d(*rng.normal(size=3)))
    return m


def make_stage(path, seed, held=False, moving_parent=False, partial_channels=False):
    rng = np.random.default_rng(seed)
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(5)
    if held:
        stage.SetInterpolationType(Usd.InterpolationTypeHeld)
    parent = UsdGeom.Xform.Define(stage, "/World")
    op = parent.AddTransformOp()
    op.Set(random_matrix(rng))
    if moving_parent:
        for t in (1, 3, 5):
            op.Set(random_matrix(rng), t)
    UsdSkel.Root.Define(stage, "/World/Char")
    skel = UsdSkel.Skeleton.Define(stage, "/World/Char/Skel")
    UsdGeom.Xformable(skel).AddTranslateOp().Set(Gf.Vec3d(*rng.normal(size=3)))
    n = int(rng.integers(2, 9))
    joints = ["j0"]
    for i in range(1, n):
        joints.append(joints[int(rng.integers(0, i))] + f"/j{i}")
    skel.CreateJointsAttr(joints)
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([random_matrix(rng) for _ in joints]))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([random_matrix(rng, False) for _ in joints]))
    anim = UsdSkel.Animation.Define(stage, "/World/Char/Skel/Anim")
    animated = list(rng.permutation(n)[: max(1, n - 1)])
    anim.CreateJointsAttr([joints[i] for i in animated])
    k = len(animated)
    for t in (1, 2.5, 4):
        anim.CreateTranslationsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*rng.normal(size=3)) for _ in range(k)]), t)
        quats = []
        for _ in range(k):
            q = rng.normal(size=4)
            q /= np.linalg.norm(q)
            quats.append(Gf.Quatf(*q))
        anim.CreateRotationsAttr().Set(Vt.QuatfArray(quats), t)
        if not partial_channels:
            anim.CreateScalesAttr().Set(Vt.Vec3hArray([Gf.Vec3h(*rng.uniform(0.5, 2, 3)) for _ in range(k)]), t)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    stage.GetRootLayer().Save()
    return path


@pytest.mark.parametrize("seed", range(12))
def test_random_stages_agree_with_usdskel(tmp_path, seed):
    path = make_stage(tmp_path / f"r{seed}.usda", seed, held=seed % 3 == 1, moving_parent=seed % 2 == 0)
    compare(path, "/World/Char/Skel")


def make_baked_stage(path, seed, n_codes):
    """A stage whose animation has a sample at every time code (as baked
    animation does), under a moving parent, with one root left unanimated."""
    rng = np.random.default_rng(seed)
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(n_codes)
    op = UsdGeom.Xform.Define(stage, "/World").AddTransformOp()
    for t in (1, n_codes // 2, n_codes):
        op.Set(random_matrix(rng), t)
    UsdSkel.Root.Define(stage, "/World/Char")
    skel = UsdSkel.Skeleton.Define(stage, "/World/Char/Skel")
    joints = ["a", "a/b", "a/b/c", "a/d", "e", "e/f"]        # two roots; "e" is not animated
    skel.CreateJointsAttr(joints)
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([random_matrix(rng) for _ in joints]))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([random_matrix(rng, False) for _ in joints]))
    anim = UsdSkel.Animation.Define(stage, "/World/Char/Skel/Anim")
    animated = ["e/f", "a/b", "a", "a/d", "a/b/c"]
    anim.CreateJointsAttr(animated)
    for t in range(1, n_codes + 1):
        q = rng.normal(size=(len(animated), 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        anim.CreateTranslationsAttr().Set(Vt.Vec3fArray.FromNumpy(rng.normal(size=(len(animated), 3)).astype(np.float32)), t)
        anim.CreateRotationsAttr().Set(Vt.QuatfArray([Gf.Quatf(*x) for x in q]), t)
        anim.CreateScalesAttr().Set(Vt.Vec3hArray([Gf.Vec3h(*rng.uniform(0.5, 2, 3)) for _ in animated]), t)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    stage.GetRootLayer().Save()
    return path


def test_long_animations_are_posed_chunk_by_chunk_as_usdskel_poses_them(tmp_path, monkeypatch):
    """Many frames take the chunked path (sampled, composed and walked a few
    frames at a time); chunks of 7 frames here, so chunk edges fall everywhere."""
    import fkcore.animation

    monkeypatch.setattr(fkcore.animation, "CHUNK_MATRICES", 7 * 6)
    path = make_baked_stage(tmp_path / "baked.usda", 3, n_codes=120)
    scene = fkcore.load(path)
    codes = list(scene.default_times)
    rng = np.random.default_rng(4)
    for times in (codes, list(rng.uniform(-5, 130, size=150)), codes[40:] + codes[:40]):
        poses = animation_poses(scene, None, times, None)
        ours = fkcore.forward(scene.skeleton, poses)
        theirs = usdskel_world(path, "/World/Char/Skel", times)
        size = float(np.abs(theirs[..., 3, :3]).max())
        np.testing.assert_allclose(ours, theirs, atol=1e-6 * size, rtol=0)
        # The same matrices composed in one piece and walked from a plain dict.
        whole = fkcore.Poses(poses.values, poses.times, {j: poses.base_local[j] for j in poses.base_local})
        np.testing.assert_array_equal(fkcore.forward(scene.skeleton, whole), ours)


def test_rest_pose_of_a_random_stage_to_1e_9(tmp_path):
    path = make_stage(tmp_path / "rest.usda", 99)
    stage = Usd.Stage.Open(str(path))
    stage.GetPrimAtPath("/World/Char/Skel").RemoveProperty("skel:animationSource")
    stage.GetRootLayer().Save()
    scene = compare(path, "/World/Char/Skel")
    assert scene.default_times is None


def test_usdc_and_usdz_read_the_same(tmp_path):
    src = make_stage(tmp_path / "a.usda", 5)
    layer = Sdf.Layer.FindOrOpen(str(src))
    layer.Export(str(tmp_path / "a.usdc"))
    a = run_fk("pose", src).stdout
    b = run_fk("pose", tmp_path / "a.usdc").stdout
    assert a and a == b


def test_table_names_joints_by_path_with_short_names(tmp_path):
    arm = SAMPLES / "usd" / "openusd" / "testUsdImagingGLUsdSkel" / "arm.usda"
    r = run_fk("pose", arm, "--frames", "1:10:3")
    lines = r.stdout.decode().splitlines()
    assert lines[0] == "frame,joint,x,y,z,time,short_name"
    assert lines[2].startswith("0,Shoulder/Elbow,") and lines[2].endswith(",1.0,Elbow")
    assert [line.split(",")[5] for line in lines[1::3]] == ["1.0", "4.0", "7.0", "10.0"]
    # angle sets by full path or unique short name, on top of the animation
    full = run_fk("pose", arm, "--time", "1", "--set", "Shoulder/Elbow=0,90,0").stdout
    short = run_fk("pose", arm, "--time", "1", "--set", "Elbow=0,90,0").stdout
    assert full == short
    _, pos = table_positions(full)
    np.testing.assert_allclose(pos[2], [0, -2, 2], atol=1e-12)   # pitch 90 about X turns +Z to -Y


# -- bad input ---------------------------------------------------------------------------

def write(tmp_path, text, name="bad.usda"):
    path = tmp_path / name
    path.write_text("#usda 1.0\n" + text)
    return path


SKEL = '''def Skeleton "S" {{
    uniform token[] joints = {joints}
    uniform matrix4d[] restTransforms = {rest}
}}
'''
I4 = "((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1))"


@pytest.mark.parametrize("text, message", [
    ('def Xform "X" {}\n', "has no UsdSkel Skeleton"),
    (SKEL.format(joints='["A", "A/B/C"]', rest=f"[{I4}, {I4}]"), "joint 'A/B/C' has no parent joint 'A/B'"),
    (SKEL.format(joints='["A/B", "A"]', rest=f"[{I4}, {I4}]"), "joint 'A/B' comes before its parent 'A'"),
    (SKEL.format(joints='["A", "A/B"]', rest=f"[{I4}]"), "restTransforms holds 1 matrices for 2 joints"),
])
def test_bad_stages(tmp_path, text, message):
    path = write(tmp_path, text)
    r = run_fk("pose", path)
    assert r.returncode == 2
    err = r.stderr.decode()
    assert err.startswith(f"fk: error: {path}: ") and message in err and err.count("\n") == 1


def test_animation_arrays_must_match_their_joints(tmp_path):
    text = SKEL.format(joints='["A"]', rest=f"[{I4}]").replace(
        "}\n", '    rel skel:animationSource = </S/Anim>\n    def SkelAnimation "Anim" {\n'
               '        uniform token[] joints = ["A"]\n        float3[] translations = [(0,0,0), (1,1,1)]\n    }\n}\n', 1)
    path = write(tmp_path, text)
    r = run_fk("pose", path)
    assert r.returncode == 2 and b"translations at time" in r.stderr and b"hold 2 values for 1 joints" in r.stderr


def test_not_usd_and_external_sublayers(tmp_path):
    bad = tmp_path / "x.usda"
    bad.write_text("hello, not usd")
    r = run_fk("pose", bad)
    assert r.returncode == 2 and r.stderr.decode().startswith(f"fk: error: {bad}: not a USD file")
    outside = tmp_path / "outside.usda"
    outside.write_text("#usda 1.0\n" + SKEL.format(joints='["A"]', rest=f"[{I4}]"))
    inner = tmp_path / "inner"
    inner.mkdir()
    (inner / "main.usda").write_text('#usda 1.0\n(\n    subLayers = [@../outside.usda@]\n)\n')
    r = run_fk("pose", inner / "main.usda")
    assert r.returncode == 2 and b"outside the input's folder (--allow-external-assets to allow)" in r.stderr
    r = run_fk("pose", inner / "main.usda", "--allow-external-assets")
    assert r.returncode == 0, r.stderr


def test_info_lists_skeletons_animation_and_skinned_meshes():
    lbs = SAMPLES / "usd" / "openusd" / "testUsdSkelBakeSkinning" / "lbs.usda"
    text = run_fk("info", lbs).stdout.decode()
    assert "/Root/Skeleton, 3 joints  (chosen)" in text
    assert "/Root/Skeleton/Animation, 3 joints, translations, rotations, scales, time codes 1 to 30" in text
    assert "/Root/Mesh: 40 points, 3 influences per point (vertex), classicLinear, skeleton /Root/Skeleton" in text
    doc = json.loads(run_fk("info", lbs, "--json").stdout)
    assert doc["format"] == "usd" and doc["up"] == "y"
    assert [m["path"] for m in doc["skinned_meshes"]][:3] == ["/Root/Mesh", "/Root/MeshWithFaceVaryingNormals",
                                                              "/Root/MeshWithNormals"]
    several = run_fk("info", SAMPLES / "usd" / "openusd" / "testUsdSkelSkinningQuery" / "jointInfluences.usda")
    assert several.returncode == 2 and b"has 3 skeletons (/Skel1, /Skel2, /Skel3), none with joints" in several.stderr
