"""The fk command as a user runs it: output, formats, errors, exit codes."""

import json
import subprocess
import sys

import numpy as np
import pytest

import fkcore
from tests import reference as ref
from tests.conftest import (ROOT, SAMPLES, assert_table_matches_golden, read_csv_table, run_fk,
                            run_fk_subprocess, table_positions)

SAMPLE_NAMES = ["arm4", "planar2", "humanoid"]


def sample_paths(name):
    folder = SAMPLES / name
    angles = next(folder.glob(f"{name}.angles.*"))
    return folder / f"{name}.json", angles, folder / f"{name}.expected.csv"


def test_every_sample_is_bundled_complete():
    for name in SAMPLE_NAMES:
        hierarchy, angles, expected = sample_paths(name)
        assert hierarchy.exists() and angles.exists() and expected.exists()
    assert len(list(SAMPLES.glob("*/*.expected.csv"))) == len(SAMPLE_NAMES)


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_pose_on_each_sample_matches_its_expected_table(name):
    hierarchy, angles, expected = sample_paths(name)
    result = run_fk("pose", hierarchy, "-a", angles)
    assert result.returncode == 0, result.stderr.decode()
    assert result.stderr == b""
    assert_table_matches_golden(result.stdout, expected)


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_expected_tables_agree_with_the_independent_reference(name):
    """The golden files are not just fk's own output: check them independently."""
    hierarchy, angles, expected = sample_paths(name)
    doc = json.loads(hierarchy.read_text())
    scene = fkcore.load(hierarchy)
    poses = fkcore.read_angles(angles, scene.skeleton)
    frames = []
    for f in range(poses.n_frames):   # back to file units: degrees and lengths
        frame = {}
        for j, jname in enumerate(scene.skeleton.names):
            ch = scene.skeleton.channels[j]
            s = scene.skeleton.value_start[j]
            vals = poses.values[f, s:s + ch.count].copy()
            vals[: ch.rotation_count] = np.degrees(vals[: ch.rotation_count])
            frame[jname] = list(vals)
        frames.append(frame)
    world = ref.world_positions(doc, frames)
    keys, pos = table_positions(expected.read_bytes())
    assert len(keys) == poses.n_frames * scene.skeleton.n_joints
    for (f, jname), p in zip(keys, pos):
        np.testing.assert_allclose(p, world[jname][f, 3, :3], atol=1e-12)


def test_csv_keeps_full_round_trip_precision():
    hierarchy, angles, _ = sample_paths("humanoid")
    result = run_fk("pose", hierarchy, "-a", angles)
    scene = fkcore.load(hierarchy)
    world = fkcore.forward(scene.skeleton, fkcore.read_angles(angles, scene.skeleton))
    _, pos = table_positions(result.stdout)
    assert np.array_equal(pos, (world[..., 3, :3] + 0.0).reshape(-1, 3))   # exactly, not approximately


def test_header_and_rows_follow_the_documented_shape():
    hierarchy, angles, _ = sample_paths("arm4")
    header, rows = read_csv_table(run_fk("pose", hierarchy, "-a", angles, "--columns", "parent,quat,matrix").stdout)
    assert header[:5] == ["frame", "joint", "x", "y", "z"]
    assert header[5:10] == ["parent", "qw", "qx", "qy", "qz"]
    assert header[10:] == [f"m{i}{j}" for i in range(4) for j in range(4)]
    assert [r[0] for r in rows[:7]] == ["0"] * 6 + ["1"]
    assert [r[1] for r in rows[:6]] == ["link0", "link1", "link2", "link3", "tip2", "tip3"]
    assert rows[0][5] == "" and rows[1][5] == "link0"
    for r in rows:
        m = np.array([float(v) for v in r[10:]]).reshape(4, 4)
        np.testing.assert_allclose(m[3, :3], [float(v) for v in r[2:5]], atol=0)
        q = np.array([float(v) for v in r[6:10]])
        np.testing.assert_allclose(fkcore.transforms.matrix_from_quat_wxyz(q)[:3, :3], m[:3, :3], atol=1e-12)


