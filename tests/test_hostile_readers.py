"""Hostile inputs to fk's readers: every one is one clean refusal.

Each case builds a crafted file in a temporary folder (glTF, a JSON
hierarchy, an angle set, or a frame request) and holds fk to the contract of
issue 12: exit 2, exactly one ``fk: error: FILE: ...`` line naming the file
(and the place where useful), nothing on stdout, no traceback, nothing
created in the folder. Cases that would allocate without bound run in a
subprocess with a memory cap and a time bound. Hypothesis substitutes random
JSON values into valid files: fk may accept them or refuse them cleanly,
never fail with an internal error.
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fkcore.limits import LIMITS
from tests.gltf_builder import Builder
from tests.hostile import assert_refused, run_in_process, run_subprocess, snapshot

RAW = "@@raw@@"


@pytest.fixture(autouse=True)
def default_limits():
    """In-process runs set fkcore's limits from --max-* options: restore them."""
    saved = (LIMITS.input_mib, LIMITS.frames, LIMITS.elements)
    yield
    LIMITS.input_mib, LIMITS.frames, LIMITS.elements = saved


def refused_in(folder: Path, *args, names=(), stdin: bytes = b"") -> str:
    """Run ``fk ARGS`` in-process: assert a clean refusal naming ``names``
    and that nothing under ``folder`` changed; returns the error line."""
    before = snapshot(folder)
    line = assert_refused(run_in_process(*args, stdin=stdin), *names)
    assert snapshot(folder) == before, "fk created or changed files after refusing"
    return line


# -- glTF ------------------------------------------------------------------------

def skinned_doc() -> dict:
    """A valid glTF: two bones, an animated rotation, a skinned triangle with
    indices, a material, and a morph target."""
    b = Builder()
    root = b.node(name="root", translation=[0, 1, 0])
    arm = b.node(root, name="arm", translation=[1, 0, 0])
    b.node(arm, name="hand", translation=[0.5, 0, 0])
    b.animate(arm, "rotation", [0, 1], [[0, 0, 0, 1], [0, 0, 1, 0]])
    positions = b.accessor([[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    joints = b.accessor([[0, 1, 0, 0]] * 3, component=5121)
    weights = b.accessor([[0.5, 0.5, 0, 0]] * 3)
    indices = b.accessor([[0], [1], [2]], component=5123)
    ibm = b.accessor(np.tile(np.eye(4).reshape(1, 16), (2, 1)))
    delta = b.accessor([[0, 0, 1]] * 3)
    b.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": positions, "JOINTS_0": joints,
                                                        "WEIGHTS_0": weights},
                                         "indices": indices, "material": 0,
                                         "targets": [{"POSITION": delta}]}],
                        "weights": [0.5]}]
    b.doc["materials"] = [{"pbrMetallicRoughness": {"baseColorFactor": [1, 0.5, 0.5, 1]}}]
    b.doc["skins"] = [{"joints": [root, arm], "inverseBindMatrices": ibm}]
    b.node(name="body", mesh=0, skin=0)
    doc = b._finish("data:application/octet-stream;base64," + base64.b64encode(bytes(b.blob)).decode())
    return doc


def write_gltf(folder: Path, doc, raw: str | None = None, name: str = "m.gltf") -> Path:
    """``doc`` as a .gltf file; ``raw`` replaces the string RAW (with its
    quotes) by hostile JSON text that json.dumps would never write."""
    text = json.dumps(doc)
    if raw is not None:
        assert f'"{RAW}"' in text
        text = text.replace(f'"{RAW}"', raw)
    path = folder / name
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    return path


def nested(depth: int) -> str:
    return "[" * depth + "]" * depth


def _set(path, value):
    """A mutation setting doc[path...] to value."""
    def mutate(doc):
        target = doc
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
    return mutate


def _pop(path):
    def mutate(doc):
        target = doc
        for key in path[:-1]:
            target = target[key]
        target.pop(path[-1])
    return mutate


def _extra_node_child(doc):
    doc["nodes"][1]["children"].append(2)        # hand gets a second parent... itself listed twice
    doc["nodes"][0]["children"].append(2)


def _cycle(doc):
    doc["nodes"][2]["children"] = [1]


def _no_view(count, kind="VEC3"):
    def mutate(doc):
        doc["accessors"].append({"componentType": 5126, "count": count, "type": kind})
        doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = len(doc["accessors"]) - 1
    return mutate


def _many_targets(doc):
    doc["accessors"].append({"componentType": 5126, "count": 3, "type": "VEC3"})
    doc["meshes"][0]["primitives"][0]["targets"] = [{}] * 5000
    doc["meshes"][0]["weights"] = [0.0] * 5000


def _sparse(**fields):
    def mutate(doc):
        sparse = {"count": 1, "indices": {"bufferView": 0, "componentType": 5123},
                  "values": {"bufferView": 0}}
        for key, value in fields.items():
            if key.startswith("indices_"):
                sparse["indices"][key[len("indices_"):]] = value
            else:
                sparse[key] = value
        doc["accessors"][0]["sparse"] = sparse
    return mutate


