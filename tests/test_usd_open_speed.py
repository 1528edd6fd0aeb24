"""The quick paths of opening a stage and posing it (``fk pose STAGE
--time T``, every time code): each gives the numbers of the general path
it stands in for, bit for bit where the code says so."""

import numpy as np
import pytest

import fkcore
from fkcore import kinematics
from fkcore.few_frames import FewFramesProgram
from fkcore.sampling import animation_poses
from tests.test_usd import make_baked_stage, make_stage, usdskel_world

SKEL = "/World/Char/Skel"


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    return make_baked_stage(tmp_path_factory.mktemp("speed") / "baked.usda", 9, n_codes=40)


def program_world(scene, poses):
    """The few-frames program's world matrices: motion of the values (all
    zero here) times each joint's animated or rest matrix."""
    program = FewFramesProgram(scene.skeleton)
    values = np.asarray(poses.values, dtype=np.float64)
    return program.compose(program.local(values, poses.base_local))


@pytest.mark.parametrize("times", [[17.25], [1.0, 40.0], [-3.0, 12.5, 99.0]])
def test_few_times_of_an_animation_skip_the_program_and_give_its_numbers(baked, times):
    scene = fkcore.load(baked)
    poses = animation_poses(scene, None, times, None)
    assert len(times) <= kinematics.SMALL_BATCH and not np.any(poses.values)
    world = fkcore.forward(scene.skeleton, poses)
    np.testing.assert_array_equal(world, program_world(scene, animation_poses(scene, None, times, None)))
    theirs = usdskel_world(baked, SKEL, times)
    np.testing.assert_allclose(world, theirs, atol=1e-6 * float(np.abs(theirs[..., 3, :3]).max()), rtol=0)


def test_angles_on_top_of_an_animation_still_take_the_program(baked):
    scene = fkcore.load(baked)
    poses = animation_poses(scene, None, [17.25], None)
    poses.values[0, 4] = 0.3                       # one angle on top of the animated pose
    world = fkcore.forward(scene.skeleton, poses)
    np.testing.assert_array_equal(world, program_world(scene, poses))
    assert not np.array_equal(world, fkcore.forward(scene.skeleton, animation_poses(scene, None, [17.25], None)))


@pytest.mark.parametrize("options", [{}, {"held": True, "moving_parent": True, "partial_channels": True}])
def test_partly_animated_stages_skip_the_program_alike(tmp_path, options):
    path = make_stage(tmp_path / "stage.usda", 11, **options)
    scene = fkcore.load(path)
    times = list(scene.default_times[:3] + 0.4)
    world = fkcore.forward(scene.skeleton, animation_poses(scene, None, times, None))
    np.testing.assert_array_equal(world, program_world(scene, animation_poses(scene, None, times, None)))
