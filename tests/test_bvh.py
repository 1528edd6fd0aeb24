"""BVH read and written (fkcore/formats/bvh/).

Oracles: an evaluation of BVH written here from the format's description
(no fkcore code: column vectors, world = parent . T(offset) . T(positions)
. R(first) R(second) R(third), angles in degrees), and bvhio, a maintained
BVH library from PyPI; the samples are the CMU 01_01 take and bvhio's own
example (samples/bvh/).
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np
import pytest

from fkcore.limits import LIMITS
from tests.conftest import ROOT, run_fk
from tests.hostile import assert_refused, run_in_process, snapshot

SAMPLES = ROOT / "samples" / "bvh"
EXAMPLE = SAMPLES / "bvhio_example" / "example.bvh"
CMU = SAMPLES / "cmu_01_01" / "01_01.bvh"


@pytest.fixture(autouse=True)
def default_limits():
    saved = (LIMITS.input_mib, LIMITS.frames, LIMITS.elements)
    yield
    LIMITS.input_mib, LIMITS.frames, LIMITS.elements = saved


# -- the oracle written from the format's description --------------------------------------------


def _rot(axis: str, degrees: np.ndarray) -> np.ndarray:
    """Rotations (F, 4, 4) about ``axis`` by each of ``degrees`` (F,)."""
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    i = "XYZ".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    m = np.tile(np.eye(4), (len(a), 1, 1))
    m[:, j, j] = m[:, k, k] = c
    m[:, j, k], m[:, k, j] = -s, s
    return m


def _translate(v: np.ndarray) -> np.ndarray:
    """Translations (F, 4, 4) by each row of ``v`` (F, 3)."""
    m = np.tile(np.eye(4), (len(v), 1, 1))
    m[:, :3, 3] = v
    return m


def oracle(text: str) -> tuple[list[str], np.ndarray, float]:
    """Joint names (End Sites as <parent>_end) and world positions (F, J, 3)
    of a BVH text, by its description alone (every frame at once, joint by
    joint: a frame at a time took 1.5 s on the CMU take)."""
    words = re.findall(r"[{}]|[^\s{}]+", text.split("MOTION")[0])
    joints = []          # (name, parent index, offset, channels)
    stack, at = [], 1
    while at < len(words):
        w = words[at]
        if w in ("ROOT", "JOINT"):
            joints.append([words[at + 1], stack[-1] if stack else -1, None, []])
            stack.append(len(joints) - 1)
            at += 3
        elif w == "End":
            joints.append([joints[stack[-1]][0] + "_end", stack[-1], None, []])
            stack.append(len(joints) - 1)
            at += 3
        elif w == "OFFSET":
            joints[stack[-1]][2] = [float(v) for v in words[at + 1:at + 4]]
            at += 4
        elif w == "CHANNELS":
            n = int(words[at + 1])
            joints[stack[-1]][3] = words[at + 2:at + 2 + n]
            at += 2 + n
        elif w == "}":
            stack.pop()
            at += 1
        else:
            raise AssertionError(w)
    motion = text.split("MOTION")[1].strip().splitlines()
    frame_time = float(motion[1].split(":")[1])
    rows = [[float(v) for v in line.split()] for line in motion[2:] if line.strip()]
    n_channels = sum(len(j[3]) for j in joints)
    assert all(len(row) >= n_channels for row in rows)
    values = np.array([row[:n_channels] for row in rows]).reshape(len(rows), n_channels)
    out = np.zeros((len(rows), len(joints), 3))
    world, column = [], 0
    for name, parent, offset, channels in joints:
        mine = {ch: values[:, column + c] for c, ch in enumerate(channels)}
        column += len(channels)
        position = np.stack([mine.get(axis + "position", np.zeros(len(rows))) for axis in "XYZ"], axis=1)
        m = _translate(np.add(offset, position))
        for ch in channels:
            if ch.endswith("rotation"):
                m = m @ _rot(ch[0], mine[ch])
        m = world[parent] @ m if parent >= 0 else m
        world.append(m)
        out[:, len(world) - 1] = m[:, :3, 3]
    return [j[0] for j in joints], out, frame_time


def fk_positions(*args) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Names, positions (F, J, 3) and times of ``fk pose ARGS``."""
    result = run_fk("pose", *args)
    assert result.returncode == 0, result.stderr
    header, *rows = csv.reader(io.StringIO(result.stdout.decode()))      # not DictReader: 3x faster
    at = {name: k for k, name in enumerate(header)}
    short = at.get("short_name")
    names = list(dict.fromkeys(r[short] if short is not None and r[short] else r[at["joint"]]    # USD: short names
                               for r in rows))
    frames = sorted({int(r[at["frame"]]) for r in rows})
    xyz = [at[k] for k in "xyz"]
    out = np.array([[float(r[k]) for k in xyz] for r in rows]).reshape(len(frames), len(names), 3)
    times = (np.array([float(r[at["time"]]) for r in rows]).reshape(len(frames), len(names))[:, 0]
             if rows and "time" in at else None)
    return names, out, times


