"""What fk writes, and what it never touches: special files, links, modes,
inputs, batches, write failures, all-or-nothing outputs.

Every target lives in a temporary folder: the character devices here are
made with mknod in that folder (these tests run as root in CI), never the
machine's own /dev nodes.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import stat
import subprocess
import sys
import threading

import pytest

from tests.conftest import ROOT, SAMPLES
from tests.hostile import assert_refused, run_in_process, run_subprocess, snapshot

ARM = SAMPLES / "arm4" / "arm4.json"
ARM_ANGLES = SAMPLES / "arm4" / "arm4.angles.csv"
CESIUM = SAMPLES / "gltf" / "CesiumMan" / "glTF" / "CesiumMan.gltf"
NULL_DEVICE, FULL_DEVICE = (1, 3), (1, 7)


def make_device(path, numbers) -> None:
    os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(*numbers))


def expected_table() -> bytes:
    result = run_in_process("pose", ARM, "-a", ARM_ANGLES)
    assert result.code == 0
    return result.stdout


# --- special files are written through, never replaced --------------------------

def test_a_character_device_is_written_through(tmp_path):
    device = tmp_path / "null"
    make_device(device, NULL_DEVICE)
    for command in (["pose", ARM, "-a", ARM_ANGLES], ["convert", ARM], ["mesh", ARM]):
        target = device if command[0] == "pose" else tmp_path / "link.glb"
        if command[0] != "pose":
            target.unlink(missing_ok=True)
            target.symlink_to(device)          # .glb names the format; the link leads to the device
        result = run_in_process(*command, "-o", target, "-q")
        assert result.code == 0, result.stderr
        assert stat.S_ISCHR(device.stat().st_mode), "the device was replaced by a file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.glb", "null"]


def test_a_full_device_is_a_write_error_not_success(tmp_path):
    device = tmp_path / "full"
    make_device(device, FULL_DEVICE)
    line = assert_refused(run_in_process("pose", ARM, "-a", ARM_ANGLES, "-o", device), str(device))
    assert "No space left" in line
    assert stat.S_ISCHR(device.stat().st_mode)


def test_a_fifo_is_written_through_in_order(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = {}

    def read():
        with open(fifo, "rb") as stream:
            got["data"] = stream.read()

    reader = threading.Thread(target=read)
    reader.start()
    result = run_subprocess("pose", ARM, "-a", ARM_ANGLES, "-o", fifo, "-q", timeout=30)
    reader.join(10)
    assert result.code == 0, result.stderr
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    assert got["data"] == expected_table()
    assert sorted(os.listdir(tmp_path)) == ["pipe"]


@pytest.mark.parametrize("name", ["/proc/self/fd/1", "/dev/fd/1"])
def test_a_descriptor_named_as_a_path_is_written_through(name):
    """(Named through /proc, where no file can be created: were the
    write-through broken, nothing of the machine's could be replaced.)"""
    result = run_subprocess("pose", ARM, "-a", ARM_ANGLES, "-o", name, "-q")
    assert result.code == 0 and result.stdout == expected_table()


def test_dev_stdout_and_stderr_are_their_descriptors():
    """Checked without writing: /dev/stdout is the machine's own link."""
    from fkcore.output import resolve

    assert (resolve("/dev/stdout").kind, resolve("/dev/stdout").fd) == ("fd", 1)
    assert (resolve("/dev/stderr").kind, resolve("/dev/stderr").fd) == ("fd", 2)


# --- regular files, links, modes ------------------------------------------------

def test_an_existing_file_keeps_its_mode(tmp_path):
    target = tmp_path / "t.csv"
    target.write_bytes(b"old")
    target.chmod(0o600)
    assert run_in_process("pose", ARM, "-a", ARM_ANGLES, "-o", target, "-q").code == 0
    assert stat.S_IMODE(target.stat().st_mode) == 0o600
    assert target.read_bytes() == expected_table()


def test_a_new_file_honours_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        assert run_in_process("pose", ARM, "-o", tmp_path / "t.csv", "-q").code == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "t.csv").stat().st_mode) == 0o640


def test_a_hard_linked_file_stays_linked(tmp_path):
    target, other = tmp_path / "t.csv", tmp_path / "other-name.csv"
    target.write_bytes(b"old")
    os.link(target, other)
    assert run_in_process("pose", ARM, "-a", ARM_ANGLES, "-o", target, "-q").code == 0
    assert os.path.samefile(target, other) and other.read_bytes() == expected_table()