def test_tsv_json_and_jsonl_hold_the_same_numbers(tmp_path):
    hierarchy, angles, _ = sample_paths("planar2")
    _, pos = table_positions(run_fk("pose", hierarchy, "-a", angles).stdout)
    tsv = run_fk("pose", hierarchy, "-a", angles, "--format", "tsv").stdout.decode()
    rows = [line.split("\t") for line in tsv.splitlines()[1:]]
    np.testing.assert_array_equal(np.array([[float(v) for v in r[2:5]] for r in rows]), pos)

    out = tmp_path / "t.json"
    assert run_fk("pose", hierarchy, "-a", angles, "-o", out, "-q").returncode == 0
    doc = json.loads(out.read_text())
    assert doc["format"] == "fk-table" and doc["joints"] == ["base", "elbow", "effector"]
    assert doc["parents"] == [None, "base", "elbow"]
    np.testing.assert_array_equal(np.array([fr["positions"] for fr in doc["frames"]]).reshape(-1, 3), pos)

    jsonl = run_fk("pose", hierarchy, "-a", angles, "--format", "jsonl").stdout.decode().splitlines()
    objs = [json.loads(line) for line in jsonl]
    assert objs[0] == {"frame": 0, "joint": "base", "x": 0.0, "y": 0.0, "z": 0.0}
    np.testing.assert_array_equal(np.array([[o["x"], o["y"], o["z"]] for o in objs]), pos)


def test_joint_subset_local_space_and_precision():
    hierarchy, angles, _ = sample_paths("arm4")
    header, rows = read_csv_table(run_fk("pose", hierarchy, "-a", angles, "--joints", "tip3,link1").stdout)
    assert {r[1] for r in rows} == {"tip3", "link1"}
    _, local = table_positions(run_fk("pose", hierarchy, "-a", angles, "--space", "local").stdout)
    np.testing.assert_allclose(local[1], [0, 0, 1])          # link1 sits at (0, 0, 1) from link0
    result = run_fk("pose", hierarchy, "--set", "link0=30", "--precision", "3")
    assert b"0,link1,0,-0.5,0.866\n" in result.stdout


def test_angles_from_stdin_and_set_over_them():
    hierarchy, _, _ = sample_paths("arm4")
    result = run_fk_subprocess("pose", hierarchy, "-a", "-", "--set", "link1=90", stdin=b"link0\n90\n0\n")
    assert result.returncode == 0, result.stderr
    keys, pos = table_positions(result.stdout)
    assert keys[0] == (0, "link0") and keys[-1] == (1, "tip3")
    np.testing.assert_allclose(pos[keys.index((1, "link2"))], [0, 0, 1] + np.array([0, -1, 0]), atol=1e-12)


def test_output_file_and_note_on_stderr(tmp_path):
    hierarchy, angles, expected = sample_paths("arm4")
    out = tmp_path / "arm4.csv"
    result = run_fk_subprocess("pose", hierarchy, "-a", angles, "-o", out)
    assert result.returncode == 0 and result.stdout == b""
    assert f"wrote {out}".encode() in result.stderr
    assert_table_matches_golden(out.read_bytes(), expected)
    assert not [p for p in tmp_path.iterdir() if p.name != "arm4.csv"]   # no temporary left


@pytest.mark.parametrize("make_bad, message", [
    (lambda d: d / "missing.json", "no such file"),
    (lambda d: (d / "bad.json").write_text('{"joints": [') and d / "bad.json", "invalid JSON"),
    (lambda d: (d / "cyc.json").write_text(
        '{"joints": [{"name": "a", "parent": "b"}, {"name": "b", "parent": "a"}]}') and d / "cyc.json",
     "joints form a cycle"),
    (lambda d: (d / "nan.json").write_text('{"joints": [{"name": "a", "offset": [NaN, 0, 0]}]}') and d / "nan.json",
     "NaN is not a number"),
    (lambda d: (d / "x.txt").write_text("hello") and d / "x.txt", "cannot read '.txt'"),
])
def test_bad_hierarchy_one_line_exit_2_no_output(tmp_path, make_bad, message):
    bad = make_bad(tmp_path)
    out = tmp_path / "out.csv"
    result = run_fk("pose", bad, "-o", out)
    assert result.returncode == 2
    err = result.stderr.decode()
    assert err.count("\n") == 1 and err.startswith(f"fk: error: {bad}: ")
    assert message in err and "Traceback" not in err
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_bad_angles_keep_an_existing_output_untouched(tmp_path):
    hierarchy, _, _ = sample_paths("arm4")
    out = tmp_path / "out.csv"
    out.write_text("precious\n")
    angles = tmp_path / "a.csv"
    angles.write_text("link0,lnk1\n1,2\n")
    result = run_fk("pose", hierarchy, "-a", angles, "-o", out)
    assert result.returncode == 2
    assert result.stderr.decode() == (f"fk: error: {angles}: column 'lnk1': unknown joint "
                                      "(did you mean 'link1'?)\n")
    assert out.read_text() == "precious\n"