def bvhio_positions(path, frames, folder: Path) -> tuple[list[str], np.ndarray]:
    """Names and world positions (len(frames), J, 3) by bvhio, of the given
    frames of a BVH file. bvhio builds every frame's pose as it reads (3 s
    for the CMU take's 2,752 frames): it reads a copy in ``folder`` that holds
    only those frames' lines, each as written."""
    bvhio = pytest.importorskip("bvhio")
    head, motion = path.read_text().split("MOTION", 1)
    lines = motion.strip().splitlines()
    declared, rows = int(lines[0].split(":")[1]), [line for line in lines[2:] if line.strip()]
    assert lines[0].startswith("Frames:") and lines[1].startswith("Frame Time:") and len(rows) == declared
    copy = folder / f"bvhio-{path.stem}.bvh"
    copy.write_text(f"{head}MOTION\nFrames: {len(frames)}\n{lines[1]}\n" + "".join(rows[f] + "\n" for f in frames))
    root = bvhio.readAsHierarchy(str(copy))
    out, names = [], None
    for k in range(len(frames)):
        root.loadPose(k)
        layout = root.layout()
        names = [j.Name for j, _, _ in layout]
        out.append([list(j.PositionWorld) for j, _, _ in layout])
    return names, np.array(out, dtype=np.float64)


# -- reading ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("sample", [EXAMPLE, CMU], ids=["bvhio-example", "cmu-01-01"])
def test_every_frame_matches_the_description(sample):
    names, want, frame_time = oracle(sample.read_text())
    got_names, got, times = fk_positions(str(sample))
    assert got_names == names
    assert got.shape == want.shape
    np.testing.assert_allclose(got, want, atol=1e-9 * max(1.0, np.abs(want).max()))
    np.testing.assert_allclose(times, np.arange(len(times)) * frame_time, rtol=1e-12)


@pytest.mark.parametrize("sample", [EXAMPLE, CMU], ids=["bvhio-example", "cmu-01-01"])
def test_bvhio_agrees_on_the_samples(sample, tmp_path):
    names, got, _ = fk_positions(str(sample), "--frames", "0:0.2")
    frames = range(got.shape[0])
    io_names, io_pos = bvhio_positions(sample, frames, tmp_path)
    for k, name in enumerate(io_names):
        assert name in names
        np.testing.assert_allclose(io_pos[:, k], got[:, names.index(name)], atol=1e-4 * np.abs(got).max())


def test_time_selects_the_frame_at_or_before_it():
    _, all_frames, _ = fk_positions(str(EXAMPLE))
    _, picked, times = fk_positions(str(EXAMPLE), "--time", "0,0.02,0.0334,5,-1")
    np.testing.assert_array_equal(times, [0, 0.02, 0.0334, 5, -1])
    for k, frame in enumerate([0, 0, 1, 1, 0]):
        np.testing.assert_array_equal(picked[k], all_frames[frame])


