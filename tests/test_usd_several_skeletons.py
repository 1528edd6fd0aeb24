"""A USD stage of several Skeletons: fk poses every one (as UsdSkel's
BakeSkinning does) unless --skeleton picks one; checked against UsdSkel's
SkeletonQuery and SkinningQuery."""

import json

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

import fkcore
from tests.conftest import read_csv_table, run_fk, table_positions
from tests.test_usd import add_skinned_mesh, random_matrix, usdskel_world
from tests.test_usd_mesh import usdskel_points

SKEL_A, SKEL_B = "/World/CharA/Skel", "/World/Moved/CharB/Skel"
MESH_A, MESH_B = "/World/CharA/Mesh", "/World/Moved/CharB/Mesh"
CODES_A, CODES_B = (1.0, 3.0, 5.0), (2.0, 4.5, 7.0, 8.0)


def add_character(stage, rng, root, n_joints, codes, method, moving=False):
    """A SkelRoot at ``root`` with a Skeleton of ``n_joints`` (its first
    joint "j0", as in every character here), its own SkelAnimation sampled
    at ``codes`` and a Mesh skinned by ``method``; ``moving``: the
    Skeleton's own transform is animated."""
    UsdSkel.Root.Define(stage, root)
    skel = UsdSkel.Skeleton.Define(stage, root + "/Skel")
    op = UsdGeom.Xformable(skel).AddTransformOp()
    op.Set(random_matrix(rng, scale=False))
    if moving:
        for t in codes[::2]:
            op.Set(random_matrix(rng, scale=False), t)
    joints = ["j0"]
    for i in range(1, n_joints):
        joints.append(joints[int(rng.integers(0, i))] + f"/j{i}")
    skel.CreateJointsAttr(joints)
    # rigid rest and bind transforms: dual-quaternion skinning needs them rigid
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([random_matrix(rng, scale=False) for _ in joints]))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([random_matrix(rng, scale=False) for _ in joints]))
    anim = UsdSkel.Animation.Define(stage, root + "/Skel/Anim")
    animated = [joints[i] for i in rng.permutation(n_joints)]
    anim.CreateJointsAttr(animated)
    for t in codes:
        anim.CreateTranslationsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*rng.normal(size=3)) for _ in animated]), t)
        quats = [q / np.linalg.norm(q) for q in rng.normal(size=(len(animated), 4))]
        anim.CreateRotationsAttr().Set(Vt.QuatfArray([Gf.Quatf(*map(float, q)) for q in quats]), t)
        # (UsdSkel poses an animation only with all three channels authored)
        anim.CreateScalesAttr().Set(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * len(animated)), t)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    add_skinned_mesh(stage, root + "/Mesh", skel, n_joints, 8, 2, rng, method, lowest_weight=0.1)


def two_skeleton_stage(path, seed=7):
    """Skeleton A (3 joints, keys at 1, 3, 5, linear blend skinning) and B
    (5 joints, keys at 2, 4.5, 7, 8, dual quaternions) under an animated,
    scaled Xform, each with its own animation and skinned mesh."""
    rng = np.random.default_rng(seed)
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.Xform.Define(stage, "/World")
    add_character(stage, rng, "/World/CharA", 3, CODES_A, "classicLinear")
    moved = UsdGeom.Xform.Define(stage, "/World/Moved")
    op = moved.AddTransformOp()
    for t in (2.0, 8.0):
        op.Set(Gf.Matrix4d().SetScale(Gf.Vec3d(2.0, 2.0, 2.0)) * random_matrix(rng, scale=False), t)
    add_character(stage, rng, "/World/Moved/CharB", 5, CODES_B, "dualQuaternion", moving=True)
    stage.GetRootLayer().Save()
    return path


@pytest.fixture(scope="module")
def stage_path(tmp_path_factory):
    return two_skeleton_stage(tmp_path_factory.mktemp("several") / "two.usda")


def joint_paths(path, skel_path):
    stage = Usd.Stage.Open(str(path))
    return [str(j) for j in UsdSkel.Skeleton(stage.GetPrimAtPath(skel_path)).GetJointsAttr().Get()]