def test_a_symlink_is_followed_and_stays_a_link(tmp_path):
    (tmp_path / "real").mkdir()
    link = tmp_path / "link.csv"
    link.symlink_to("real/t.csv")
    assert run_in_process("pose", ARM, "-a", ARM_ANGLES, "-o", link, "-q").code == 0
    assert link.is_symlink() and (tmp_path / "real" / "t.csv").read_bytes() == expected_table()
    assert sorted(os.listdir(tmp_path / "real")) == ["t.csv"]       # the temporary file was beside the target


def test_no_folder_is_made_on_the_far_side_of_a_link(tmp_path):
    link = tmp_path / "link.csv"
    link.symlink_to(tmp_path / "elsewhere" / "deeper" / "t.csv")
    assert_refused(run_in_process("pose", ARM, "-o", link), str(link))
    assert not (tmp_path / "elsewhere").exists()


def test_missing_output_folders_are_made_only_when_writing(tmp_path):
    assert run_in_process("pose", ARM, "-o", tmp_path / "a" / "b" / "t.csv", "-q").code == 0
    assert (tmp_path / "a" / "b" / "t.csv").is_file()
    # a command that fails makes no folder
    assert run_in_process("pose", tmp_path / "missing.json", "-o", tmp_path / "c" / "t.csv").code == 2
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("output, problem", [
    ("", "empty"),
    ("{dir}", "folder"),
    ("{dir}/file.csv/x.csv", "Not a directory"),
])
def test_unusable_output_names_are_refused(tmp_path, output, problem):
    (tmp_path / "file.csv").write_bytes(b"keep")
    before = snapshot(tmp_path)
    line = assert_refused(run_in_process("pose", ARM, "-o", output.format(dir=tmp_path)))
    assert problem in line
    assert snapshot(tmp_path) == before


# --- inputs are never outputs ---------------------------------------------------

def copy_sample(tmp_path, *names):
    for name in names:
        source = next(SAMPLES.glob(f"*/{name}"))
        (tmp_path / name).write_bytes(source.read_bytes())


@pytest.mark.parametrize("argv, culprit", [
    (["pose", "arm4.json", "-o", "arm4.json"], "arm4.json"),
    (["pose", "arm4.json", "-a", "arm4.angles.csv", "-o", "arm4.angles.csv"], "arm4.angles.csv"),
    (["pose", "arm4.json", "-o", "./arm4.json"], "arm4.json"),
    (["pose", "arm4.json", "-o", "hard.json"], "hard.json"),
    (["pose", "arm4.json", "-o", "soft.json"], "soft.json"),
    (["pose", "arm4.json", "planar2.json", "-o", "{stem}.json"], "arm4.json"),
    (["convert", "arm4.json", "--to", "json", "-o", "."], "arm4.json"),
    (["convert", "arm4.json", "-a", "arm4.angles.csv", "-o", "arm4.json"], "arm4.json"),
    (["convert", "planar2.json", "-a", "arm4.angles.json", "-o", "arm4.json"], "arm4.angles.json"),
    (["mesh", "arm4.json", "-o", "soft.json.glb"], "soft.json.glb"),
    (["plot", "arm4.json", "-a", "arm4.angles.csv", "-o", "arm4.json.png"], "arm4.json.png"),
    (["pose", "arm4.json", "--from-list", "list.txt", "-o", "list.txt"], "list.txt"),
])
def test_an_output_that_is_an_input_is_refused_before_any_work(tmp_path, argv, culprit):
    copy_sample(tmp_path, "arm4.json", "arm4.angles.csv", "planar2.json")
    (tmp_path / "arm4.angles.json").write_text('{"link0": 10}')
    os.link(tmp_path / "arm4.json", tmp_path / "hard.json")
    (tmp_path / "soft.json").symlink_to("arm4.json")
    (tmp_path / "soft.json.glb").symlink_to("arm4.json")
    (tmp_path / "arm4.json.png").symlink_to("arm4.angles.csv")
    (tmp_path / "list.txt").write_text("planar2.json\n")
    before = snapshot(tmp_path)
    line = assert_refused(run_in_process(*argv, cwd=tmp_path), culprit)
    assert "input" in line
    assert snapshot(tmp_path) == before


def test_a_buffer_read_by_the_reader_is_not_overwritten(tmp_path):
    for name in ("CesiumMan.gltf", "CesiumMan_data.bin"):
        (tmp_path / name).write_bytes((CESIUM.parent / name).read_bytes())
    (tmp_path / "out.csv").symlink_to("CesiumMan_data.bin")
    before = snapshot(tmp_path)
    line = assert_refused(run_in_process("pose", tmp_path / "CesiumMan.gltf", "-o", tmp_path / "out.csv"), "out.csv")
    assert "CesiumMan_data.bin" in line
    assert snapshot(tmp_path) == before