def test_angle_sets_replace_the_motion_and_set_overrides_it(tmp_path):
    names, rest, _ = fk_positions(str(EXAMPLE), "-a", _write(tmp_path / "rest.json", "{}"))
    assert rest.shape[0] == 1
    assert rest[0, names.index("Chest"), 1] == pytest.approx(5.21)
    # --set over the file's motion: the root pinned at the origin unrotated in every frame
    _, moved, _ = fk_positions(str(EXAMPLE), "--set", "Hips=0,0,0,0,0,0")
    assert moved.shape[0] == 2
    np.testing.assert_allclose(moved[:, names.index("Chest")], [[0, 5.21, 0]] * 2, atol=1e-12)
    # values in fk's order for the joint: rotations last-listed first (ry, rx, rz), then positions
    _, turned, _ = fk_positions(str(EXAMPLE), "-a", _write(tmp_path / "a.json", '{"Hips": [0, 0, 90, 0, 0, 0]}'))
    np.testing.assert_allclose(turned[0, names.index("Chest")], [-5.21, 0, 0], atol=1e-12)


TWO_ROOTS = """HIERARCHY
ROOT a
{
  OFFSET 1 2 3
  CHANNELS 5 Yrotation Zposition Xrotation Xposition Zrotation
  JOINT b
  {
    OFFSET 0 1 0
    CHANNELS 2 Yposition Xrotation
    End Site
    {
      OFFSET 0 0 1
    }
  }
}
ROOT c
{
  OFFSET 5 0 0
  CHANNELS 1 Zrotation
  End Site
  {
    OFFSET 1 0 0
  }
}
MOTION
Frames: 3
Frame Time: 0.5
10 0.5 20 -1 30 0.25 45 90
-40 1 50 2 60 -0.5 -30 -90
0 0 0 0 0 0 0 0
"""


def test_channels_in_any_order_and_several_roots(tmp_path):
    text = TWO_ROOTS
    path = tmp_path / "two.bvh"
    path.write_text(text)
    names, want, _ = oracle(text)
    got_names, got, times = fk_positions(str(path))
    assert got_names == names == ["a", "b", "b_end", "c", "c_end"]
    np.testing.assert_allclose(got, want, atol=1e-12)
    np.testing.assert_allclose(times, [0, 0.5, 1.0])


def test_times_select_frames_of_the_motion_not_of_an_angle_set(tmp_path):
    angles = _write(tmp_path / "a.json", "{}")
    line = assert_refused(run_in_process("pose", str(EXAMPLE), "-a", angles, "--time", "0"), "--time")
    assert "replaces" in line
    assert_refused(run_in_process("pose", str(EXAMPLE), "--animation", "0"), str(EXAMPLE))


def test_several_roots_and_any_channel_order_survive_writing(tmp_path):
    source = tmp_path / "two.bvh"
    source.write_text(TWO_ROOTS)
    out = tmp_path / "out.bvh"
    _convert(str(source), "-o", str(out))
    a, b = oracle(TWO_ROOTS), oracle(out.read_text())
    assert b[0] == a[0] and b[2] == a[2]
    np.testing.assert_allclose(b[1], a[1], atol=1e-12)
    assert out.read_text().count("ROOT ") == 2


def test_fps_resamples_the_motion_holding_each_frame(tmp_path):
    out = tmp_path / "x.glb"
    _convert(str(EXAMPLE), "--fps", "120", "-o", str(out))
    _, sampled, _ = fk_positions(str(EXAMPLE), "--fps", "120")
    assert sampled.shape[0] == 5                       # 0.033333 s at 120 fps, both ends
    _, got, _ = fk_positions(str(out), "--time", ",".join(str(k / 120) for k in range(5)))
    _, want, _ = fk_positions(str(EXAMPLE))
    np.testing.assert_allclose(got[:4], np.repeat(want[:1], 4, axis=0), atol=1e-4 * np.abs(want).max())
    np.testing.assert_allclose(got[4], want[1], atol=1e-4 * np.abs(want).max())


