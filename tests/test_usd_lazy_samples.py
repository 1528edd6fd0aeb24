"""USD animation samples read when they are sampled (fkcore/formats/usd/samples.py):
a few times read the keys around them, all times read every key once, and
the answers are those of reading everything at once."""

import numpy as np
import pytest

import fkcore
from fkcore.formats.usd import samples
from fkcore.sampling import animation_poses
from tests.conftest import run_fk
from tests.test_usd import make_baked_stage, usdskel_world

SKEL = "/World/Char/Skel"


@pytest.fixture
def reads(monkeypatch):
    """Every stage read lazily (as a long animation is); records the number
    of keys each read asked for (None: all)."""
    monkeypatch.setattr(samples, "EAGER_VALUES", 0)
    asked = []
    real = samples.SampleReader.__call__

    def counted(self, keys=None):
        asked.append(None if keys is None else len(keys))
        return real(self, keys)

    monkeypatch.setattr(samples.SampleReader, "__call__", counted)
    return asked


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    return make_baked_stage(tmp_path_factory.mktemp("lazy") / "baked.usda", 5, n_codes=120)


def eager_world(path, times):
    scene = fkcore.load(path)          # small: read whole at load
    return fkcore.forward(scene.skeleton, animation_poses(scene, None, times, None))


def test_opening_reads_no_sample_and_one_time_reads_two_keys(baked, reads):
    scene = fkcore.load(baked)
    assert reads == []
    world = fkcore.forward(scene.skeleton, animation_poses(scene, None, [33.25], None))
    assert reads == [2, 2, 2]                      # translations, rotations, scales: the keys at 33 and 34
    np.testing.assert_array_equal(world, eager_world(baked, [33.25]))
    theirs = usdskel_world(baked, SKEL, [33.25])
    np.testing.assert_allclose(world, theirs, atol=1e-6 * float(np.abs(theirs[..., 3, :3]).max()), rtol=0)


def test_every_time_code_reads_every_key_once(baked, reads):
    scene = fkcore.load(baked)
    codes = list(scene.default_times)
    world = fkcore.forward(scene.skeleton, animation_poses(scene, None, codes, None))
    assert reads == [None, None, None]
    fkcore.forward(scene.skeleton, animation_poses(scene, None, codes[::-1], None))
    assert reads == [None, None, None]             # kept
    np.testing.assert_array_equal(world, eager_world(baked, codes))


def test_chunks_of_a_long_animation_read_their_own_keys(baked, reads, monkeypatch):
    import fkcore.animation

    monkeypatch.setattr(fkcore.animation, "CHUNK_MATRICES", 7 * 6)     # 7 frames a chunk
    rng = np.random.default_rng(2)
    times = list(np.sort(rng.uniform(-3, 125, size=30)))
    scene = fkcore.load(baked)
    world = fkcore.forward(scene.skeleton, animation_poses(scene, None, times, None))
    assert reads and all(k is not None and k <= 14 for k in reads)
    np.testing.assert_array_equal(world, eager_world(baked, times))


def test_a_broken_sample_is_refused_when_it_is_read(tmp_path, reads):
    from pxr import Gf, Usd, UsdSkel, Vt

    path = make_baked_stage(tmp_path / "broken.usda", 6, n_codes=120)
    stage = Usd.Stage.Open(str(path))
    UsdSkel.Animation(stage.GetPrimAtPath(SKEL + "/Anim")).GetTranslationsAttr().Set(
        Vt.Vec3fArray([Gf.Vec3f(0, 0, 0)] * 2), 100.0)
    stage.GetRootLayer().Save()
    assert run_fk("info", path).returncode == 0
    assert run_fk("pose", path, "--time", "5").returncode == 0          # keys 5 and 6 only
    r = run_fk("pose", path)
    assert r.returncode == 2 and not r.stdout
    assert r.stderr.decode() == (f"fk: error: {path}: animation {SKEL}/Anim: translations at time 100 "
                                 "hold 2 values for 5 joints\n")


def test_small_animations_are_read_and_checked_when_the_stage_opens(tmp_path):
    from pxr import Gf, Usd, UsdSkel, Vt

    path = make_baked_stage(tmp_path / "small.usda", 7, n_codes=12)
    stage = Usd.Stage.Open(str(path))
    UsdSkel.Animation(stage.GetPrimAtPath(SKEL + "/Anim")).GetRotationsAttr().Set(
        Vt.QuatfArray([Gf.Quatf(1, 0, 0, 0)] * 3), 4.0)
    stage.GetRootLayer().Save()
    r = run_fk("info", path)
    assert r.returncode == 2 and b"rotations at time 4 hold 3 values for 5 joints" in r.stderr


