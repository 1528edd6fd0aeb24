"""Angle sets: JSON, JSON Lines, wide CSV/TSV, --set; units, limits, errors."""

import math

import numpy as np
import pytest

import fkcore
from fkcore.errors import InputError
from fkcore.formats.json import parse
from fkcore.poses import apply_sets, parse_angles, sets_only

DOC = {"joints": [
    {"name": "root", "rotate": "x"},
    {"name": "j1", "parent": "root", "offset": [0, 0, 1], "rotate": "ypr", "limits": [[-90, 90], [-180, 180], [-180, 180]]},
    {"name": "slide", "parent": "j1", "offset": [0, 0, 1], "translate": "z"},
    {"name": "tip", "parent": "slide", "offset": [0, 0, 1]},
]}
SK = parse(DOC).skeleton
D = math.pi / 180


def angles(text, fmt, **kw):
    return parse_angles(text, SK, fmt=fmt, source="a", **kw)


def test_json_one_pose_in_degrees():
    p = angles('{"j1": [30, 45, 0], "root": 90}', "json")
    np.testing.assert_allclose(p.values, [[90 * D, 30 * D, 45 * D, 0, 0]])
    assert p.times is None


def test_json_frames_radians_and_translations_are_lengths():
    p = angles('{"units": "rad", "frames": [{"root": 1.0}, {"slide": 0.5, "j1": [0.1, 0.2, 0.3]}]}', "json")
    np.testing.assert_allclose(p.values, [[1.0, 0, 0, 0, 0], [0, 0.1, 0.2, 0.3, 0.5]])


def test_json_times_are_carried():
    p = angles('{"frames": [{}, {}], "times": [0, 0.5]}', "json")
    np.testing.assert_allclose(p.times, [0, 0.5])


def test_csv_wide_with_index_and_value_names():
    text = "frame,root,j1.0,j1.pitch,j1.2,slide\n0,90,30,45,0,0.25\n1,0,0,0,10,0\n"
    p = angles(text, "csv")
    np.testing.assert_allclose(p.values, [[90 * D, 30 * D, 45 * D, 0, 0.25], [0, 0, 0, 10 * D, 0]])
    t = angles(text.replace(",", "\t"), "tsv")
    np.testing.assert_allclose(t.values, p.values)


def test_csv_time_column_and_radians_flag():
    p = angles("time,root\n0.0,1\n0.1,2\n", "csv", angle_unit="rad")
    np.testing.assert_allclose(p.values[:, 0], [1, 2])
    np.testing.assert_allclose(p.times, [0, 0.1])


def test_json_lines():
    p = angles('{"root": 10, "time": 0}\n\n{"root": 20, "time": 0.5}\n', "jsonl")
    assert p.n_frames == 2
    np.testing.assert_allclose(p.values[:, 0], [10 * D, 20 * D])
    np.testing.assert_allclose(p.times, [0, 0.5])
    assert angles('{"root": 10}\n', "jsonl").times is None


def test_sets_override_every_frame_and_stand_alone():
    p = angles('{"frames": [{"root": 10}, {"root": 20}]}', "json")
    q = apply_sets(p, SK, ["j1=1,2,3", "root=5"])
    np.testing.assert_allclose(q.values[:, 0], [5 * D, 5 * D])
    np.testing.assert_allclose(q.values[:, 1:4], [[D, 2 * D, 3 * D]] * 2)
    one = sets_only(SK, ["slide=2"])
    np.testing.assert_allclose(one.values, [[0, 0, 0, 0, 2]])


def test_read_angles_from_a_file_guesses_the_format(tmp_path):
    path = tmp_path / "a.csv"
    path.write_text("root\n45\n")
    p = fkcore.read_angles(path, SK)
    assert p.values[0, 0] == pytest.approx(math.pi / 4)


@pytest.mark.parametrize("text, fmt, message", [
    ('{"j2": 5}', "json", "unknown joint 'j2' (did you mean 'j1'?)"),
    ('{"j1": 5}', "json", "joint 'j1' takes 3 values (rotate ypr), got 1"),
    ('{"tip": 5}', "json", "joint 'tip' is fixed (no values), got 1"),
    ('{"root": "a"}', "json", "values must be numbers"),
    ('{"root": NaN}', "json", "NaN is not a number"),
    ('{"frames": []}', "json", "non-empty list"),
    ('{"units": "grad", "root": 1}', "json", "unknown angle unit 'grad'"),
    ('[1, 2]', "json", "is a JSON object"),
    ("j1\n1\n", "csv", "joint 'j1' has 3 values: name them j1.0 ... j1.2"),
    ("j1.5\n1\n", "csv", "joint 'j1' has no value '5'"),
    ("jj.0\n1\n", "csv", "unknown joint (did you mean"),
    ("root,root\n1,2\n", "csv", "set the same value"),
    ("root\n1,2\n", "csv", "row 1: 2 fields, the header has 1"),
    ("root\nabc\n", "csv", "row 1, column 'root': not a number: 'abc'"),
    ("root\n", "csv", "no frames"),
    ('{"root": 1}\n[2]\n', "jsonl", "line 2: each line is one pose object"),
    ('{"root": 1}\n{"root": 2, "time": 1}\n', "jsonl", "line 2: give \"time\" on every line or on none"),
])
def test_errors_name_joint_and_place(text, fmt, message):
    with pytest.raises(InputError) as err:
        angles(text, fmt)
    assert message in str(err.value)
    assert err.value.source == "a"


def test_limits_fail_or_clamp(tmp_path):
    path = tmp_path / "a.json"
    path.write_text('{"frames": [{"j1": [10, 0, 0]}, {"j1": [120, 0, 0]}]}')
    with pytest.raises(InputError, match=r"joint 'j1': value 1 of 3 \(yaw\) = 120 deg is outside its limits \[-90, 90\] \(frame 1"):
        fkcore.read_angles(path, SK)
    clamped = fkcore.read_angles(path, SK, clamp=True)
    assert clamped.values[1, 1] == pytest.approx(math.pi / 2)


def test_bad_set_items():
    with pytest.raises(InputError, match="expected JOINT=VALUE"):
        sets_only(SK, ["root"])
    with pytest.raises(InputError, match="unknown joint 'rot'"):
        sets_only(SK, ["rot=1"])
    with pytest.raises(InputError, match="values must be numbers"):
        sets_only(SK, ["root=x"])