# (id, mutation, raw JSON text for RAW or None, names the line must hold)
GLTF_CASES = [
    ("count-string", _set(["accessors", 0, "count"], "abc"), None, ["accessors[0].count", "'abc'"]),
    ("count-bool", _set(["accessors", 0, "count"], True), None, ["accessors[0].count"]),
    ("count-negative", _set(["accessors", 0, "count"], -2), None, ["accessors[0].count"]),
    ("count-zero", _set(["accessors", 0, "count"], 0), None, ["accessors[0].count"]),
    ("count-float", _set(["accessors", 0, "count"], 2.0), None, ["accessors[0].count"]),
    ("count-past-view", _set(["accessors", 3, "count"], 50), None, ["accessor 3", "50 elements need"]),
    ("count-huge-with-view", _set(["accessors", 3, "count"], 10 ** 15), None, ["accessor 3", "--max-elements"]),
    ("component-list", _set(["accessors", 0, "componentType"], [5126]), None, ["componentType"]),
    ("component-float", _set(["accessors", 0, "componentType"], 5126.0), None, ["componentType"]),
    ("type-dict", _set(["accessors", 0, "type"], {"a": 1}), None, ["accessors[0].type"]),
    ("normalized-string", _set(["accessors", 4, "normalized"], "false"), None, ["accessors[4].normalized"]),
    ("accessor-offset-string", _set(["accessors", 3, "byteOffset"], "4"), None, ["accessors[3].byteOffset"]),
    ("accessor-offset-past", _set(["accessors", 3, "byteOffset"], 4000), None, ["accessor 3"]),
    ("view-offset-past-buffer", _set(["bufferViews", 2, "byteOffset"], 10_000), None, ["bufferView 2"]),
    ("view-length-string", _set(["bufferViews", 2, "byteLength"], "12"), None, ["bufferViews[2].byteLength"]),
    ("view-length-zero", _set(["bufferViews", 2, "byteLength"], 0), None, ["bufferViews[2].byteLength"]),
    ("view-stride-odd", _set(["bufferViews", 2, "byteStride"], 6), None, ["bufferView 2", "byteStride"]),
    ("view-stride-huge", _set(["bufferViews", 2, "byteStride"], 1 << 40), None, ["bufferView 2", "byteStride"]),
    ("view-buffer-index", _set(["bufferViews", 2, "buffer"], 5), None, ["bufferViews[2].buffer", "out of range"]),
    ("view-buffer-negative", _set(["bufferViews", 2, "buffer"], -1), None, ["bufferViews[2].buffer"]),
    ("view-index-huge", _set(["accessors", 3, "bufferView"], 10 ** 30), None, ["accessors[3].bufferView"]),
    ("buffer-length-over-data", _set(["buffers", 0, "byteLength"], 10 ** 6), None, ["buffer 0", "byteLength"]),
    ("buffer-length-zero", _set(["buffers", 0, "byteLength"], 0), None, ["buffers[0].byteLength"]),
    ("buffer-length-missing", _pop(["buffers", 0, "byteLength"]), None, ["byteLength"]),
    ("buffer-uri-int", _set(["buffers", 0, "uri"], 7), None, ["buffers[0].uri"]),
    ("buffer-file-missing", _set(["buffers", 0, "uri"], "gone.bin"), None, ["buffer 0", "missing file"]),
    ("buffer-uri-escapes", _set(["buffers", 0, "uri"], "../../etc/passwd"), None, ["escapes"]),
    ("buffer-uri-nul", _set(["buffers", 0, "uri"], "a\u0000b.bin"), None, ["buffer 0"]),
    ("data-uri-not-base64", _set(["buffers", 0, "uri"], "data:application/octet-stream;base64,@@@@"), None,
     ["not valid base64"]),
    ("data-uri-not-base64-kind", _set(["buffers", 0, "uri"], "data:text/plain,hello"), None, ["base64"]),
    ("data-uri-non-ascii", _set(["buffers", 0, "uri"], "data:application/octet-stream;base64,\u00e9\u00e9\u00e9\u00e9"),
     None, ["not valid base64"]),
    ("sparse-not-object", _set(["accessors", 0, "sparse"], [1]), None, ["accessors[0].sparse"]),
    ("sparse-count-over", _sparse(count=99), None, ["sparse", "count 99"]),
    ("sparse-count-string", _sparse(count="1"), None, ["accessors[0].sparse.count"]),
    ("sparse-index-type", _sparse(indices_componentType=5126), None, ["sparse.indices.componentType"]),
    ("sparse-view-missing", _sparse(indices_bufferView=99), None, ["sparse.indices.bufferView"]),
    ("children-int", _set(["nodes", 0, "children"], 1), None, ["nodes[0].children"]),
    ("children-dict", _set(["nodes", 0, "children"], {"1": 1}), None, ["nodes[0].children"]),
    ("child-huge", _set(["nodes", 0, "children"], [10 ** 30]), None, ["nodes[0].children[0]"]),
    ("child-negative", _set(["nodes", 0, "children"], [-1]), None, ["nodes[0].children[0]"]),
    ("child-bool", _set(["nodes", 0, "children"], [True]), None, ["nodes[0].children[0]"]),
    ("child-self", _set(["nodes", 1, "children"], [1]), None, ["node 1", "reached twice"]),
    ("two-parents", _extra_node_child, None, ["node 2", "reached twice"]),
    ("cycle", _cycle, None, ["reached twice", "cycle"]),
    ("root-is-child", _set(["scenes", 0, "nodes"], [0, 1, 3]), None, ["node 1", "reached twice"]),
    ("name-surrogate", _set(["nodes", 0, "name"], RAW), '"\\ud800"', ["nodes[0].name", "not valid Unicode"]),
    ("key-surrogate", _set(["nodes", 0, "extras"], RAW), '{"\\udfff": 1}', ["nodes[0].extras", "not valid Unicode"]),
    ("name-int", _set(["nodes", 0, "name"], 5), None, ["nodes[0].name"]),
    ("translation-strings", _set(["nodes", 0, "translation"], ["0", "1", "2"]), None, ["node 0: translation"]),
    ("translation-huge-int", _set(["nodes", 0, "translation"], RAW), "[1" + "0" * 400 + ", 0, 0]",
     ["nodes[0].translation[0]", "too large"]),
    ("int-5000-digits", _set(["nodes", 0, "extras"], RAW), "9" * 5000, ["digits"]),
    ("float-overflow", _set(["nodes", 0, "translation"], RAW), "[1e400, 0, 0]",
     ["nodes[0].translation[0]", "not a finite number"]),
    ("nan-literal", _set(["nodes", 0, "translation"], RAW), "[NaN, 0, 0]", ["NaN is not a number"]),
    ("nesting-recursion", _set(["nodes", 0, "extras"], RAW), nested(100_000), ["nested"]),
    ("nesting-deep", _set(["nodes", 0, "extras"], RAW), nested(200), ["nested"]),
    ("rotation-zero", _set(["nodes", 0, "rotation"], [0, 0, 0, 0]), None, ["node 0", "zero length"]),
    ("rotation-overflow", _set(["nodes", 0, "rotation"], [1e308, 1e308, 0, 1]), None, ["node 0", "rotation"]),
    ("matrix-strings", _set(["nodes", 0, "matrix"], ["1"] * 16), None, ["node 0: matrix"]),
    ("mesh-index-range", _set(["nodes", 3, "mesh"], 4), None, ["nodes[3].mesh", "out of range"]),
    ("mesh-index-list", _set(["nodes", 3, "mesh"], [0]), None, ["nodes[3].mesh"]),
    ("skin-index-bool", _set(["nodes", 3, "skin"], False), None, ["nodes[3].skin"]),
    ("skin-joints-string", _set(["skins", 0, "joints"], ["0", 1]), None, ["skins[0].joints[0]"]),
    ("skin-joints-dict", _set(["skins", 0, "joints"], {"0": 0}), None, ["skins[0].joints"]),
    ("skin-joints-duplicate", _set(["skins", 0, "joints"], [0, 0]), None, ["skin 0", "listed twice"]),
    ("skin-ibm-count", _set(["skins", 0, "joints"], [0, 1, 2]), None, ["skin 0", "inverseBindMatrices"]),
    ("position-index-range", _set(["meshes", 0, "primitives", 0, "attributes", "POSITION"], 99), None,
     ["attributes.POSITION", "out of range"]),
    ("attributes-list", _set(["meshes", 0, "primitives", 0, "attributes"], [0]), None,
     ["meshes[0].primitives[0].attributes"]),
    ("primitives-int", _set(["meshes", 0, "primitives"], 3), None, ["meshes[0].primitives"]),
    ("mode-string", _set(["meshes", 0, "primitives", 0, "mode"], "4"), None, ["meshes[0].primitives[0].mode"]),
    ("indices-past-vertices", _set(["accessors", 2, "count"], 2), None, ["index 2 is past the 2 vertices"]),
    ("target-count", _set(["accessors", 7, "count"], 2), None, ["target 0 POSITION", "for 3 vertices"]),
    ("joints-set-name", _set(["meshes", 0, "primitives", 0, "attributes", "JOINTS_x"], 1), None, ["JOINTS_x"]),
    ("weights-wrong-length", _set(["meshes", 0, "weights"], [1, 2]), None, ["2 default weights"]),
    ("weights-strings", _set(["meshes", 0, "weights"], ["1"]), None, ["meshes[0].weights"]),
    ("color-strings", _set(["materials", 0, "pbrMetallicRoughness", "baseColorFactor"], ["1"] * 4), None,
     ["baseColorFactor"]),
    ("color-huge", _set(["materials", 0, "pbrMetallicRoughness", "baseColorFactor"], [7.2e16, 0, 0, 1]), None,
     ["baseColorFactor", "from 0 to 1", "7.2e+16"]),
    ("color-negative", _set(["materials", 0, "pbrMetallicRoughness", "baseColorFactor"], [0.5, -1, 0, 1]), None,
     ["baseColorFactor", "from 0 to 1"]),
    ("material-range", _set(["meshes", 0, "primitives", 0, "material"], 3), None, ["material", "out of range"]),
    ("sampler-range", _set(["animations", 0, "channels", 0, "sampler"], 9), None, ["sampler 9"]),
    ("sampler-string", _set(["animations", 0, "channels", 0, "sampler"], "0"), None, ["channels[0].sampler"]),
    ("target-path-list", _set(["animations", 0, "channels", 0, "target", "path"], ["rotation"]), None,
     ["unknown target path"]),
    ("target-node-string", _set(["animations", 0, "channels", 0, "target", "node"], "1"), None,
     ["target.node"]),
    ("target-not-object", _set(["animations", 0, "channels", 0, "target"], "arm"), None,
     ["animations[0].channels[0].target"]),
    ("interpolation-list", _set(["animations", 0, "samplers", 0, "interpolation"], ["LINEAR"]), None,
     ["interpolation"]),
    ("input-not-times", _set(["animations", 0, "samplers", 0, "input"], 5), None, ["input must be a float"]),
    ("channel-twice", lambda d: d["animations"][0]["channels"].append(d["animations"][0]["channels"][0]), None,
     ["channel 1", "already animated by channel 0"]),
    ("animations-dict", _set(["animations"], {"a": 1}), None, ["animations"]),
    ("scene-range", _set(["scene"], 3), None, ["scene", "out of range"]),
    ("scene-string", _set(["scene"], "0"), None, ["scene"]),
    ("scenes-nodes-string", _set(["scenes", 0, "nodes"], "0"), None, ["scenes[0].nodes"]),
    ("version-number", _set(["asset", "version"], 2), None, ["not supported"]),
]


