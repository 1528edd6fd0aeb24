"""glTF 2.0 in: the Khronos samples and generated files against independent oracles."""

import json
import math
import struct

import numpy as np
import pytest

import fkcore
from fkcore.errors import InputError
from fkcore.sampling import animation_poses
from tests.conftest import SAMPLES, run_fk, table_positions
from tests.gltf_builder import Builder
from tests.gltf_reference import Reference

GLTF = SAMPLES / "gltf"
KHRONOS = [
    GLTF / "SimpleSkin" / "glTF-Embedded" / "SimpleSkin.gltf",
    GLTF / "RiggedSimple" / "glTF-Embedded" / "RiggedSimple.gltf",
    GLTF / "RiggedFigure" / "glTF-Embedded" / "RiggedFigure.gltf",
    GLTF / "CesiumMan" / "glTF" / "CesiumMan.gltf",
    GLTF / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb",
]


def posed(path, times, **options):
    scene = fkcore.load(path, **options)
    poses = animation_poses(scene, None, list(times), None)
    return scene, fkcore.forward(scene.skeleton, poses)


def test_every_khronos_sample_is_bundled():
    assert all(p.exists() for p in KHRONOS)


@pytest.mark.parametrize("path", KHRONOS, ids=lambda p: p.name)
def test_animated_joints_match_an_independent_evaluation(path):
    ref = Reference(path)
    scene = fkcore.load(path)
    anim = scene.animations[0]
    keys = sorted({t for tr in anim.tracks for t in tr.times})
    times = [anim.start - 1.0, anim.start, keys[len(keys) // 2], 0.5 * (keys[-2] + keys[-1]),
             anim.start + 0.37 * anim.duration, anim.end, anim.end + 3.0]
    _, world = posed(path, times)
    size = max(1.0, float(np.abs(world[..., 3, :3]).max()))
    for j, node in enumerate(scene.skeleton.attributes["node"]):
        for f, t in enumerate(times):
            expected = ref.world(node, 0, t).T           # column-vector -> row-vector
            np.testing.assert_allclose(world[f, j], expected, atol=1e-9 * size, rtol=0)


@pytest.mark.parametrize("path", KHRONOS, ids=lambda p: p.name)
def test_rest_pose_is_the_files_static_scene_per_trimesh(path):
    import trimesh  # its scene graph: an oracle nobody here wrote
    loaded = trimesh.load(path)
    scene = fkcore.load(path)
    world = fkcore.forward(scene.skeleton)[0]
    doc_nodes = Reference(path).doc["nodes"]
    checked = 0
    for j, node in enumerate(scene.skeleton.attributes["node"]):
        key = doc_nodes[node].get("name") or str(node)
        if key not in loaded.graph.nodes:
            continue
        matrix, _ = loaded.graph.get(frame_to=key)
        np.testing.assert_allclose(world[j], np.asarray(matrix).T, atol=1e-5)   # float32 data
        checked += 1
    assert checked >= scene.skeleton.n_joints - 1


def test_glb_and_gltf_of_cesium_man_agree_exactly():
    a = run_fk("pose", KHRONOS[3], "--fps", "10")
    b = run_fk("pose", KHRONOS[4], "--fps", "10")
    assert a.returncode == 0 and a.stdout == b.stdout
    header = a.stdout.split(b"\n", 1)[0].decode()
    assert header == "frame,joint,x,y,z,time,node"


def test_cli_table_has_node_and_time_columns():
    r = run_fk("pose", KHRONOS[0], "--time", "0,1.25", "--time", "5.5")
    lines = r.stdout.decode().splitlines()
    assert lines[0] == "frame,joint,x,y,z,time,node"
    assert lines[1] == "0,node#0,0.0,0.0,0.0,0.0,0"
    assert lines[-1].endswith(",5.5,2") and lines[-1].startswith("2,node#2,")


def test_fps_samples_start_to_end_inclusive():
    scene = fkcore.load(KHRONOS[0])
    poses = animation_poses(scene, None, None, 2.0)
    np.testing.assert_allclose(poses.times, np.arange(12) * 0.5)   # 0 .. 5.5


def test_angles_apply_on_top_of_the_animated_pose():
    scene = fkcore.load(KHRONOS[0])
    j = scene.skeleton.index["node#1"]
    r = run_fk("pose", KHRONOS[0], "--time", "1", "--set", "node#1=0,0,90", "--columns", "matrix")
    _, pos = table_positions(r.stdout)
    ref = Reference(KHRONOS[0])
    animated = ref.local(2, 0, 1.0).T @ np.eye(4)
    roll = fkcore.transforms.rotation_z(math.pi / 2)
    world1 = roll @ ref.local(1).T
    world2 = animated @ world1
    np.testing.assert_allclose(pos[j], world1[3, :3], atol=1e-12)
    np.testing.assert_allclose(pos[2], world2[3, :3], atol=1e-12)


# -- generated files: every accessor layout -------------------------------------------

def _two_bones(b: Builder):
    root = b.node(name="root", translation=[0, 1, 0])
    arm = b.node(root, name="arm", translation=[1, 0, 0], rotation=[0, 0, 0.3826834, 0.9238795])
    b.node(arm, name="hand", translation=[0.5, 0, 0], scale=[2, 2, 2])
    return root, arm


@pytest.mark.parametrize("interpolation", ["LINEAR", "STEP", "CUBICSPLINE"])
@pytest.mark.parametrize("layout", ["plain", "strided", "sparse", "normalized-short", "normalized-byte"])
def test_generated_animation_layouts(tmp_path, interpolation, layout):
    b = Builder()
    root, arm = _two_bones(b)
    times = [0.0, 0.5, 1.25, 2.0]
    rng = np.random.default_rng(5)
    quats = rng.normal(size=(4, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    trans = rng.normal(size=(4, 3))
    if interpolation == "CUBICSPLINE":
        quats = np.stack([rng.normal(size=(4, 4)) * 0.1, quats, rng.normal(size=(4, 4)) * 0.1], 1).reshape(-1, 4)
        trans = np.stack([rng.normal(size=(4, 3)), trans, rng.normal(size=(4, 3))], 1).reshape(-1, 3)
    if layout == "normalized-short":
        b.animate(arm, "rotation", times, np.round(quats * 32767), interpolation, component=5122, normalized=True)
    elif layout == "normalized-byte":
        b.animate(arm, "rotation", times, np.round(quats * 127), interpolation, component=5120, normalized=True)
    else:
        b.animate(arm, "rotation", times, quats, interpolation)
    if layout == "strided":
        anim = b.doc["animations"][0]
        out = b.accessor(trans, stride=16)
        anim["samplers"].append({"input": anim["samplers"][0]["input"], "output": out, "interpolation": interpolation})
        anim["channels"].append({"sampler": 1, "target": {"node": root, "path": "translation"}})
    elif layout == "sparse":
        anim = b.doc["animations"][0]
        base = np.zeros_like(trans)
        out = b.accessor(base, sparse=([1, 3], trans[[1, 3]]))
        anim["samplers"].append({"input": anim["samplers"][0]["input"], "output": out, "interpolation": interpolation})
        anim["channels"].append({"sampler": 1, "target": {"node": root, "path": "translation"}})
    else:
        b.animate(root, "translation", times, trans, interpolation)
    path = b.write_gltf(tmp_path / "gen.gltf")
    ref = Reference(path)
    sample_times = [-1, 0, 0.1, 0.5, 0.9, 1.25, 1.7, 2.0, 3.0]
    scene, world = posed(path, sample_times)
    for j, node in enumerate(scene.skeleton.attributes["node"]):
        for f, t in enumerate(sample_times):
            np.testing.assert_allclose(world[f, j], ref.world(node, 0, t).T, atol=1e-9)


def test_exact_key_time_gives_the_stored_value(tmp_path):
    b = Builder()
    root, _ = _two_bones(b)
    b.animate(root, "translation", [0.0, 1.0, 2.0], [[0, 0, 0], [0.1, 0.2, 0.3], [1, 1, 1]])
    path = b.write_gltf(tmp_path / "k.gltf")
    _, world = posed(path, [1.0])
    assert world[0, 0, 3, :3].tolist() == np.float32([0.1, 0.2, 0.3]).astype(np.float64).tolist()


def test_external_bin_glb_and_node_matrix(tmp_path):
    b = Builder()
    m = fkcore.transforms.rotation_x(0.3) @ fkcore.transforms.translation([1, 2, 3])
    root = b.node(name="m", matrix=m.ravel().tolist())      # row-major = glTF's column-major
    b.node(root, name="tip", translation=[0, 0, 1])
    b.accessor([[0.0]])
    gltf = b.write_gltf(tmp_path / "ext.gltf", external_bin="ext.bin")
    glb = b.write_glb(tmp_path / "ext.glb")
    for path in (gltf, glb):
        world = fkcore.forward(fkcore.load(path).skeleton)[0]
        np.testing.assert_allclose(world[0], m, atol=1e-15)
        np.testing.assert_allclose(world[1, 3, :3], (np.array([0, 0, 1, 1]) @ m)[:3], atol=1e-12)


def test_names_missing_and_duplicate_are_made_unique(tmp_path):
    b = Builder()
    r = b.node(name="bone")
    b.node(r, name="bone")
    b.node(r)
    b.node(r, name="solo")
    b.accessor([[0.0]])
    sk = fkcore.load(b.write_gltf(tmp_path / "n.gltf")).skeleton
    assert sk.names == ("bone#0", "bone#1", "node#2", "solo")
    assert sk.attributes["node"] == (0, 1, 2, 3)


def test_scene_choice(tmp_path):
    b = Builder()
    b.node(name="a")
    b.doc["nodes"].append({"name": "b"})
    b.doc["scenes"].append({"name": "second", "nodes": [1]})
    b.accessor([[0.0]])
    del b.doc["scene"]
    path = b.write_gltf(tmp_path / "s.gltf")
    assert fkcore.load(path).skeleton.names == ("a",)                  # no "scene": scene 0
    assert fkcore.load(path, scene="second").skeleton.names == ("b",)
    assert fkcore.load(path, scene="1").skeleton.names == ("b",)
    with pytest.raises(InputError, match="no scene named 'secnd' \\(did you mean 'second'\\?\\)"):
        fkcore.load(path, scene="secnd")


# -- bad input -----------------------------------------------------------------------

def _glb_bytes(tmp_path):
    b = Builder()
    _two_bones(b)
    b.accessor([[0.0]])
    return b.write_glb(tmp_path / "ok.glb").read_bytes()


def _bad_doc(tmp_path, mutate, name="bad.gltf"):
    b = Builder()
    root, arm = _two_bones(b)
    b.animate(arm, "rotation", [0, 1], [[0, 0, 0, 1], [0, 0, 1, 0]])
    doc = b._finish("data:application/octet-stream;base64," + __import__("base64").b64encode(bytes(b.blob)).decode())
    mutate(doc)
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d["accessors"][0].update(count=50), "accessor 0: 50 elements need"),
    (lambda d: d["bufferViews"][0].update(byteOffset=10_000), "bufferView 0: bytes 10000"),
    (lambda d: d["buffers"][0].update(uri="missing.bin"), "buffer 0: missing file 'missing.bin'"),
    (lambda d: d["buffers"][0].update(uri="../escape.bin"), "escapes the input's folder"),
    (lambda d: d["buffers"][0].update(uri="/etc/passwd"), "is absolute or has a scheme"),
    (lambda d: d["buffers"][0].update(uri="http://example.invalid/x.bin"), "is absolute or has a scheme"),
    (lambda d: d["nodes"][2].update(children=[0]), "reached twice"),
    (lambda d: d["nodes"][0].update(translation=[0, 1]), "node 0: translation must be 3 numbers"),
    (lambda d: d["nodes"][0].update(matrix=[1] * 15), "node 0: matrix must be 16 numbers"),
    (lambda d: d["asset"].update(version="1.0"), "glTF version 1.0 is not supported"),
    (lambda d: d.pop("asset"), "no \"asset\" object"),
    (lambda d: d["accessors"][0].update(componentType=9999), "unknown componentType 9999"),
    (lambda d: d["animations"][0]["samplers"][0].update(interpolation="SMOOTH"), "unknown interpolation"),
    (lambda d: d["animations"][0]["channels"][0]["target"].update(path="colour"), "unknown target path"),
    (lambda d: d["scenes"][0].update(nodes=[7]), "index 7 is out of range"),
])
def test_bad_gltf_is_one_clear_error(tmp_path, mutate, message):
    path = _bad_doc(tmp_path, mutate)
    with pytest.raises(InputError) as err:
        scene = fkcore.load(path)
        animation_poses(scene, None, [0.5], None)
    assert message in str(err.value)
    assert err.value.source == str(path)