# --- batches --------------------------------------------------------------------

def test_two_inputs_of_one_name_are_refused_before_any_work(tmp_path):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        copy_sample(tmp_path / folder, "arm4.json")
    before = snapshot(tmp_path)
    line = assert_refused(run_in_process("pose", "a/arm4.json", "b/arm4.json", "-o", "out/{stem}.csv", cwd=tmp_path))
    assert "a/arm4.json" in line and "b/arm4.json" in line
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("name", ["..json", "..", "."])
def test_a_stem_never_leaves_the_output_folder(tmp_path, name):
    copy_sample(tmp_path, "arm4.json")
    (tmp_path / "out").mkdir()
    if name.endswith(".json"):
        (tmp_path / name).write_bytes((tmp_path / "arm4.json").read_bytes())
    before = snapshot(tmp_path)
    outcome = run_in_process("pose", "arm4.json", name, "-o", "out/{stem}/p.csv", cwd=tmp_path)
    assert_refused(outcome, name)
    assert snapshot(tmp_path) == before


def test_output_glued_to_its_option_in_a_batch(tmp_path):
    copy_sample(tmp_path, "arm4.json", "planar2.json")
    result = run_in_process("pose", "arm4.json", "planar2.json", "-oout/{stem}.csv", "-q", cwd=tmp_path)
    assert result.code == 0, result.stderr
    assert sorted(os.listdir(tmp_path / "out")) == ["arm4.csv", "planar2.csv"]


# --- write failures: exit 2, one line, nothing left -----------------------------

def limited_file_size(nbytes):
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))
    return limit


@pytest.mark.parametrize("argv, name", [
    (["pose", ARM, "-a", ARM_ANGLES], "t.csv"),
    (["plot", ARM, "-a", ARM_ANGLES], "p.png"),
    (["plot", ARM, "-a", ARM_ANGLES], "p.gif"),
    (["mesh", CESIUM, "--time", "0.5"], "m.glb"),
    (["convert", CESIUM], "c.usda"),
    (["convert", ARM, "-a", ARM_ANGLES], "c.json"),
])
def test_a_file_size_limit_is_a_clean_error(tmp_path, argv, name):
    """As on a full disk: the write fails, fk says so in one line, exit 2,
    and neither the output nor a temporary file is left."""
    # (and no bytecode written: under the limit Python would write a cut-off
    # .pyc into the repository's __pycache__, which later imports fail on)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONDONTWRITEBYTECODE": "1"}
    env.pop("PYTHONWARNINGS", None)
    target = tmp_path / name
    proc = subprocess.run([sys.executable, "-m", "fk_cli.main", *map(str, argv), "-o", str(target)],
                          capture_output=True, cwd=tmp_path, env=env, timeout=120,
                          preexec_fn=limited_file_size(100))
    lines = proc.stderr.decode().splitlines()
    assert proc.returncode == 2, proc.stderr.decode()
    assert len(lines) == 1 and lines[0].startswith(f"fk: error: {target}: cannot write"), lines
    assert os.listdir(tmp_path) == []


def test_frames_of_one_mesh_command_are_all_or_nothing(tmp_path):
    """Frame 2's file is a (made) full device: frames 0 and 1 must not be
    left behind when it fails."""
    make_device(tmp_path / "full", FULL_DEVICE)
    (tmp_path / "f_2.ply").symlink_to("full")
    before = snapshot(tmp_path)
    outcome = run_in_process("mesh", ARM, "-a", ARM_ANGLES, "-o", tmp_path / "f_{frame}.ply")
    assert_refused(outcome, "f_2.ply")
    assert snapshot(tmp_path) == before


# --- --debug adds a traceback, nothing else --------------------------------------

def test_debug_keeps_the_exit_code_and_ends_with_the_error_line(tmp_path):
    missing = tmp_path / "missing.json"
    plain = run_subprocess("pose", missing)
    debug = run_subprocess("pose", missing, "--debug")
    assert plain.code == debug.code == 2
    assert "Traceback" in debug.stderr.decode()
    assert debug.error_lines[-1] == plain.error_lines[0] == f"fk: error: {missing}: no such file"