@pytest.mark.parametrize("case, mutate, raw, names", GLTF_CASES, ids=[c[0] for c in GLTF_CASES])
def test_hostile_gltf_values_are_one_clean_refusal(tmp_path, case, mutate, raw, names):
    doc = skinned_doc()
    mutate(doc)
    path = write_gltf(tmp_path, doc, raw)
    refused_in(tmp_path, "mesh", path, "--time", "0.5", "-o", tmp_path / "out.glb", names=[str(path), *names])


def test_the_base_gltf_of_the_hostile_cases_is_valid(tmp_path):
    path = write_gltf(tmp_path, skinned_doc())
    outcome = run_in_process("mesh", path, "--time", "0.5", "-o", tmp_path / "out.glb", "-q")
    assert outcome.code == 0, outcome.stderr
    assert run_in_process("info", path).code == 0


def test_key_times_that_do_not_increase(tmp_path):
    b = Builder()
    root = b.node(name="root")
    b.animate(root, "translation", [0.0, 1.0, 1.0], [[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    path = b.write_gltf(tmp_path / "t.gltf")
    refused_in(tmp_path, "pose", path, "--fps", "10", names=[str(path), "increase strictly"])


def test_a_document_that_is_not_an_object(tmp_path):
    path = tmp_path / "list.gltf"
    path.write_text("[1, 2]")
    refused_in(tmp_path, "info", path, names=[str(path), "asset"])


def test_non_finite_float_data_in_a_buffer(tmp_path):
    b = Builder()
    root = b.node(name="root")
    b.animate(root, "translation", [0.0, 1.0], [[0, 0, 0], [np.nan, 0, 0]])
    path = b.write_gltf(tmp_path / "nan.gltf")
    refused_in(tmp_path, "pose", path, "--fps", "10", names=[str(path), "accessor 1", "NaN"])


def test_a_morph_weights_channel_of_the_wrong_size(tmp_path):
    doc = skinned_doc()
    anim = doc["animations"][0]
    anim["samplers"].append({"input": 0, "output": 0})               # 2 weights for 2 keys, 1 target: fine
    anim["channels"].append({"sampler": 1, "target": {"node": 3, "path": "weights"}})
    doc["meshes"][0]["primitives"][0]["targets"] = [{}, {}]           # ... but 2 targets' worth per key is not
    doc["meshes"][0]["weights"] = [0, 0]
    path = write_gltf(tmp_path, doc)
    refused_in(tmp_path, "mesh", path, "--time", "0.5", "-o", tmp_path / "o.glb",
               names=[str(path), "morph targets of node 3"])


def test_scene_option_that_looks_like_a_digit(tmp_path):
    path = write_gltf(tmp_path, skinned_doc())
    refused_in(tmp_path, "pose", path, "--scene", "\u00b2", names=[str(path), "scene"])


def test_an_external_buffer_over_the_input_limit(tmp_path):
    b = Builder()
    root = b.node(name="root")
    b.animate(root, "translation", [0.0, 1.0], [[0, 0, 0], [1, 0, 0]])
    path = b.write_gltf(tmp_path / "ext.gltf", external_bin="big.bin")
    big = tmp_path / "big.bin"
    big.write_bytes(big.read_bytes() + bytes(3 << 20))
    doc = json.loads(path.read_text())
    doc["buffers"][0]["byteLength"] = big.stat().st_size
    path.write_text(json.dumps(doc))
    refused_in(tmp_path, "pose", path, "--fps", "1", "--max-input-mib", "1",
               names=[str(path), "buffer 0", "big.bin", "--max-input-mib"])
    LIMITS.input_mib = 1024               # (main sets only the limits given; it keeps the last run's)
    assert run_in_process("pose", path, "--fps", "1").code == 0


def glb_bytes(doc: dict, blob: bytes) -> bytes:
    body = json.dumps(doc).encode()
    body += b" " * (-len(body) % 4)
    blob += bytes(-len(blob) % 4)
    total = 12 + 8 + len(body) + 8 + len(blob)
    return (struct.pack("<III", 0x46546C67, 2, total) + struct.pack("<II", len(body), 0x4E4F534A) + body
            + struct.pack("<II", len(blob), 0x004E4942) + blob)


def _valid_glb(tmp_path) -> bytes:
    b = Builder()
    b.node(name="root")
    b.accessor([[0.0], [1.0]])
    return b.write_glb(tmp_path / "ok.glb").read_bytes()


GLB_DAMAGE = [
    ("magic", lambda d: b"glTX" + d[4:], "not a GLB file"),
    ("version", lambda d: d[:4] + struct.pack("<I", 3) + d[8:], "version 3"),
    ("short-header", lambda d: d[:11], "12-byte header"),
    ("length-over-file", lambda d: d[:8] + struct.pack("<I", len(d) + 100) + d[12:], "truncated GLB"),
    ("chunk-length-huge", lambda d: d[:12] + struct.pack("<I", 0xFFFFFFF0) + d[16:], "past the end"),
    ("chunk-header-cut", lambda d: d[:8] + struct.pack("<I", len(d) - 4) + d[12:-4], "past the end"),
    ("bin-first", lambda d: d[:16] + struct.pack("<I", 0x004E4942) + d[20:], "first chunk is not JSON"),
    ("json-not-utf8", lambda d: d[:20] + b"\xff\xfe" + d[22:], "not UTF-8"),
    ("json-garbage", lambda d: d[:20] + b"}}" + d[22:], "invalid JSON"),
    ("bin-short", lambda d: d[:-8] + b"", "truncated GLB"),
]


@pytest.mark.parametrize("case, damage, message", GLB_DAMAGE, ids=[c[0] for c in GLB_DAMAGE])
def test_damaged_glb_containers(tmp_path, case, damage, message):
    path = tmp_path / "bad.glb"
    path.write_bytes(damage(_valid_glb(tmp_path)))
    (tmp_path / "ok.glb").unlink()
    refused_in(tmp_path, "pose", path, names=[str(path), message])


def test_glb_with_two_json_chunks(tmp_path):
    data = _valid_glb(tmp_path)
    extra = b'{}  '
    data = data + struct.pack("<II", len(extra), 0x4E4F534A) + extra
    data = data[:8] + struct.pack("<I", len(data)) + data[12:]
    path = tmp_path / "two.glb"
    path.write_bytes(data)
    refused_in(tmp_path, "pose", path, names=[str(path), "more than one JSON chunk"])


# -- allocation bombs: bounded time and memory ------------------------------------

def _bomb(folder: Path, mutate) -> Path:
    doc = skinned_doc()
    mutate(doc)
    return write_gltf(folder, doc, name="bomb.gltf")


@pytest.mark.parametrize("case, mutate, args, names", [
    ("accessor-300M-no-view", _no_view(300_000_000, "SCALAR"), ["mesh", "--time", "0"], ["accessor 8"]),
    ("mesh-100M-zero-vertices", _no_view(100_000_000), ["mesh", "--time", "0"], ["accessor 8", "VEC3"]),
    ("accessor-1e15-mat4", _no_view(10 ** 15, "MAT4"), ["mesh", "--time", "0"], []),
    ("morph-targets-5000", _many_targets, ["mesh", "--time", "0", "--max-elements", "1000"], ["morph targets"]),
], ids=lambda v: v if isinstance(v, str) else "")
def test_allocation_bombs_are_refused_before_allocating(tmp_path, case, mutate, args, names):
    path = _bomb(tmp_path, mutate)
    command, *rest = args
    out = ["-o", str(tmp_path / "out.glb")] if command == "mesh" else []
    before = snapshot(tmp_path)
    outcome = run_subprocess(command, path, *rest, *out, timeout=20, memory_mib=1500)
    assert_refused(outcome, str(path), "--max-elements", *names)
    assert snapshot(tmp_path) == before
    assert outcome.seconds < 20


def test_a_zero_accessor_under_the_limit_costs_no_memory(tmp_path):
    # 30 M zero positions (90 M numbers, under the default limit): info reads
    # only the count, and the zeros are never touched
    path = _bomb(tmp_path, _no_view(30_000_000))
    outcome = run_subprocess("info", path, timeout=20, memory_mib=1500)
    assert outcome.code == 0, outcome.stderr
    assert b"30000000 vertices" in outcome.stdout


def test_vertex_batches_pose_a_mesh_as_one_batch_does(monkeypatch):
    """Runs of vertices give what one run gives, on both skinning paths: the
    float64 blend of morphed points cut by BLEND_BUDGET, and the dense
    float32 products (fkcore.skinning) cut into blocks."""
    import dataclasses

    import fkcore
    from fkcore import meshes, skinning
    from fkcore.formats.gltf.meshes import mesh_parts
    from fkcore.sampling import animation_poses
    from tests.conftest import SAMPLES

    scene = fkcore.load(SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb")
    world = fkcore.forward(scene.skeleton, animation_poses(scene, None, [0.3, 0.7, 1.1], None))
    (part,), _ = mesh_parts(scene)
    shift = np.random.default_rng(0).normal(size=(1,) + part.positions.shape) * 0.01
    morphed = dataclasses.replace(part, morph_positions=shift, morph_normals=shift,
                                  morph_weights=np.array([0.5]))
    whole = [meshes.pose_part(p, world) for p in (part, morphed)]
    calls = []
    blend = meshes._pose_batch
    monkeypatch.setattr(meshes, "_pose_batch", lambda *a, **k: calls.append(1) or blend(*a, **k))
    monkeypatch.setattr(meshes, "BLEND_BUDGET", 1000)        # runs of 83 vertices
    monkeypatch.setattr(skinning, "BLOCK_ENTRIES", 1000)
    monkeypatch.setattr(skinning, "PRODUCT_ENTRIES", 1000)
    monkeypatch.setattr(skinning, "MIN_ROWS", 50)
    monkeypatch.setattr(skinning, "INVERTED_ROWS", 83)
    batched = [meshes.pose_part(p, world) for p in (part, morphed)]
    assert len(calls) > len(part.positions) // 100          # the morphed part went in runs
    for (positions, normals), (positions_b, normals_b) in zip(whole, batched):
        np.testing.assert_array_equal(positions_b, positions)
        np.testing.assert_array_equal(normals_b, normals)


# -- JSON hierarchies ----------------------------------------------------------------

def _hierarchy(folder: Path, text: str, name: str = "h.json") -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    return path


TWO = '{"joints": [{"name": "a", "rotate": "x"}, {"name": "b", "parent": "a", "offset": [0, 0, 1]}]}'

HIERARCHY_CASES = [
    ("name-surrogate", '{"joints": [{"name": "\\ud800"}]}', ["joint 0", "not valid Unicode"]),
    ("parent-surrogate", '{"joints": [{"name": "a"}, {"name": "b", "parent": "\\udc00"}]}',
     ["joint 'b': parent", "not valid Unicode"]),
    ("key-surrogate", '{"joints": [{"name": "a", "\\ud83d": 1}]}', ["joint 'a'", "not valid Unicode"]),
    ("offset-huge-int", '{"joints": [{"name": "a", "offset": [1' + "0" * 400 + ', 0, 0]}]}',
     ["joint 'a': offset[0]", "too large"]),
    ("int-5000-digits", '{"joints": [{"name": "a", "offset": [' + "7" * 5000 + ', 0, 0]}]}', ["digits"]),
    ("nesting-recursion", '{"joints": [{"name": "a"}], "description": ' + nested(100_000) + '}', ["nested"]),
    ("nesting-deep", '{"joints": [{"name": "a", "geometry": {"shape": "sphere", "offset": ' + nested(100) + '}}]}',
     ["nested"]),
    ("joints-dict", '{"joints": {"name": "a"}}', ["joints"]),
    ("joints-int", '{"joints": 3}', ["joints"]),
    ("name-int", '{"joints": [{"name": 5}]}', ["joint 0: name must be string"]),
    ("name-list-huge", '{"joints": [{"name": [' + ",".join(["1"] * 5000) + ']}]}', ["name"]),
    ("offset-strings", '{"joints": [{"name": "a", "offset": ["0", "1", "2"]}]}', ["joint 'a': offset[0]"]),
    ("offset-overflow", '{"joints": [{"name": "a", "offset": [1e400, 0, 0]}]}', ["joint 'a'", "non-finite"]),
    ("limits-huge-int", '{"joints": [{"name": "a", "rotate": "x", "limits": [[-1' + "0" * 400 + ', 1]]}]}',
     ["joint 'a': limits[0][0]"]),
    ("rest-rotation-nan", '{"joints": [{"name": "a", "rest_rotation": [NaN, 0, 0]}]}', ["NaN"]),
    ("rest-rotation-zero-quat", '{"joints": [{"name": "a", "rest_rotation": [0, 0, 0, 0]}]}', ["zero length"]),
    ("long-cycle", '{"joints": [' + ", ".join(f'{{"name": "j{i}", "parent": "j{(i + 1) % 3000}"}}'
                                               for i in range(3000)) + ']}', ["cycle", "more"]),
    ("unknown-keys-many", '{"joints": [{"name": "a", ' + ", ".join(f'"k{i}": 1' for i in range(2000)) + '}]}',
     ["unknown keys", "more"]),
    ("not-utf8", b'{"joints": [\n{"name": "\xff"}]}', ["not UTF-8", "line 2"]),
    ("top-level-list", '[{"name": "a"}]', ["hierarchy"]),
    ("empty-file", "", ["invalid JSON"]),
]


@pytest.mark.parametrize("case, text, names", HIERARCHY_CASES, ids=[c[0] for c in HIERARCHY_CASES])
def test_hostile_hierarchies_are_one_clean_refusal(tmp_path, case, text, names):
    path = tmp_path / "h.json"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        _hierarchy(tmp_path, text)
    refused_in(tmp_path, "pose", path, "-o", tmp_path / "out.csv", names=[str(path), *names])
    refused_in(tmp_path, "info", path, names=[str(path), *names])


def _chain(n: int) -> str:
    joints = [{"name": "j0", "rotate": "x"}] + [{"name": f"j{i}", "parent": f"j{i - 1}", "offset": [0, 0, 1],
                                                "rotate": "x"} for i in range(1, n)]
    return json.dumps({"joints": joints})


@pytest.mark.parametrize("command", [["info"], ["info", "--json"], ["pose"]])
def test_a_20000_joint_chain_works_in_bounded_memory_and_output(tmp_path, command):
    path = _hierarchy(tmp_path, _chain(20_000))
    outcome = run_subprocess(command[0], path, *command[1:], timeout=30, memory_mib=1500)
    assert outcome.code == 0, outcome.stderr[-500:]
    assert len(outcome.stdout) < 8 << 20          # drawn in full, the tree was 800 MB
    assert outcome.max_rss_mib < 400
    if command == ["info"]:
        lines = outcome.stdout.decode().splitlines()
        assert lines[-1].lstrip().startswith("└── [level 19999] j19999")
        assert max(map(len, lines)) < 300


# -- link geometry -------------------------------------------------------------------

def _with_geometry(folder: Path, geometry) -> Path:
    return _hierarchy(folder, json.dumps({"joints": [{"name": "a", "geometry": geometry},
                                                     {"name": "b", "parent": "a", "offset": [0, 0, 1]}]}))


@pytest.mark.parametrize("geometry, names", [
    ({"shape": "cylinder", "radius": 1e308}, ["joint 'a': geometry", "32-bit"]),
    ({"shape": "sphere", "radius": 1e300}, ["joint 'a': geometry", "32-bit"]),
    ({"shape": "box", "size": [1e308, 1e308], "scale": 1e308}, ["joint 'a': geometry", "not finite"]),
    ({"shape": "sphere", "rotation": [0, 0, 0, 0]}, ["joint 'a': geometry", "quaternion"]),
    ({"shape": "sphere", "rotation": [1e308, 1e308, 0, 0]}, ["joint 'a': geometry", "quaternion"]),
    ({"shape": "cone", "scale": [1e200, 1e200, 1e200], "radius": 1e200}, ["joint 'a': geometry"]),
], ids=["cylinder-radius", "sphere-radius", "box-overflow", "zero-quaternion", "huge-quaternion", "cone-scale"])
def test_generated_geometry_that_no_mesh_file_can_hold(tmp_path, geometry, names):
    path = _with_geometry(tmp_path, geometry)
    refused_in(tmp_path, "mesh", path, "-o", tmp_path / "out.glb", names=[str(path), *names])


TRIANGLE_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def test_a_mesh_file_symlinked_from_outside_is_refused(tmp_path):
    inner = tmp_path / "inner"
    inner.mkdir()
    (tmp_path / "secret.obj").write_text(TRIANGLE_OBJ)
    (inner / "link.obj").symlink_to(tmp_path / "secret.obj")
    path = _with_geometry(inner, {"shape": "mesh", "file": "link.obj"})
    refused_in(tmp_path, "mesh", path, "-o", inner / "out.glb", names=[str(path), "link.obj", "outside"])
    assert run_in_process("mesh", path, "--allow-external-assets", "-o", inner / "out.glb", "-q").code == 0


def test_a_mesh_file_folder_symlinked_from_outside_is_refused(tmp_path):
    inner = tmp_path / "inner"
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "m.obj").write_text(TRIANGLE_OBJ)
    inner.mkdir()
    (inner / "assets").symlink_to(tmp_path / "elsewhere")
    path = _with_geometry(inner, {"shape": "mesh", "file": "assets/m.obj"})
    refused_in(tmp_path, "mesh", path, "-o", inner / "out.glb", names=[str(path), "outside"])


def test_a_mesh_file_over_the_input_limit(tmp_path):
    (tmp_path / "big.obj").write_text(TRIANGLE_OBJ + "# " + "x" * (2 << 20) + "\n")
    path = _with_geometry(tmp_path, {"shape": "mesh", "file": "big.obj"})
    refused_in(tmp_path, "mesh", path, "--max-input-mib", "1", "-o", tmp_path / "out.glb",
               names=[str(path), "big.obj", "--max-input-mib"])


def test_a_mesh_file_over_the_element_limit(tmp_path):
    (tmp_path / "m.obj").write_text("".join(f"v {i} {i % 2} 0\n" for i in range(300))
                                    + "".join(f"f {i} {i + 1} {i + 2}\n" for i in range(1, 299, 3)))
    path = _with_geometry(tmp_path, {"shape": "mesh", "file": "m.obj"})
    refused_in(tmp_path, "mesh", path, "--max-elements", "500", "-o", tmp_path / "out.glb",
               names=[str(path), "m.obj", "--max-elements"])


def test_a_gltf_mesh_file_cannot_read_buffers_outside(tmp_path):
    inner = tmp_path / "inner"
    inner.mkdir()
    b = Builder()
    b.node(name="a", mesh=0)
    pos = b.accessor([[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    b.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": pos}}]}]
    b.write_gltf(inner / "m.gltf", external_bin="../outside.bin")
    path = _with_geometry(inner, {"shape": "mesh", "file": "m.gltf"})
    refused_in(tmp_path, "mesh", path, "-o", inner / "out.glb", names=[str(path), "m.gltf"])


# -- angle sets ----------------------------------------------------------------------

ANGLE_CASES = [
    ("csv-time-nan", "a.csv", "time,a\n0,1\nnan,2\n", ["row 2, column 'time'", "nan"]),
    ("csv-time-inf", "a.csv", "time,a\ninf,1\n", ["row 1, column 'time'"]),
    ("csv-time-overflow", "a.csv", "time,a\n1e400,1\n", ["row 1, column 'time'"]),
    ("csv-value-nan", "a.csv", "a\nnan\n", ["joint 'a'", "not finite"]),
    ("csv-header-only", "a.csv", "frame,a\n", ["no frames"]),
    ("csv-garbage", "a.csv", "\x01\x02\x03,\x7f\n1,2\n", ["unknown joint"]),
    ("csv-time-twice", "a.csv", "time,time\n1,2\n", ["'time' twice"]),
    ("csv-field-too-large", "a.csv", 'a\n"' + "1" * 200_000 + '"\n', ["row 1"]),
    ("csv-not-utf8", "a.csv", b"a\n1\n\xff\n", ["not UTF-8", "line 3"]),
    ("json-times-nan", "a.json", '{"frames": [{"a": 1}], "times": [NaN]}', ["NaN"]),
    ("json-times-overflow", "a.json", '{"frames": [{"a": 1}], "times": [1e400]}', ["times", "non-finite"]),
    ("json-times-strings", "a.json", '{"frames": [{"a": 1}], "times": ["0"]}', ["times"]),
    ("json-huge-int", "a.json", '{"a": 1' + "0" * 400 + '}', ["too large"]),
    ("json-5000-digits", "a.json", '{"a": ' + "3" * 5000 + '}', ["digits"]),
    ("json-value-dict", "a.json", '{"a": {"b": 1}}', ["joint 'a'", "numbers"]),
    ("json-value-bool", "a.json", '{"a": true}', ["joint 'a'", "numbers"]),
    ("json-frames-dict", "a.json", '{"frames": {"a": 1}}', ["frames"]),
    ("json-units-list", "a.json", '{"units": ["rad"], "a": 1}', ["unit"]),
    ("json-key-surrogate", "a.json", '{"\\ud800": 1}', ["not valid Unicode"]),
    ("json-deep", "a.json", '{"a": ' + nested(100_000) + '}', ["nested"]),
    ("json-deep-no-suffix", "angles", '{"a": ' + nested(100_000) + '}', []),
    ("jsonl-huge-int", "a.jsonl", '{"a": 1}\n{"a": 1' + "0" * 400 + '}\n', ["line 2", "too large"]),
    ("jsonl-deep", "a.jsonl", '{"a": 1}\n' + nested(100_000) + '\n', ["line 2", "nested"]),
    ("jsonl-time-nan", "a.jsonl", '{"a": 1, "time": 0}\n{"a": 1, "time": NaN}\n', ["line 2", "NaN"]),
]


@pytest.mark.parametrize("case, name, text, names", ANGLE_CASES, ids=[c[0] for c in ANGLE_CASES])
def test_hostile_angle_sets_are_one_clean_refusal(tmp_path, case, name, text, names):
    hierarchy = _hierarchy(tmp_path, TWO)
    angles = tmp_path / name
    if isinstance(text, bytes):
        angles.write_bytes(text)
    else:
        angles.write_text(text, encoding="utf-8", errors="surrogatepass")
    refused_in(tmp_path, "pose", hierarchy, "-a", angles, "-o", tmp_path / "out.csv", names=[str(angles), *names])


@pytest.mark.parametrize("name, text", [
    ("a.csv", "a\n" + "1\n" * 11),
    ("a.json", json.dumps({"frames": [{"a": 1}] * 11})),
    ("a.jsonl", '{"a": 1}\n' * 11),
], ids=["csv", "json", "jsonl"])
def test_angle_sets_over_the_frame_limit(tmp_path, name, text):
    hierarchy = _hierarchy(tmp_path, TWO)
    angles = tmp_path / name
    angles.write_text(text)
    refused_in(tmp_path, "pose", hierarchy, "-a", angles, "--max-frames", "10", "-o", tmp_path / "out.csv",
               names=[str(angles), "--max-frames", "11"])
    LIMITS.frames = 1_000_000
    assert run_in_process("pose", hierarchy, "-a", angles, "--max-frames", "11", "-o", tmp_path / "o.csv").code == 0


def test_angle_set_values_over_the_element_limit(tmp_path):
    hierarchy = _hierarchy(tmp_path, _chain(1000))
    angles = tmp_path / "a.json"
    angles.write_text(json.dumps({"frames": [{}] * 2000}))     # 2,000 x 1,000 values from a 6 KB file
    refused_in(tmp_path, "pose", hierarchy, "-a", angles, "--max-elements", "1000000", "-o", tmp_path / "o.csv",
               names=[str(angles), "--max-elements"])


# -- frame requests ------------------------------------------------------------------

def _animated(folder: Path) -> Path:
    b = Builder()
    root = b.node(name="root")
    b.animate(root, "translation", [0.0, 2.0], [[0, 0, 0], [1, 0, 0]])
    return b.write_gltf(folder / "anim.gltf")


@pytest.mark.parametrize("args, option", [
    (["--frames", "0:9999999"], "--frames"),
    (["--frames=-1e308:1e308"], "--frames"),
    (["--frames", "0:1:1e-300"], "--frames"),
    (["--fps", "5000000"], "--fps"),
    (["--fps", "1e308"], "--fps"),
    (["--time", "1,2,3,4", "--time", "5", "--max-frames", "4"], "--time"),
    (["--fps", "10", "--max-frames", "20"], "--fps"),
], ids=["frames-10M", "frames-overflow", "frames-tiny-step", "fps-5M", "fps-overflow", "many-times", "fps-limit"])
def test_frame_requests_over_the_limit(tmp_path, args, option):
    path = _animated(tmp_path)
    line = refused_in(tmp_path, "pose", path, *args, "-o", tmp_path / "out.csv", names=[option, "--max-frames"])
    assert line.startswith(f"fk: error: {option}: ")


def test_a_frame_request_over_the_limit_fails_fast_in_bounded_memory(tmp_path):
    path = _animated(tmp_path)
    outcome = run_subprocess("pose", path, "--fps", "5000000", timeout=20, memory_mib=1500)
    assert_refused(outcome, "--fps", "--max-frames")
    assert outcome.seconds < 20


# -- random values into valid files: accepted, or refused cleanly ------------------------

JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-3, 5) | st.integers() | st.integers(-2 ** 1100, 2 ** 1100)
    | st.floats() | st.sampled_from(["", "x", "\ud800", "SCALAR", "LINEAR", "rotation", "../x.bin"])
    | st.text(max_size=4),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=3), inner, max_size=3),
    max_leaves=8)


def json_paths(value, path=()):
    """Every place of a document: the paths of its values, containers included."""
    yield path
    if isinstance(value, dict):
        for key, item in value.items():
            yield from json_paths(item, path + (key,))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from json_paths(item, path + (i,))


def substituted(doc, path, value):
    doc = json.loads(json.dumps(doc))
    if not path:
        return value
    target = doc
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return doc


def assert_clean(outcome) -> None:
    """Exit 0, or a clean refusal; never an internal error or a traceback."""
    if outcome.code == 0:
        return
    lines = outcome.error_lines
    assert outcome.code == 2, outcome.stderr.decode("utf-8", "replace")[-1000:]
    assert len(lines) == 1 and lines[0].startswith("fk: error: "), lines[:5]


def _dumped(doc) -> str:
    return json.dumps(doc)          # NaN and Infinity are written as such: fk must refuse them


GLTF_BASE = skinned_doc()
GLTF_PATHS = [p for p in json_paths(GLTF_BASE) if not (p[:1] == ("buffers",) and p[-1:] == ("uri",))]
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(path=st.sampled_from(GLTF_PATHS), value=JSON_VALUES)
def test_random_values_in_a_gltf_are_accepted_or_refused_cleanly(tmp_path_factory, path, value):
    folder = tmp_path_factory.mktemp("fuzz")
    gltf = folder / "m.gltf"
    gltf.write_text(_dumped(substituted(GLTF_BASE, path, value)))
    assert_clean(run_in_process("mesh", gltf, "--time", "0.25", "-o", folder / "out.glb", "-q"))
    assert_clean(run_in_process("info", gltf))
    assert_clean(run_in_process("pose", gltf, "--fps", "4", "-o", folder / "out.csv", "-q"))


HIERARCHY_BASE = {"name": "arm", "angle_unit": "deg", "joints": [
    {"name": "root", "rotate": "ypr", "limits": [[-90, 90], [-90, 90], [-90, 90]],
     "geometry": [{"shape": "box", "size": [0.2, 0.1]}, {"shape": "sphere", "radius": 0.2, "segments": 8}]},
    {"name": "j1", "parent": "root", "offset": [0, 0, 1], "rotate": [0, 1, 0], "rest_rotation": [1, 0, 0, 0],
     "geometry": {"shape": "capsule", "radius": 0.1, "rotation": [0, 0, 10], "scale": [1, 1, 2]}},
    {"name": "tip", "parent": "j1", "offset": [0, 0, 1], "translate": "z", "rest_scale": [1, 1, 1],
     "geometry": {"shape": "cone", "direction": [1, 0, 0], "color": [1, 0, 0]}},
]}
HIERARCHY_PATHS = list(json_paths(HIERARCHY_BASE))


@FUZZ
@given(path=st.sampled_from(HIERARCHY_PATHS), value=JSON_VALUES)
def test_random_values_in_a_hierarchy_are_accepted_or_refused_cleanly(tmp_path_factory, path, value):
    folder = tmp_path_factory.mktemp("fuzz")
    hierarchy = folder / "h.json"
    hierarchy.write_text(_dumped(substituted(HIERARCHY_BASE, path, value)))
    assert_clean(run_in_process("mesh", hierarchy, "-o", folder / "out.glb", "-q"))
    assert_clean(run_in_process("info", hierarchy))
    assert_clean(run_in_process("pose", hierarchy, "--set", "tip=1", "-o", folder / "out.csv", "-q"))


ANGLES_BASE = {"units": "deg", "times": [0.0, 0.5], "frames": [{"root": [1, 2, 3], "j1": 4}, {"tip": 0.5}]}


@FUZZ
@given(path=st.sampled_from(list(json_paths(ANGLES_BASE))), value=JSON_VALUES, suffix=st.sampled_from(
    [".json", ".jsonl", ".csv", ""]))
def test_random_angle_sets_are_accepted_or_refused_cleanly(tmp_path_factory, path, value, suffix):
    folder = tmp_path_factory.mktemp("fuzz")
    hierarchy = folder / "h.json"
    hierarchy.write_text(json.dumps(HIERARCHY_BASE))
    angles = folder / f"a{suffix}"
    angles.write_text(_dumped(substituted(ANGLES_BASE, path, value)))
    assert_clean(run_in_process("pose", hierarchy, "-a", angles, "-o", folder / "out.csv", "-q"))


@pytest.mark.parametrize("fmt", ["csv", "json", "jsonl"])
def test_a_table_of_names_that_are_not_unicode_is_refused_not_a_crash(fmt):
    import io

    from fkcore.errors import InputError
    from fkcore.skeleton import JointSpec, Skeleton
    from fkcore.tables import TableSpec, write_table

    skeleton = Skeleton.from_joints([JointSpec("ok", None, np.eye(4)), JointSpec("\udc80", "ok", np.eye(4))])
    with pytest.raises(InputError, match="not valid Unicode"):
        write_table(io.BytesIO(), skeleton, np.tile(np.eye(4), (1, 2, 1, 1)), TableSpec(fmt=fmt))


def test_one_mesh_on_many_nodes_is_counted_once_per_node(tmp_path):
    doc = skinned_doc()
    for node in doc["nodes"]:
        node.pop("skin", None)
        node["mesh"] = 0                         # 3 vertices on each of 4 nodes: 36 numbers
    path = write_gltf(tmp_path, doc)
    refused_in(tmp_path, "mesh", path, "--max-elements", "30", "-o", tmp_path / "o.glb",
               names=[str(path), "the scene's meshes", "--max-elements"])


def test_many_link_shapes_are_counted_together(tmp_path):
    # 200 x 1,986 vertices from a 7 KB file: each sphere's 5,958 numbers far under the limit, all of
    # them 20 times over it; refused at the 11th sphere made (the same count as 256-segment spheres
    # against 1,000,000, at a 16th of the work)
    shapes = [{"shape": "sphere", "segments": 64}] * 200
    path = _with_geometry(tmp_path, shapes)
    refused_in(tmp_path, "mesh", path, "--max-elements", "60000", "-o", tmp_path / "o.glb",
               names=[str(path), "link geometry", "--max-elements"])