def test_nan_in_a_node_matrix(tmp_path):
    path = tmp_path / "nan.gltf"
    path.write_text('{"asset": {"version": "2.0"}, "nodes": [{"matrix": [NaN,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}],'
                    ' "scenes": [{"nodes": [0]}]}')
    with pytest.raises(InputError, match="NaN is not a number"):
        fkcore.load(path)


@pytest.mark.parametrize("damage, message", [
    (lambda d: b"glTX" + d[4:], "not a GLB file"),
    (lambda d: d[:10], "truncated GLB: shorter than its 12-byte header"),
    (lambda d: d[:-8], "truncated GLB: the header says"),
    (lambda d: d[:12] + struct.pack("<I", 10_000) + d[16:], "past the end of the file"),
    (lambda d: d[:4] + struct.pack("<I", 1) + d[8:], "GLB container version 1"),
])
def test_damaged_glb(tmp_path, damage, message):
    path = tmp_path / "bad.glb"
    path.write_bytes(damage(_glb_bytes(tmp_path)))
    with pytest.raises(InputError, match=message.replace("(", "\\(")):
        fkcore.load(path)


def test_not_gltf_at_all(tmp_path):
    path = tmp_path / "x.gltf"
    path.write_text("hello")
    with pytest.raises(InputError, match="not glTF: invalid JSON"):
        fkcore.load(path)


