"""Hostile command lines: options, streams, batches and special inputs.

Each case must be refused with exit 2 and one ``fk: error:`` line naming
the option or file at fault, print nothing on stdout, and leave the folder it
ran in as it was. (Readers' own hostile files are in test_hostile_readers,
USD and comparisons in test_hostile_usd and test_hostile_compare.)
"""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys

import pytest

from tests.conftest import ROOT, SAMPLES
from tests.hostile import assert_refused, run_in_process, run_subprocess, snapshot

ARM = str(SAMPLES / "arm4" / "arm4.json")
ARM_ANGLES = str(SAMPLES / "arm4" / "arm4.angles.csv")
CESIUM = str(SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb")
LBS = str(SAMPLES / "usd" / "openusd" / "testUsdSkelBakeSkinning" / "lbs.usda")

# (command line, what the error line must name); {tmp} is the test's folder
OPTION_CASES = [
    (["pose", ARM, "--max-frames", "0"], "--max-frames"),
    (["pose", ARM, "--max-input-mib", "-1"], "--max-input-mib"),
    (["pose", ARM, "--max-elements", "0"], "--max-elements"),
    (["pose", ARM, "--max-pixels", "-5"], "--max-pixels"),
    (["pose", ARM, ARM, "--jobs", "-1", "-o", "{tmp}/{{stem}}.csv"], "--jobs"),
    (["pose", ARM, "--precision", "0"], "--precision"),
    (["pose", ARM, "--precision", "18"], "--precision"),
    (["pose", ARM, "--columns", "parent,bogus"], "--columns"),
    (["pose", ARM, "--joints", "link0,nosuch"], "nosuch"),
    (["pose", ARM, "--explain", "nosuch"], "nosuch"),
    (["pose", ARM, "--explain", "tip3", "--frame", "99"], "--frame"),
    (["pose", ARM, "--set", "nosuch=1"], "nosuch"),
    (["pose", ARM, "--set", "link0=abc"], "--set"),
    (["pose", ARM, "--set", "link0=nan"], "--set"),
    (["pose", ARM, "--set", "link0=1,2"], "link0"),
    (["pose", CESIUM, "--time", "nan"], "--time"),
    (["pose", CESIUM, "--time", "abc"], "--time"),
    (["pose", CESIUM, "--frames", "5:1"], "--frames"),
    (["pose", CESIUM, "--frames", "0:1:0"], "--frames"),
    (["pose", CESIUM, "--frames", "0:9999999"], "--frames"),
    (["pose", CESIUM, "--fps", "5000000"], "--fps"),
    (["pose", CESIUM, "--fps", "-3"], "--fps"),
    (["pose", CESIUM, "--animation", "nosuch", "--fps", "10"], "nosuch"),
    (["pose", ARM, "-o", ""], "-o"),
    (["plot", ARM, "-a", ARM_ANGLES, "--size", "8192x8192", "-o", "{tmp}/p.gif"], "--max-pixels"),
    (["plot", ARM, "--size", "10x10", "-o", "{tmp}/p.png"], "--size"),
    (["plot", ARM, "--size", "bigxsmall", "-o", "{tmp}/p.png"], "--size"),
    (["plot", ARM, "--background", "2,0,0", "-o", "{tmp}/p.png"], "--background"),
    (["plot", ARM, "--gif-fps", "0", "-o", "{tmp}/p.gif"], "--gif-fps"),
    (["plot", ARM, "--gif-fps", "nan", "-o", "{tmp}/p.gif"], "--gif-fps"),
    (["plot", ARM, "--trace", "nosuch", "-o", "{tmp}/p.png"], "nosuch"),
    (["plot", ARM, "-o", "{tmp}/p.jpg"], "p.jpg"),
    (["mesh", ARM, "-o", "{tmp}/m.xyz"], "m.xyz"),
    (["mesh", ARM, "-a", ARM_ANGLES, "-o", "{tmp}/m.ply"], "m.ply"),
    (["mesh", ARM, "-a", ARM_ANGLES, "-o", "{tmp}/m_{{frame:q}}.ply"], "m_{frame:q}.ply"),
    (["mesh", ARM, "--animate", "-o", "{tmp}/m.ply"], "m.ply"),
    (["convert", ARM, "-o", "{tmp}/c.xyz"], "c.xyz"),
    (["convert", ARM, ARM, "-o", "{tmp}/c.json"], "{stem}"),
    (["convert", ARM, ARM, "-o", "{tmp}/out/"], "--to"),
    (["convert", ARM, "-o", "-"], "--to"),
    (["convert", ARM, "--to", "usda", "-o", "{tmp}/c.usdc"], "--to"),
    (["pose", ARM, "-o", "{tmp}/t.xyz"], "--format"),
    (["pose", ARM, "--frame", "2"], "--explain"),
    (["convert", ARM, "--to", "bogus", "-o", "{tmp}"], "--to"),
    (["convert", CESIUM, "--fps", "inf", "-o", "{tmp}/c.glb"], "--fps"),
    (["pose", ARM, "--glob", "{tmp}/*.nothing"], "*.nothing"),
    (["pose", ARM, "--from-list", "{tmp}/missing.txt"], "missing.txt"),
    (["pose", "{tmp}/missing.json"], "missing.json"),
    (["pose", "{tmp}"], "folder"),
    (["pose", "{tmp}/model.obj"], "model.obj"),
    (["pose", ARM, "-a", "{tmp}"], "is a directory"),
    (["pose", ARM, "-a", "{tmp}/missing.csv"], "missing.csv"),
    (["info", "{tmp}/missing.glb"], "missing.glb"),
]


@pytest.mark.parametrize("argv, named", OPTION_CASES, ids=[" ".join(a[:1] + a[2:])[:60] for a, _ in OPTION_CASES])
def test_bad_options_are_one_line_and_touch_nothing(tmp_path, argv, named):
    argv = [a.format(tmp=tmp_path) for a in argv]
    (tmp_path / "keep.txt").write_text("mine")
    before = snapshot(tmp_path)
    assert_refused(run_in_process(*argv), named)
    assert snapshot(tmp_path) == before


# --- streams: stdin as a user's pipeline gives it -------------------------------

STDIN_CASES = [
    (b"", "empty"),
    (b"link0\n", "no frames"),
    (b"link0,link1\n1,2\n\xff\xfe,3\n", "line 3"),
    (b'{"link0": 1}\n\xff\n', "line 2"),
    (b'{"link0": 1}\n{"link0": NaN}\n', "line 2"),
    (b"link0,time\n1,nan\n", "time"),
    (b"link0\n1e400\n", "frame 0"),
    (b"nosuch\n1\n", "nosuch"),
    (b'{"frames": [{"link0": "x"}]}', "link0"),
    (b'{"frames": ', "<stdin>"),
]


@pytest.mark.parametrize("data, named", STDIN_CASES)
def test_bad_streams_on_stdin_are_refused(tmp_path, data, named):
    outcome = run_in_process("pose", ARM, "-a", "-", "-o", tmp_path / "t.csv", stdin=data)
    line = assert_refused(outcome, "<stdin>")
    assert named in line
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("argv", [["pose", ARM, "-a", "-"], ["pose", ARM, "--from-list", "-"]])
def test_a_closed_stdin_is_bad_input(argv):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "fk_cli.main", *argv], capture_output=True, env=env,
                          stdin=subprocess.DEVNULL, cwd=ROOT, timeout=60,
                          preexec_fn=lambda: os.close(0))
    assert proc.returncode == 2
    assert proc.stderr.decode().splitlines() == ["fk: error: <stdin>: standard input is closed"]


