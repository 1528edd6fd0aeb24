"""fk mesh on glTF: skinning per the spec, rigid meshes, morph targets, outputs."""

import json

import numpy as np
import pytest

from tests.conftest import SAMPLES, run_fk, validate_gltf
from tests.gltf_builder import Builder
from tests.gltf_reference import Reference, skinned_vertices

CESIUM = SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
SIMPLE = SAMPLES / "gltf" / "SimpleSkin" / "glTF-Embedded" / "SimpleSkin.gltf"
RIGGED = SAMPLES / "gltf" / "RiggedFigure" / "glTF-Embedded" / "RiggedFigure.gltf"


def load_points(path):
    import trimesh

    loaded = trimesh.load(path, process=False)
    if hasattr(loaded, "geometry"):
        return {name: (np.asarray(g.vertices), g) for name, g in loaded.geometry.items()}
    return {"mesh": (np.asarray(loaded.vertices), loaded)}


@pytest.mark.parametrize("sample, node, time", [(CESIUM, 2, 0.7), (SIMPLE, 0, 3.3), (RIGGED, 1, 0.6)])
def test_skinned_vertices_follow_the_spec_formula(tmp_path, sample, node, time):
    out = tmp_path / "posed.glb"
    r = run_fk("mesh", sample, "--time", str(time), "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    expected, expected_normals = skinned_vertices(Reference(sample), node, 0, time)
    (points, mesh), = load_points(out).values()
    assert points.shape == expected.shape                       # same count, same order
    scale = np.abs(expected).max()
    np.testing.assert_allclose(points, expected, atol=2e-6 * scale)   # float32 file
    if expected_normals is not None:
        np.testing.assert_allclose(np.asarray(mesh.vertex_normals), expected_normals, atol=1e-5)
    assert validate_gltf(out)[0]["numErrors"] == 0


def test_every_output_format_holds_the_same_points(tmp_path):
    expected, _ = skinned_vertices(Reference(CESIUM), 2, 0, 1.1)
    for ext in ("glb", "gltf", "obj", "ply"):
        out = tmp_path / f"m.{ext}"
        assert run_fk("mesh", CESIUM, "--time", "1.1", "-o", out, "-q").returncode == 0
        (points, _), = load_points(out).values()
        assert len(points) == len(expected), ext
        np.testing.assert_allclose(points, expected, atol=1e-5, err_msg=ext)
    stl = tmp_path / "m.stl"
    assert run_fk("mesh", CESIUM, "--time", "1.1", "-o", stl, "-q").returncode == 0
    reports = validate_gltf(tmp_path / "m.glb", tmp_path / "m.gltf")
    assert [r["numErrors"] for r in reports] == [0, 0]


def test_several_times_write_a_pattern_of_files(tmp_path):
    r = run_fk("mesh", SIMPLE, "--time", "0,1,2", "-o", tmp_path / "s_{frame:02d}.glb")
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["s_00.glb", "s_01.glb", "s_02.glb"]
    for f, t in enumerate((0, 1, 2)):
        expected, _ = skinned_vertices(Reference(SIMPLE), 0, 0, t)
        (points, _), = load_points(tmp_path / f"s_{f:02d}.glb").values()
        np.testing.assert_allclose(points, expected, atol=1e-6)
    r = run_fk("mesh", SIMPLE, "--time", "0,1", "-o", tmp_path / "one.glb")
    assert r.returncode == 2 and b"2 frames need a pattern with {frame}" in r.stderr


def _rigid_and_morph(tmp_path, joint_sets=1):
    b = Builder()
    root = b.node(name="root", translation=[0, 1, 0], rotation=[0, 0.3826834, 0, 0.9238795])
    bone = b.node(root, name="bone", translation=[0, 1, 0])
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float)
    tri = np.array([[0, 1, 2], [2, 1, 3]])
    delta = np.array([[0, 0, 1], [0, 0, 0], [0, 0, 0], [0, 0, 2]], dtype=float)
    prim = {"attributes": {"POSITION": b.accessor(pos)}, "indices": b.accessor(tri.reshape(-1, 1), 5123),
            "targets": [{"POSITION": b.accessor(delta)}]}
    rigid_prim = {"attributes": {"POSITION": b.accessor(pos)}, "indices": b.accessor(tri.reshape(-1, 1), 5123)}
    if joint_sets == 2:
        prim["attributes"].update({
            "JOINTS_0": b.accessor([[0, 1, 0, 0]] * 4, 5121), "WEIGHTS_0": b.accessor([[0.25, 0.25, 0, 0]] * 4),
            "JOINTS_1": b.accessor([[1, 0, 0, 0]] * 4, 5121), "WEIGHTS_1": b.accessor([[0.5, 0, 0, 0]] * 4)})
    b.doc["meshes"] = [{"primitives": [prim], "weights": [0.5]}, {"primitives": [rigid_prim]}]
    skinned = b.node(None, name="skinned", mesh=0, translation=[9, 9, 9])   # ignored when skinned
    b.node(bone, name="rigid", mesh=1, translation=[0, 0, 1])
    if joint_sets == 2:
        b.doc["nodes"][skinned]["skin"] = 0
        b.doc["skins"] = [{"joints": [root, bone]}]
    b.animate(bone, "rotation", [0, 1], [[0, 0, 0, 1], [0.7071068, 0, 0, 0.7071068]])
    anim = b.doc["animations"][0]
    anim["samplers"].append({"input": anim["samplers"][0]["input"], "output": b.accessor([[0.0], [1.0]])})
    anim["channels"].append({"sampler": 1, "target": {"node": skinned, "path": "weights"}})
    return b.write_gltf(tmp_path / "gen.gltf"), skinned


