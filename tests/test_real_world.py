"""Files as real tools write them (issue 16): glTF compressed and quantized by
the glTF-Transform CLI (npm ``@gltf-transform/cli``, installed by the README's
test command beside the glTF-Validator), and extensions a file requires.

The compressed variants are made once per session from the bundled samples;
``fk pose`` and ``fk mesh`` on them must give what the uncompressed original
gives, within the compression's error (vertices compared as point sets:
Draco reorders and duplicates them)."""

from __future__ import annotations

import base64
import json
import os
import shutil
import struct
import subprocess

import numpy as np
import pytest

from tests.conftest import ROOT, SAMPLES, gltf_validator_path, run_fk, table_positions, validate_gltf
from tests.hostile import Outcome, assert_refused, snapshot

CESIUM = SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
RIGGED = SAMPLES / "gltf" / "RiggedSimple" / "glTF-Embedded" / "RiggedSimple.gltf"

# under pytest-xdist (--dist loadgroup), on one worker: the compressed files are made once
pytestmark = pytest.mark.xdist_group("gltf-transform")


def gltf_transform():
    modules = gltf_validator_path()
    cli = modules / "@gltf-transform" / "cli" / "bin" / "cli.js"
    if not cli.is_file():
        raise AssertionError(f"the glTF-Transform CLI is not installed in {modules}: run the README's test "
                             "command (it installs @gltf-transform/cli with npm), or set FK_GLTF_VALIDATOR")
    return ["node", str(cli)]


@pytest.fixture(scope="session")
def compressed(tmp_path_factory):
    """{name: path} of compressed and quantized variants of the samples."""
    folder = tmp_path_factory.mktemp("compressed")
    gltf_transform()
    made, commands = {}, []
    for name, source, args in [
        ("cesium-draco.glb", CESIUM, ["draco"]),
        ("cesium-draco-q8.glb", CESIUM, ["draco", "--quantize-position", "8", "--quantize-normal", "6"]),
        ("cesium-quantized.glb", CESIUM, ["quantize"]),
        ("cesium-meshopt.glb", CESIUM, ["meshopt"]),                    # with lossy filters
        ("cesium-meshopt-medium.glb", CESIUM, ["meshopt", "--level", "medium"]),
        ("rigged-draco.gltf", RIGGED, ["draco"]),
    ]:
        made[name] = folder / name
        commands.append([args[0], str(source), str(made[name]), *args[1:]])
    # the CLI's own commands, run in one node process (tests/tools/gltf_transform_many.mjs): the
    # same files, byte for byte, as six starts of bin/cli.js, in a quarter of the time
    out = subprocess.run(["node", str(ROOT / "tests" / "tools" / "gltf_transform_many.mjs"), json.dumps(commands)],
                         capture_output=True, timeout=120,
                         env={**os.environ, "NO_COLOR": "1", "NODE_PATH": str(gltf_validator_path())})
    assert out.returncode == 0, out.stderr.decode()
    assert all(path.is_file() for path in made.values()), out.stderr.decode()
    return made


# -- reading and rewriting a glTF's JSON (either container) ------------------
def load_doc(path):
    data = path.read_bytes()
    if data[:4] != b"glTF":
        return json.loads(data), None
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + length])
    rest = data[20 + length:]
    return doc, rest


def save_doc(path, doc, rest):
    if rest is None:
        path.write_text(json.dumps(doc))
        return
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + rest
    path.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)


def edited(source, target, change):
    doc, rest = load_doc(source)
    change(doc)
    save_doc(target, doc, rest)
    if rest is None:                # a .gltf's .bin files stay beside it
        for buf in doc.get("buffers", []):
            uri = buf.get("uri", "")
            if uri and not uri.startswith("data:") and not (target.parent / uri).exists():
                shutil.copy(source.parent / uri, target.parent / uri)
    return target


def refused(tmp_path, *args) -> Outcome:
    before = snapshot(tmp_path)
    r = run_fk(*args, cwd=tmp_path)
    assert snapshot(tmp_path) == before
    return Outcome(r.returncode, r.stdout, r.stderr)


