"""Findings of a hostile-input hunt, one test (or a few) each: every input is
built here, in a temporary folder, and each test fails without its fix.

Bad input is exit 2 with one ``fk: error: FILE: problem`` line naming the
file (and the place), nothing on stdout and nothing written; a comparison
that must find a difference exits 1.
"""

from __future__ import annotations

import json
import os
import stat

import pytest

from fkcore.errors import InputError
from tests.hostile import assert_refused, run_in_process, snapshot

TABLE_HEADER = "frame,joint,x,y,z\n"


def _write(path, text):
    path.write_text(text, encoding="utf-8") if isinstance(text, str) else path.write_bytes(text)
    return path


def _chain(path, joints=None, **extra):
    joints = joints or [{"name": "link0", "rotate": "z"},
                        {"name": "link1", "parent": "link0", "rotate": "ypr", "offset": [1, 0, 0],
                         "limits": [[-90, 90], [-90, 90], [-90, 90]]}]
    return _write(path, json.dumps({"joints": joints, **extra}))


def _refused_unchanged(tmp_path, *args, names=(), stdin=b""):
    before = snapshot(tmp_path)
    outcome = run_in_process(*args, stdin=stdin, cwd=tmp_path)
    line = assert_refused(outcome, *names)
    assert snapshot(tmp_path) == before
    return line


# -- 1: infinities in the expected file ---------------------------------------------

@pytest.mark.parametrize("a_cells, b_cells", [
    ("1,2,3", "inf,2,3"),           # a finite value against inf in B
    ("1,2,3", "1,-inf,3"),
    ("inf,2,3", "-inf,2,3"),        # inf against -inf
    ("1,2,3", "inf,-inf,inf"),
    ("nan,2,3", "nan,2,3"),         # NaN equals nothing, not even NaN
])
def test_non_finite_values_differ_unless_identical(tmp_path, a_cells, b_cells):
    a = _write(tmp_path / "a.csv", TABLE_HEADER + f"0,j,{a_cells}\n")
    b = _write(tmp_path / "b.csv", TABLE_HEADER + f"0,j,{b_cells}\n")
    outcome = run_in_process("diff", a, b)
    assert outcome.code == 1, outcome.stdout
    assert b"tables differ" in outcome.stdout


def test_identical_infinities_are_equal_and_finite_tolerance_still_holds(tmp_path):
    a = _write(tmp_path / "a.csv", TABLE_HEADER + "0,j,inf,-inf,1e308\n")
    b = _write(tmp_path / "b.csv", TABLE_HEADER + "0,j,inf,-inf,-1e308\n")
    outcome = run_in_process("diff", a, a)
    assert outcome.code == 0, outcome.stdout
    outcome = run_in_process("diff", a, b)          # the difference overflows: still a difference
    assert outcome.code == 1 and b"1 of 3 values" in outcome.stdout, outcome.stdout


def test_a_json_number_that_overflows_is_bad_input(tmp_path):
    table = {"joints": ["j"], "frames": [{"frame": 0, "positions": [[0, 0, 0]]}]}
    a = _write(tmp_path / "a.json", json.dumps(table))
    b = _write(tmp_path / "b.json", json.dumps(table).replace("[[0, 0, 0]]", "[[1e400, 0, 0]]"))
    _refused_unchanged(tmp_path, "diff", a, b, names=("b.json", "frames[0]", "'x'", "too large"))
    rows = _write(tmp_path / "b.jsonl", '{"frame": 0, "joint": "j", "x": 0, "y": -1e999, "z": 0}\n')
    other = _write(tmp_path / "a.jsonl", '{"frame": 0, "joint": "j", "x": 0, "y": 0, "z": 0}\n')
    _refused_unchanged(tmp_path, "diff", other, rows, names=("b.jsonl", "line 1", "'y'", "too large"))


