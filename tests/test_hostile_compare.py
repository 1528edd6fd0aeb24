"""Hostile inputs to fk diff and fk check: broken tables, meshes and images,
NaN tolerances and values, manifests of the wrong shape, and manifests whose
paths leave their folder. Bad input is one line naming the file (and the
row or case), exit 2, nothing on stdout, nothing created or changed; NaN is
never equal to anything (exit 1).
"""

from __future__ import annotations

import json
import zipfile

import pytest

from tests.conftest import SAMPLES
from tests.hostile import assert_refused, run_in_process, run_subprocess, snapshot

GOOD = "frame,joint,x,y,z\n0,a,0.0,0.0,0.0\n0,b,0.0,1.0,0.0\n1,a,0.5,0.0,0.0\n1,b,0.5,1.0,0.0\n"
ARM = SAMPLES / "arm4"


def _table_cases():
    lines = GOOD.splitlines(keepends=True)
    return [
        ("ragged-row", "b.csv", "".join(lines[:2]) + "0,b,0.0,1.0\n" + "".join(lines[3:]), ["row 3", "4 fields"]),
        ("extra-field", "b.csv", "".join(lines[:2]) + "0,b,0.0,1.0,0.0,9\n" + "".join(lines[3:]), ["row 3"]),
        ("text-in-x", "b.csv", GOOD.replace("0,b,0.0,1.0,0.0", "0,b,abc,1.0,0.0"), ["row 3", "'x'", "abc"]),
        ("header-only", "b.csv", "frame,joint,x,y,z\n", ["the table has no rows"]),
        ("empty-file", "b.csv", "", ["the table is empty"]),
        ("no-joint-column", "b.csv", GOOD.replace("frame,joint,", "frame,name,"), ["no 'joint' column"]),
        ("repeated-column", "b.csv", GOOD.replace("x,y,z", "x,x,z"), ["repeated column name 'x'"]),
        ("frame-not-whole", "b.csv", GOOD.replace("1,a,", "1.5,a,"), ["row 4", "frame '1.5'"]),
        ("row-twice", "b.csv", GOOD + "1,b,0.5,1.0,0.0\n", ["row 6", "frame 1, joint 'b' is in the table twice"]),
        ("field-over-csv-limit", "b.csv", GOOD.replace("0,b,", '0,"' + "b" * 200_000 + '",'), ["row 3", "not CSV"]),
        ("not-utf8", "b.csv", GOOD.encode() + b"\xff\xfe\n", ["not UTF-8"]),
        ("jsonl-keys-differ", "b.jsonl",
         '{"frame": 0, "joint": "a", "x": 0, "y": 0, "z": 0}\n{"frame": 0, "joint": "b", "x": 0, "y": 1}\n',
         ["line 2", "keys differ from line 1"]),
        ("jsonl-string-number", "b.jsonl", '{"frame": 0, "joint": "a", "x": "0", "y": 0, "z": 0}\n',
         ["line 1", "'x'", "not a number"]),
        ("jsonl-frame-bool", "b.jsonl", '{"frame": true, "joint": "a", "x": 0, "y": 0, "z": 0}\n',
         ["line 1", "frame True is not a whole number"]),
        ("json-short-positions", "b.json",
         json.dumps({"joints": ["a", "b"], "frames": [{"frame": 0, "positions": [[0, 0, 0]]}]}),
         ["frames[0]", "'positions' must hold 2 lists of 3 numbers"]),
        ("json-not-a-table", "b.json", "[1, 2, 3]", ["not an fk joint table"]),
        ("json-deeply-nested", "b.json", "[" * 100_000, ["nested more deeply than fk reads"]),
    ]


TABLE_CASES = _table_cases()


def _write(path, content):
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return path


@pytest.mark.parametrize("name, content, names", [c[1:] for c in TABLE_CASES], ids=[c[0] for c in TABLE_CASES])
def test_broken_tables_are_bad_input(tmp_path, name, content, names):
    good = _write(tmp_path / ("a" + name[1:]), GOOD if name.endswith(".csv") else content)
    if not name.endswith(".csv"):
        good = _write(tmp_path / "a.csv", GOOD)
    bad = _write(tmp_path / name, content)
    before = snapshot(tmp_path)
    assert_refused(run_in_process("diff", good, bad), str(bad), *names)
    assert snapshot(tmp_path) == before


