"""Issue 13: the Python API takes plain poses; messages that say what they mean;
fk info's output formats."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import fkcore
from fkcore.errors import InputError
from fkcore.formats.json import parse
from fkcore.poses import sets_only
from tests.conftest import ROOT, SAMPLES, run_fk
from tests.gltf_builder import Builder
from tests.hostile import run_in_process

ARM = str(SAMPLES / "arm4" / "arm4.json")
ARM_ANGLES = str(SAMPLES / "arm4" / "arm4.angles.csv")
GLB = str(SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb")
USDA = str(SAMPLES / "usd" / "openusd" / "testUsdSkelBakeSkinning" / "lbs.usda")
YPR = {"joints": [{"name": "root", "rotate": "ypr", "limits": [[-90, 90], [-90, 90], [-90, 90]]},
                  {"name": "tip", "parent": "root", "offset": [0, 0, 1]}]}


@pytest.fixture(scope="module")
def arm():
    return fkcore.load(ARM).skeleton


def one_error_line(outcome) -> str:
    assert outcome.code == 2, outcome
    lines = outcome.error_lines
    assert len(lines) == 1, lines
    return lines[0]


# -- the Python API ---------------------------------------------------------------

def test_forward_takes_a_mapping_as_one_pose_in_degrees(arm):
    world = fkcore.forward(arm, {"link0": 30})
    expected = fkcore.forward(arm, sets_only(arm, ["link0=30"]))
    assert world.shape == (1, arm.n_joints, 4, 4)
    np.testing.assert_allclose(world, expected, atol=1e-15)
    # link1 sits at (0, 0, 1) rotated by 30 degrees about x
    np.testing.assert_allclose(world[0, 1, 3, :3], [0, -math.sin(math.pi / 6), math.cos(math.pi / 6)], atol=1e-12)


def test_forward_takes_a_list_of_mappings_as_frames(arm):
    world = fkcore.forward(arm, [{"link0": 0}, {"link0": 90, "link1": -45}])
    assert world.shape == (2, arm.n_joints, 4, 4)
    np.testing.assert_allclose(world[0], fkcore.forward(arm)[0], atol=1e-15)
    np.testing.assert_allclose(world[1], fkcore.forward(arm, {"link0": 90, "link1": -45})[0], atol=1e-15)


def test_a_mapping_is_read_as_a_json_pose_units_lists_and_numpy_numbers(arm):
    degrees = fkcore.forward(arm, {"link0": 30})
    np.testing.assert_allclose(fkcore.forward(arm, {"link0": math.pi / 6, "units": "rad"}), degrees, atol=1e-15)
    np.testing.assert_allclose(fkcore.forward(arm, {"link0": [30]}), degrees, atol=1e-15)
    np.testing.assert_allclose(fkcore.forward(arm, {"link0": np.float32(30)}), degrees, atol=1e-6)
    np.testing.assert_allclose(fkcore.forward(arm, {"link0": (30,)}), degrees, atol=1e-15)
    frames = fkcore.forward(arm, {"frames": [{"link0": 30}, {}], "times": [0, 1]})
    assert frames.shape[0] == 2


def test_forward_takes_numpy_values_in_radians(arm):
    values = np.zeros(arm.n_values)
    values[0] = math.pi / 6
    np.testing.assert_allclose(fkcore.forward(arm, values), fkcore.forward(arm, {"link0": 30}), atol=1e-15)
    many = np.tile(values, (3, 1))
    assert fkcore.forward(arm, many).shape == (3, arm.n_joints, 4, 4)
    with pytest.raises(ValueError, match=r"the skeleton takes \(frames, 4\)"):
        fkcore.forward(arm, np.zeros(3))


def test_local_transforms_take_the_same_forms(arm):
    local = fkcore.local_transforms(arm, {"link0": 30})
    np.testing.assert_allclose(local, fkcore.local_transforms(arm, sets_only(arm, ["link0=30"])))
    assert fkcore.local_transforms(arm, [{}, {}]).shape == (2, arm.n_joints, 4, 4)
    with pytest.raises(TypeError, match=r"local_transforms\(poses\) must be"):
        fkcore.local_transforms(arm, "link0=30")


@pytest.mark.parametrize("poses, message", [
    ({"lnk0": 30}, "unknown joint 'lnk0' (did you mean 'link0'?)"),
    ({"link0": [30, 40]}, "joint 'link0' takes 1 value (rotate x), got 2"),
    ({"link0": float("nan")}, "joint 'link0': value 1 of 1 (rx) is not finite (nan)"),
    ({"link0": "30"}, "joint 'link0': values must be numbers"),
    ({"link0": True}, "joint 'link0': values must be numbers"),
    ({"link0": 1, "units": "grad"}, "unknown angle unit 'grad'"),
    ([{"link0": 1}, {"link9": 2}], "frame 1: unknown joint 'link9'"),
])
def test_a_bad_mapping_is_an_input_error_as_for_a_file(arm, poses, message):
    with pytest.raises(InputError) as err:
        fkcore.forward(arm, poses)
    assert message in str(err.value)
    assert err.value.source == "forward(poses)"


def test_a_mapping_is_held_to_the_joints_limits():
    skeleton = parse(YPR).skeleton
    fkcore.forward(skeleton, {"root": [90, 0, 0]})
    with pytest.raises(InputError, match="outside its limits"):
        fkcore.forward(skeleton, {"root": [91, 0, 0]})


@pytest.mark.parametrize("poses, got", [
    ("samples/arm4/arm4.angles.csv", "got str; to read an angle-set file, use fkcore.read_angles"),
    (30, "got int"),
    ([30.0, 0, 0, 0], "got a list holding float; for values in pose-vector order, give np.array"),
    ([], "got an empty list"),
    ([{"link0": 1}, 2], "got a list holding int"),
])
def test_other_types_are_a_type_error_naming_what_is_taken(arm, poses, got):
    with pytest.raises(TypeError) as err:
        fkcore.forward(arm, poses)
    text = str(err.value)
    assert text.startswith("forward(poses) must be a Poses (fkcore.read_angles), a mapping of joint name")
    for form in ("a list of such mappings (frames)", "numpy array of shape (frames, n_values) or (n_values,) in radians",
                 "None (the rest pose)"):
        assert form in text
    assert got in text


def test_forward_documents_its_forms():
    doc = fkcore.forward.__doc__
    for words in ("mapping", "degrees", "list", "(F, skeleton.n_values)", "radians", "TypeError"):
        assert words in doc


def test_poses_and_none_work_as_before(arm):
    poses = fkcore.read_angles(ARM_ANGLES, arm)
    assert fkcore.forward(arm, poses).shape == (poses.n_frames, arm.n_joints, 4, 4)
    np.testing.assert_allclose(fkcore.forward(arm, None), fkcore.forward(arm, {}), atol=0)


# -- messages ----------------------------------------------------------------------

@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e999"])
def test_a_set_value_that_is_not_finite_is_named_by_place_and_text(value):
    line = one_error_line(run_in_process("pose", ARM, "--set", f"link0={value}"))
    assert line == f"fk: error: --set: joint 'link0': value 1 of 1 (rx) is not finite ({value})"


def test_a_set_value_of_a_ypr_joint_is_named_by_its_name(tmp_path):
    hierarchy = tmp_path / "ypr.json"
    hierarchy.write_text(json.dumps(YPR))
    line = one_error_line(run_in_process("pose", hierarchy, "--set", "root=0,nan,0"))
    assert line == "fk: error: --set: joint 'root': value 2 of 3 (pitch) is not finite (nan)"


def test_the_set_message_through_the_real_command():
    result = run_fk("pose", "samples/arm4/arm4.json", "--set", "link0=nan")
    assert result.returncode == 2
    assert result.stderr.decode() == "fk: error: --set: joint 'link0': value 1 of 1 (rx) is not finite (nan)\n"


@pytest.mark.parametrize("name, text, expected", [
    ("a.csv", "link0,link1\n1,2\n3,nan\n", "row 2 (frame 1): joint 'link1': value 1 of 1 (rx) is not finite (nan)"),
    ("a.csv", "link0\n1e400\n", "row 1 (frame 0): joint 'link0': value 1 of 1 (rx) is not finite (1e400)"),
    ("a.tsv", "link0\tlink1\n1\tinf\n", "row 1 (frame 0): joint 'link1': value 1 of 1 (rx) is not finite (inf)"),
    ("a.jsonl", '{"link0": 1}\n{"link1": 1e400}\n', "line 2: joint 'link1': value 1 of 1 (rx) is not finite (inf)"),
    ("a.json", '{"frames": [{}, {"link1": [1e400]}]}', "frame 1: joint 'link1': value 1 of 1 (rx) is not finite (inf)"),
    ("a.json", '{"link1": -1e400}', "joint 'link1': value 1 of 1 (rx) is not finite (-inf)"),
])
def test_angle_set_values_that_are_not_finite_are_named_alike(tmp_path, name, text, expected):
    path = tmp_path / name
    path.write_text(text)
    line = one_error_line(run_in_process("pose", ARM, "-a", path))
    assert line == f"fk: error: {path}: {expected}"


def test_a_streamed_value_that_is_not_finite_is_named_alike():
    line = one_error_line(run_in_process("pose", ARM, "-a", "-", stdin=b"link0\n0\nnan\n"))
    assert line == "fk: error: <stdin>: row 2 (frame 1): joint 'link0': value 1 of 1 (rx) is not finite (nan)"


HIERARCHY_HINT = "not an angle set (give it as the HIERARCHY argument)"


@pytest.mark.parametrize("path, what", [
    (ARM, "a joint hierarchy"),
    (str(SAMPLES / "gltf" / "CesiumMan" / "glTF" / "CesiumMan.gltf"), "a glTF document"),
    (GLB, "a binary glTF (GLB) file"),
    (USDA, "a USD layer"),
])
def test_a_hierarchy_given_as_an_angle_set_is_named(path, what):
    line = one_error_line(run_in_process("pose", ARM, "-a", path))
    assert line == f"fk: error: {path}: this is {what}, {HIERARCHY_HINT}"


def test_a_hierarchy_given_as_an_angle_set_through_the_real_command():
    result = run_fk("pose", "samples/arm4/arm4.json", "-a", "samples/arm4/arm4.json")
    assert result.returncode == 2
    assert result.stderr.decode() == f"fk: error: samples/arm4/arm4.json: this is a joint hierarchy, {HIERARCHY_HINT}\n"


def test_a_hierarchy_without_a_format_key_and_a_usdz_are_named(tmp_path):
    bare = tmp_path / "h.json"
    bare.write_text(json.dumps(YPR))
    assert "this is a joint hierarchy" in one_error_line(run_in_process("pose", ARM, "-a", bare))
    usdz = tmp_path / "s.usdz"
    usdz.write_bytes(b"PK\x03\x04" + b"\0" * 60)
    assert f"this is a USD package, {HIERARCHY_HINT}" in one_error_line(run_in_process("pose", ARM, "-a", usdz))


@pytest.mark.parametrize("fmt", ["csv", "tsv", "json", "jsonl"])
def test_a_joint_table_given_as_an_angle_set_is_named(tmp_path, fmt):
    table = run_in_process("pose", ARM, "--format", fmt)
    assert table.code == 0
    path = tmp_path / f"table.{fmt}"
    path.write_bytes(table.stdout)
    line = one_error_line(run_in_process("pose", ARM, "-a", path))
    assert "this is a joint table (what fk pose writes), not an angle set" in line


def test_a_joint_named_like_a_hierarchy_key_is_still_a_joint(tmp_path):
    hierarchy = tmp_path / "h.json"
    hierarchy.write_text(json.dumps({"joints": [{"name": "joints", "rotate": "x"},
                                                {"name": "format", "parent": "joints", "rotate": "x"}]}))
    skeleton = fkcore.load(hierarchy).skeleton
    assert fkcore.forward(skeleton, {"joints": 10, "format": 20}).shape == (1, 2, 4, 4)


def gltf_with_one_scene(tmp_path, scene):
    b = Builder()
    b.node(name="a")
    b.accessor([[0.0, 0.0, 0.0]])       # a buffer of at least one byte
    b.doc["scene"] = scene
    return b.write_gltf(tmp_path / "s.gltf")


def test_counts_in_gltf_messages_agree_with_their_number(tmp_path):
    line = one_error_line(run_in_process("info", gltf_with_one_scene(tmp_path, 3)))
    assert "index 3 is out of range (the file has 1 scene)" in line


def test_fk_info_counts_say_one_thing_or_many():
    text = run_in_process("info", GLB).stdout.decode()
    assert "1 primitive, 3273 vertices" in text and "(s)" not in text
    assert "1 root, 6 end effectors" in text
    arm = run_in_process("info", ARM).stdout.decode()
    assert arm.startswith(f"{ARM}: arm4, 6 joints, 4 values, 1 root, 2 end effectors")


def test_fk_info_help_mentions_no_output_option():
    result = run_fk("info", "--help")
    text = result.stdout.decode()
    assert result.returncode == 0
    assert "-o" not in text.replace("--", "")
    assert "--format {text,json,jsonl}" in text


# -- fk info --format ---------------------------------------------------------------

def test_info_format_json_is_json_and_jsonl_is_the_same_on_one_line():
    indented = run_in_process("info", ARM, "--format", "json")
    synonym = run_in_process("info", ARM, "--json")
    lines = run_in_process("info", ARM, "--format", "jsonl")
    assert indented.code == synonym.code == lines.code == 0
    assert indented.stdout == synonym.stdout
    assert indented.stdout.startswith(b"{\n  ")
    assert lines.stdout.count(b"\n") == 1
    assert json.loads(lines.stdout) == json.loads(indented.stdout)
    text = run_in_process("info", ARM, "--format", "text")
    assert text.stdout == run_in_process("info", ARM).stdout
    assert text.stdout.startswith(ARM.encode())


def test_info_jsonl_is_compact():
    out = run_in_process("info", GLB, "--format", "jsonl").stdout
    assert out.endswith(b"\n") and b"\n" not in out[:-1]
    assert b'{"source":' in out and b'", "' not in out


@pytest.mark.parametrize("argv", [["--json", "--format", "jsonl"], ["--format", "text", "--json"]])
def test_json_and_a_different_format_contradict(argv):
    line = one_error_line(run_in_process("info", ARM, *argv))
    assert "contradicts" in line and "--json" in line


def test_json_and_format_json_agree():
    assert run_in_process("info", ARM, "--format", "json", "--json").code == 0


@pytest.mark.parametrize("argv", [["--format", "jsonl"], ["--format", "json"], ["--json"]])
def test_a_batch_joins_the_documents(argv):
    planar = str(SAMPLES / "planar2" / "planar2.json")
    result = run_fk("info", ARM, planar, *argv, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    if argv == ["--format", "jsonl"]:
        rows = [json.loads(line) for line in result.stdout.decode().splitlines()]
        assert [r["file"] for r in rows] == [ARM, planar]
        assert rows[0]["n_joints"] == 6
    else:
        docs = json.loads(result.stdout)
        assert [d["file"] for d in docs] == [ARM, planar]