def test_unknown_animation_and_missing_animation():
    r = run_fk("pose", KHRONOS[0], "--animation", "animaton0")
    assert r.returncode == 2
    assert r.stderr.decode().strip() == (f"fk: error: {KHRONOS[0]}: no animation 'animaton0' "
                                         "(did you mean 'animation0'?) (it has: animation0)")
    r = run_fk("pose", SAMPLES / "arm4" / "arm4.json", "--time", "1")
    assert r.returncode == 2 and b"has no animation to sample" in r.stderr


def test_external_uris_allowed_on_request(tmp_path):
    inner = tmp_path / "inner"
    inner.mkdir()
    b = Builder()
    _two_bones(b)
    b.accessor([[0.0]])
    b.write_gltf(inner / "m.gltf", external_bin="../outside.bin")
    (tmp_path / "outside.bin").write_bytes((inner / "../outside.bin").read_bytes())
    with pytest.raises(InputError, match="escapes"):
        fkcore.load(inner / "m.gltf")
    assert fkcore.load(inner / "m.gltf", allow_external_uris=True).skeleton.n_joints == 3
    r = run_fk("pose", inner / "m.gltf", "--allow-external-uris")
    assert r.returncode == 0


def test_accessor_decoding_of_each_component_type(tmp_path):
    from fkcore.formats.gltf.container import GltfFile

    b = Builder()
    b.node(name="a")
    ints = np.array([[-128, -127, 0, 127]])
    plain = b.accessor(np.array([[1, 2, 3], [4, 5, 6]]), component=5125)
    norm_byte = b.accessor(ints, component=5120, normalized=True)
    norm_ubyte = b.accessor([[0, 51, 255, 255]], component=5121, normalized=True)
    norm_short = b.accessor([[-32768, 32767, 0, 16384]], component=5122, normalized=True)
    mats = np.arange(32, dtype=float).reshape(2, 16)
    mat = b.accessor(mats)
    path = b.write_gltf(tmp_path / "acc.gltf")
    g = GltfFile(path)
    assert g.accessor(plain).dtype == np.int64 and g.accessor(plain).tolist() == [[1, 2, 3], [4, 5, 6]]
    np.testing.assert_array_equal(g.accessor(norm_byte)[0], [-1.0, -1.0, 0.0, 1.0])   # -128 clamps to -1
    np.testing.assert_array_equal(g.accessor(norm_ubyte)[0], [0.0, 0.2, 1.0, 1.0])
    np.testing.assert_array_equal(g.accessor(norm_short)[0], [-1.0, 1.0, 0.0, 16384 / 32767])
    # MAT4: the 16 stored numbers, read row by row, are our row-vector matrix
    np.testing.assert_array_equal(g.accessor(mat), mats.reshape(2, 4, 4))


