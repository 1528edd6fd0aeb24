"""fk mesh on JSON hierarchies: link geometry rigidly attached, checked against fk pose."""

import json

import numpy as np
import pytest

import fkcore
from fkcore.formats.json.links import DEFAULT_SEGMENTS, parts_for
from tests.conftest import SAMPLES, read_csv_table, run_fk, run_fk_subprocess, validate_gltf

ARM4 = SAMPLES / "arm4" / "arm4.json"
ARM4_ANGLES = SAMPLES / "arm4" / "arm4.angles.csv"
HUMANOID = SAMPLES / "humanoid" / "humanoid.json"


def world_from_table(hierarchy, angles):
    """{(frame, joint): 4x4} from fk pose's matrix columns: the test's view of the pose."""
    header, rows = read_csv_table(run_fk("pose", hierarchy, "-a", angles, "--columns", "matrix").stdout)
    start = header.index("m00")
    return {(int(r[0]), r[1]): np.array([float(v) for v in r[start:start + 16]]).reshape(4, 4) for r in rows}


def load_points(path):
    import trimesh

    loaded = trimesh.load(path, process=False)
    if hasattr(loaded, "geometry"):
        return {name: np.asarray(g.vertices) for name, g in loaded.geometry.items()}
    return {"mesh": np.asarray(loaded.vertices)}