def test_a_list_of_files_that_is_not_text_is_refused(tmp_path):
    listing = tmp_path / "list.txt"
    listing.write_bytes(ARM.encode() + b"\n\xff\xfe\n")
    assert "line 2" in assert_refused(run_in_process("pose", "--from-list", listing), "list.txt")


# --- inputs that never end -------------------------------------------------------

def make_zero_device(path):
    os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(1, 5))


@pytest.mark.parametrize("argv", [["pose", "{tmp}/zero.json"], ["pose", ARM, "-a", "{tmp}/zero.csv"],
                                  ["pose", "{tmp}/link.json"], ["pose", ARM, "-a", "-"]])
def test_an_endless_input_is_cut_at_the_read_limit(tmp_path, argv):
    """The size guard counts bytes read: /dev/zero reports a size of 0."""
    make_zero_device(tmp_path / "zero.json")
    make_zero_device(tmp_path / "zero.csv")
    (tmp_path / "link.json").symlink_to("zero.json")
    argv = [a.format(tmp=tmp_path) for a in argv]
    stdin = b"\0" * (3 << 20) if argv[-1] == "-" else None
    outcome = run_subprocess(*argv, "--max-input-mib", "2", stdin=stdin, timeout=30, memory_mib=1500)
    line = assert_refused(outcome)
    assert "--max-input-mib" in line and outcome.seconds < 20


# --- names and text that are not what they seem ----------------------------------

def test_undecodable_bytes_in_arguments_still_give_one_line():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable.encode(), b"-m", b"fk_cli.main", b"pose", ARM.encode(),
                           b"--joints", b"link\xff"], capture_output=True, env=env, cwd=ROOT, timeout=60)
    lines = proc.stderr.decode("utf-8", "replace").splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith("fk: error: "), lines


def test_a_root_with_six_hundred_branches_plots(tmp_path):
    joints = [{"name": "root"}] + [{"name": f"c{i}", "parent": "root", "offset": [i * 0.01, 1, 0]}
                                   for i in range(600)]
    (tmp_path / "wide.json").write_text(json.dumps({"joints": joints}))
    outcome = run_in_process("plot", tmp_path / "wide.json", "-o", tmp_path / "wide.png", "-q")
    assert outcome.code == 0, outcome.stderr
    assert (tmp_path / "wide.png").stat().st_size > 1000