# -- NaN is never equal ------------------------------------------------------------

def test_a_nan_cell_differs_from_a_number(tmp_path):
    a = _write(tmp_path / "a.csv", GOOD)
    b = _write(tmp_path / "b.csv", GOOD.replace("1,b,0.5,1.0,0.0", "1,b,0.5,nan,0.0"))
    for first, second in ((a, b), (b, a), (b, b)):
        outcome = run_in_process("diff", first, second)
        assert outcome.code == 1, outcome.stdout
        assert b"tables differ: 1 of" in outcome.stdout and b"nan" in outcome.stdout


def test_identical_infinities_are_equal(tmp_path):
    a = _write(tmp_path / "a.csv", GOOD.replace("1,b,0.5,1.0,0.0", "1,b,0.5,inf,0.0"))
    assert run_in_process("diff", a, a).code == 0


def test_meshes_with_nan_vertices_differ(tmp_path):
    obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
    a = _write(tmp_path / "a.obj", obj)
    b = _write(tmp_path / "b.obj", obj.replace("v 1 0 0", "v nan 0 0"))
    outcome = run_in_process("diff", a, b)
    assert outcome.code == 1 and b"meshes differ: 1 of 3 vertices" in outcome.stdout
    assert run_in_process("diff", b, b).code == 1


def test_float_images_with_nan_pixels_differ(tmp_path):
    import numpy as np
    import OpenImageIO as oiio

    pixels = np.zeros((4, 4, 3), np.float32)
    paths = []
    for name, nan in (("a.exr", False), ("b.exr", True)):
        data = pixels.copy()
        if nan:
            data[1, 2, 0] = np.nan
        out = oiio.ImageOutput.create(str(tmp_path / name))
        out.open(str(tmp_path / name), oiio.ImageSpec(4, 4, 3, oiio.FLOAT))
        out.write_image(data)
        out.close()
        paths.append(tmp_path / name)
    outcome = run_in_process("diff", *paths)
    assert outcome.code == 1 and b"1 of 16 pixels" in outcome.stdout


@pytest.mark.parametrize("option, value", [("--atol", "nan"), ("--rtol", "nan"), ("--atol", "-1"),
                                           ("--threshold", "inf"), ("--fail-fraction", "2")])
def test_tolerances_that_pass_everything_are_refused(tmp_path, option, value):
    a = _write(tmp_path / "a.csv", GOOD)
    assert_refused(run_in_process("diff", a, a, option, value), option)


# -- meshes and images ----------------------------------------------------------------

def test_a_truncated_png_is_bad_input_in_one_line(tmp_path):
    """Not a difference with libpng's complaints before it: one line, exit 2
    (in a child process: libpng writes to descriptor 2)."""
    good = SAMPLES / "arm4" / "arm4.plot.png"
    data = good.read_bytes()
    bad = _write(tmp_path / "bad.png", data[: len(data) // 2])
    before = snapshot(tmp_path)
    outcome = run_subprocess("diff", good, bad, timeout=60)
    assert_refused(outcome, str(bad), "cannot read the image")
    assert b"libpng" not in outcome.stderr
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("content", [b"", b"\x89PNG\r\n\x1a\n" + b"\0" * 40, b"not an image at all"],
                         ids=["empty", "png-signature-only", "text"])
def test_corrupt_images_are_bad_input(tmp_path, content):
    bad = _write(tmp_path / "bad.png", content)
    assert_refused(run_in_process("diff", SAMPLES / "arm4" / "arm4.plot.png", bad), str(bad))


def test_a_gltf_mesh_reading_outside_its_folder_is_refused(tmp_path):
    secret = _write(tmp_path / "secret.bin", b"\0" * 36)
    inner = tmp_path / "in"
    inner.mkdir()
    doc = {"asset": {"version": "2.0"}, "buffers": [{"uri": "../secret.bin", "byteLength": 36}],
           "bufferViews": [{"buffer": 0, "byteLength": 36}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                          "min": [0, 0, 0], "max": [0, 0, 0]}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}], "nodes": [{"mesh": 0}],
           "scenes": [{"nodes": [0]}], "scene": 0}
    mesh = _write(inner / "m.gltf", json.dumps(doc))
    outcome = run_in_process("diff", mesh, mesh)
    assert_refused(outcome, str(mesh), "../secret.bin", "outside its folder")
    assert secret.read_bytes() == b"\0" * 36