@pytest.mark.parametrize("joint_sets", [1, 2])
def test_rigid_meshes_morph_targets_and_all_joint_sets(tmp_path, joint_sets):
    path, skinned = _rigid_and_morph(tmp_path, joint_sets)
    ref = Reference(path)
    for t in (0.0, 0.25, 1.0):
        out = tmp_path / f"o{t}.glb"
        r = run_fk("mesh", path, "--time", str(t), "-o", out, "-q")
        assert r.returncode == 0, r.stderr.decode()
        got = load_points(out)
        assert len(got) == 2
        exp_skinned, _ = skinned_vertices(ref, skinned, 0, t)
        exp_rigid, _ = skinned_vertices(ref, 3, 0, t)
        np.testing.assert_allclose(got["skinned"][0], exp_skinned, atol=1e-6)
        np.testing.assert_allclose(got["rigid"][0], exp_rigid, atol=1e-6)
        assert validate_gltf(out)[0]["numErrors"] == 0
    # without an animation time: the mesh's default weights (0.5) and the rest pose
    out = tmp_path / "rest.glb"
    assert run_fk("mesh", path, "-o", out, "-q").returncode == 0
    exp_rest, _ = skinned_vertices(ref, skinned, None, None)
    np.testing.assert_allclose(load_points(out)["skinned"][0], exp_rest, atol=1e-6)


def test_joint_index_past_the_skin_is_refused(tmp_path):
    doc = json.loads(SIMPLE.read_text())
    path = tmp_path / "bad.gltf"
    # JOINTS_0 of SimpleSkin is accessor 2: point the skin at one joint only
    doc["skins"][0]["joints"] = [1]
    doc["skins"][0].pop("inverseBindMatrices")
    path.write_text(json.dumps(doc))
    out = tmp_path / "x.glb"
    r = run_fk("mesh", path, "-o", out)
    assert r.returncode == 2
    assert r.stderr.decode() == f"fk: error: {path}: mesh 0, primitive 0: joint index 1 is past the skin's 1 joint\n"
    assert not out.exists()


def test_bad_output_extensions(tmp_path):
    r = run_fk("mesh", SIMPLE, "-o", tmp_path / "a.fbx")
    assert r.returncode == 2 and b"cannot write '.fbx'" in r.stderr