def test_default_bones_run_from_joint_to_child_in_every_frame(tmp_path):
    world = world_from_table(ARM4, ARM4_ANGLES)
    out = tmp_path / "arm_{frame}.ply"
    r = run_fk_subprocess("mesh", ARM4, "-a", ARM4_ANGLES, "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    scene = fkcore.load(ARM4)
    parts = parts_for(scene)
    assert [p.name for p in parts] == ["link0->link1", "link1->link2", "link1->link3", "link2->tip2", "link3->tip3"]
    per_bone = 2 * DEFAULT_SEGMENTS + 2
    for f in range(6):
        (points,) = load_points(tmp_path / f"arm_{f}.ply").values()
        assert points.shape == (len(parts) * per_bone, 3)
        for b, part in enumerate(parts):
            bone = points[b * per_bone:(b + 1) * per_bone]
            parent, child = part.name.split("->")
            # the cap centres sit on the two joints, as fk pose puts them
            np.testing.assert_allclose(bone[2 * DEFAULT_SEGMENTS], world[(f, parent)][3, :3], atol=1e-6)
            np.testing.assert_allclose(bone[2 * DEFAULT_SEGMENTS + 1], world[(f, child)][3, :3], atol=1e-6)
            # and every vertex is the rest geometry moved by the joint's world matrix
            expected = part.positions @ world[(f, parent)][:3, :3] + world[(f, parent)][3, :3]
            np.testing.assert_allclose(bone, expected, atol=1e-6)


def hierarchy_with_shapes(tmp_path):
    import trimesh

    trimesh.creation.icosahedron().export(tmp_path / "gem.obj")
    doc = {"joints": [
        {"name": "root", "rotate": "z", "geometry": {"shape": "box", "size": [0.3, 0.2], "color": [1, 0, 0]}},
        {"name": "a", "parent": "root", "offset": [1, 0, 0], "rotate": "ypr",
         "geometry": [{"shape": "cylinder", "radius": 0.05, "length": 0.8, "direction": [0, 1, 0]},
                      {"shape": "sphere", "radius": 0.1, "offset": [0, 0, 0.5]}]},
        {"name": "b", "parent": "a", "offset": [0, 1, 0], "rotate": "x",
         "geometry": {"shape": "capsule", "radius": 0.1, "length": 0.6, "direction": [0, 0, 1]}},
        {"name": "c", "parent": "b", "offset": [0, 0, 1],
         "geometry": {"shape": "mesh", "file": "gem.obj", "scale": 0.2, "rotation": [0, 90, 0],
                      "offset": [0, 0, 0.3]}},
        {"name": "d", "parent": "b", "offset": [0, 0.5, 0], "geometry": {"shape": "cone"}},
    ]}
    path = tmp_path / "shapes.json"
    path.write_text(json.dumps(doc))
    return path


def test_every_shape_follows_its_joint(tmp_path):
    path = hierarchy_with_shapes(tmp_path)
    angles = tmp_path / "a.json"
    angles.write_text(json.dumps({"frames": [{}, {"root": 30, "a": [10, 20, 30], "b": 45}]}))
    world = world_from_table(path, angles)
    scene = fkcore.load(path)
    parts = parts_for(scene)
    assert [p.name for p in parts] == ["root", "a.0", "a.1", "b", "c", "d"]
    r = run_fk("mesh", path, "-a", angles, "--split", "-o", tmp_path / "s_{frame}.glb")
    assert r.returncode == 0, r.stderr.decode()
    for f in range(2):
        got = load_points(tmp_path / f"s_{f}.glb")
        for part in parts:
            joint = scene.skeleton.names[part.joint]
            m = world[(f, joint)]
            np.testing.assert_allclose(got[part.name], part.positions @ m[:3, :3] + m[3, :3], atol=1e-6)
        assert validate_gltf(tmp_path / f"s_{f}.glb")[0]["numErrors"] == 0
    # the gem mesh keeps its file's vertex count
    import trimesh

    assert len(parts[4].positions) == len(trimesh.load(tmp_path / "gem.obj", process=False).vertices)


@pytest.mark.parametrize("ext", ["glb", "gltf", "obj", "ply", "stl", "usda", "usdc"])
def test_every_format_round_trips(tmp_path, ext):
    out = tmp_path / f"h.{ext}"
    r = run_fk("mesh", HUMANOID, "--set", "l_elbow=-45", "-o", out, "-q")
    assert r.returncode == 0, r.stderr.decode()
    scene = fkcore.load(HUMANOID)
    parts = parts_for(scene)
    world = fkcore.forward(scene.skeleton, fkcore.poses.sets_only(scene.skeleton, ["l_elbow=-45"]))[0]
    expected = np.concatenate([p.positions @ world[p.joint, :3, :3] + world[p.joint, 3, :3] for p in parts])
    if ext.startswith("usd"):
        from pxr import Usd, UsdGeom

        from tests.test_usd_mesh import usd_validation_errors

        stage = Usd.Stage.Open(str(out))
        assert usd_validation_errors(stage) == []
        meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
        assert len(meshes) == 1
        got = np.array(UsdGeom.Mesh(meshes[0]).GetPointsAttr().Get())
    elif ext == "stl":
        import trimesh

        tri = trimesh.load(out, process=False)
        assert len(tri.faces) == sum(len(p.faces) for p in parts)
        return
    else:
        (got,) = load_points(out).values()
    assert got.shape == expected.shape
    np.testing.assert_allclose(got, expected, atol=1e-6)
    if ext in ("glb", "gltf"):
        assert validate_gltf(out)[0]["numErrors"] == 0


@pytest.mark.parametrize("geometry, message", [
    ({"shape": "mesh", "file": "../outside.obj"}, "is outside the hierarchy's folder"),
    ({"shape": "mesh", "file": "missing.obj"}, "does not exist"),
    ({"shape": "mesh", "file": "x" * 300 + ".obj"}, "cannot be looked up ([Errno 36] File name too long"),
    ({"shape": "mesh"}, "a mesh needs \"file\""),
    ({"shape": "capsule", "radius": 1, "length": 1}, "needs a length of at least 2"),
    ({"shape": "blob"}, "geometry"),
    ({"shape": "box", "size": [1, 1, 1]}, "a box takes size [width, depth]"),
])
def test_bad_geometry(tmp_path, geometry, message):
    path = tmp_path / "h.json"
    path.write_text(json.dumps({"joints": [{"name": "a", "geometry": geometry}]}))
    (tmp_path.parent / "outside.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    r = run_fk("mesh", path, "-o", tmp_path / "x.glb")
    assert r.returncode == 2 and message.encode() in r.stderr and r.stderr.count(b"\n") == 1, r.stderr
    assert not (tmp_path / "x.glb").exists()


def test_external_mesh_allowed_on_request(tmp_path):
    (tmp_path / "outside.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    inner = tmp_path / "inner"
    inner.mkdir()
    (inner / "h.json").write_text(json.dumps({"joints": [{"name": "a", "geometry": {"shape": "mesh",
                                                                                     "file": "../outside.obj"}}]}))
    assert run_fk("mesh", inner / "h.json", "-o", tmp_path / "x.glb").returncode == 2
    assert run_fk("mesh", inner / "h.json", "--allow-external-assets", "-o", tmp_path / "x.glb").returncode == 0


@pytest.mark.parametrize("ext", ["glb", "usda"])
def test_animate_writes_one_file_that_replays_every_frame(tmp_path, ext):
    out = tmp_path / f"anim.{ext}"
    r = run_fk("mesh", ARM4, "-a", ARM4_ANGLES, "--animate", "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    assert run_fk("mesh", ARM4, "-a", ARM4_ANGLES, "-o", tmp_path / "f_{frame}.ply", "-q").returncode == 0
    for f in range(6):
        t = f / 30 if ext == "glb" else f
        replay = tmp_path / f"r{f}.ply"
        r = run_fk("mesh", out, "--time", repr(float(t)), "--merge", "-o", replay, "-q")
        assert r.returncode == 0, r.stderr.decode()
        (expected,) = load_points(tmp_path / f"f_{f}.ply").values()
        (got,) = load_points(replay).values()
        np.testing.assert_allclose(got, expected, atol=1e-5)
    if ext == "glb":
        assert validate_gltf(out)[0]["numErrors"] == 0
    else:
        from pxr import Usd

        from tests.test_usd_mesh import usd_validation_errors

        assert usd_validation_errors(Usd.Stage.Open(str(out))) == []