def test_signals_are_handled_in_the_command_line_process_only():
    """The handlers are installed by entry(), not by main(): a library user
    (or this test process) keeps its own."""
    before = signal.getsignal(signal.SIGTERM)
    run_in_process("pose", ARM)
    assert signal.getsignal(signal.SIGTERM) is before


# --- found by the hostile hunt ---------------------------------------------------

@pytest.mark.parametrize("suffix", ["stl", "glb", "usda", "ply"])
def test_vertices_beyond_32_bit_floats_are_refused_not_written_as_inf(tmp_path, suffix):
    doc = json.loads(ARM.read_text())
    doc["joints"][0]["offset"] = [0, 0, 1e100]
    (tmp_path / "big.json").write_text(json.dumps(doc))
    line = assert_refused(run_in_process("mesh", tmp_path / "big.json", "-o", tmp_path / f"b.{suffix}"), "big.json")
    assert "32-bit" in line
    assert sorted(os.listdir(tmp_path)) == ["big.json"]


def test_an_output_folder_with_a_slash_takes_one_input_too(tmp_path):
    assert run_in_process("pose", ARM, "-o", f"{tmp_path}/out/", "-q").code == 0
    assert os.listdir(tmp_path / "out") == ["arm4.csv"]


def test_no_folder_is_made_through_a_dangling_link_in_the_path(tmp_path):
    (tmp_path / "dangle").symlink_to("nowhere/deep")
    assert_refused(run_in_process("pose", ARM, "-o", tmp_path / "dangle" / "a.csv"), "dangle")
    assert sorted(os.listdir(tmp_path)) == ["dangle"]


def test_a_failed_stream_leaves_no_folder_it_made(tmp_path):
    outcome = run_in_process("pose", ARM, "-a", "-", "-o", tmp_path / "a" / "b" / "x.csv", stdin=b"nosuch\n1\n")
    assert_refused(outcome, "nosuch")
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("pattern", ["f_{frame:99999999999d}.ply", "f_{frame:c}.ply", "f_{frame!r}.ply",
                                     "f_{stem}.ply", "f_{stem}_{frame:c}.ply", "f_{frame.real}.ply", "f_{0}.ply"])
def test_frame_patterns_are_whole_numbers_of_a_sane_width(tmp_path, pattern):
    outcome = run_subprocess("mesh", ARM, "-a", ARM_ANGLES, "-o", tmp_path / pattern, memory_mib=1500)
    # ({stem} is the input's stem, as in a batch: what is refused is the frame pattern left)
    assert_refused(outcome, pattern.replace("{stem}", ARM.stem))
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("argv", [["pose", ARM], ["info", ARM, "--json"], ["-V"], ["pose", "--help"],
                                  ["diff", SAMPLES / "arm4" / "arm4.expected.csv",
                                   SAMPLES / "planar2" / "planar2.expected.csv"]])
def test_stdout_on_a_full_disk_is_one_error_line(tmp_path, argv):
    make_device(tmp_path / "full", FULL_DEVICE)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with open(tmp_path / "full", "wb") as full:
        proc = subprocess.run([sys.executable, "-m", "fk_cli.main", *map(str, argv)], stdout=full,
                              stderr=subprocess.PIPE, env=env, cwd=ROOT, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.decode().splitlines() == ["fk: error: <stdout>: cannot write: No space left on device"]


def test_a_closed_stdout_is_one_error_line():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "fk_cli.main", "pose", str(ARM)], stderr=subprocess.PIPE,
                          env=env, cwd=ROOT, timeout=60, preexec_fn=lambda: os.close(1))
    assert proc.returncode == 2
    assert proc.stderr.decode().splitlines() == ["fk: error: <stdout>: standard output is closed"]


def test_a_comparison_keeps_its_verdict_when_the_reader_goes_away(tmp_path):
    a, b = SAMPLES / "arm4" / "arm4.expected.csv", SAMPLES / "planar2" / "planar2.expected.csv"
    cmd = f"{sys.executable} -m fk_cli.main diff {a} {b} | head -c 1 > {tmp_path / 'first'}; exit ${{PIPESTATUS[0]}}"
    proc = subprocess.run(["bash", "-c", cmd], capture_output=True, cwd=ROOT, timeout=60)
    assert proc.returncode == 1, proc.stderr


def test_the_junit_report_is_never_written_over_the_manifest(tmp_path):
    manifest = tmp_path / "suite.toml"
    manifest.write_text((SAMPLES / "check.toml").read_text())
    before = snapshot(tmp_path)
    assert_refused(run_in_process("check", manifest, "--junit", manifest), "suite.toml")
    assert snapshot(tmp_path) == before