@pytest.mark.parametrize("case", ["offset sublayer", "stronger samples", "scaled reference"])
def test_samples_read_in_one_call_are_the_ones_usd_resolves(tmp_path, reads, case):
    """All keys come from one layer in one call only where that layer's
    samples are the stage's values; time offsets and stronger opinions are
    honoured as UsdSkel sees them."""
    from pxr import Gf, Sdf, Usd, UsdSkel, Vt

    inner = make_baked_stage(tmp_path / "inner.usda", 8, n_codes=40)
    path = tmp_path / "outer.usda"
    if case == "scaled reference":
        stage = Usd.Stage.CreateNew(str(path))
        prim = stage.DefinePrim("/World")
        prim.GetReferences().AddReference(str(inner), "/World", Sdf.LayerOffset(5.0, 2.0))
        stage.GetRootLayer().Save()
    else:
        layer = Sdf.Layer.CreateNew(str(path))
        layer.subLayerPaths.append(inner.name)
        if case == "offset sublayer":
            layer.subLayerOffsets[0] = Sdf.LayerOffset(10.0)
        layer.Save()
        if case == "stronger samples":
            stage = Usd.Stage.Open(str(path))
            attr = UsdSkel.Animation(stage.GetPrimAtPath(SKEL + "/Anim")).GetTranslationsAttr()
            for t in (1.0, 20.0, 40.0):
                attr.Set(Vt.Vec3fArray([Gf.Vec3f(t, 0, 1)] * 5), t)
            stage.GetRootLayer().Save()
    scene = fkcore.load(path)
    times = list(np.arange(-3.0, 95.0, 0.75))
    world = fkcore.forward(scene.skeleton, animation_poses(scene, None, times, None))
    assert reads == [None, None, None]
    theirs = usdskel_world(path, SKEL, times)
    np.testing.assert_allclose(world, theirs, atol=1e-6 * float(np.abs(theirs[..., 3, :3]).max()), rtol=0)
    # one call where the samples are one layer's as they are; else one Get a sample
    opened = Usd.Stage.Open(str(path))
    attr = UsdSkel.Animation(opened.GetPrimAtPath(SKEL + "/Anim")).GetTranslationsAttr()
    direct = samples._authored_samples(attr, list(attr.GetTimeSamples()))
    assert (direct is not None) == (case == "stronger samples")


@pytest.mark.parametrize("kind", ["Vec3fArray", "Vec3hArray", "Vec3dArray", "QuatfArray", "QuathArray", "QuatdArray"])
def test_vt_arrays_are_joined_into_the_array_numpy_makes_of_them(kind):
    from pxr import Vt

    width = 4 if kind.startswith("Quat") else 3
    rng = np.random.default_rng(3)
    values = [getattr(Vt, kind).FromNumpy(rng.normal(size=(5, width))) for _ in range(7)]
    joined = samples._joined(values, 5, width)
    expected = np.array(values)
    assert joined is not None and joined.dtype == expected.dtype
    np.testing.assert_array_equal(joined, expected)
    assert samples._stacked(values, 5, width).tobytes() == expected.tobytes()


def test_vt_arrays_not_all_alike_are_left_to_numpy_and_its_checks():
    from pxr import Vt

    rows = np.ones((5, 3))
    ragged = [Vt.Vec3fArray.FromNumpy(rows), Vt.Vec3fArray.FromNumpy(np.ones((4, 3))),
              Vt.Vec3fArray.FromNumpy(np.ones((6, 3)))]      # 15 rows in all, as three of 5 would be
    mixed = [Vt.Vec3fArray.FromNumpy(rows), Vt.Vec3dArray.FromNumpy(rows)]
    for values in (ragged, mixed, [Vt.Vec3fArray.FromNumpy(rows), None], [Vt.IntArray([1, 2])] * 2, []):
        assert samples._joined(values, 5, 3) is None
    assert samples._stacked(ragged, 5, 3) is None                 # then each sample is checked and named
    np.testing.assert_array_equal(samples._stacked(mixed, 5, 3), np.ones((2, 5, 3)))