# -- comparing results ------------------------------------------------------
def mesh_points(path):
    import trimesh

    loaded = trimesh.load(path, process=False)
    if hasattr(loaded, "geometry"):
        return np.concatenate([np.asarray(g.vertices) for g in loaded.geometry.values()])
    return np.asarray(loaded.vertices)


def farthest_apart(a, b) -> float:
    """The symmetric Hausdorff distance of two point sets.

    Every pair's squared distance is computed once, per axis on 2-D blocks,
    and serves both directions; the square root is taken of the largest
    minimum only (sqrt is monotonic and correctly rounded: the same value as
    the square root of every pair, ten times faster)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    a_to_b = np.empty(len(a))
    b_to_a = np.full(len(b), np.inf)
    for start in range(0, len(a), 256):
        chunk = a[start:start + 256]
        d2 = sum((chunk[:, k, None] - b[None, :, k]) ** 2 for k in range(3))
        a_to_b[start:start + 256] = d2.min(axis=1)
        np.minimum(b_to_a, d2.min(axis=0), out=b_to_a)
    return float(np.sqrt(max(a_to_b.max(initial=0.0), b_to_a.max(initial=0.0))))


def posed_points(tmp_path, source, name, *args):
    out = tmp_path / f"{name}.ply"
    r = run_fk("mesh", source, *args, "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    return mesh_points(out)


def table(source, *args):
    r = run_fk("pose", source, *args)
    assert r.returncode == 0, r.stderr.decode()
    return table_positions(r.stdout)


# -- Draco and quantization: decoded, equal to the original within the error --
@pytest.mark.parametrize("name, source, relative", [
    ("cesium-draco.glb", CESIUM, 1e-3),            # 14-bit positions (the CLI's default)
    ("cesium-draco-q8.glb", CESIUM, 1e-2),         # 8-bit positions: 1/256 of the extent
    ("cesium-quantized.glb", CESIUM, 2e-3),        # 14-bit positions, 8-bit weights
    ("rigged-draco.gltf", RIGGED, 1e-3),
])
@pytest.mark.parametrize("frame", [[], ["--time", "1.0"]])
def test_compressed_mesh_poses_like_the_original(tmp_path, compressed, name, source, relative, frame):
    original = posed_points(tmp_path, source, "original", *frame)
    points = posed_points(tmp_path, compressed[name], "compressed", *frame)
    extent = float(np.linalg.norm(np.ptp(original, axis=0)))
    assert np.abs(points).max() > 0.1 * extent          # not every vertex at the origin
    assert farthest_apart(points, original) < relative * extent


@pytest.mark.parametrize("name, source", [("cesium-draco.glb", CESIUM), ("cesium-quantized.glb", CESIUM),
                                          ("rigged-draco.gltf", RIGGED)])
def test_compressed_pose_is_the_originals(compressed, name, source):
    for frame in ([], ["--time", "0.5,1.25"]):
        joints, expected = table(source, *frame)
        got_joints, got = table(compressed[name], *frame)
        assert got_joints == joints
        np.testing.assert_allclose(got, expected, atol=1e-6)   # the CLI rewrites float32 nodes


def test_written_gltf_of_a_draco_file_is_plain_and_valid(tmp_path, compressed):
    out = tmp_path / "posed.glb"
    r = run_fk("mesh", compressed["cesium-draco.glb"], "--time", "1.0", "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    doc, _ = load_doc(out)
    assert "extensionsRequired" not in doc and "extensionsUsed" not in doc
    assert validate_gltf(out)[0]["numErrors"] == 0
    original = posed_points(tmp_path, CESIUM, "original", "--time", "1.0")
    extent = float(np.linalg.norm(np.ptp(original, axis=0)))
    assert farthest_apart(mesh_points(out), original) < 1e-3 * extent


def test_draco_file_converts_to_plain_gltf(tmp_path, compressed):
    out = tmp_path / "converted.gltf"
    r = run_fk("convert", compressed["cesium-draco.glb"], "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    assert validate_gltf(out)[0]["numErrors"] == 0
    joints, expected = table(CESIUM, "--time", "1.0")
    assert table(out, "--time", "1.0")[0] == joints


# -- hostile Draco ------------------------------------------------------------
def _draco_prim(doc):
    return doc["meshes"][0]["primitives"][0]


@pytest.mark.parametrize("change, names", [
    (lambda doc: doc["accessors"][_draco_prim(doc)["attributes"]["POSITION"]].update(count=10),
     ["mesh 0, primitive 0", "POSITION", "KHR_draco_mesh_compression"]),
    (lambda doc: doc["accessors"][_draco_prim(doc)["indices"]].update(count=12),
     ["mesh 0, primitive 0", "indices"]),
    (lambda doc: _draco_prim(doc)["extensions"]["KHR_draco_mesh_compression"]["attributes"].update(POSITION=40),
     ["mesh 0, primitive 0", "no attribute 40"]),
    (lambda doc: _draco_prim(doc)["extensions"]["KHR_draco_mesh_compression"].update(bufferView=99),
     ["bufferView"]),
    (lambda doc: _draco_prim(doc)["extensions"]["KHR_draco_mesh_compression"]["attributes"].update(COLOR_0=1),
     ["COLOR_0"]),
    (lambda doc: _draco_prim(doc).update(targets=[{"POSITION": 2}]), ["morph targets"]),
])
def test_hostile_draco_is_refused(tmp_path, compressed, change, names):
    bad = edited(compressed["cesium-draco.glb"], tmp_path / "bad.glb", change)
    assert_refused(refused(tmp_path, "mesh", bad, "-o", tmp_path / "out.ply"), "bad.glb", *names)


def test_corrupt_draco_data_is_refused(tmp_path, compressed):
    doc, rest = load_doc(compressed["cesium-draco.glb"])
    view = doc["bufferViews"][_draco_prim(doc)["extensions"]["KHR_draco_mesh_compression"]["bufferView"]]
    start = 8 + view.get("byteOffset", 0)              # past the BIN chunk's header
    broken = bytearray(rest)
    broken[start:start + view["byteLength"]] = bytes(view["byteLength"])
    bad = tmp_path / "bad.glb"
    save_doc(bad, doc, bytes(broken))
    assert_refused(refused(tmp_path, "mesh", bad, "-o", tmp_path / "out.ply"), "bad.glb",
                   "mesh 0, primitive 0", "cannot be decoded")


def test_draco_accessor_is_never_read_as_zeros(tmp_path, compressed):
    """An accessor whose data a Draco primitive holds, used elsewhere (here:
    as an animation's output), is refused, not read as zeros."""
    def change(doc):
        position = _draco_prim(doc)["attributes"]["POSITION"]
        doc["animations"][0]["samplers"][0]["output"] = position
    bad = edited(compressed["cesium-draco.glb"], tmp_path / "bad.glb", change)
    assert_refused(refused(tmp_path, "pose", bad), "bad.glb", "KHR_draco_mesh_compression")


# -- extensionsRequired -------------------------------------------------------
def _require(*names):
    def change(doc):
        doc["extensionsUsed"] = sorted(set(doc.get("extensionsUsed", [])) | set(names))
        doc["extensionsRequired"] = sorted(set(doc.get("extensionsRequired", [])) | set(names))
    return change


@pytest.mark.parametrize("command", [["pose"], ["info"], ["mesh", "-o", "out.ply"], ["convert", "-o", "out.usda"]])
def test_unknown_required_extension_is_refused_by_name(tmp_path, command):
    bad = edited(CESIUM, tmp_path / "bad.glb", _require("EXT_made_up"))
    line = assert_refused(refused(tmp_path, command[0], bad, *command[1:]), "bad.glb", "EXT_made_up")
    assert "requires the glTF extension" in line


def test_several_unknown_required_extensions_are_named(tmp_path):
    bad = edited(CESIUM, tmp_path / "bad.glb", _require("EXT_one", "EXT_mesh_gpu_instancing"))
    line = assert_refused(refused(tmp_path, "pose", bad), "EXT_one", "EXT_mesh_gpu_instancing")
    assert "instance" in line


def test_unknown_extension_only_used_is_ignored(tmp_path):
    def change(doc):
        doc["extensionsUsed"] = ["EXT_made_up"]
        doc["nodes"][0]["extensions"] = {"EXT_made_up": {"anything": 1}}
    ok = edited(CESIUM, tmp_path / "ok.glb", change)
    assert table(ok, "--time", "1.0")[1].tolist() == table(CESIUM, "--time", "1.0")[1].tolist()


@pytest.mark.parametrize("extension", ["KHR_texture_transform", "KHR_materials_emissive_strength",
                                       "KHR_materials_unlit", "KHR_lights_punctual", "KHR_mesh_quantization"])
def test_required_extensions_that_do_not_change_geometry_are_read(tmp_path, extension):
    ok = edited(CESIUM, tmp_path / "ok.glb", _require(extension))
    r = run_fk("mesh", ok, "--time", "1.0", "-o", tmp_path / "ok.ply")
    assert r.returncode == 0, r.stderr.decode()
    assert farthest_apart(mesh_points(tmp_path / "ok.ply"), posed_points(tmp_path, CESIUM, "o", "--time", "1.0")) == 0


@pytest.mark.parametrize("value", ["not a list", [1], [None]])
def test_malformed_extension_lists_are_refused(tmp_path, value):
    bad = edited(CESIUM, tmp_path / "bad.glb", lambda doc: doc.update(extensionsRequired=value))
    assert_refused(refused(tmp_path, "pose", bad), "bad.glb", "extensionsRequired")


def test_quantized_integer_positions_are_their_values(tmp_path):
    """KHR_mesh_quantization allows plain (not normalized) integer positions."""
    positions = np.array([[0, 0, 0, 0], [2, 0, 0, 0], [0, 3, 0, 0]], dtype=np.int16)   # padded to 8 bytes
    raw = positions.tobytes()
    doc = {"asset": {"version": "2.0"}, "extensionsUsed": ["KHR_mesh_quantization"],
           "extensionsRequired": ["KHR_mesh_quantization"],
           "buffers": [{"byteLength": len(raw), "uri": "data:application/octet-stream;base64,"
                        + base64.b64encode(raw).decode()}],
           "bufferViews": [{"buffer": 0, "byteLength": 24, "byteStride": 8}],
           "accessors": [{"bufferView": 0, "componentType": 5122, "type": "VEC3", "count": 3,
                          "min": [0, 0, 0], "max": [2, 3, 0]}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
           "nodes": [{"mesh": 0, "translation": [1, 0, 0]}], "scenes": [{"nodes": [0]}], "scene": 0}
    src = tmp_path / "q.gltf"
    src.write_text(json.dumps(doc))
    r = run_fk("mesh", src, "-o", tmp_path / "q.ply")
    assert r.returncode == 0, r.stderr.decode()
    np.testing.assert_allclose(np.sort(mesh_points(tmp_path / "q.ply"), axis=0),
                               np.sort(positions[:, :3] + [1, 0, 0], axis=0))


# -- meshopt ----------------------------------------------------------------
def decompressed(compressed_path, target):
    """The file decoded by glTF-Transform's own decoders, written plain."""
    gltf_transform()
    out = subprocess.run(["node", str(ROOT / "tests" / "tools" / "decompress_gltf.mjs"), str(compressed_path),
                          str(target)], capture_output=True, timeout=120,
                         env={**os.environ, "NODE_PATH": str(gltf_validator_path())})
    assert out.returncode == 0, out.stderr.decode()
    return target


@pytest.mark.parametrize("name", ["cesium-meshopt.glb", "cesium-meshopt-medium.glb"])
def test_meshopt_decodes_as_gltf_transform_does(tmp_path, compressed, name):
    from fkcore.formats.gltf.container import GltfFile

    plain = decompressed(compressed[name], tmp_path / "plain.glb")
    ours, theirs = GltfFile(compressed[name]), GltfFile(plain)
    ours_prim, their_prim = (f.doc["meshes"][0]["primitives"][0] for f in (ours, theirs))
    for key in [*ours_prim["attributes"], "indices"]:
        a = ours.accessor(ours_prim["attributes"][key] if key != "indices" else ours_prim["indices"])
        b = theirs.accessor(their_prim["attributes"][key] if key != "indices" else their_prim["indices"])
        # the octahedral filter of the JavaScript decoder rounds one step apart now and then
        np.testing.assert_allclose(a, b, atol=1.01 / 127 if key == "NORMAL" else 0, err_msg=key)
    for frame in ([], ["--time", "0.5,1.25"]):
        np.testing.assert_allclose(table(compressed[name], *frame)[1], table(plain, *frame)[1], atol=1e-12)


@pytest.mark.parametrize("name", ["cesium-meshopt.glb", "cesium-meshopt-medium.glb"])
@pytest.mark.parametrize("frame", [[], ["--time", "1.0"]])
def test_meshopt_mesh_poses_like_the_original(tmp_path, compressed, name, frame):
    original = posed_points(tmp_path, CESIUM, "original", *frame)
    points = posed_points(tmp_path, compressed[name], "compressed", *frame)
    assert points.shape == original.shape
    extent = float(np.linalg.norm(np.ptp(original, axis=0)))
    assert farthest_apart(points, original) < 2e-3 * extent   # 14-bit positions, 8-bit weights


def test_meshopt_pose_is_the_originals_within_its_filters(compressed):
    """Animation keys pass lossy filters (quaternions at 12 bits or so)."""
    for frame in ([], ["--time", "0.5,1.25"]):
        joints, expected = table(CESIUM, *frame)
        got_joints, got = table(compressed["cesium-meshopt.glb"], *frame)
        assert got_joints == joints
        np.testing.assert_allclose(got, expected, atol=1e-3)


def _meshopt_view(doc, mode):
    return next(v for v in doc["bufferViews"]
                if v.get("extensions", {}).get("EXT_meshopt_compression", {}).get("mode") == mode)


@pytest.mark.parametrize("change, names", [
    (lambda doc: _meshopt_view(doc, "TRIANGLES")["extensions"]["EXT_meshopt_compression"].update(count=9),
     ["bufferView", "EXT_meshopt_compression", "are not the bufferView's"]),
    (lambda doc: _meshopt_view(doc, "TRIANGLES")["extensions"]["EXT_meshopt_compression"].update(byteStride=3),
     ["byteStride 3"]),
    (lambda doc: _meshopt_view(doc, "ATTRIBUTES")["extensions"]["EXT_meshopt_compression"].update(byteStride=6),
     ["byteStride 6"]),
    (lambda doc: _meshopt_view(doc, "TRIANGLES")["extensions"]["EXT_meshopt_compression"].update(
        filter="OCTAHEDRAL"), ["only for ATTRIBUTES"]),
    (lambda doc: _meshopt_view(doc, "ATTRIBUTES")["extensions"]["EXT_meshopt_compression"].update(filter="ZIP"),
     ["unknown filter"]),
    (lambda doc: _meshopt_view(doc, "ATTRIBUTES")["extensions"]["EXT_meshopt_compression"].update(
        byteOffset=10 ** 9), ["lie outside buffer 0"]),
    (lambda doc: _meshopt_view(doc, "ATTRIBUTES")["extensions"]["EXT_meshopt_compression"].update(buffer=1),
     ["holds no data"]),
    (lambda doc: _meshopt_view(doc, "TRIANGLES")["extensions"]["EXT_meshopt_compression"].update(byteLength=3),
     ["cannot be decoded"]),
    # a plain bufferView reading the empty fallback buffer: said so, not "only buffer 0 may use the BIN chunk"
    (lambda doc: _meshopt_view(doc, "TRIANGLES").pop("extensions"), ["fallback buffer", "holds no data"]),
])
def test_hostile_meshopt_is_refused(tmp_path, compressed, change, names):
    bad = edited(compressed["cesium-meshopt.glb"], tmp_path / "bad.glb", change)
    line = assert_refused(refused(tmp_path, "mesh", bad, "-o", tmp_path / "out.ply"), "bad.glb", *names)
    assert "BIN chunk" not in line


def test_meshopt_hostile_size_is_refused_before_decoding(tmp_path, compressed):
    def change(doc):
        view = _meshopt_view(doc, "TRIANGLES")
        doc["buffers"][view["buffer"]]["byteLength"] = 2 * 999_999_999
        view.update(byteOffset=0, byteLength=2 * 999_999_999)
        view["extensions"]["EXT_meshopt_compression"].update(count=999_999_999, byteStride=2)
    bad = edited(compressed["cesium-meshopt.glb"], tmp_path / "bad.glb", change)
    assert_refused(refused(tmp_path, "mesh", bad, "-o", tmp_path / "out.ply"), "bad.glb", "--max-elements")


def test_meshopt_with_fallback_data_reads_the_fallback(tmp_path, compressed):
    """Only used, with uncompressed fallback data: fk reads the fallback (here
    the meshopt data is nonsense, so decoding it would fail)."""
    def change(doc):
        doc["extensionsUsed"] = sorted(set(doc.get("extensionsUsed", [])) | {"EXT_meshopt_compression"})
        for view in doc["bufferViews"]:
            view["extensions"] = {"EXT_meshopt_compression": {
                "buffer": 0, "byteOffset": 0, "byteLength": 4, "byteStride": view.get("byteStride", 4),
                "count": 1, "mode": "ATTRIBUTES"}}
    ok = edited(compressed["cesium-quantized.glb"], tmp_path / "ok.glb", change)
    expected = posed_points(tmp_path, compressed["cesium-quantized.glb"], "plain", "--time", "1.0")
    assert farthest_apart(posed_points(tmp_path, ok, "fallback", "--time", "1.0"), expected) == 0


def test_written_gltf_of_a_meshopt_file_is_plain_and_valid(tmp_path, compressed):
    outs = [tmp_path / "posed.glb", tmp_path / "converted.gltf"]
    for out in outs:
        command = ["mesh", "--time", "1.0"] if out.stem == "posed" else ["convert"]
        r = run_fk(command[0], compressed["cesium-meshopt.glb"], *command[1:], "-o", out)
        assert r.returncode == 0, r.stderr.decode()
        doc, _ = load_doc(out)
        assert "extensionsRequired" not in doc and "extensionsUsed" not in doc
    reports = validate_gltf(*outs)                  # one validator start for both files
    assert [r["file"] for r in reports] == list(map(str, outs))
    assert [r["numErrors"] for r in reports] == [0, 0]


@pytest.mark.parametrize("name, module", [("cesium-draco.glb", "DracoPy"), ("cesium-meshopt.glb", "meshoptimizer")])
def test_a_missing_decoder_is_named(tmp_path, compressed, monkeypatch, name, module):
    import sys

    monkeypatch.setitem(sys.modules, module, None)          # import fails as if not installed
    line = assert_refused(refused(tmp_path, "mesh", compressed[name], "-o", tmp_path / "out.ply"), name, module)
    assert f"pip install {module}" in line


def test_decoders_are_not_imported_at_start_up():
    import subprocess
    import sys

    code = ("import sys, fk_cli.main, fkcore, fkcore.formats.gltf.reader, fkcore.formats.gltf.meshes; "
            "print(sorted(m for m in ('DracoPy', 'meshoptimizer') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, cwd=ROOT, timeout=60)
    assert out.stdout.decode().strip() == "[]", out.stderr.decode()