def test_usage_errors_exit_2():
    bare = run_fk()
    # the help on stdout for the reader, the usage error's one line on stderr
    assert bare.returncode == 2 and b"commands:" in bare.stdout
    assert bare.stderr.decode().startswith("fk: error: no command given") and bare.stderr.count(b"\n") == 1
    assert run_fk("frobnicate").returncode == 2
    assert b"did you mean 'pose'" in run_fk("poze").stderr
    r = run_fk("pose", SAMPLES / "arm4" / "arm4.json", "--columns", "colour")
    assert r.returncode == 2 and b"unknown column set 'colour'" in r.stderr
    assert run_fk("pose").returncode == 2
    # an option of another command says whose it is
    r = run_fk("pose", SAMPLES / "arm4" / "arm4.json", "--onion", "3")
    assert r.returncode == 2 and r.stderr.decode().startswith("fk: error: --onion: an option of fk plot, not of fk pose")


def test_version_and_help():
    v = run_fk("--version")
    assert v.returncode == 0 and v.stdout.decode().strip() == f"fk {fkcore.__version__}"
    h = run_fk("--help").stdout.decode()
    for word in ("pose", "info", "exit codes", "0      done", "1      a comparison found differences",
                 "2      bad usage", "128+n  stopped by signal n"):
        assert word in h
    p = run_fk("pose", "--help").stdout.decode()
    assert "--angles" in p and "--columns" in p and "frame, joint, x, y, z" in p


def test_info_tree_and_json():
    tree = run_fk_subprocess("info", SAMPLES / "humanoid" / "humanoid.json").stdout.decode()
    assert "24 joints" in tree and "1 root" in tree and "5 end effectors" in tree
    assert "│       ├── l_clavicle  [rotate ypr]" in tree
    assert "└── r_toe  [fixed]  offset (0, -0.08, 0.15)  (end effector)" in tree
    doc = json.loads(run_fk_subprocess("info", SAMPLES / "arm4" / "arm4.json", "--json").stdout)
    assert doc["n_joints"] == 6 and doc["n_values"] == 4
    assert doc["roots"] == ["link0"] and doc["end_effectors"] == ["tip2", "tip3"]
    assert doc["joints"][1]["children"] == ["link2", "link3"]


def test_json_path_imports_no_heavy_library(tmp_path):
    code = ("import sys\nfrom fk_cli.main import main\n"
            f"main(['pose', {str(SAMPLES / 'arm4' / 'arm4.json')!r}, '-a', "
            f"{str(SAMPLES / 'arm4' / 'arm4.angles.csv')!r}, '-o', {str(tmp_path / 'out.csv')!r}, '-q'])\n"
            "heavy = sorted({m.split('.')[0] for m in sys.modules} & {'pxr', 'trimesh', 'OpenImageIO', 'scipy', 'pyarrow'})\n"
            "print(heavy)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, cwd=ROOT, check=True)
    assert out.stdout.decode().strip() == "[]"


@pytest.mark.parametrize("args", [
    ["pose", SAMPLES / "usd/usdwg_RiggedFigure/RiggedFigure.usdz", "--time", "7.5"],
    ["plot", SAMPLES / "humanoid/humanoid.json", "-a", SAMPLES / "humanoid/walk.angles.json", "--grid"],
    ["plot", SAMPLES / "gltf/CesiumMan/glTF-Binary/CesiumMan.glb", "--mesh"],
], ids=["usd-pose-time", "plot-grid", "plot-mesh"])
def test_commands_do_not_import_numpy_ma(tmp_path, args):
    """numpy 2 imports numpy.ma (~10 ms) at a process's first np.unique;
    fkcore.arrays.sorted_unique is what fk uses instead."""
    out = tmp_path / ("out.png" if args[0] == "plot" else "out.csv")
    argv = [str(a) for a in args] + ["-o", str(out), "-q"]
    code = f"import sys\nfrom fk_cli.main import main\nprint(main({argv!r}), 'numpy.ma' in sys.modules)\n"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, cwd=ROOT, check=True)
    assert result.stdout.decode().split() == ["0", "False"], result.stderr.decode()
    assert out.stat().st_size > 0


