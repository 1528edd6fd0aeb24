"""Stdin and stdout for every kind of file: hierarchies read from '-' with
their format sniffed, any output written to '-' with --to, binary refused on
a terminal; --fps timing an angle set's frames."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys

import pytest

from tests.conftest import ROOT, SAMPLES, run_fk
from tests.hostile import assert_refused, run_in_process

ARM = SAMPLES / "arm4" / "arm4.json"
CESIUM_GLB = SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
SKIN = SAMPLES / "gltf" / "SimpleSkin" / "glTF-Embedded" / "SimpleSkin.gltf"
LBS = SAMPLES / "usd" / "openusd" / "testUsdSkelBakeSkinning" / "lbs.usda"


@pytest.mark.parametrize("path, extra", [(ARM, []), (SKIN, []), (CESIUM_GLB, ["--time", "0.5"]),
                                         (LBS, ["--frames", "1:3"])])
def test_a_hierarchy_on_stdin_gives_the_same_table_as_the_file(path, extra):
    from_file = run_fk("pose", path, *extra)
    from_stdin = run_fk("pose", "-", *extra, stdin=path.read_bytes())
    assert from_stdin.returncode == 0, from_stdin.stderr.decode()
    assert from_stdin.stdout == from_file.stdout.replace(str(path).encode(), b"<stdin>")


def test_input_format_names_what_the_content_does_not_tell():
    doc = ARM.read_bytes()
    assert run_fk("pose", "-", "--input-format", "json", stdin=doc).returncode == 0
    assert_refused(run_in_process("pose", "-", stdin=b"not a hierarchy"), "<stdin>", "--input-format")
    assert_refused(run_in_process("pose", "-", "--input-format", "gltf", stdin=doc), "<stdin>")


def test_errors_in_a_hierarchy_on_stdin_name_stdin_not_a_temporary_file():
    line = assert_refused(run_in_process("pose", "-", stdin=b'#usda 1.0\ndef "X" {\n  bad\n}\n'), "<stdin>")
    assert "fk-stdin" not in line and "/tmp" not in line


def test_the_hierarchy_and_the_angles_cannot_both_be_stdin():
    assert_refused(run_in_process("pose", "-", "-a", "-", stdin=ARM.read_bytes()), "-a")


@pytest.mark.parametrize("argv, magic", [
    (["mesh", ARM, "--to", "glb"], b"glTF"),
    (["mesh", ARM, "--to", "usdc"], b"PXR-USDC"),
    (["mesh", ARM, "--to", "usda"], b"#usda"),
    (["plot", ARM, "--to", "png"], b"\x89PNG"),
    (["plot", ARM, "--to", "gif"], b"GIF8"),
    (["convert", ARM, "--to", "glb"], b"glTF"),
    (["convert", ARM, "--to", "usdz"], b"PK\x03\x04"),
])
def test_any_output_goes_to_stdout_with_to(tmp_path, argv, magic):
    result = run_fk(*argv, "-o", "-", cwd=tmp_path)
    assert result.returncode == 0, result.stderr.decode()
    assert result.stdout.startswith(magic) and result.stderr == b""
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("argv", [["mesh", ARM, "-o", "-"], ["plot", ARM, "-o", "-"]])
def test_stdout_needs_to(argv):
    assert "--to" in assert_refused(run_in_process(*argv))


@pytest.mark.parametrize("argv", [["mesh", ARM, "--to", "glb"], ["plot", ARM, "--to", "png"],
                                  ["convert", ARM, "--to", "usdc"]])
def test_binary_output_to_a_terminal_is_refused_with_a_hint(argv):
    """stdout is a pseudo-terminal this test opened (no device of the machine's)."""
    primary, secondary = os.openpty()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "fk_cli.main", *map(str, argv), "-o", "-"], stdout=secondary,
                          stderr=subprocess.PIPE, env=env, cwd=ROOT, timeout=60)
    os.close(secondary)
    os.close(primary)
    assert proc.returncode == 2
    lines = proc.stderr.decode().splitlines()
    assert len(lines) == 1 and "to a terminal" in lines[0] and "redirect" in lines[0]


def test_fps_times_an_angle_sets_frames_on_a_file_without_animation(tmp_path):
    angles = SAMPLES / "arm4" / "arm4.angles.csv"
    out = tmp_path / "arm.glb"
    result = run_fk("convert", ARM, "-a", angles, "--fps", "60", "-o", out)
    assert result.returncode == 0, result.stderr.decode()
    data = out.read_bytes()
    length = struct.unpack("<I", data[12:16])[0]
    doc = json.loads(data[20:20 + length])
    times = doc["accessors"][doc["animations"][0]["samplers"][0]["input"]]
    frames = len(angles.read_text().strip().splitlines()) - 1
    assert times["count"] == frames and times["max"][0] == pytest.approx((frames - 1) / 60)
