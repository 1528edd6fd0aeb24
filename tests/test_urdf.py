"""URDF robots: link frames checked against pinocchio (an independent URDF
parser and kinematics library) at random configurations within limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

import fkcore
from tests.conftest import SAMPLES, run_fk

URDF = SAMPLES / "urdf"
ROBOTS = sorted(URDF.rglob("*.urdf"))


def _pinocchio_frames(path, values):
    """Every link's world frame (column-vector 4x4) from pinocchio, with URDF
    joint values (radians, metres) by joint name."""
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    q = pin.neutral(model)
    for jid in range(1, model.njoints):
        name = model.names[jid]
        joint = model.joints[jid]
        value = values.get(name, 0.0)
        if joint.nq == 2:                   # continuous: (cos, sin)
            q[joint.idx_q:joint.idx_q + 2] = (math.cos(value), math.sin(value))
        elif joint.nq == 1:
            q[joint.idx_q] = value
    pin.framesForwardKinematics(model, data, q)
    return {f.name: data.oMf[k].homogeneous.copy() for k, f in enumerate(model.frames) if f.type == pin.BODY}


def _random_values(scene, rng):
    """URDF joint name -> a random value within its limits (radians, metres)."""
    sk = scene.skeleton
    values = {}
    for j in range(sk.n_joints):
        joint = sk.attributes["urdf_joint"][j]
        if joint is None or sk.channels[j].count != 1:
            continue
        lo, hi = sk.limits[sk.value_start[j]]
        bound = math.pi if sk.value_is_angle[sk.value_start[j]] else 1.0
        if max(lo, -bound) <= min(hi, bound):
            lo, hi = max(lo, -bound), min(hi, bound)
        values[joint] = float(rng.uniform(lo, hi))
    return values


@pytest.mark.parametrize("path", ROBOTS, ids=lambda p: p.name)
def test_link_frames_match_pinocchio_at_random_configurations(path):
    scene = fkcore.load(path)
    rng = np.random.default_rng(17)
    for _ in range(10):
        values = _random_values(scene, rng)
        world = fkcore.forward(scene.skeleton, {**values, "units": "rad"})[0]
        expected = _pinocchio_frames(path, values)
        assert set(expected) == set(scene.skeleton.names)
        for name, frame in expected.items():
            np.testing.assert_allclose(world[scene.skeleton.index[name]].T, frame, atol=1e-9, err_msg=name)


def test_a_robot_has_one_row_per_link_and_set_names_urdf_joints(tmp_path):
    path = URDF / "urdf_tutorial" / "06-flexible.urdf"
    r = run_fk("pose", path, "--set", "head_swivel=90", "--format", "csv", "-o", tmp_path / "t.csv")
    assert r.returncode == 0, r.stderr
    rows = (tmp_path / "t.csv").read_text().splitlines()
    scene = fkcore.load(path)
    assert len(rows) == 1 + scene.skeleton.n_joints
    # head_swivel (continuous, axis z) turns the head link, and the box on it
    world = fkcore.forward(scene.skeleton, {"head_swivel": 90})[0]
    box = world[scene.skeleton.index["box"]]
    rest = fkcore.forward(scene.skeleton)[0][scene.skeleton.index["box"]]
    head = world[scene.skeleton.index["head"]]
    np.testing.assert_allclose((box[3, :3] - head[3, :3])[[1, 0]] * [1, -1], (rest[3, :3] - head[3, :3])[:2],
                               atol=1e-12)


def test_limits_come_from_the_file_in_radians_and_angle_sets_stay_in_degrees(tmp_path):
    path = URDF / "urdf_tutorial" / "06-flexible.urdf"
    scene = fkcore.load(path)
    sk = scene.skeleton
    j = sk.lookup("left_gripper_joint")
    assert sk.names[j] == "left_gripper"
    np.testing.assert_allclose(sk.limits[sk.value_start[j]], (0.0, 0.548))
    assert run_fk("pose", path, "--set", "left_gripper_joint=30").returncode == 0      # 0.52 rad
    r = run_fk("pose", path, "--set", "left_gripper_joint=40", "-o", tmp_path / "t.csv")
    assert r.returncode == 2 and b"limit" in r.stderr and not (tmp_path / "t.csv").exists()
    # named as the user named it: the URDF joint, not the link it moves
    assert r.stderr.decode().startswith("fk: error: --set: joint 'left_gripper_joint': value 1 of 1")
    # prismatic: metres
    j = sk.lookup("gripper_extension")
    np.testing.assert_allclose(sk.limits[sk.value_start[j]], (-0.38, 0.0))


def test_info_and_plot_work_on_a_robot(tmp_path):
    path = URDF / "kdl_parser_tests" / "test_robot.urdf"
    r = run_fk("info", path, "--format", "json")
    assert r.returncode == 0, r.stderr
    assert b"head_swivel" in r.stdout
    r = run_fk("plot", path, "-o", tmp_path / "p.png")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "p.png").stat().st_size > 0


def test_stdin_is_sniffed_as_urdf():
    data = (URDF / "urdf_tutorial" / "03-origins.urdf").read_bytes()
    r = run_fk("pose", "-", stdin=data)
    assert r.returncode == 0, r.stderr
    assert b"right_leg" in r.stdout


@pytest.mark.parametrize("kind, channel", [("floating", 6), ("planar", 2)])
def test_floating_and_planar_joints(tmp_path, kind, channel):
    path = tmp_path / "r.urdf"
    path.write_text(f"""<robot name="r"><link name="a"/><link name="b"/>
      <joint name="j" type="{kind}"><parent link="a"/><child link="b"/><origin xyz="1 2 3" rpy="0.1 0.2 0.3"/>
      <axis xyz="0 0 1"/></joint></robot>""")
    scene = fkcore.load(path)
    sk = scene.skeleton
    assert sk.channels[sk.lookup("j")].count == channel
    origin = fkcore.forward(sk)[0][1]
    if kind == "planar":
        world = fkcore.forward(sk, {"j": [0.5, -0.25]})[0][1]
        np.testing.assert_allclose(world[3, :3], origin[3, :3] + [0.5, -0.25, 0.0] @ origin[:3, :3], atol=1e-12)
    else:
        world = fkcore.forward(sk, {"j": [90, 0, 0, 0.5, 0, 0]})[0][1]
        # roll about the joint frame's x, then move 0.5 along it
        np.testing.assert_allclose(world[0, :3], origin[0, :3], atol=1e-12)
        np.testing.assert_allclose(world[1, :3], origin[2, :3], atol=1e-12)
        np.testing.assert_allclose(world[3, :3], origin[3, :3] + 0.5 * origin[0, :3], atol=1e-12)


MIMIC = """<robot name="gripper">
  <link name="palm"/><link name="left"/><link name="right"/><link name="tip"/><link name="slider"/>
  <joint name="left_joint" type="revolute"><parent link="palm"/><child link="left"/><origin xyz="0 0.1 0"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="right_joint" type="revolute"><parent link="palm"/><child link="right"/><origin xyz="0 -0.1 0"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
    <mimic joint="left_joint" multiplier="-1" offset="0.1"/></joint>
  <joint name="tip_joint" type="continuous"><parent link="right"/><child link="tip"/><origin xyz="0.2 0 0" rpy="0.3 0 0"/>
    <axis xyz="1 0 0"/><mimic joint="right_joint" multiplier="2"/></joint>
  <joint name="slide" type="prismatic"><parent link="palm"/><child link="slider"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
    <mimic joint="left_joint" multiplier="0.05" offset="0.01"/></joint>