def test_a_usd_mesh_with_an_outside_sublayer_is_refused(tmp_path):
    (tmp_path / "outside.usda").write_text('#usda 1.0\ndef Mesh "M" {\n    point3f[] points = [(0, 0, 0)]\n}\n')
    inner = tmp_path / "in"
    inner.mkdir()
    with zipfile.ZipFile(inner / "m.usdz", "w", zipfile.ZIP_STORED) as z:
        z.writestr("root.usda", f"#usda 1.0\n(\n    subLayers = [@{tmp_path / 'outside.usda'}@]\n)\n")
    assert_refused(run_in_process("diff", inner / "m.usdz", inner / "m.usdz"), str(inner / "m.usdz"),
                   "outside the input's folder")


# -- manifests ------------------------------------------------------------------------

CASE = {"name": "arm", "command": "pose", "input": "arm4.json", "args": ["-a", "arm4.angles.csv"],
        "expected": "arm4.expected.csv"}


def _suite(tmp_path, doc=None, **case_changes):
    """A copy of arm4 with a JSON manifest of one case (changed as asked)."""
    folder = tmp_path / "suite"
    folder.mkdir()
    for name in ("arm4.json", "arm4.angles.csv", "arm4.expected.csv"):
        (folder / name).write_bytes((ARM / name).read_bytes())
    case = {**CASE, **case_changes}
    case = {k: v for k, v in case.items() if v is not None}
    manifest = folder / "check.json"
    manifest.write_text(json.dumps({"case": [case]} if doc is None else doc))
    return manifest


MANIFEST_CASES = [
    ("args-not-a-list", {"args": "-a arm4.angles.csv"}, None, ["case 1 ('arm')", "'args' must be a list of strings"]),
    ("args-of-numbers", {"args": ["--set", 5]}, None, ["case 1 ('arm')", "'args' must be a list of strings"]),
    ("atol-a-string", {"atol": "1e-9"}, None, ["case 1 ('arm')", "atol must be a number"]),
    ("atol-negative", {"atol": -1.0}, None, ["case 1 ('arm')", "atol must be a finite number of at least 0"]),
    ("rtol-a-bool", {"rtol": True}, None, ["case 1 ('arm')", "rtol must be a number"]),
    ("fail-fraction-over-1", {"fail_fraction": 3}, None, ["case 1 ('arm')", "fail_fraction"]),
    ("name-a-number", {"name": 7}, None, ["case 1", "'name' must be a non-empty string"]),
    ("case-not-a-table", None, {"case": ["pose arm4.json"]}, ["case 1 is not a table"]),
    ("manifest-a-list", None, [CASE], ["not a valid manifest"]),
    ("defaults-unknown-key", None, {"defaults": {"atoll": 1}, "case": [CASE]}, ["defaults", "atoll"]),
    ("defaults-nan", None, {"defaults": {"atol": float("nan")}, "case": [CASE]}, ["defaults", "atol must be"]),
    ("expected-outside", {"expected": "../victim.csv"}, None, ["case 1 ('arm')", "'../victim.csv'",
                                                               "outside the manifest's folder"]),
    ("expected-absolute", {"expected": "/tmp/victim-of-fk-check.csv"}, None, ["case 1 ('arm')", "outside"]),
    ("input-outside", {"input": "../arm4.json"}, None, ["case 1 ('arm')", "input '../arm4.json'"]),
    ("angles-outside", {"args": ["-a", "../x.csv"]}, None, ["case 1 ('arm')", "'../x.csv'"]),
    ("args-pick-the-output", {"args": ["-o", "../victim.csv"]}, None, ["case 1 ('arm')", "may not use -o"]),
    ("args-batch", {"args": ["--glob", "*.json"]}, None, ["case 1 ('arm')", "may not use --glob"]),
    ("args-more-inputs", {"args": ["arm4.json"]}, None, ["case 1 ('arm')", "more inputs"]),
    ("args-external-assets", {"args": ["--allow-external-assets"]}, None, ["--allow-external-assets"]),
    ("args-unknown-option", {"args": ["--bogus"]}, None, ["case 1 ('arm')", "not valid for fk pose"]),
    ("expected-not-comparable", {"expected": "arm4.txt"}, None, ["case 1 ('arm')", "cannot compare"]),
]