def test_pose_puts_every_skeleton_in_one_table(stage_path):
    r = run_fk("pose", stage_path)
    assert r.returncode == 0, r.stderr
    header, rows = read_csv_table(r.stdout)
    assert header == ["frame", "joint", "x", "y", "z", "time", "short_name", "skeleton"]
    names = ([f"{SKEL_A}:{j}" for j in joint_paths(stage_path, SKEL_A)]
             + [f"{SKEL_B}:{j}" for j in joint_paths(stage_path, SKEL_B)])
    codes = sorted(set(CODES_A) | set(CODES_B))       # every skeleton's time codes
    assert [r[1] for r in rows] == names * len(codes)
    assert [float(r[5]) for r in rows[::len(names)]] == codes
    assert [r[7] for r in rows[:len(names)]] == [SKEL_A] * 3 + [SKEL_B] * 5
    assert [r[6] for r in rows[:len(names)]] == [n.rsplit("/", 1)[-1].rsplit(":", 1)[-1] for n in names]
    # world positions: UsdSkel's joint world transforms (the prims' world
    # transforms included) of each skeleton, side by side
    _, ours = table_positions(r.stdout)
    theirs = np.concatenate([usdskel_world(stage_path, SKEL_A, codes), usdskel_world(stage_path, SKEL_B, codes)],
                            axis=1)[..., 3, :3].reshape(-1, 3)
    np.testing.assert_allclose(ours, theirs, atol=1e-6 * max(1.0, np.abs(theirs).max()), rtol=0)