def test_no_option_silently_switches_a_batch_off(tmp_path):
    """A batch rebuilds each file's command line: every boolean option must
    survive it (a new store_true option once swallowed the next input)."""
    (tmp_path / "a.json").write_bytes(open(ARM, "rb").read())
    (tmp_path / "b.json").write_bytes(open(ARM, "rb").read())
    outcome = run_in_process("mesh", "a.json", "b.json", "--merge", "--allow-external-assets", "-q",
                             "-o", "out/{stem}.ply", cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr
    assert sorted(os.listdir(tmp_path / "out")) == ["a.ply", "b.ply"]


# --- what posing would allocate is counted first -------------------------------

HUMANOID = str(SAMPLES / "humanoid" / "humanoid.json")
HUMANOID_ANGLES = str(SAMPLES / "humanoid" / "humanoid.angles.json")


@pytest.mark.parametrize("argv", [
    ["pose", HUMANOID, "-a", HUMANOID_ANGLES, "--max-elements", "1000"],
    ["pose", CESIUM, "--fps", "60", "--max-elements", "10000"],
    ["mesh", CESIUM, "--fps", "30", "--max-elements", "100000", "-o", "{tmp}/m_{{frame}}.ply"],
    ["plot", CESIUM, "--fps", "30", "--mesh", "--grid", "--max-elements", "100000", "-o", "{tmp}/p.png"],
])
def test_posing_beyond_the_element_limit_is_refused_before_allocating(tmp_path, argv):
    argv = [a.format(tmp=tmp_path) for a in argv]
    line = assert_refused(run_in_process(*argv))
    assert "--max-elements raises it" in line
    assert os.listdir(tmp_path) == []


def test_limits_given_to_one_command_do_not_hold_for_the_next():
    assert run_in_process("pose", HUMANOID, "-a", HUMANOID_ANGLES, "--max-elements", "1000").code == 2
    assert run_in_process("pose", HUMANOID, "-a", HUMANOID_ANGLES).code == 0


def test_a_deeply_nested_first_line_on_stdin_is_bad_input(tmp_path):
    deep = b"{" + b'"a":[' * 5000 + b"]" * 5000 + b"}\n"
    assert_refused(run_in_process("pose", ARM, "-a", "-", stdin=deep), "<stdin>")


@pytest.mark.parametrize("argv, named", [(["pose", ARM, "--joints", "link0,link0"], "link0"),
                                         (["pose", ARM, "--joints", ","], "--joints"),
                                         (["plot", ARM, "--trace", "tip2,tip2", "-o", "{tmp}/p.png"], "tip2")])
def test_joint_lists_name_each_joint_once(tmp_path, argv, named):
    argv = [a.format(tmp=tmp_path) for a in argv]
    assert_refused(run_in_process(*argv), named)
    assert os.listdir(tmp_path) == []


# --- found by the review ----------------------------------------------------------

def test_a_streamed_batch_of_frames_stays_within_the_element_limit(tmp_path):
    """A 2,000-joint chain streamed: each batch of frames is cut to fit
    --max-elements (4,096 frames of it would be 1 GB of matrices)."""
    joints = [{"name": f"j{i}", "parent": f"j{i - 1}" if i else None, "offset": [0, 0, 1], "rotate": "x"}
              for i in range(2000)]
    (tmp_path / "chain.json").write_text(json.dumps({"joints": joints}))
    rows = b"j0\n" + b"1\n" * 50
    outcome = run_subprocess("pose", tmp_path / "chain.json", "-a", "-", "--joints", "j1999",
                             "--max-elements", "200000", stdin=rows, memory_mib=1500, timeout=60)
    assert outcome.code == 0, outcome.stderr
    assert outcome.stdout.count(b"\n") == 51
    line = assert_refused(run_in_process("pose", tmp_path / "chain.json", "-a", "-", "--max-elements", "1000",
                                         stdin=rows), "<stdin>")
    assert "--max-elements" in line


@pytest.mark.parametrize("argv", [["pose", ARM, str(SAMPLES / "planar2" / "planar2.json"), "-a", "-"],
                                  ["pose", "-", ARM]])
def test_stdin_cannot_feed_a_batch(argv):
    assert "stdin" in assert_refused(run_in_process(*argv, stdin=b"link0\n1\n"))


def test_a_joined_table_keeps_quoted_cells_whole(tmp_path):
    import csv
    import io

    doc = {"joints": [{"name": "a\nb"}, {"name": "c,d", "parent": "a\nb", "offset": [0, 1, 0]}]}
    (tmp_path / "q.json").write_text(json.dumps(doc))
    outcome = run_in_process("pose", tmp_path / "q.json", ARM)
    assert outcome.code == 0, outcome.stderr
    rows = list(csv.reader(io.StringIO(outcome.stdout.decode())))
    assert [r[2] for r in rows[1:3]] == ["a\nb", "c,d"]
    assert {len(r) for r in rows} == {6}


def test_a_json_hierarchy_with_its_angle_set_needs_a_file(tmp_path):
    line = assert_refused(run_in_process("convert", ARM, "-a", ARM_ANGLES, "--to", "json", "-o", "-"), "-o")
    assert "angles.json" in line