@pytest.mark.parametrize("joints, named", [
    ('{"name": "a", "parent": null, "offset": [0, 0, 0], "rest_scale": [2, 2, 2], "rotate": "z"}, '
     '{"name": "b", "parent": "a", "offset": [1, 0, 0]}', "scale"),        # BVH has no scale
    ('{"name": "a b{", "parent": null, "offset": [0, 0, 0], "rotate": "z"}', "name"),  # nor such names
])
def test_what_bvh_cannot_hold_is_refused_before_writing(tmp_path, joints, named):
    source = _write(tmp_path / "h.json", '{"format": "fk-hierarchy", "version": 1, "joints": [' + joints + ']}')
    before = snapshot(tmp_path)
    line = assert_refused(run_in_process("convert", source, "-o", str(tmp_path / "x.bvh")), "h.json")
    assert named in line
    assert snapshot(tmp_path) == before


def test_bvh_through_the_real_entry_path(tmp_path):
    from tests.conftest import run_fk_subprocess

    out = tmp_path / "x.bvh"
    result = run_fk_subprocess("convert", str(EXAMPLE), "-o", str(out))
    assert result.returncode == 0, result.stderr
    result = run_fk_subprocess("pose", str(out))
    assert result.returncode == 0 and result.stdout.count(b"\n") == 1 + 2 * 23


def test_info_and_plot_read_bvh(tmp_path):
    result = run_fk("info", str(EXAMPLE))
    assert result.returncode == 0 and b"Head_end" in result.stdout
    assert run_fk("plot", str(EXAMPLE), "-o", str(tmp_path / "p.png")).returncode == 0
    result = run_fk("pose", "-", stdin=EXAMPLE.read_bytes())
    assert result.returncode == 0 and result.stdout.count(b"\n") == 1 + 2 * 23


# -- writing ---------------------------------------------------------------------------------------


def _write(path: Path, text: str) -> str:
    path.write_text(text)
    return str(path)


def _convert(*args):
    result = run_fk("convert", "-q", *args)
    assert result.returncode == 0, result.stderr


def _same_joints(a_names, a, b_names, b, tol):
    """``b`` (its joints a superset of ``a``'s) agrees with ``a`` on every joint of ``a``."""
    index = [b_names.index(n) for n in a_names]
    np.testing.assert_allclose(b[:, index], a, atol=tol)


SOURCES = {
    "bvh": (EXAMPLE, ()),
    "cmu": (CMU, ("--frames", "0:1")),                 # its first second: 121 frames
    "json-angles": (ROOT / "samples/humanoid/humanoid.json", ("-a", str(ROOT / "samples/humanoid/walk.angles.json"))),
    "glb": (ROOT / "samples/gltf/CesiumMan/glTF-Binary/CesiumMan.glb", ("--fps", "30")),
    "usd": (ROOT / "samples/usd/usdwg_RiggedFigure/RiggedFigure.usdz", ("--fps", "30")),
}