def test_matrices_agree_with_usdskel_between_and_outside_samples(stage_path):
    scene = fkcore.load(stage_path)
    times = [0.0, 1.0, 1.7, 2.0, 3.3, 4.5, 6.1, 8.0, 9.5]
    poses = fkcore.sampling.animation_poses(scene, None, times, None)
    ours = fkcore.forward(scene.skeleton, poses)
    theirs = np.concatenate([usdskel_world(stage_path, SKEL_A, times), usdskel_world(stage_path, SKEL_B, times)],
                            axis=1)
    np.testing.assert_allclose(ours, theirs, atol=1e-6 * max(1.0, np.abs(theirs[..., 3, :3]).max()), rtol=0)
    # the rest pose (no --time): each skeleton's rest transforms, concatenated
    # by UsdSkel, in its prim's world space at the default time
    stage = Usd.Stage.Open(str(stage_path))
    theirs = []
    for skel_path in (SKEL_A, SKEL_B):
        skel = UsdSkel.Skeleton(stage.GetPrimAtPath(skel_path))
        topology = UsdSkel.Topology(skel.GetJointsAttr().Get())
        in_skel = np.array(UsdSkel.ConcatJointTransforms(topology, skel.GetRestTransformsAttr().Get()))
        to_world = np.array(UsdGeom.Xformable(skel.GetPrim()).ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
        theirs.append(in_skel @ to_world)
    np.testing.assert_allclose(fkcore.forward(scene.skeleton)[0], np.concatenate(theirs), atol=1e-9 * 10, rtol=0)


def test_mesh_skins_each_mesh_with_its_own_skeleton(stage_path, tmp_path):
    times = [1.0, 2.0, 3.3, 4.5, 8.0]
    r = run_fk("mesh", stage_path, "--time", ",".join(map(str, times)), "-o", tmp_path / "posed_{frame}.usda")
    assert r.returncode == 0, r.stderr
    for f, t in enumerate(times):
        written = Usd.Stage.Open(str(tmp_path / f"posed_{f}.usda"))
        for mesh_path, skel_path in ((MESH_A, SKEL_A), (MESH_B, SKEL_B)):
            ours = np.array(UsdGeom.Mesh(written.GetPrimAtPath(mesh_path)).GetPointsAttr().Get())
            theirs = usdskel_points(stage_path, mesh_path, skel_path, t)
            np.testing.assert_allclose(ours, theirs, atol=1e-4 * max(1.0, np.abs(theirs).max()), rtol=0)


def test_dual_quaternion_mesh_is_skinned_in_its_own_skeletons_space(stage_path):
    """Mesh B's dual quaternions need B's world transform (A's is another)."""
    from fkcore import posing

    scene = fkcore.load(stage_path)
    parts, _ = posing.mesh_parts(scene)
    times = [2.0, 4.5, 8.0]
    poses = fkcore.sampling.animation_poses(scene, None, times, None)
    spaces = posing.mesh_spaces(scene, parts, poses)
    by_name = dict(zip([p.name for p in parts], spaces))
    assert not np.allclose(by_name[MESH_A], by_name[MESH_B])
    stage = Usd.Stage.Open(str(stage_path))
    for f, t in enumerate(times):
        for mesh_path, skel_path in ((MESH_A, SKEL_A), (MESH_B, SKEL_B)):
            expected = np.array(UsdGeom.Xformable(stage.GetPrimAtPath(skel_path)).ComputeLocalToWorldTransform(t))
            np.testing.assert_allclose(by_name[mesh_path][f], expected, atol=1e-12)


def test_skeleton_picks_one_and_its_table_is_as_for_a_one_skeleton_stage(stage_path, tmp_path):
    r = run_fk("pose", stage_path, "--skeleton", SKEL_B)
    assert r.returncode == 0, r.stderr
    header, rows = read_csv_table(r.stdout)
    assert header == ["frame", "joint", "x", "y", "z", "time", "short_name"]
    assert [row[1] for row in rows[:5]] == joint_paths(stage_path, SKEL_B)
    assert [float(row[5]) for row in rows[::5]] == list(CODES_B)
    _, ours = table_positions(r.stdout)
    theirs = usdskel_world(stage_path, SKEL_B, CODES_B)[..., 3, :3].reshape(-1, 3)
    np.testing.assert_allclose(ours, theirs, atol=1e-6 * max(1.0, np.abs(theirs).max()), rtol=0)
    # the same bytes as the stage holding skeleton B alone
    alone = tmp_path / "alone.usda"
    alone.write_bytes(stage_path.read_bytes())
    stage = Usd.Stage.Open(str(alone))
    stage.RemovePrim("/World/CharA")
    stage.GetRootLayer().Save()
    assert run_fk("pose", alone).stdout == r.stdout
    # fk mesh with --skeleton: B's mesh skinned, A's placed by its transform
    r = run_fk("mesh", stage_path, "--skeleton", SKEL_B, "--time", "4.5", "-o", tmp_path / "b.usda")
    assert r.returncode == 0 and b"/World/CharA/Mesh: bound to another skeleton" in r.stderr
    written = Usd.Stage.Open(str(tmp_path / "b.usda"))
    points = np.array(UsdGeom.Mesh(written.GetPrimAtPath(MESH_B)).GetPointsAttr().Get())
    theirs = usdskel_points(stage_path, MESH_B, SKEL_B, 4.5)
    np.testing.assert_allclose(points, theirs, atol=1e-4 * max(1.0, np.abs(theirs).max()), rtol=0)


def test_an_unknown_skeleton_is_refused_naming_the_skeletons(stage_path):
    r = run_fk("pose", stage_path, "--skeleton", "/World/Nope")
    assert r.returncode == 2 and not r.stdout
    assert r.stderr.decode() == (f"fk: error: {stage_path}: no Skeleton at '/World/Nope' "
                                 f"(skeletons: {SKEL_A}, {SKEL_B})\n")


def test_joints_are_named_by_unique_joint_paths_and_short_names(stage_path):
    scene = fkcore.load(stage_path)
    sk = scene.skeleton
    assert sk.n_joints == 8 and len(set(sk.names)) == 8 and sk.roots == (0, 3)
    # "j0" is in both skeletons: only the full name says which
    assert "j0" not in sk.aliases and sk.resolve(f"{SKEL_B}:j0") == 3
    b_paths = joint_paths(stage_path, SKEL_B)
    unique = next(p for p in b_paths if "/" in p and p not in joint_paths(stage_path, SKEL_A))
    assert sk.resolve(unique) == 3 + b_paths.index(unique)
    r = run_fk("pose", stage_path, "--joints", f"{SKEL_B}:j0,{SKEL_A}:j0", "--time", "2")
    assert [row[1] for row in read_csv_table(r.stdout)[1]] == [f"{SKEL_B}:j0", f"{SKEL_A}:j0"]
    # a name both skeletons answer to is ambiguous, said as such, with each joint it could be
    r = run_fk("pose", stage_path, "--set", "j0=0,10,0", "--time", "2")
    err = r.stderr.decode()
    assert r.returncode == 2 and err.count("\n") == 1, err
    assert f"joint name 'j0' is ambiguous: 2 joints answer to it ('{SKEL_A}:j0', '{SKEL_B}:j0')" in err
    # so in an angle set's pose objects and columns
    for name, text in (("a.json", '{"j0": [0, 10, 0]}'), ("a.csv", "j0.0,j0.1,j0.2\n0,10,0\n")):
        (stage_path.parent / name).write_text(text)
        r = run_fk("pose", stage_path, "-a", stage_path.parent / name)
        assert r.returncode == 2 and "joint name 'j0' is ambiguous" in r.stderr.decode(), r.stderr


@pytest.mark.parametrize("fmt", ["jsonl", "json", "tsv"])
def test_every_table_format_carries_the_skeleton_column(stage_path, fmt):
    r = run_fk("pose", stage_path, "--time", "2", "--format", fmt)
    assert r.returncode == 0, r.stderr
    expected = [SKEL_A] * 3 + [SKEL_B] * 5
    if fmt == "json":
        assert json.loads(r.stdout)["skeleton"] == expected
    elif fmt == "jsonl":
        assert [json.loads(line)["skeleton"] for line in r.stdout.splitlines()] == expected
    else:
        lines = r.stdout.decode().splitlines()
        assert lines[0].split("\t")[-1] == "skeleton"
        assert [line.split("\t")[-1] for line in lines[1:]] == expected


def test_parquet_table_carries_the_skeleton_column(stage_path, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    r = run_fk("pose", stage_path, "--time", "2", "-o", tmp_path / "t.parquet")
    assert r.returncode == 0, r.stderr
    table = pq.read_table(tmp_path / "t.parquet")
    assert table.column("skeleton").to_pylist() == [SKEL_A] * 3 + [SKEL_B] * 5


def test_info_lists_both_skeletons_and_their_animations(stage_path):
    doc = json.loads(run_fk("info", stage_path, "--json").stdout)
    assert [(s["path"], s["joints"], s["chosen"]) for s in doc["skeletons"]] == [(SKEL_A, 3, True), (SKEL_B, 5, True)]
    assert [(a["path"], a["start"], a["end"]) for a in doc["skel_animations"]] == [
        (SKEL_A + "/Anim", 1.0, 5.0), (SKEL_B + "/Anim", 2.0, 8.0)]
    assert {m["path"]: m["skeleton"] for m in doc["skinned_meshes"]} == {MESH_A: SKEL_A, MESH_B: SKEL_B}


def test_convert_writes_one_hierarchy_of_every_skeletons_joints(stage_path, tmp_path):
    out = tmp_path / "both.glb"
    r = run_fk("convert", stage_path, "--time", "2,8", "-o", out)
    assert r.returncode == 0, r.stderr
    source = run_fk("pose", stage_path, "--time", "2,8")
    converted = run_fk("pose", out, "--frames", "0:1")
    keys, ours = table_positions(converted.stdout)
    source_keys, theirs = table_positions(source.stdout)
    assert keys == source_keys                    # the same joints, names and order
    np.testing.assert_allclose(ours, theirs, atol=1e-5 * max(1.0, np.abs(theirs).max()), rtol=0)


def test_a_skeleton_without_joints_is_left_out_with_a_warning(tmp_path):
    path = tmp_path / "one_empty.usda"
    path.write_text('#usda 1.0\ndef Skeleton "Empty" {\n}\n'
                    'def Skeleton "S" {\n    uniform token[] joints = ["A", "A/B"]\n'
                    '    uniform matrix4d[] restTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1)), '
                    '((1,0,0,0),(0,1,0,0),(0,0,1,0),(1,2,3,1))]\n}\n')
    r = run_fk("pose", path)
    assert r.returncode == 0
    assert r.stderr.decode() == f"fk: warning: {path}: skeleton /Empty has no joints: left out\n"
    assert r.stdout.decode().splitlines() == ["frame,joint,x,y,z,short_name", "0,A,0.0,0.0,0.0,A",
                                              "0,A/B,1.0,2.0,3.0,B"]