def test_fk_check_fails_an_expected_file_of_infinities(tmp_path):
    _chain(tmp_path / "h.json")
    _write(tmp_path / "expected.csv", TABLE_HEADER + "0,link0,inf,-inf,inf\n0,link1,inf,-inf,inf\n")
    _write(tmp_path / "suite.toml", '[[case]]\ncommand = "pose"\ninput = "h.json"\nexpected = "expected.csv"\n')
    outcome = run_in_process("check", "suite.toml", cwd=tmp_path)
    assert outcome.code == 1, outcome.stdout
    assert b"FAIL" in outcome.stdout and b"0 passed, 1 failed" in outcome.stdout


def test_mesh_vertices_at_infinity_in_b_differ(tmp_path):
    a = _write(tmp_path / "a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    b = _write(tmp_path / "b.obj", "v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n")
    outcome = run_in_process("diff", a, b)
    assert outcome.code == 1 and b"meshes differ" in outcome.stdout, outcome.stdout


# -- 2: mesh faces that use vertices the mesh does not have ------------------------------

def test_ply_face_index_out_of_range_is_bad_input(tmp_path):
    obj = _write(tmp_path / "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    ply = _write(tmp_path / "m_face_huge.ply",
                 "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                 "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                 "0 0 0\n1 0 0\n0 1 0\n3 0 1 99999\n")
    _refused_unchanged(tmp_path, "diff", obj, ply, names=("m_face_huge.ply", "99999", "3 vertices"))
    _refused_unchanged(tmp_path, "diff", ply, obj, names=("m_face_huge.ply", "99999"))


# -- 3: keys given twice ----------------------------------------------------------------

@pytest.mark.parametrize("name, text", [
    ("a.json", '{"link0": 1, "link0": 2}'),
    ("f.json", '{"frames": [{"link0": 1, "link0": 2}]}'),
    ("a.jsonl", '{"link0": 1}\n{"link0": 1, "link0": 2}\n'),
])
def test_angle_sets_with_a_key_twice_are_refused(tmp_path, name, text):
    _chain(tmp_path / "h.json")
    _write(tmp_path / name, text)
    _refused_unchanged(tmp_path, "pose", "h.json", "-a", name, names=(name, "'link0'", "twice"))


def test_json_manifest_with_expected_twice_is_refused(tmp_path):
    _chain(tmp_path / "h.json")
    _write(tmp_path / "suite.json", '{"case": [{"command": "pose", "input": "h.json", '
                                     '"expected": "a.csv", "expected": "b.csv"}]}')
    _refused_unchanged(tmp_path, "check", "suite.json", names=("suite.json", "'expected'", "twice"))


# -- 4: numbers as plain decimals only -----------------------------------------------

@pytest.mark.parametrize("text, names", [
    ('link0\n"1\n', ["row 1", "never closed"]),              # an unterminated quote
    ('"link0\n1\n', ["header", "never closed"]),
    ("link0\n1_000\n", ["row 1", "'link0'", "'1_000'"]),
    ("link0\n\u0663\n", ["row 1", "'link0'", "not a number"]),   # ARABIC-INDIC DIGIT THREE
    ("link0\n\u00a01\n", ["row 1", "not a number"]),         # a no-break space
    ("link0\n0x10\n", ["row 1", "not a number"]),
])
def test_csv_cells_must_be_plain_numbers(tmp_path, text, names):
    _chain(tmp_path / "h.json")
    _write(tmp_path / "a.csv", text)
    _refused_unchanged(tmp_path, "pose", "h.json", "-a", "a.csv", names=("a.csv", *names))


@pytest.mark.parametrize("value", ["1_000", "\u0663", "1e", "+-1", " \u20071"])
def test_set_values_must_be_plain_numbers(tmp_path, value):
    _chain(tmp_path / "h.json")
    _refused_unchanged(tmp_path, "pose", "h.json", "--set", f"link0={value}",
                       names=("--set", "'link0'", "must be numbers"))


@pytest.mark.parametrize("value", ["1", "-1.5", "+.5", "5.", "1e-3", "2E+1", '"7"'])
def test_plain_numbers_are_still_read(tmp_path, value):
    _chain(tmp_path / "h.json")
    _write(tmp_path / "a.csv", f"link0\n{value}\n")
    assert run_in_process("pose", "h.json", "-a", "a.csv", cwd=tmp_path).code == 0
    assert run_in_process("pose", "h.json", "--set", f"link0={value.strip().strip(chr(34))}",
                          cwd=tmp_path).code == 0


@pytest.mark.parametrize("word", ["inf", "-Infinity", "nan"])
def test_non_finite_words_are_still_refused_as_not_finite(tmp_path, word):
    _chain(tmp_path / "h.json")
    _write(tmp_path / "a.csv", f"link0\n{word}\n")
    _refused_unchanged(tmp_path, "pose", "h.json", "-a", "a.csv", names=("a.csv", "not finite"))
    _refused_unchanged(tmp_path, "pose", "h.json", "--set", f"link0={word}", names=("--set", "not finite"))


# -- 5: joint lists ----------------------------------------------------------------------

def test_skeleton_resolve_list_refuses_duplicates_and_empty_lists(tmp_path):
    import fkcore

    skeleton = fkcore.load(_chain(tmp_path / "h.json")).skeleton
    assert skeleton.resolve_list("link1, link0", "--joints") == [1, 0]
    assert skeleton.resolve_list(["link0"], "--trace") == [0]
    with pytest.raises(InputError) as err:
        skeleton.resolve_list("link0,link0", "--joints")
    assert err.value.source == "--joints" and "'link0'" in err.value.message and "twice" in err.value.message
    for empty in (",", "", " , "):
        with pytest.raises(InputError) as err:
            skeleton.resolve_list(empty, "--joints")
        assert err.value.source == "--joints" and "names no joint" in err.value.message
    with pytest.raises(InputError, match="did you mean 'link1'"):
        skeleton.resolve_list("link0,lnk1", "--joints")


# -- 12: messages ------------------------------------------------------------------------

def test_limits_message_counts_values_from_one_and_names_them(tmp_path):
    _chain(tmp_path / "h.json")
    _write(tmp_path / "a.json", '{"frames": [{"link1": [10, 0, 0]}, {"link1": [120, 0, 0]}]}')
    line = _refused_unchanged(tmp_path, "pose", "h.json", "-a", "a.json", names=("a.json",))
    assert ("joint 'link1': value 1 of 3 (yaw) = 120 deg is outside its limits [-90, 90] "
            "(frame 1; --clamp clamps instead)") in line


def test_comparing_a_mesh_with_an_image_says_an_image(tmp_path):
    a = _write(tmp_path / "a.obj", "v 0 0 0\n")
    line = _refused_unchanged(tmp_path, "diff", a, tmp_path / "b.png", names=("a.obj",))
    assert "is a mesh, and" in line and "is an image" in line


def test_manifest_unknown_key_is_counted(tmp_path):
    _write(tmp_path / "suite.toml", '[[case]]\ncommand = "pose"\ninput = "h.json"\nexpected = "a.csv"\n'
                                    'colour = 1\n')
    line = _refused_unchanged(tmp_path, "check", "suite.toml", names=("suite.toml", "unknown key colour"))
    assert "key(s)" not in line
    _write(tmp_path / "suite.toml", '[defaults]\natoll = 1\nrtoll = 2\n[[case]]\ncommand = "pose"\n'
                                    'input = "h.json"\nexpected = "a.csv"\n')
    _refused_unchanged(tmp_path, "check", "suite.toml", names=("unknown keys atoll, rtoll",))


# -- 6: rotation axes of huge or tiny components -----------------------------------------

@pytest.mark.parametrize("axis", [[1e308, 1e308, 0], [1e-320, 0, 0], [-1e308, 0, 1e-320]])
def test_axes_of_extreme_components_are_directions(tmp_path, axis):
    _write(tmp_path / "h.json", json.dumps({"joints": [
        {"name": "a", "rotate": axis}, {"name": "b", "parent": "a", "offset": [0, 1, 0]}]}))
    outcome = run_in_process("pose", "h.json", "--set", "a=90", cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr
    assert outcome.stderr == b""                     # no numpy warnings either


def test_zero_axis_is_quoted_as_given(tmp_path):
    _write(tmp_path / "h.json", '{"joints": [{"name": "a", "rotate": [0, 0.0, -0]}]}')
    line = _refused_unchanged(tmp_path, "pose", "h.json", names=("h.json", "joint 'a'", "no direction"))
    assert "rotate axis [0, 0.0, 0] has no direction" in line


def test_unit_vectors_and_norms_do_not_overflow():
    import warnings

    import numpy as np

    from fkcore import transforms

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert transforms.vector_norm([1e308, 1e308, 0]) == pytest.approx(1e308 * 2 ** 0.5)
        assert transforms.vector_norm([1e-320, 0, 0]) == 1e-320
        assert np.allclose(transforms.unit_vectors([1e308, 1e308, 0]), [2 ** -0.5, 2 ** -0.5, 0])
        assert np.allclose(transforms.unit_vectors([1e-320, 0, 0]), [1, 0, 0])
        assert np.isinf(transforms.vector_norm([np.inf, 0, 0]))
        m = transforms.rotation_axis([1e-320, 0, 0], 0.5)
        assert np.allclose(m, transforms.rotation_x(0.5))


# -- 7: a rest scale too large for glTF ----------------------------------------------------

@pytest.mark.parametrize("key, value, said", [
    ("rest_scale", [1e308, 1e308, 1e308], "rest scale"),
    ("offset", [1e300, 0, 0], "rest translation"),
])
def test_rest_values_beyond_gltf_floats_are_one_clear_line(tmp_path, key, value, said):
    _write(tmp_path / "big.json", json.dumps({"joints": [{"name": "a", key: value}]}))
    for out in ("x.glb", "x.gltf"):
        line = _refused_unchanged(tmp_path, "convert", "big.json", "-o", out,
                                  names=("big.json", "joint 'a'", said, "32-bit"))
        assert line.count("big.json") == 1 and "shear" not in line


def test_decompose_names_its_source_once():
    import numpy as np

    from fkcore.formats.base import require_trs as decompose

    m = np.eye(4)
    m[0, :3] = [1, 1, 0]                  # shear
    with pytest.raises(InputError) as err:
        decompose(m[None], "s.json")
    assert err.value.source == "s.json" and "s.json" not in err.value.message
    big = np.diag([1e308, 1e308, 1e308, 1.0])
    t, q, s = decompose(big[None], "s.json")          # a scale of 1e308 is a scale, not a shear
    assert np.allclose(s, 1e308) and np.allclose(q, [1, 0, 0, 0])


# -- 12: counted words in hierarchy messages ---------------------------------------------

@pytest.mark.parametrize("joint, said", [
    ({"name": "a", "rotate": "x", "limits": [[0, 1], [0, 1]]}, "limits has 2 pairs; the joint has 1 value (rotate x)"),
    ({"name": "a", "rotate": "xy", "limits": [[0, 1]]}, "limits has 1 pair; the joint has 2 values"),
    ({"name": "a", "offset": [0]}, "offset has 1 item; it must"),
])
def test_hierarchy_counts_agree_with_their_numbers(tmp_path, joint, said):
    _write(tmp_path / "h.json", json.dumps({"joints": [joint]}))
    line = _refused_unchanged(tmp_path, "pose", "h.json", names=("h.json", said))
    assert "(s)" not in line


# -- 13: geometry keys out of range --------------------------------------------------------

@pytest.mark.parametrize("geometry, said", [
    ({"shape": "cylinder", "segments": 10 ** 9}, "geometry.segments must be a whole number from 3 to 256"),
    ({"shape": "box", "length": 0}, "geometry.length must be a number above 0; got 0"),
    ([{"shape": "box"}, {"shape": "box", "color": [1, 2, 0]}], "geometry[1].color[1] must be a number from 0 to 1"),
    ({"shape": "sphere", "scale": -1}, "geometry.scale must be a number above 0, or [sx, sy, sz]"),
    ({"shape": "box", "colour": [1, 0, 0]}, "geometry: unknown key 'colour'"),
    ([], "geometry is an empty list"),
])
def test_geometry_schema_messages_name_the_key(tmp_path, geometry, said):
    _write(tmp_path / "h.json", json.dumps({"joints": [{"name": "a", "geometry": geometry}]}))
    line = _refused_unchanged(tmp_path, "mesh", "h.json", "-o", "out.obj",
                              names=("h.json", "joint 'a'", said))
    assert "exactly by one definition" not in line


# -- 14: a link mesh that is not a regular file ------------------------------------------

def test_link_mesh_that_is_a_device_is_not_a_regular_file(tmp_path):
    os.mknod(tmp_path / "null.obj", 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    (tmp_path / "folder.obj").mkdir()
    for name, kind in (("null.obj", "a character device"), ("folder.obj", "a folder")):
        _write(tmp_path / "h.json", json.dumps({"joints": [{"name": "a", "geometry": {"shape": "mesh", "file": name}}]}))
        line = _refused_unchanged(tmp_path, "mesh", "h.json", "-o", "out.obj",
                                  names=("h.json", repr(name), "not a regular file", kind))
        assert "does not exist" not in line


# -- 8: bytes that are not UTF-8 in a .usda ------------------------------------------------

USDA = b"""#usda 1.0
(
    defaultPrim = "Root"
)
# cafe
def SkelRoot "Root"
{
    def Skeleton "Skel"
    {
        uniform token[] joints = ["a", "a/b"]
        uniform matrix4d[] restTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1)), ((1,0,0,0),(0,1,0,0),(0,0,1,0),(1,0,0,1))]
    }
}
"""


@pytest.mark.parametrize("old, new, line", [
    (b"# cafe", b"# caf\xe9", "line 5"),                                     # a comment
    (b'defaultPrim = "Root"', b'defaultPrim = "Root"\n    doc = "caf\xe9"', "line 4"),   # doc
    (b'"a/b"', b'"a/b\xe9"', "line 10"),                                       # a joint token
])
@pytest.mark.parametrize("command", ["pose", "info"])
def test_usda_bytes_that_are_not_utf8_are_bad_input(tmp_path, old, new, line, command):
    assert run_in_process("pose", _write(tmp_path / "ok.usda", USDA)).code == 0
    (tmp_path / "ok.usda").unlink()
    _write(tmp_path / "bad.usda", USDA.replace(old, new))
    _refused_unchanged(tmp_path, command, "bad.usda", names=("bad.usda", "not UTF-8", line))


def test_a_sublayer_that_is_not_utf8_is_named(tmp_path):
    _write(tmp_path / "bad.usda", USDA.replace(b"# cafe", b"# caf\xe9"))
    _write(tmp_path / "top.usda", b"#usda 1.0\n(\n    subLayers = [@bad.usda@]\n)\n")
    _refused_unchanged(tmp_path, "pose", "top.usda", names=("top.usda", "bad.usda", "not UTF-8", "line 5"))


# -- 9: joint names converted to USD keep their names -------------------------------------

def test_usd_joint_names_valid_as_they_are_are_kept(tmp_path):
    from fkcore.formats.usd.writer import joint_tokens
    import fkcore

    joints = [{"name": "root"}, {"name": "a b", "parent": "root"}, {"name": "a_b", "parent": "root"},
              {"name": "x/b", "parent": "root"}, {"name": "b", "parent": "root"},
              {"name": "y/b_1", "parent": "root"}, {"name": "b_1", "parent": "root"},
              {"name": "9", "parent": "root"}, {"name": "_9", "parent": "root"}]
    skeleton = fkcore.load(_chain(tmp_path / "h.json", joints)).skeleton
    tokens = dict(zip(skeleton.names, joint_tokens(skeleton)))
    for kept in ("root", "a_b", "b", "b_1", "_9"):
        assert tokens[kept] == ("root" if kept == "root" else f"root/{kept}")
    assert len(set(tokens.values())) == len(tokens)
    assert tokens["a b"] == "root/a_b_1" and tokens["x/b"] == "root/b_2" and tokens["9"] == "root/_9_1"


def test_set_on_a_converted_file_moves_the_joint_of_that_name(tmp_path):
    _chain(tmp_path / "h.json", [{"name": "root"}, {"name": "a b", "parent": "root", "rotate": "z"},
                                 {"name": "a_b", "parent": "root", "rotate": "z", "offset": [1, 0, 0]},
                                 {"name": "tip", "parent": "a_b", "offset": [1, 0, 0]}])
    assert run_in_process("convert", "h.json", "-o", "h.usda", cwd=tmp_path).code == 0
    outcome = run_in_process("pose", "h.usda", "--set", "a_b=90,0,0", cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr
    rows = {line.split(",")[1]: line.split(",") for line in outcome.stdout.decode().splitlines()[1:]}
    assert "root/a_b" in rows and "root/a_b/tip" in rows
    tip = [float(v) for v in rows["root/a_b/tip"][2:5]]
    assert tip != pytest.approx([2.0, 0.0, 0.0])          # the joint called a_b turned, and moved its tip


# -- 10: long chains to USD ----------------------------------------------------------------

def test_a_long_chain_to_usd_is_refused_fast_by_the_element_limit(tmp_path):
    from tests.hostile import run_subprocess

    joints = [{"name": "link0"}] + [{"name": f"link{i}", "parent": f"link{i - 1}", "offset": [0, 1, 0]}
                                    for i in range(1, 20_000)]
    _write(tmp_path / "chain.json", json.dumps({"joints": joints}))
    before = snapshot(tmp_path)
    outcome = run_subprocess("convert", "chain.json", "-o", "chain.usda", cwd=tmp_path, timeout=60, memory_mib=1500)
    assert_refused(outcome, "chain.json", "characters of joint paths", "--max-elements")
    assert snapshot(tmp_path) == before
    assert outcome.max_rss_mib < 600


# -- 11, 12: glTF primitives --------------------------------------------------------------

def _gltf_triangle(tmp_path, mode=None, joints_index=None):
    from tests.gltf_builder import Builder

    b = Builder()
    b.node(name="root")
    prim = {"attributes": {"POSITION": b.accessor([[0, 0, 0], [1, 0, 0], [0, 1, 0]])}}
    if mode is not None:
        prim["mode"] = mode
    if joints_index is not None:
        prim["attributes"]["JOINTS_0"] = b.accessor([[joints_index, 0, 0, 0]] * 3, component=5121)
        prim["attributes"]["WEIGHTS_0"] = b.accessor([[1, 0, 0, 0]] * 3)
        b.doc["skins"] = [{"joints": [0]}]
        b.doc["nodes"][0]["skin"] = 0
    b.doc["meshes"] = [{"primitives": [{"attributes": dict(prim["attributes"])}, prim]}]
    b.doc["nodes"][0]["mesh"] = 0
    return b.write_gltf(tmp_path / "m.gltf")


def test_a_primitive_mode_glTF_does_not_have_is_named(tmp_path):
    _gltf_triangle(tmp_path, mode=9)
    line = _refused_unchanged(tmp_path, "mesh", "m.gltf", "-o", "out.obj",
                              names=("m.gltf", "meshes[0].primitives[1].mode", "9", "4 TRIANGLES"))
    assert "no meshes" not in line


def test_skin_joint_count_is_counted(tmp_path):
    _gltf_triangle(tmp_path, joints_index=3)
    line = _refused_unchanged(tmp_path, "mesh", "m.gltf", "-o", "out.obj", names=("m.gltf", "joint index 3"))
    assert "the skin's 1 joint" in line and "1 joints" not in line


def test_no_animation_to_sample_names_frames_too(tmp_path):
    _chain(tmp_path / "h.json")
    _refused_unchanged(tmp_path, "pose", "h.json", "--frames", "0:3",
                       names=("h.json", "no animation to sample", "--frames"))