@pytest.mark.parametrize("name", SOURCES)
def test_written_bvh_keeps_every_frame_for_fk_the_oracle_and_bvhio(tmp_path, name):
    source, options = SOURCES[name]
    out = tmp_path / "out.bvh"
    _convert(str(source), *options, "-o", str(out))
    names, want, _ = fk_positions(str(source), *options)
    size = max(1.0, float(np.ptp(want.reshape(-1, 3), axis=0).max()))
    tol = 1e-4 * size
    got_names, got, _ = fk_positions(str(out))
    assert got.shape[0] == want.shape[0]               # as many frames as fk pose gives
    _same_joints(names, want, got_names, got, tol)
    o_names, o_pos, frame_time = oracle(out.read_text())
    assert o_names == got_names
    np.testing.assert_allclose(o_pos, got, atol=1e-9 * size)
    frames = sorted({0, want.shape[0] // 2, want.shape[0] - 1})
    io_names, io_pos = bvhio_positions(out, frames, tmp_path)      # bvhio drops End Sites
    kept = [n for n in names if n in io_names]
    assert set(names) - set(kept) <= {n for n in got_names if n.endswith("_end")}
    _same_joints(kept, want[frames][:, [names.index(n) for n in kept]], io_names, io_pos, tol)


def test_bvh_round_trip_keeps_its_hierarchy_and_frame_time(tmp_path):
    out = tmp_path / "again.bvh"
    _convert(str(EXAMPLE), "-o", str(out))
    a, b = oracle(EXAMPLE.read_text()), oracle(out.read_text())
    assert a[0] == b[0] and a[2] == pytest.approx(b[2], rel=1e-12)
    np.testing.assert_allclose(b[1], a[1], atol=1e-9)
    assert re.findall(r"CHANNELS.*", out.read_text())[1:3] == ["CHANNELS 3 Zrotation Xrotation Yrotation"] * 2


def test_leaves_keep_their_names_behind_a_zero_end_site(tmp_path):
    out = tmp_path / "h.bvh"
    _convert(str(ROOT / "samples/humanoid/humanoid.json"), "-o", str(out))
    text = out.read_text()
    assert "JOINT head_top\n" in text.replace("\t", "").replace("  ", "")
    io_names, _ = bvhio_positions(out, [0], tmp_path)
    assert "head_top" in io_names


@pytest.mark.parametrize("order", ["XYZ", "ZYX", "YZX"])
def test_bvh_order_names_every_joints_order(tmp_path, order):
    out = tmp_path / "o.bvh"
    source, options = SOURCES["glb"]
    _convert(str(source), *options, "--bvh-order", order.lower(), "-o", str(out))
    orders = {"".join(re.findall(r"([XYZ])rotation", line)) for line in re.findall(r"CHANNELS.*", out.read_text())}
    assert orders == {order}
    names, want, _ = fk_positions(str(source), *options)
    got_names, got, _ = fk_positions(str(out))
    _same_joints(names, want, got_names, got, 1e-5)


def test_full_rotations_near_gimbal_lock_take_another_order():
    from fkcore.formats.bvh.writer import DEFAULT_ORDER, ORDERS, axis_matrix, euler, rotation_orders
    from fkcore.skeleton import Channels, JointSpec, Skeleton

    rng = np.random.default_rng(7)
    for order in ORDERS:
        angles = rng.uniform(-3, 3, (50, 3))
        angles[:5, 1] = np.pi / 2            # locked frames too
        r = axis_matrix(order[0], angles[:, 0]) @ axis_matrix(order[1], angles[:, 1]) @ axis_matrix(order[2], angles[:, 2])
        a = euler(r, order)
        back = axis_matrix(order[0], a[:, 0]) @ axis_matrix(order[1], a[:, 1]) @ axis_matrix(order[2], a[:, 2])
        np.testing.assert_allclose(back, r, atol=1e-9)
    skeleton = Skeleton.from_joints([JointSpec("a", None, np.eye(4), Channels(rotate="x"))])
    tilt = axis_matrix("X", np.radians(np.linspace(0, 89, 10)))[:, None]
    assert rotation_orders(skeleton, tilt, None)[0][1] != "X"          # ZXY would lock at 90 degrees about X
    assert rotation_orders(skeleton, tilt, "ZXY") == ["ZXY"]              # --bvh-order is kept as asked
    assert rotation_orders(skeleton, np.tile(np.eye(3), (3, 1, 1, 1)), None) == [DEFAULT_ORDER]


def test_bvh_converts_to_gltf_and_usd_with_every_frame(tmp_path):
    names, want, times = fk_positions(str(EXAMPLE))
    for suffix, tol in ((".glb", 1e-4), (".usda", 1e-4)):      # both hold 32-bit floats
        out = tmp_path / f"x{suffix}"
        _convert(str(EXAMPLE), "-o", str(out))
        options = ("--fps", str(1 / 0.033333)) if suffix == ".glb" else ()
        got_names, got, got_times = fk_positions(str(out), *options)
        _same_joints(names, want, got_names, got, tol * np.abs(want).max())
    assert 'timeCodesPerSecond = 30.0003' in (tmp_path / "x.usda").read_text()
    from tests.conftest import validate_gltf

    assert validate_gltf(tmp_path / "x.glb")[0]["numErrors"] == 0


def test_bvh_converts_to_json_with_its_motion_as_the_angle_set(tmp_path):
    out = tmp_path / "x.json"
    _convert(str(EXAMPLE), "-o", str(out))
    names, want, _ = fk_positions(str(EXAMPLE))
    got_names, got, _ = fk_positions(str(out), "-a", str(tmp_path / "x.angles.json"))
    assert got_names == names
    np.testing.assert_allclose(got, want, atol=1e-9)
    back = tmp_path / "back.bvh"
    _convert(str(out), "-a", str(tmp_path / "x.angles.json"), "-o", str(back))
    np.testing.assert_allclose(oracle(back.read_text())[1], oracle(EXAMPLE.read_text())[1], atol=1e-9)


def test_bvh_is_known_by_its_content():
    from fkcore import formats

    data = EXAMPLE.read_bytes()
    assert formats.sniff(data) == "bvh"
    assert all(formats.get(e.name).sniff(data) is None for e in formats.REGISTRY if e.reads and e.name != "bvh")


# -- bad input -------------------------------------------------------------------------------------

GOOD = EXAMPLE.read_text()
SMALL = """HIERARCHY
ROOT a
{
  OFFSET 0 0 0
  CHANNELS 3 Xposition Yposition Zposition
  JOINT b
  {
    OFFSET 0 1 0
    CHANNELS 1 Zrotation
    End Site
    {
      OFFSET 0 1 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.1
0 0 0 10
1 1 1 20
"""


def _lines(text, line, new):
    rows = text.split("\n")
    rows[line - 1] = new
    return "\n".join(rows)


HOSTILE = [
    ("truncated row", SMALL.replace("1 1 1 20\n", "1 1 1\n"), "line 20"),
    ("missing row", SMALL.replace("1 1 1 20\n", ""), "line 19"),
    ("extra row", SMALL + "2 2 2 2\n", "line 21"),
    ("too many values", SMALL.replace("0 0 0 10", "0 0 0 10 5"), "line 19"),
    ("nan", SMALL.replace("0 0 0 10", "0 nan 0 10"), "line 19"),
    ("overflow", SMALL.replace("0 0 0 10", "0 1e999 0 10"), "line 19"),
    ("nan offset", SMALL.replace("OFFSET 0 1 0\n    CHANNELS", "OFFSET 0 nan 0\n    CHANNELS"), "line 8"),
    ("unknown channel", SMALL.replace("1 Zrotation", "1 Wrotation"), "line 9"),
    ("channel twice", SMALL.replace("Yposition Zposition", "Yposition Yposition"), "line 5"),
    ("channel count", SMALL.replace("CHANNELS 1", "CHANNELS 7"), "line 9"),
    ("fractional count", SMALL.replace("CHANNELS 1", "CHANNELS 1.5"), "line 9"),
    ("frames -1", SMALL.replace("Frames: 2", "Frames: -1"), "line 17"),
    ("frames 1e12", SMALL.replace("Frames: 2", "Frames: 1000000000000"), "line 17"),
    ("frames 1e400", SMALL.replace("Frames: 2", "Frames: 1e400"), "line 17"),
    ("frames beyond the file", SMALL.replace("Frames: 2", "Frames: 900000"), "line 20"),
    ("frames word", SMALL.replace("Frames: 2", "Frames: two"), "line 17"),
    ("frame time zero", SMALL.replace("Frame Time: 0.1", "Frame Time: 0"), "line 18"),
    ("no frame time", SMALL.replace("Frame Time: 0.1", "Time: 0.1"), "line 18"),
    ("duplicate names", SMALL.replace("JOINT b", "JOINT a"), "line 6"),
    ("end site clash", SMALL.replace("JOINT b", "JOINT a_end").replace("  }\n}\nMOTION",
                                                                         "  }\n  End Site\n  {\n  OFFSET 0 0 0\n  }\n}\nMOTION"), "line"),
    ("missing close brace", SMALL.replace("  }\n}\nMOTION", "  }\nMOTION"), "line 15"),
    ("missing open brace", SMALL.replace("JOINT b\n  {", "JOINT b\n"), "line 8"),
    ("no motion", SMALL.split("MOTION")[0], "line"),
    ("no root", "HIERARCHY\nMOTION\nFrames: 0\nFrame Time: 1\n", "line 2"),
    ("not bvh", "HIERARCH\n", "line 1"),
    ("no offset", SMALL.replace("    OFFSET 0 1 0\n    CHANNELS 1", "    CHANNELS 1"), "line 8"),
    ("end site channels", SMALL.replace("      OFFSET 0 1 0\n", "      OFFSET 0 1 0\n      CHANNELS 0\n"), "line 13"),
    ("deep nesting", "HIERARCHY\n" + "JOINT x{OFFSET 0 0 0\n".replace("JOINT", "ROOT", 1)
     + "".join(f"JOINT j{k} {{ OFFSET 0 0 0\n" for k in range(10_001)), "line 10002"),
    ("binary", "HIERARCHY\n\xff", "line"),
]


@pytest.mark.parametrize("case, text, where", HOSTILE, ids=[c[0] for c in HOSTILE])
def test_bad_bvh_is_one_clean_refusal(tmp_path, case, text, where):
    path = tmp_path / "bad.bvh"
    path.write_bytes(text.encode("latin-1") if case == "binary" else text.encode())
    before = snapshot(tmp_path)
    for args in (("pose", str(path)), ("convert", str(path), "-o", str(tmp_path / "out.glb"))):
        line = assert_refused(run_in_process(*args), str(path))
        assert where in line, line
    assert snapshot(tmp_path) == before


def test_the_base_of_the_bad_cases_reads():
    import fkcore
    from fkcore.formats.bvh.reader import parse

    scene = parse(SMALL, "small.bvh")
    assert scene.skeleton.names == ("a", "b", "b_end")
    assert fkcore.load(str(EXAMPLE)).skeleton.n_joints == 23


def test_fk_mesh_draws_a_bvh_as_stand_in_bones_on_its_posed_joints(tmp_path):
    """A BVH has no geometry: fk mesh draws each bone as the tutorial's
    tapered cylinder, from its joint to its child, where the frame puts them."""
    import trimesh

    from tests.conftest import table_positions, validate_gltf

    take = ROOT / "samples" / "bvh" / "cmu_01_01" / "01_01.bvh"
    out = tmp_path / "bones.glb"
    r = run_fk("mesh", take, "--time", "1.0", "--split", "-o", out, "-q")
    assert r.returncode == 0, r.stderr
    assert validate_gltf(out)[0]["numErrors"] == 0
    keys, positions = table_positions(run_fk("pose", take, "--time", "1.0").stdout)
    at = {joint: p for (_, joint), p in zip(keys, positions)}
    scene = trimesh.load(out, process=False)
    assert len(scene.geometry) > 20
    for name, mesh in scene.geometry.items():
        parent, child = name.split("->")
        a, b = at[parent], at[child]
        length = np.linalg.norm(b - a)
        s = np.clip((mesh.vertices - a) @ (b - a) / length ** 2, 0.0, 1.0)
        distance = np.linalg.norm(mesh.vertices - (a + s[:, None] * (b - a)), axis=1)
        assert distance.max() <= 0.1 * length * (1 + 1e-5) + 1e-6, name
