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


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64])
def test_keys_are_kept_component_by_component_with_the_same_numbers(dtype):
    from fkcore.formats.usd import samples

    stored = np.random.default_rng(5).normal(size=(7, 5, 4)).astype(dtype)
    planes = samples._component_planes(stored, samples._WXYZ_FROM_VT)
    assert planes.dtype == np.float64 and planes.transpose(2, 1, 0).flags.c_contiguous      # (width, n, K)
    np.testing.assert_array_equal(planes, stored[..., [3, 0, 1, 2]].astype(np.float64))


def test_quaternions_lying_component_by_component_give_the_same_matrices():
    from fkcore import transforms
    from fkcore.formats.usd import samples

    q = np.random.default_rng(6).normal(size=(9, 6, 4))
    planes = samples._component_planes(q, range(4)).transpose(1, 0, 2)       # joint-major, as compose takes them
    assert np.moveaxis(planes, -1, 0).flags.c_contiguous
    expected = transforms.matrix_from_quat_wxyz(np.ascontiguousarray(planes), normalize=False)
    np.testing.assert_array_equal(transforms.matrix_from_quat_wxyz(planes, normalize=False), expected)
    before = planes.copy()
    transforms.compose_trs(np.zeros((6, 9, 3)), planes, np.full((6, 9, 3), 2.0), normalize=False)
    np.testing.assert_array_equal(planes, before)                           # the keys are read, not written


def test_every_time_code_of_a_long_animation_gives_the_numbers_of_a_small_one(baked, monkeypatch):
    """Keys read lazily (kept component by component) pose as keys read
    when the stage opens."""
    from fkcore.formats.usd import samples

    codes = list(np.arange(1.0, 41.0)) + [3.5, 39.25]
    eager = fkcore.load(baked)
    expected = fkcore.forward(eager.skeleton, animation_poses(eager, None, codes, None))
    monkeypatch.setattr(samples, "EAGER_VALUES", 0)
    lazy = fkcore.load(baked)
    assert all(tr._values is None for tr in lazy.animations[0].tracks)
    np.testing.assert_array_equal(fkcore.forward(lazy.skeleton, animation_poses(lazy, None, codes, None)), expected)


def layered_stage(tmp_path, case):
    """A stage whose /P.v samples reach it through ``case``; (stage, attribute)."""
    from pxr import Gf, Sdf, Usd, Vt

    inner = Sdf.Layer.CreateNew(str(tmp_path / "inner.usda"))
    inner.timeCodesPerSecond = 48 if case == "other time codes per second" else 24
    stage = Usd.Stage.Open(inner)
    attr = stage.DefinePrim("/P").CreateAttribute("v", Sdf.ValueTypeNames.Float3Array)
    for t in (0.0, 10.0, 20.5, 31.0):
        attr.Set(Vt.Vec3fArray([Gf.Vec3f(t, 0, 0)]), t)
    inner.Save()
    if case == "one layer":
        stage = Usd.Stage.Open(inner.identifier)
        return stage, stage.GetPrimAtPath("/P").GetAttribute("v")
    outer = Sdf.Layer.CreateNew(str(tmp_path / "outer.usda"))
    outer.timeCodesPerSecond = 24
    if case == "scaled reference":
        stage = Usd.Stage.Open(outer)
        stage.DefinePrim("/P").GetReferences().AddReference(inner.identifier, "/P", Sdf.LayerOffset(5.0, 2.0))
    else:
        outer.subLayerPaths.append(inner.identifier)
        if case == "offset sublayer":
            outer.subLayerOffsets[0] = Sdf.LayerOffset(-3.0)
        stage = Usd.Stage.Open(outer)
        attr = stage.GetPrimAtPath("/P").GetAttribute("v")
        if case == "stronger samples":
            attr.Set(Vt.Vec3fArray([Gf.Vec3f(1, 2, 3)]), 7.0)
        elif case == "stronger default":
            attr.Set(Vt.Vec3fArray([Gf.Vec3f(1, 2, 3)]))
    return stage, stage.GetPrimAtPath("/P").GetAttribute("v")


@pytest.mark.parametrize("case", ["one layer", "plain sublayer", "offset sublayer", "other time codes per second",
                                  "scaled reference", "stronger samples", "stronger default"])
def test_time_samples_asked_of_a_layer_are_the_stages(tmp_path, case):
    from fkcore.formats.usd import samples

    stage, attr = layered_stage(tmp_path, case)
    assert samples.time_samples(attr) == list(attr.GetTimeSamples())
    plain = samples._plain_samples_spec(attr) is not None
    assert plain == (case in ("one layer", "plain sublayer", "stronger samples"))


def test_rest_components_are_decomposed_only_for_what_the_animation_leaves(baked, tmp_path):
    from fkcore import transforms

    scene = fkcore.load(baked)
    animation = scene.animations[0]
    fkcore.forward(scene.skeleton, animation_poses(scene, None, list(scene.default_times), None))
    assert animation._rest_trs is None                  # every component of every animated joint is animated
    partial = fkcore.load(make_stage(tmp_path / "partial.usda", 12, partial_channels=True))
    animation = partial.animations[0]
    fkcore.forward(partial.skeleton, animation_poses(partial, None, [1.5], None))
    assert animation._rest_trs is not None
    for ours, expected in zip(animation.rest_trs, transforms.decompose_trs(animation.rest_local)):
        np.testing.assert_array_equal(ours, expected)


def test_a_skeleton_given_parents_first_keeps_its_order_and_marks_its_angles():
    """Joints given parents first keep their order (the topological sort is
    skipped), as the sort keeps them; value_is_angle marks each joint's
    rotation values, whatever its channels."""
    from fkcore.skeleton import Channels, JointSpec, Skeleton

    channels = [Channels("ypr"), Channels(None, "xz"), Channels((0.0, 0.6, 0.8), "y"), Channels(),
                Channels("zx", (1.0, 0.0, 0.0))]
    specs = [JointSpec(f"j{i}", None if i == 0 else f"j{(i - 1) // 2}", np.eye(4), channels[i % len(channels)])
             for i in range(23)]
    quick = Skeleton.from_joints(specs)
    assert quick.names == tuple(s.name for s in specs)
    np.testing.assert_array_equal(quick.parents, [-1] + [(i - 1) // 2 for i in range(1, 23)])
    expected_angles = np.concatenate([[True] * ch.rotation_count + [False] * ch.translation_count
                                      for ch in quick.channels])
    np.testing.assert_array_equal(quick.value_is_angle, expected_angles)
    # a child before its parent: sorted, file order kept where it can be
    shuffled = [specs[3], specs[0], specs[1], specs[2]] + specs[4:]
    assert Skeleton.from_joints(shuffled).names[:4] == ("j0", "j1", "j3", "j2")