</robot>"""


def test_mimic_joints_follow_their_leader_as_pinocchio_says(tmp_path):
    path = tmp_path / "gripper.urdf"
    path.write_text(MIMIC)
    scene = fkcore.load(path)
    for left in (0.0, 0.4, -0.7):
        right = -left + 0.1
        values = {"left_joint": left, "right_joint": right, "tip_joint": 2 * right, "slide": 0.05 * left + 0.01}
        # pinocchio reads the mimic joints as joints of their own here: it is given their derived values
        expected = _pinocchio_frames(path, values)
        world = fkcore.forward(scene.skeleton, {"left_joint": left, "units": "rad"})[0]
        for name, frame in expected.items():
            np.testing.assert_allclose(world[scene.skeleton.index[name]].T, frame, atol=1e-9, err_msg=name)
    # the rest pose holds the offsets too, and so does every command
    rest = fkcore.forward(scene.skeleton)[0]
    np.testing.assert_allclose(rest[scene.skeleton.index["slider"], 3, :3], [0, 0.01, 0.3], atol=1e-12)
    r = run_fk("pose", path, "--set", "left_joint=20", "--format", "json")
    assert r.returncode == 0, r.stderr
    import json

    info = json.loads(run_fk("info", path, "--format", "json").stdout)
    right = next(j for j in info["urdf_joints"] if j["name"] == "right_joint")
    assert right["mimic"] == {"joint": "left_joint", "multiplier": -1.0, "offset": 0.1}


def test_a_value_given_to_a_mimic_joint_is_refused(tmp_path):
    from tests.hostile import assert_refused, run_in_process

    path = tmp_path / "gripper.urdf"
    path.write_text(MIMIC)
    assert_refused(run_in_process("pose", path, "--set", "right_joint=10", "-o", tmp_path / "t.csv"),
                   "'right_joint' follows joint 'left_joint'")
    assert not (tmp_path / "t.csv").exists()


@pytest.mark.parametrize("change, words", [
    ('<mimic joint="left_joint" multiplier="2"/></joint>\n  <joint name="slide"',
     ("unknown", "did you mean")),
    ('multiplier="-1" offset="0.1"', ("cycle",)),
])
def test_bad_mimics_are_refused(tmp_path, change, words):
    from tests.hostile import assert_refused, run_in_process

    text = MIMIC
    if "cycle" in words:
        text = text.replace('<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>',
                            '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>'
                            '<mimic joint="tip_joint"/></joint>', 1)
    else:
        text = text.replace('<mimic joint="left_joint" multiplier="0.05"', '<mimic joint="left_jiont" multiplier="0.05"')
    path = tmp_path / "gripper.urdf"
    path.write_text(text)
    assert_refused(run_in_process("pose", path), str(path), "line", "<mimic>", *words)


@pytest.mark.parametrize("path", ROBOTS, ids=lambda p: p.name)
def test_urdf_content_is_known_and_no_other_format_claims_it(path):
    from fkcore import formats

    data = path.read_bytes()
    assert formats.sniff(data) == "urdf"
    assert all(formats.get(e.name).sniff(data) is None for e in formats.REGISTRY if e.reads and e.name != "urdf")


@pytest.mark.parametrize("head, known", [
    (b"<?xml version='1.0'?>\n<!-- a robot -->\n<robot name='r'>", True),
    (b"\xef\xbb\xbf<robot>", True),
    (b"<?xml version='1.0'?><!DOCTYPE robot [<!ENTITY a 'b'>]><robot/>", True),
    (b"<?xml version='1.0'?><sdf version='1.6'/>", False),
    (b"<robots/>", False),
])
def test_sniffing_wants_a_robot_root(head, known):
    from fkcore.formats.urdf import FORMAT

    assert (FORMAT.sniff(head) == ".urdf") is known


@pytest.mark.parametrize("suffix", [".json", ".glb", ".usda"])
def test_converted_mimic_robots_keep_their_rest_pose_and_motion(tmp_path, suffix):
    path = tmp_path / "gripper.urdf"
    path.write_text(MIMIC)
    scene = fkcore.load(path)
    out = tmp_path / f"g{suffix}"
    rest_out = tmp_path / f"rest{suffix}"
    assert run_fk("convert", path, "-o", rest_out).returncode == 0
    written = fkcore.load(rest_out)
    names = [n.rsplit("/", 1)[-1] for n in written.skeleton.names]
    rest = fkcore.forward(written.skeleton)[0]
    expected = fkcore.forward(scene.skeleton)[0]
    for name in scene.skeleton.names:       # the mimics' offsets included
        np.testing.assert_allclose(rest[names.index(name)], expected[scene.skeleton.index[name]], atol=1e-6)
    np.testing.assert_allclose(rest[names.index("slider"), 3, :3], [0, 0.01, 0.3], atol=1e-6)
    if suffix == ".json":                   # JSON holds no animation of another format's joints
        return
    angles = tmp_path / "a.json"
    angles.write_text('{"frames": [{"left_joint": 0}, {"left_joint": 30}, {"left_joint": -20}]}')
    r = run_fk("convert", path, "-a", angles, "-o", out)
    assert r.returncode == 0, r.stderr
    expected = fkcore.forward(scene.skeleton, [{"left_joint": v} for v in (0, 30, -20)])
    from fkcore.sampling import animation_poses

    written = fkcore.load(out)
    poses = animation_poses(written, None, [0, 1 / 30, 2 / 30] if suffix == ".glb" else [0, 1, 2], None)
    world = fkcore.forward(written.skeleton, poses)
    for name in scene.skeleton.names:
        np.testing.assert_allclose(world[:, names.index(name)], expected[:, scene.skeleton.index[name]], atol=1e-6)


def test_the_sample_sweep_found_robots():
    assert len(ROBOTS) >= 8


def _random_robot(rng, n_links: int) -> str:
    """A random tree of links: random origins, axes, joint types and limits."""
    parts = ['<robot name="random">'] + [f'<link name="l{k}"/>' for k in range(n_links)]
    for k in range(1, n_links):
        kind = rng.choice(["revolute", "continuous", "prismatic", "fixed"])
        xyz = " ".join(f"{v:.17g}" for v in rng.normal(size=3))
        rpy = " ".join(f"{v:.17g}" for v in rng.uniform(-math.pi, math.pi, size=3))
        axis = " ".join(f"{v:.17g}" for v in rng.normal(size=3))
        lo = rng.uniform(-2, 0)
        limit = f'<limit lower="{lo:.17g}" upper="{lo + rng.uniform(0.1, 3):.17g}" effort="1" velocity="1"/>'
        parts.append(f'<joint name="j{k}" type="{kind}"><parent link="l{int(rng.integers(k))}"/>'
                     f'<child link="l{k}"/><origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}</joint>')
    return "\n".join(parts + ["</robot>"])


def test_random_robots_match_pinocchio(tmp_path):
    rng = np.random.default_rng(2026)
    for trial in range(25):
        path = tmp_path / f"r{trial}.urdf"
        path.write_text(_random_robot(rng, int(rng.integers(2, 12))))
        scene = fkcore.load(path)
        for _ in range(3):
            values = _random_values(scene, rng)
            world = fkcore.forward(scene.skeleton, {**values, "units": "rad"})[0]
            expected = _pinocchio_frames(path, values)
            for name, frame in expected.items():
                np.testing.assert_allclose(world[scene.skeleton.index[name]].T, frame, atol=1e-9,
                                           err_msg=f"{path.name}: {name}")


@pytest.mark.parametrize("suffix", [".json", ".glb", ".usda"])
def test_a_converted_robot_has_the_same_rest_frames(tmp_path, suffix):
    import trimesh

    path = URDF / "urdf_tutorial" / "07-physics.urdf"
    package = tmp_path / "urdf_tutorial"
    (package / "meshes").mkdir(parents=True)
    for name in ("l_finger", "l_finger_tip"):         # stand-ins for the tutorial's meshes
        trimesh.creation.box((0.1, 0.02, 0.02)).export(package / "meshes" / f"{name}.dae")
    out = tmp_path / f"robot{suffix}"
    r = run_fk("convert", path, "--package-path", f"urdf_tutorial={package}", "-o", out)
    assert r.returncode == 0, r.stderr
    ours = fkcore.load(path).skeleton
    written = fkcore.load(out).skeleton
    names = [n.rsplit("/", 1)[-1] for n in written.names]
    expected, world = fkcore.forward(ours)[0], fkcore.forward(written)[0]
    for name in ours.names:
        np.testing.assert_allclose(world[names.index(name)], expected[ours.index[name]], atol=1e-6)
