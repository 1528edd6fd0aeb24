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
        lo, hi = (max(lo, -math.pi), min(hi, math.pi)) if sk.value_is_angle[sk.value_start[j]] else \
            (max(lo, -1.0), min(hi, 1.0))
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