def test_broken_pipe_is_not_an_error():
    hierarchy = SAMPLES / "humanoid" / "humanoid.json"
    big = {"frames": [{"root": [i % 360, 0, 0, 0, 0, 0]} for i in range(3000)]}
    cmd = f"{sys.executable} -m fk_cli.main pose {hierarchy} -a - | head -n 2"
    result = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], input=json.dumps(big).encode(),
                            capture_output=True, cwd=ROOT)
    assert result.stdout.decode().splitlines()[0] == "frame,joint,x,y,z"
    assert result.stderr == b"" and result.returncode == 0


def test_explain_walks_the_stack_to_the_joint():
    hierarchy, angles, _ = sample_paths("humanoid")
    r = run_fk("pose", hierarchy, "-a", angles, "--explain", "l_hand", "--frame", "3")
    assert r.returncode == 0, r.stderr.decode()
    text = r.stdout.decode()
    pushes = [line.split("'")[1] for line in text.splitlines() if line.startswith("Push()")]
    assert pushes == ["root", "spine", "chest", "l_clavicle", "l_shoulder", "l_elbow",
                      "l_wrist", "l_hand"]
    assert "TranslateLocal(0, 0.95, 0)" in text and "TranslateLocal(0.3, 0, 0.3)" in text
    keys, pos = table_positions(run_fk("pose", hierarchy, "-a", angles, "--joints", "l_hand").stdout)
    expected = pos[[f for f, _ in keys].index(3)]
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("= ("))
    got = np.array([float(v) for v in line.split("(")[1].split(")")[0].split(",")])
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-6)
    assert run_fk("pose", hierarchy, "--explain", "l_hnd").returncode == 2
    assert run_fk("pose", hierarchy, "--explain", "l_hand", "--frame", "9").returncode == 2