def test_byte_matrices_keep_columns_on_4_byte_boundaries(tmp_path):
    from fkcore.formats.gltf.container import GltfFile

    b = Builder()
    b.node(name="a")
    # a MAT3 of unsigned bytes: each 3-byte column is padded to 4 bytes
    raw = bytes([1, 2, 3, 0, 4, 5, 6, 0, 7, 8, 9, 0])
    view = b._view(raw)
    b.doc["accessors"].append({"bufferView": view, "componentType": 5121, "count": 1, "type": "MAT3"})
    g = GltfFile(b.write_gltf(tmp_path / "m3.gltf"))
    np.testing.assert_array_equal(g.accessor(0)[0], [[1, 2, 3], [4, 5, 6], [7, 8, 9]])


def test_info_lists_scenes_skins_meshes_animations():
    text = run_fk("info", KHRONOS[4]).stdout.decode()
    assert "22 joints" in text
    assert "0: Armature, 19 joints, root Skeleton_torso_joint_1" in text
    assert "0: Cesium_Man, skinned, 1 primitive, 3273 vertices, on Cesium_Man" in text
    assert "0: animation0, 57 channels on 19 joints, 0.0416666 to 2 s" in text
    doc = json.loads(run_fk("info", KHRONOS[0], "--json").stdout)
    assert doc["format"] == "gltf" and doc["n_joints"] == 3
    assert doc["skins"][0]["joints"] == 2 and doc["meshes"][0]["primitives"][0]["vertices"] == 10
    assert doc["animations"][0]["duration"] == 5.5
