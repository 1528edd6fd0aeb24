"""Mistakes a new user made in a fresh-clone walk-through, each answered
with one line that says what to do."""

import pytest

from tests.conftest import SAMPLES, run_fk

ARM4 = SAMPLES / "arm4" / "arm4.json"


def one_error_line(r) -> str:
    assert r.returncode == 2, r.stderr.decode()
    lines = r.stderr.decode().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fk: error: "), lines
    return lines[0]


def test_an_angle_set_given_as_the_hierarchy_says_so():
    line = one_error_line(run_fk("pose", SAMPLES / "humanoid" / "humanoid.angles.json"))
    assert "this is an angle set, not a joint hierarchy (give the hierarchy first, and this with -a)" in line


def test_a_refused_conversion_is_one_line_without_the_notes_before_it(tmp_path):
    # (CesiumMan's meshes would be noted as left out, were it written)
    line = one_error_line(run_fk("convert", SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb",
                                 "-o", tmp_path / "man.json"))
    assert "JSON cannot hold this animation" in line
    assert list(tmp_path.iterdir()) == []


def test_notes_still_follow_a_conversion_that_is_written(tmp_path):
    r = run_fk("convert", SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb", "--time", "0.5",
               "-o", tmp_path / "man.json")
    assert r.returncode == 0, r.stderr.decode()
    lines = r.stderr.decode().splitlines()
    assert any("note:" in line and "meshes are left out" in line for line in lines), lines
    assert lines[-1].startswith("fk: wrote ")


def test_diff_of_stdin_says_to_write_a_file_first(tmp_path):
    line = one_error_line(run_fk("diff", "-", SAMPLES / "arm4" / "arm4.expected.csv", stdin=b"frame,joint\n"))
    assert "fk diff compares two files, not stdin" in line


@pytest.mark.parametrize("command", ["pose", "mesh", "plot"])
def test_a_folder_as_the_output_is_named_as_one(tmp_path, command):
    line = one_error_line(run_fk(command, ARM4, "-o", tmp_path))
    assert line == f"fk: error: {tmp_path}: is a folder; give a file name for the output"


def test_a_name_without_an_extension_says_so(tmp_path):
    line = one_error_line(run_fk("mesh", ARM4, "-o", tmp_path / "posed"))
    assert "cannot write a file without an extension (fk mesh writes: glb," in line


def test_split_frames_is_listed_by_fk_pose_alone_and_refused_elsewhere_by_name():
    assert b"--split-frames" in run_fk("pose", "--help").stdout
    for command in ("info", "mesh", "plot", "convert"):
        assert b"--split-frames" not in run_fk(command, "--help").stdout
    line = one_error_line(run_fk("info", ARM4, "--split-frames", "10"))
    assert "--split-frames: splits the frames of fk pose" in line
