"""Hostile inputs found in the sixth hunt (BVH and URDF numbers, streamed
angle sets), each pinned here: fk refuses them in one line, or gives the
same bytes however its input arrives."""

from __future__ import annotations

import pytest

from tests.hostile import assert_refused, run_in_process

_BVH = ("HIERARCHY\nROOT Hips\n{{\n  OFFSET {offset} 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "  End Site\n  {{\n    OFFSET 0 1 0\n  }}\n}}\nMOTION\nFrames: {frames}\nFrame Time: 0.0333\n{row}\n")


# -- BVH numbers in other scripts' digits -------------------------------------------------------------------------

@pytest.mark.parametrize("offset, frames, row, line, shown", [
    ("\u0661", "1", "30 0 0", 4, "'\u0661'"),             # ARABIC-INDIC DIGIT ONE in an OFFSET
    ("1", "\u0661", "30 0 0", 12, "'\u0661'"),            # ... as the frame count
    ("1", "1", "\u0663\u0660 0 0", 14, "'\u0663\u0660'"),  # ... in a MOTION row (read as 30)
    ("1", "1", "\uff13 0 0", 14, "'\uff13'"),             # FULLWIDTH DIGIT THREE
])
def test_bvh_numbers_of_other_scripts_digits_are_refused(tmp_path, offset, frames, row, line, shown):
    """``\\d`` of a str pattern matches every script's digits and float()
    reads them: an OFFSET of U+0661 was 1, a MOTION cell U+0663 U+0660 was
    30 degrees. The README's numbers are plain decimals (ASCII digits), as
    CSV cells are."""
    path = tmp_path / "digits.bvh"
    path.write_text(_BVH.format(offset=offset, frames=frames, row=row), encoding="utf-8")
    line_text = assert_refused(run_in_process("pose", path), str(path), f"line {line}:")
    assert ("not a number" in line_text or "needs a number" in line_text) and shown in line_text, line_text


def test_bvh_plain_numbers_are_still_read(tmp_path):
    path = tmp_path / "plain.bvh"
    path.write_text(_BVH.format(offset="+1.5e0", frames="1", row="30 -.5 1."), encoding="utf-8")
    outcome = run_in_process("pose", path)
    assert outcome.code == 0, outcome.stderr
    assert outcome.stdout.splitlines()[1].startswith(b"0,Hips,1.5,0.0,0.0")


# -- URDF numbers that float() reads and URDF parsers refuse ------------------------------------------------------

_URDF = ('<robot name="r"><link name="base"/><link name="arm"/>'
         '<joint name="j" type="revolute"><parent link="base"/><child link="arm"/>'
         '<origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1"/></joint></robot>')


@pytest.mark.parametrize("xyz", ["1_0 0 0", "\u0661 0 0", "0 \uff12 0", "1\u00a02 0"])
def test_urdf_numbers_that_are_not_plain_decimals_are_refused(tmp_path, xyz):
    """float() reads "1_0" as 10 and other scripts' digits as digits, and
    str.split() splits at a no-break space: such an origin was read as a
    number where urdfdom (what ROS loads a robot with) refuses it."""
    path = tmp_path / "robot.urdf"
    path.write_text(_URDF.format(xyz=xyz), encoding="utf-8")
    line = assert_refused(run_in_process("pose", path), str(path), "xyz must be 3 finite numbers")
    assert repr(xyz) in line, line


def test_urdf_plain_numbers_are_still_read(tmp_path):
    path = tmp_path / "robot.urdf"
    path.write_text(_URDF.format(xyz=" +1.5e0\t-.5  2. "), encoding="utf-8")
    outcome = run_in_process("pose", path)
    assert outcome.code == 0, outcome.stderr
    assert b"0,arm,1.5,-0.5,2.0" in outcome.stdout, outcome.stdout


# -- streamed angle sets (-a -) -----------------------------------------------------------------------------------

HUMANOID = "samples/humanoid/humanoid.json"      # rest offsets under ypr rotations: the drives differ in last bits


def _humanoid_angles(n_frames: int, *, seed: int = 5, elbow_at: int | None = None) -> bytes:
    import numpy as np

    import fkcore
    from tests.conftest import ROOT

    skeleton = fkcore.load(ROOT / HUMANOID).skeleton
    labels = list(skeleton.value_labels())
    rows = np.random.default_rng(seed).uniform(-170, 170, size=(n_frames, len(labels)))
    if elbow_at is not None:
        rows[:] = 0.0
        rows[elbow_at, next(i for i, label in enumerate(labels) if label.startswith("l_elbow"))] = 60.0
    lines = [",".join(labels)] + [",".join(repr(float(v)) for v in row) for row in rows]
    return ("\n".join(lines) + "\n").encode()


