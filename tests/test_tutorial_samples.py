"""The tutorial's worked examples on the bundled samples (Fig.10, Fig.11)."""

import math

import numpy as np
import pytest

import fkcore
from tests.conftest import ATOL, SAMPLES


def get_link_tip_position(n_link: int, rotation_deg) -> np.ndarray:
    """CSceneView::GetLinkTipPosition, line by line, on fkcore's MatrixStack."""
    stack = fkcore.MatrixStack()
    zero = np.array([0.0, 0.0, 0.0, 1.0])
    result = zero
    stack.rotate_yaw_pitch_roll(0.0, math.radians(rotation_deg[0]), 0.0)
    stack.translate_local(0.0, 0.0, 1.0)
    if n_link == 0:
        result = zero @ stack.top()[0]
    stack.rotate_yaw_pitch_roll_local(0.0, math.radians(rotation_deg[1]), 0.0)
    stack.translate_local(0.0, 0.0, 1.0)
    if n_link == 1:
        result = zero @ stack.top()[0]
    stack.push()
    stack.rotate_yaw_pitch_roll_local(0.0, math.radians(rotation_deg[2]), 0.0)
    stack.translate_local(0.0, 0.0, 1.0)
    if n_link == 2:
        result = zero @ stack.top()[0]
    stack.pop()
    stack.push()
    stack.rotate_yaw_pitch_roll_local(0.0, math.radians(rotation_deg[3]), 0.0)
    stack.translate_local(0.0, 0.0, 1.0)
    if n_link == 3:
        result = zero @ stack.top()[0]
    stack.pop()
    return result[:3]


def arm4_closed_form(theta_deg):
    """Links along +Z turning about X: (0, 0, 1) R_x(phi) = (0, -sin phi, cos phi)."""
    t = np.radians(theta_deg)

    def link(phi):
        return np.array([0.0, -math.sin(phi), math.cos(phi)])

    tip0 = link(t[0])
    tip1 = tip0 + link(t[0] + t[1])
    return [tip0, tip1, tip1 + link(t[0] + t[1] + t[2]), tip1 + link(t[0] + t[1] + t[3])]


@pytest.fixture(scope="module")
def arm4():
    scene = fkcore.load(SAMPLES / "arm4" / "arm4.json")
    poses = fkcore.read_angles(SAMPLES / "arm4" / "arm4.angles.csv", scene.skeleton)
    return scene.skeleton, poses, fkcore.forward(scene.skeleton, poses)


def test_arm4_sample_is_the_tutorials_get_link_tip_position(arm4):
    skeleton, poses, world = arm4
    tip_joint = ["link1", "link2", "tip2", "tip3"]   # where link i ends
    assert poses.n_frames >= 5
    for f in range(poses.n_frames):
        theta = np.degrees(poses.values[f])           # link0..link3, one angle each
        closed = arm4_closed_form(theta)
        for n_link in range(4):
            expected = get_link_tip_position(n_link, theta)
            np.testing.assert_allclose(expected, closed[n_link], atol=ATOL)
            got = world[f, skeleton.index[tip_joint[n_link]], 3, :3]
            np.testing.assert_allclose(got, expected, atol=ATOL)


def test_arm4_links_branch_from_the_second_tip(arm4):
    skeleton, _, world = arm4
    np.testing.assert_allclose(world[:, skeleton.index["link2"], 3], world[:, skeleton.index["link3"], 3], atol=ATOL)


def test_planar2_sample_matches_fig10_formulas():
    scene = fkcore.load(SAMPLES / "planar2" / "planar2.json")
    poses = fkcore.read_angles(SAMPLES / "planar2" / "planar2.angles.json", scene.skeleton)
    world = fkcore.forward(scene.skeleton, poses)
    l0, l1 = 2.0, 1.0
    sk = scene.skeleton
    for f in range(poses.n_frames):
        th0, th1 = poses.values[f]                     # radians
        p1 = (l0 * math.cos(-th0), -l0 * math.sin(-th0))
        pe = (l1 * math.cos(th1 - th0) + l0 * math.cos(-th0),
              -l1 * math.sin(th1 - th0) - l0 * math.sin(-th0))
        np.testing.assert_allclose(world[f, sk.index["elbow"], 3, :3], (*p1, 0.0), atol=ATOL)
        np.testing.assert_allclose(world[f, sk.index["effector"], 3, :3], (*pe, 0.0), atol=ATOL)