@pytest.mark.parametrize("changes, doc, names", [c[1:] for c in MANIFEST_CASES], ids=[c[0] for c in MANIFEST_CASES])
def test_bad_manifests_are_refused_naming_the_case(tmp_path, changes, doc, names):
    manifest = _suite(tmp_path, doc, **(changes or {}))
    before = snapshot(tmp_path)
    assert_refused(run_in_process("check", manifest, "--update"), str(manifest), *names)
    assert snapshot(tmp_path) == before


def test_toml_nan_tolerance_is_refused(tmp_path):
    manifest = _suite(tmp_path)
    toml = manifest.with_suffix(".toml")
    toml.write_text('[[case]]\ncommand = "pose"\ninput = "arm4.json"\nargs = ["-a", "arm4.angles.csv"]\n'
                    'expected = "arm4.expected.csv"\natol = nan\n')
    assert_refused(run_in_process("check", toml), str(toml), "case 1", "atol must be a finite number")


def test_update_never_writes_outside_the_folder(tmp_path):
    """The issue's case: --update rewrote ../victim.csv with the case's output."""
    manifest = _suite(tmp_path, expected="../victim.csv")
    victim = _write(tmp_path / "victim.csv", "frame,joint,x,y,z\n0,precious,1,2,3\n")
    before = snapshot(tmp_path)
    assert_refused(run_in_process("check", manifest, "--update"), str(manifest), "outside the manifest's folder")
    assert victim.read_text() == "frame,joint,x,y,z\n0,precious,1,2,3\n"
    assert snapshot(tmp_path) == before


def test_allow_outside_lets_update_write_there(tmp_path):
    manifest = _suite(tmp_path, expected="../elsewhere.csv")
    _write(tmp_path / "elsewhere.csv", GOOD)
    outcome = run_in_process("check", manifest, "--update", "--allow-outside")
    assert outcome.code == 0, outcome.stdout + outcome.stderr
    assert b"UPDATED" in outcome.stdout
    assert (tmp_path / "elsewhere.csv").read_bytes() == (ARM / "arm4.expected.csv").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["elsewhere.csv", "suite"]   # no temporary left


def test_update_rewrites_inside_the_folder_whole(tmp_path):
    manifest = _suite(tmp_path)
    expected = manifest.parent / "arm4.expected.csv"
    expected.write_text(GOOD)
    outcome = run_in_process("check", manifest, "--update")
    assert outcome.code == 0 and b"UPDATED arm" in outcome.stdout, outcome.stdout + outcome.stderr
    assert expected.read_bytes() == (ARM / "arm4.expected.csv").read_bytes()
    assert sorted(p.name for p in manifest.parent.iterdir()) == ["arm4.angles.csv", "arm4.expected.csv",
                                                                "arm4.json", "check.json"]


def test_a_case_limit_does_not_leak_into_the_next_case(tmp_path):
    small = {**CASE, "name": "small", "args": ["-a", "arm4.angles.csv", "--max-frames", "1"]}
    manifest = _suite(tmp_path, {"case": [small, CASE]})
    outcome = run_in_process("check", manifest)
    assert b"ERROR   small" in outcome.stdout and b"ok      arm" in outcome.stdout, outcome.stdout