def test_a_limit_broken_late_in_a_stream_is_named_by_the_streams_frame(tmp_path):
    """The stream is posed a batch of 4,096 frames at a time, and a value
    outside its limits in frame 4,500 was reported as 'frame 404' (its
    place in its batch); the file gives 'frame 4500'."""
    from tests.conftest import ROOT

    data = _humanoid_angles(5000, elbow_at=4500)
    (tmp_path / "a.csv").write_bytes(data)
    whole = assert_refused(run_in_process("pose", ROOT / HUMANOID, "-a", tmp_path / "a.csv"), "frame 4500;")
    streamed = run_in_process("pose", ROOT / HUMANOID, "-a", "-", stdin=data)   # (its first batch's rows are out)
    assert streamed.code == 2 and len(streamed.error_lines) == 1, streamed.stderr
    assert streamed.error_lines[0].replace("<stdin>", str(tmp_path / "a.csv")) == whole


def test_a_stream_gives_the_same_bytes_at_any_pace(tmp_path):
    """A stream is posed a batch at a time, a batch being what had arrived
    when fk looked: a few frames (up to 64) are posed by another drive,
    equal to within an ulp, so the bytes of a row depended on how fast its
    line came. Rows arriving one by one, or a short last batch, now give the
    bytes of the same frames read from a file."""
    import subprocess
    import sys
    import time

    from tests.conftest import ROOT
    from tests.in_process import child_environment

    data = _humanoid_angles(4100)
    angles = tmp_path / "a.csv"
    angles.write_bytes(data)
    whole = run_in_process("pose", ROOT / HUMANOID, "--clamp", "-a", angles)
    assert whole.code == 0, whole.stderr
    # all at once: batches of 4,096 frames and one of 4
    fast = run_in_process("pose", ROOT / HUMANOID, "--clamp", "-a", "-", stdin=data)
    assert fast.code == 0, fast.stderr
    assert fast.stdout == whole.stdout
    # a slow producer: its first frames one at a time, each its own batch
    lines = data.splitlines(keepends=True)
    proc = subprocess.Popen([sys.executable, "-m", "fk_cli.main", "pose", str(ROOT / HUMANOID), "--clamp", "-a", "-"],
                            cwd=ROOT, env=child_environment({"PYTHONPATH": str(ROOT)}),
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    for line in lines[:4]:
        proc.stdin.write(line)
        proc.stdin.flush()
        time.sleep(0.1)
    out, err = proc.communicate(b"".join(lines[4:]), timeout=60)
    assert proc.returncode == 0, err
    assert out == whole.stdout


# -- a table refused for its rotation columns ---------------------------------------------------------------------

_OVERFLOWING = ('{"joints": [{"name": "r", "rotate": "z"},'
                ' {"name": "a", "parent": "r", "rest_scale": [1e200, 1e200, 1e200]},'
                ' {"name": "b", "parent": "a", "rest_scale": [1e200, 1e200, 1e200]}, {"name": "tip", "parent": "b"}]}')


@pytest.mark.parametrize("fmt", ["csv", "tsv", "jsonl"])
@pytest.mark.parametrize("frames", [1, 300, 60_000])        # (60,000: blocks, and the bulk writer)
def test_a_table_refused_for_its_matrix_columns_writes_no_header_first(tmp_path, fmt, frames):
    """Scales of 1e200 on two joints overflow the rotation part under finite
    positions: forward passes them and the table refuses its matrix columns,
    but a CSV table had written its header line on stdout by then."""
    hierarchy = tmp_path / "big.json"
    hierarchy.write_text(_OVERFLOWING)
    args = ["pose", hierarchy, "--columns", "matrix", "--format", fmt]
    if frames > 1:
        (tmp_path / "a.csv").write_text("r\n" + "0\n" * frames)
        args += ["-a", tmp_path / "a.csv"]
    assert_refused(run_in_process(*args), str(hierarchy), "joint 'b': its rotation is not finite in frame 0")


# -- one joint named twice in a pose object -----------------------------------------------------------------------

_WHEELS = "samples/urdf/urdf_tutorial/06-flexible.urdf"


@pytest.mark.parametrize("name, text", [
    ("a.json", '{"right_front_wheel_joint": 30, "right_front_wheel": 90}'),
    ("a.jsonl", '{"right_front_wheel_joint": 30}\n{"right_front_wheel_joint": 30, "right_front_wheel": 90}\n'),
    ("a.json", '{"frames": [{"right_front_wheel": 90, "right_front_wheel_joint": 30}]}'),
])
def test_a_pose_naming_one_joint_by_its_name_and_its_alias_is_refused(tmp_path, name, text):
    """A URDF link answers to its joint's name too: a pose object giving
    both was posed with the last one (90 degrees, the 30 dropped without a
    word), where a CSV header with both columns, or a key given twice, is
    refused."""
    from tests.conftest import ROOT

    angles = tmp_path / name
    angles.write_text(text)
    assert_refused(run_in_process("pose", ROOT / _WHEELS, "-a", angles), str(angles),
                   "'right_front_wheel_joint'", "'right_front_wheel'", "name the same joint")


# -- FIFOs named by the files fk reads ----------------------------------------------------------------------------

_TRIANGLE_OBJ = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n"


def _obj_with_a_fifo_material(folder):
    import os

    (folder / "m.obj").write_text(_TRIANGLE_OBJ)
    os.mkfifo(folder / "m.mtl")
    return folder / "m.obj"


def test_a_mesh_files_material_library_that_is_a_fifo_is_not_waited_for(tmp_path):
    """An OBJ's ``mtllib`` naming a FIFO beside it: trimesh's loader opened
    it through fk's resolver and waited for a writer for ever (fk diff, fk
    mesh of a link mesh), and it swallowed the first SIGTERM's exception
    too. A file another file names must be a regular file; the material
    library is then left out, as trimesh leaves out one it cannot read."""
    from tests.hostile import run_subprocess

    mesh = _obj_with_a_fifo_material(tmp_path)
    outcome = run_subprocess("diff", mesh, mesh, timeout=30)
    assert outcome.code == 0, outcome.stderr
    (tmp_path / "h.json").write_text('{"joints": [{"name": "a", "geometry": {"shape": "mesh", "file": "m.obj"}}]}')
    outcome = run_subprocess("mesh", tmp_path / "h.json", "-o", tmp_path / "out.ply", "-q", timeout=30)
    assert outcome.code == 0, outcome.stderr
    assert (tmp_path / "out.ply").is_file()


def test_a_gltf_buffer_that_is_a_fifo_is_refused_by_fk_diff_without_waiting(tmp_path):
    """fk's glTF reader refuses a buffer that is not a regular file; fk
    diff reads a .gltf through trimesh, whose resolver waited on it."""
    import os
    import shutil

    from tests.conftest import ROOT
    from tests.hostile import run_subprocess

    shutil.copy(ROOT / "samples/gltf/CesiumMan/glTF/CesiumMan.gltf", tmp_path / "man.gltf")
    shutil.copy(ROOT / "samples/gltf/CesiumMan/glTF/CesiumMan_img0.jpg", tmp_path)
    os.mkfifo(tmp_path / "CesiumMan_data.bin")
    outcome = run_subprocess("diff", tmp_path / "man.gltf", tmp_path / "man.gltf", timeout=30)
    assert_refused(outcome, str(tmp_path / "man.gltf"), "not a regular file")


@pytest.mark.parametrize("fifo, case", [
    ("e.csv", 'input = "arm4.json"\nexpected = "e.csv"'),
    ("in.json", 'input = "in.json"\nexpected = "e.csv"'),
    ("a.csv", 'input = "arm4.json"\nargs = ["-a", "a.csv"]\nexpected = "e.csv"'),
])
@pytest.mark.parametrize("update", [False, True])
def test_a_manifest_naming_a_fifo_is_refused_before_any_case_runs(tmp_path, fifo, case, update):
    """fk check opened an expected file (or a case's input) that is a FIFO
    and waited for a writer for ever: a suite from a checkout held CI. The
    manifest's paths are files it names, as a layer's are."""
    import os
    import shutil

    from tests.conftest import ROOT
    from tests.hostile import run_subprocess, snapshot

    shutil.copy(ROOT / "samples/arm4/arm4.json", tmp_path)
    os.mkfifo(tmp_path / fifo)
    (tmp_path / "check.toml").write_text(f'[[case]]\ncommand = "pose"\n{case}\n')
    before = snapshot(tmp_path)
    outcome = run_subprocess("check", tmp_path / "check.toml", *(["--update"] if update else []), timeout=30)
    assert_refused(outcome, str(tmp_path / "check.toml"), "case 1", repr(fifo), "not a regular file")
    assert snapshot(tmp_path) == before


# -- a signal's exception that a library swallows -----------------------------------------------------------------

def test_a_signal_whose_exception_a_library_swallows_still_stops_the_command(tmp_path, monkeypatch):
    """The handler raises Interrupted where the program is; trimesh's
    loaders catch BaseException around a material library's read, so a
    SIGTERM there was dropped and the command went on, wrote its output and
    exited 0. It is still stopped: nothing is committed once the signal's
    exception was raised, and the command ends with 128+n."""
    import argparse
    import signal

    from fk_cli import running, signals
    from fkcore import output

    monkeypatch.setattr(signals, "received", None)
    monkeypatch.setattr(signals, "unwinding", False)
    monkeypatch.setattr(output, "STOP_SIGNAL", None)
    target = tmp_path / "out.csv"

    def command(args):
        try:
            signals._interrupted(signal.SIGTERM, None)       # the handler, run inside the library's call
        except BaseException:  # noqa: BLE001 - what the library does
            pass
        with output.open_output(str(target)) as out:
            out.write(b"frame,joint,x,y,z\n")
        return 0

    assert running.run_command(command, argparse.Namespace(debug=False)) == 128 + signal.SIGTERM
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("timed_first", [True, False])
def test_a_json_lines_stream_whose_times_stop_or_start_in_a_later_batch_is_refused(timed_first):
    """Each batch of a stream was held to "time on every line or on none"
    by itself: times that stopped after the first batch of 4,096 lines made
    a table whose header has a time column and whose later rows do not
    (exit 0). The file is refused; so is the stream, at that frame."""
    import json

    from tests.conftest import ROOT

    def line(i, timed):
        return json.dumps({"link0": i % 90, **({"time": i / 30} if timed else {})})

    lines = [line(i, timed_first) for i in range(4096)] + [line(i, not timed_first) for i in range(4096, 4099)]
    outcome = run_in_process("pose", ROOT / "samples/arm4/arm4.json", "-a", "-", stdin="\n".join(lines).encode() + b"\n")
    assert outcome.code == 2 and len(outcome.error_lines) == 1, outcome.stderr
    assert outcome.error_lines[0].startswith("fk: error: <stdin>: "), outcome.error_lines
    assert 'frame 4096: give "time" on every line or on none' in outcome.error_lines[0], outcome.error_lines
    assert len({row.count(b",") for row in outcome.stdout.splitlines()}) == 1      # no ragged rows came out


# -- a manifest's cases may lower fk's limits, not lift them ------------------------------------------------------

def _limit_manifest(tmp_path, *limit_args):
    import shutil

    from tests.conftest import ROOT

    shutil.copy(ROOT / "samples/arm4/arm4.json", tmp_path)
    (tmp_path / "a.csv").write_text("link0\n" + "1\n" * 5)
    args = ", ".join(f'"{a}"' for a in ["-a", "a.csv", *limit_args])
    (tmp_path / "check.toml").write_text(f'[[case]]\ncommand = "pose"\ninput = "arm4.json"\nargs = [{args}]\n'
                                         'expected = "e.csv"\n')
    return tmp_path / "check.toml"


@pytest.mark.parametrize("option, value, given", [
    ("--max-frames", "100", ["--max-frames", "4"]),       # over what fk check was given
    ("--max-elements", "1000000000000", []),              # over the default
    ("--max-input-mib", "1000000", []),
    ("--max-pixels", "1000000000000", []),
])
def test_a_case_that_lifts_a_limit_is_refused(tmp_path, option, value, given):
    """A case's args set its command's --max-* limits, and nothing held them
    to fk check's own: a 1 KB manifest could lift every limit (1e12
    elements) and have a small file allocate what it likes. A case may
    lower a limit; lifting one is the person running fk check's choice."""
    manifest = _limit_manifest(tmp_path, option, value)
    assert_refused(run_in_process("check", manifest, *given), str(manifest), "case 1", option, "fk check")


def test_a_case_may_lower_a_limit(tmp_path):
    manifest = _limit_manifest(tmp_path, "--max-frames", "3")
    outcome = run_in_process("check", manifest)
    assert outcome.code == 2 and b"over fk's limit of 3" in outcome.stdout, outcome.stdout
    manifest = _limit_manifest(tmp_path, "--max-frames", "100")
    outcome = run_in_process("check", manifest, "--max-frames", "100")
    assert outcome.code == 1 and b"e.csv does not exist" in outcome.stdout, outcome.stdout


def test_a_json_document_on_stdin_is_posed_as_its_file_is(tmp_path):
    """A JSON document on stdin is read whole, so it is no stream: a few
    frames of it take the few-frames drive, as the file's do."""
    import json

    import numpy as np

    from tests.conftest import ROOT

    rng = np.random.default_rng(2)
    frames = [{"l_shoulder": [float(v) for v in rng.uniform(-80, 80, 3)], "spine": [float(v) for v in
                                                                                    rng.uniform(-80, 80, 3)]}
              for _ in range(3)]
    data = json.dumps({"frames": frames}).encode()
    (tmp_path / "a.json").write_bytes(data)
    whole = run_in_process("pose", ROOT / HUMANOID, "-a", tmp_path / "a.json")
    streamed = run_in_process("pose", ROOT / HUMANOID, "-a", "-", stdin=data)
    assert whole.code == 0 and streamed.code == 0, whole.stderr + streamed.stderr
    assert streamed.stdout == whole.stdout


@pytest.mark.parametrize("name, text", [("a.json", '{"frames": [{"link0": 30}, {"link0": 40}]}\n'),
                                        # (over 64 frames: a stream's drive, as a file's)
                                        ("a.jsonl", "".join('{"link0": %d}\n' % i for i in range(70))),
                                        ("a.csv", "link0\n" + "".join(f"{i}\n" for i in range(70)))])
def test_an_angle_set_with_a_byte_order_mark_on_stdin_reads_as_its_file(tmp_path, name, text):
    """The file's reader skips a UTF-8 byte order mark; on stdin the mark
    hid a JSON or JSON Lines angle set's "{", and it was read as a CSV
    header ("column '{"link0": 30}': unknown joint")."""
    from tests.conftest import ROOT

    data = b"\xef\xbb\xbf" + text.encode()
    (tmp_path / name).write_bytes(data)
    whole = run_in_process("pose", ROOT / "samples/arm4/arm4.json", "-a", tmp_path / name)
    streamed = run_in_process("pose", ROOT / "samples/arm4/arm4.json", "-a", "-", stdin=data)
    assert whole.code == 0 and streamed.code == 0, whole.stderr + streamed.stderr
    assert streamed.stdout == whole.stdout


@pytest.mark.parametrize("sample", ["samples/arm4/arm4.json", "samples/gltf/RiggedSimple/glTF-Embedded/RiggedSimple.gltf",
                                    "samples/urdf/urdf_tutorial/01-myfirst.urdf"])
def test_a_hierarchy_with_a_byte_order_mark_on_stdin_is_told_by_its_content(tmp_path, sample):
    """Its file is read past the mark; on stdin a JSON hierarchy or glTF
    with one was 'cannot tell the format of the hierarchy on stdin'."""
    from tests.conftest import ROOT

    data = b"\xef\xbb\xbf" + (ROOT / sample).read_bytes()
    path = tmp_path / f"h{(ROOT / sample).suffix}"
    path.write_bytes(data)
    from_file = run_in_process("pose", path)
    from_stdin = run_in_process("pose", "-", stdin=data)
    assert from_file.code == 0 and from_stdin.code == 0, from_file.stderr + from_stdin.stderr
    assert from_stdin.stdout == from_file.stdout


def test_a_bvh_file_with_a_byte_order_mark_is_read(tmp_path):
    """fk's JSON, glTF, URDF and angle-set readers read past a UTF-8 byte
    order mark; the BVH reader refused one ("found '\\ufeffHIERARCHY'")."""
    plain = _BVH.format(offset="1", frames="1", row="30 0 0").encode()
    (tmp_path / "plain.bvh").write_bytes(plain)
    (tmp_path / "marked.bvh").write_bytes(b"\xef\xbb\xbf" + plain)
    expected = run_in_process("pose", tmp_path / "plain.bvh")
    for args, stdin in (([tmp_path / "marked.bvh"], b""), (["-"], b"\xef\xbb\xbf" + plain)):
        outcome = run_in_process("pose", *args, stdin=stdin)
        assert outcome.code == 0, outcome.stderr
        assert outcome.stdout == expected.stdout