def test_streaming_100k_frames_in_bounded_memory():
    """-a - streams: 100,000 frames of the humanoid through stdin and stdout
    with peak RSS far below what holding them would take (300 MB of matrices)."""
    import threading
    import time

    hierarchy = SAMPLES / "humanoid" / "humanoid.json"
    n = 100_000
    stream = ("l_knee,r_elbow\n" + "".join(f"{i % 150},{(i * 7) % 150}\n" for i in range(n))).encode()
    proc = subprocess.Popen([sys.executable, "-m", "fk_cli.main", "pose", hierarchy, "-a", "-"], cwd=ROOT,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    counted = {"lines": 0, "last": b""}

    def feed():
        proc.stdin.write(stream)
        proc.stdin.close()

    def drain():        # by the chunk: 2.4 million lines one at a time took 0.4 s of this process's CPU
        tail = b""
        for chunk in iter(lambda: proc.stdout.read1(1 << 16), b""):
            counted["lines"] += chunk.count(b"\n")
            tail = (tail + chunk)[-1024:]
        if tail and not tail.endswith(b"\n"):
            counted["lines"] += 1           # a last line without its newline, a line as ever
        counted["last"] = tail.splitlines(keepends=True)[-1] if tail else b""

    threads = [threading.Thread(target=feed), threading.Thread(target=drain)]
    for t in threads:
        t.start()
    peak_kb = 0
    while proc.poll() is None:
        try:
            with open(f"/proc/{proc.pid}/status") as status:
                for line in status:
                    if line.startswith("VmHWM:"):
                        peak_kb = max(peak_kb, int(line.split()[1]))
        except FileNotFoundError:
            break
        time.sleep(0.02)
    for t in threads:
        t.join()
    assert proc.returncode == 0, proc.stderr.read().decode()
    assert counted["lines"] == 1 + n * 24
    assert counted["last"].startswith(f"{n - 1},r_toe,".encode())
    assert 0 < peak_kb < 250_000, f"peak RSS {peak_kb / 1024:.0f} MB"


@pytest.mark.parametrize("args, message", [
    (["--frames", "0:1e12"], b"asks for more than"),
    (["--frames", "5:1"], b"END >= START"),
    (["--fps", "1e9"], b"more than fk samples at once"),
    (["--time", "nan"], b"times must be finite"),
])
def test_absurd_sampling_requests_are_refused(args, message):
    r = run_fk("pose", SAMPLES / "gltf" / "SimpleSkin" / "glTF-Embedded" / "SimpleSkin.gltf", *args)
    assert r.returncode == 2 and message in r.stderr, r.stderr


OVERFLOWING = ('{"joints": [{"name": "root", "offset": [0, 0, 0]},'
               ' {"name": "a", "parent": "root", "offset": [1e308, 0, 0]},'
               ' {"name": "b", "parent": "a", "offset": [1e308, 0, 0]}]}')


@pytest.mark.parametrize("command, out", [("pose", "out.csv"), ("pose", "out.json"), ("plot", "out.png"),
                                          ("mesh", "out.glb")])
def test_transforms_that_overflow_are_bad_input_not_inf_in_the_output(tmp_path, command, out):
    # Each offset is finite; their sum is not. Without the check fk wrote
    # "inf" rows (and "Infinity", which is not JSON), NaN vertices, or crashed.
    hierarchy = tmp_path / "far.json"
    hierarchy.write_text(OVERFLOWING)
    r = run_fk(command, hierarchy, "-o", tmp_path / out)
    err = r.stderr.decode()
    assert r.returncode == 2 and err.count("\n") == 1, err                  # no numpy warning before it
    named = "mesh 'root->a': its vertices" if command == "mesh" else "joint 'b': its world position"
    assert err.startswith(f"fk: error: {hierarchy}: {named} are not finite" if command == "mesh" else
                          f"fk: error: {hierarchy}: {named} is not finite in frame 0"), err
    assert not (tmp_path / out).exists()


def test_the_core_reports_an_overflow_on_every_drive(tmp_path):
    from fkcore.errors import InputError

    far, near = tmp_path / "far.json", tmp_path / "near.json"
    far.write_text(OVERFLOWING.replace('"offset": [1e308, 0, 0]}]}', '"offset": [1e308, 0, 0], "rotate": "z"}]}'))
    near.write_text(OVERFLOWING.replace("1e308", "1e300"))
    skeleton = fkcore.load(far).skeleton
    for n_frames in (1, 5000):                 # the few-frame and the chunked, threaded walks
        with pytest.raises(InputError, match="joint 'b': its world position is not finite in frame 0"):
            fkcore.forward(skeleton, fkcore.Poses(np.zeros((n_frames, skeleton.n_values))))
    assert np.isfinite(fkcore.forward(fkcore.load(near).skeleton)).all()


def test_points_too_far_apart_for_a_plot_are_bad_input(tmp_path):
    hierarchy = tmp_path / "wide.json"
    hierarchy.write_text('{"joints": [{"name": "root", "offset": [0, 0, 0]},'
                         ' {"name": "a", "parent": "root", "offset": [1.5e308, 0, 0]},'
                         ' {"name": "b", "parent": "root", "offset": [-1.5e308, 0, 0]}]}')
    r = run_fk("plot", hierarchy, "-o", tmp_path / "x.png")
    assert r.returncode == 2 and r.stderr.decode() == (
        f"fk: error: {hierarchy}: the joints lie too far apart to fit in a plot (their extent overflows a float)\n")


@pytest.mark.parametrize("args, message", [
    (["diff", "samples/arm4/arm4.expected.csv", "samples/arm4/arm4.expected.csv", "--atol", "nan"],
     "--atol: must be a number of at least 0, got nan"),
    (["diff", "samples/arm4/arm4.expected.csv", "samples/arm4/arm4.expected.csv", "--rtol", "-1"],
     "--rtol: must be a number of at least 0, got -1"),
    (["diff", "samples/arm4/arm4.plot.png", "samples/arm4/arm4.plot.png", "--fail-fraction", "1.5"],
     "--fail-fraction: must be a number from 0 to 1, got 1.5"),
    (["plot", "samples/arm4/arm4.json", "--gif-fps", "0", "-o", "{tmp}/x.gif"],
     "--gif-fps: must be a number above 0 to 100, got 0"),
    (["plot", "samples/arm4/arm4.json", "--view", "30,inf", "-o", "{tmp}/x.png"],
     "--view: azimuth and elevation must be finite degrees, got 30,inf"),
    (["convert", "samples/arm4/arm4.json", "--fps", "inf", "-o", "{tmp}/x.glb"],
     "--fps: must be a positive number, got inf"),
])
def test_numbers_given_as_options_must_be_finite_and_in_range(tmp_path, args, message):
    # (a NaN tolerance let fk diff call any two tables equal)
    r = run_fk(*[a.replace("{tmp}", str(tmp_path)) for a in args])
    assert r.returncode == 2 and r.stderr.decode() == f"fk: error: {message}\n"
    assert not list(tmp_path.iterdir())


def test_a_sum_that_overflows_is_not_taken_for_an_overflowing_transform(tmp_path):
    # Every position is finite but near the largest double: their sum is not.
    # The one-sum check must look closer before calling that bad input.
    hierarchy = tmp_path / "edge.json"
    hierarchy.write_text('{"joints": [{"name": "root", "offset": [1.5e308, 0, 0]},'
                         ' {"name": "a", "parent": "root", "offset": [0, 1, 0]}]}')
    world = fkcore.forward(fkcore.load(hierarchy).skeleton, fkcore.Poses(np.zeros((3, 0))))
    assert np.isfinite(world).all() and world[0, 1, 3, 0] == 1.5e308


@pytest.mark.parametrize("n_frames", [1, 5000])
def test_an_overflow_inside_the_tree_shows_at_its_leaves(tmp_path, n_frames):
    # The check sums the end effectors' positions only: an inf in a parent's
    # translation reaches every descendant's. The error names the first joint.
    from fkcore.errors import InputError

    hierarchy = tmp_path / "mid.json"
    hierarchy.write_text(OVERFLOWING.replace('"offset": [1e308, 0, 0]}]}',
                                             '"offset": [1e308, 0, 0], "rotate": "z"},'
                                             ' {"name": "tip", "parent": "b", "offset": [0, 1, 0]}]}'))
    skeleton = fkcore.load(hierarchy).skeleton
    with pytest.raises(InputError, match="joint 'b': its world position is not finite in frame 0"):
        fkcore.forward(skeleton, fkcore.Poses(np.zeros((n_frames, skeleton.n_values))))


def test_a_rotation_that_overflows_under_a_finite_position_is_refused_in_tables():
    # Two scales of 1e200 overflow the rotation part; the joint below sits
    # on its parent, so positions stay finite (and forward returns them), but
    # matrix columns would be inf.
    import io

    from fkcore.errors import InputError
    from fkcore.skeleton import Channels, Skeleton
    from fkcore.tables import TableSpec, write_table

    rest = np.tile(np.eye(4), (4, 1, 1))
    rest[1, :3, :3] *= 1e200
    rest[2, :3, :3] *= 1e200
    skeleton = Skeleton(["root", "a", "b", "tip"], [-1, 0, 1, 2], rest, [Channels(rotate="z")] + [Channels()] * 3)
    world = fkcore.forward(skeleton, fkcore.Poses(np.zeros((5000, 1))))      # (the chunked walk keeps 0 offsets exact)
    assert np.isfinite(world[..., 3, :3]).all() and not np.isfinite(world).all()
    for fmt in ("csv", "jsonl", "json"):
        with pytest.raises(InputError, match="joint 'b': its rotation is not finite in frame 0"):
            write_table(io.BytesIO(), skeleton, world[:3], TableSpec(fmt=fmt, columns=("matrix",)))
        # positions, and the rotation as a quaternion (scale drops out), are numbers
        write_table(out := io.BytesIO(), skeleton, world[:3], TableSpec(fmt=fmt, columns=("quat",)))
        text = out.getvalue().lower()
        assert b"inf" not in text and b"nan" not in text


@pytest.mark.parametrize("columns", [None, "57", "200", "junk"])
def test_help_is_argparses_help_without_importing_shutil(monkeypatch, columns):
    import argparse

    from fk_cli import commands

    if columns is None:
        monkeypatch.delenv("COLUMNS", raising=False)
    else:
        monkeypatch.setenv("COLUMNS", columns)
    for name in commands.COMMANDS:
        ours, module = commands.build_parser(name)
        theirs = argparse.ArgumentParser(prog=f"fk {name}", description=module.__doc__, allow_abbrev=False,
                                         formatter_class=argparse.RawDescriptionHelpFormatter)
        commands.configure(theirs, module)
        assert ours.format_help() == theirs.format_help()


def test_pose_imports_neither_shutil_nor_fastjsonschema_nor_decimal(tmp_path):
    """argparse's formatter imports shutil, and fastjsonschema's generated
    code the whole package and decimal: fk's formatter and its compiled
    schema do not."""
    code = ("import sys\nfrom fk_cli.main import main\n"
            f"main(['pose', {str(SAMPLES / 'arm4' / 'arm4.json')!r}, '-a', "
            f"{str(SAMPLES / 'arm4' / 'arm4.angles.csv')!r}, '-o', {str(tmp_path / 'out.csv')!r}, '-q'])\n"
            "print(sorted({'shutil', 'fastjsonschema', 'decimal'} & set(sys.modules)))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, cwd=ROOT, check=True)
    assert out.stdout.decode().strip() == "[]"
