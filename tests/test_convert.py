"""fk convert: the promise that fk pose on the converted file gives the original's table."""

import json

import numpy as np
import pytest

import fkcore
from tests.conftest import SAMPLES, read_csv_table, run_fk, run_fk_subprocess, table_positions, validate_gltf

ARM4 = (SAMPLES / "arm4" / "arm4.json", SAMPLES / "arm4" / "arm4.angles.csv")
HUMANOID = (SAMPLES / "humanoid" / "humanoid.json", SAMPLES / "humanoid" / "humanoid.angles.json")
PLANAR2 = (SAMPLES / "planar2" / "planar2.json", SAMPLES / "planar2" / "planar2.angles.json")
FPS = 30


def table(*args) -> dict:
    """{(frame, joint): (x, y, z)} of fk pose; USD joints by their short name."""
    r = run_fk("pose", *args)
    assert r.returncode == 0, r.stderr.decode()
    header, rows = read_csv_table(r.stdout)
    key = header.index("short_name") if "short_name" in header else 1
    return {(int(row[0]), row[key]): np.array([float(v) for v in row[2:5]]) for row in rows}


def assert_same(a: dict, b: dict, atol):
    assert a.keys() == b.keys()
    worst = max(float(np.abs(a[k] - b[k]).max()) for k in a)
    assert worst <= atol, worst


def usd_validation_errors(path):
    from pxr import Usd

    from tests.test_usd_mesh import usd_validation_errors as errors

    return errors(Usd.Stage.Open(str(path)))


@pytest.mark.parametrize("sample", [ARM4, HUMANOID, PLANAR2], ids=lambda s: s[0].stem)
@pytest.mark.parametrize("ext", ["glb", "gltf", "usda", "usdc"])
def test_json_with_angles_converts_and_poses_alike(tmp_path, sample, ext):
    hierarchy, angles = sample
    out = tmp_path / f"{hierarchy.stem}.{ext}"
    r = run_fk("convert", hierarchy, "-a", angles, "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    original = table(hierarchy, "-a", angles)
    n_frames = 1 + max(f for f, _ in original)
    # the rest pose (the static scene / rest transforms)
    assert_same(table(hierarchy), table(out, "--time", "0"), 1e-5)
    # every frame of the angle set: k/fps seconds in glTF, time code k in USD
    times = [k / FPS for k in range(n_frames)] if ext in ("glb", "gltf") else list(range(n_frames))
    converted = table(out, "--time", ",".join(repr(float(t)) for t in times))
    assert_same(original, converted, 1e-5)                 # float32 in the file
    if ext in ("glb", "gltf"):
        assert validate_gltf(out)[0]["numErrors"] == 0
    else:
        assert usd_validation_errors(out) == []


def test_json_to_json_keeps_channels_and_the_angle_set(tmp_path):
    hierarchy, angles = HUMANOID
    out = tmp_path / "h.json"
    r = run_fk("convert", hierarchy, "-a", angles, "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    doc = json.loads(out.read_text())
    import jsonschema

    from fkcore.formats.json import schema

    jsonschema.validate(doc, schema())
    joints = {j["name"]: j for j in doc["joints"]}
    assert joints["root"]["rotate"] == "ypr" and joints["root"]["translate"] == "xyz"
    assert joints["l_knee"]["rotate"] == "x" and joints["l_knee"]["limits"] == [[0.0, 150.0]]
    written_angles = tmp_path / "h.angles.json"
    assert_same(table(hierarchy, "-a", angles), table(out, "-a", written_angles), 1e-12)   # doubles: exact


@pytest.mark.parametrize("path, ext", [
    (SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb", "usda"),
    (SAMPLES / "gltf" / "RiggedSimple" / "glTF-Embedded" / "RiggedSimple.gltf", "glb"),
    (SAMPLES / "usd" / "openusd" / "testUsdSkelBakeSkinning" / "lbs.usda", "glb"),
    (SAMPLES / "usd" / "usdwg_RiggedFigure" / "RiggedFigure.usdz", "usdc"),
], ids=lambda v: getattr(v, "name", v))
def test_animated_sources_convert_and_pose_alike(tmp_path, path, ext):
    out = tmp_path / f"c.{ext}"
    r = run_fk("convert", path, "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    scene = fkcore.load(path)
    anim = scene.animations[0]
    if scene.format == "gltf":
        n = int(np.floor(anim.duration * FPS + 1e-9)) + 1
        src_times = list(anim.start + np.arange(n) / FPS) + ([anim.end] if anim.start + (n - 1) / FPS < anim.end - 1e-9 else [])
        out_times = [k / FPS for k in range(len(src_times))] if ext in ("glb", "gltf") else list(range(len(src_times)))
    else:
        # A stage's time codes: timeCodesPerSecond of them a second, so it
        # plays as long once written (glTF: frame k at k / that rate), and a
        # stage written keeps them and the rate.
        src_times = list(scene.default_times)
        rate = scene.times_per_second
        assert rate != FPS              # (else the rate would not be seen)
        written = fkcore.load(out)
        if ext in ("glb", "gltf"):
            out_times = [k / rate for k in range(len(src_times))]
            assert written.animations[0].duration == pytest.approx((len(src_times) - 1) / rate, abs=1e-6)
        else:
            out_times = src_times
            assert written.times_per_second == rate and list(written.default_times) == src_times
    original = table(path, "--time", ",".join(map(repr, map(float, src_times))))
    converted = table(out, "--time", ",".join(map(repr, map(float, out_times))))
    scale = max(1.0, max(float(np.abs(v).max()) for v in original.values()))
    assert_same(_by_name(original), _by_name(converted), 2e-5 * scale)
    if ext in ("glb", "gltf"):
        assert validate_gltf(out)[0]["numErrors"] == 0
    else:
        assert usd_validation_errors(out) == []


def _by_name(tab):
    """Key by the last path element, the name every format keeps."""
    return {(f, name.rsplit("/", 1)[-1].replace("#", "_")): v for (f, name), v in tab.items()}


def test_batch_converts_the_good_files_and_reports_the_bad(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    outdir = tmp_path / "out"
    outdir.mkdir()
    r = run_fk("convert", ARM4[0], bad, PLANAR2[0], "--to", "glb", "-o", outdir)
    assert r.returncode == 2
    assert sorted(p.name for p in outdir.iterdir()) == ["arm4.glb", "planar2.glb"]
    err = r.stderr.decode()
    assert f"fk: error: {bad}: invalid JSON" in err and "1 of 3 files failed" in err


def test_json_target_refuses_foreign_animation(tmp_path):
    r = run_fk_subprocess("convert", SAMPLES / "gltf" / "SimpleSkin" / "glTF-Embedded" / "SimpleSkin.gltf", "-o", tmp_path / "s.json")
    assert r.returncode == 2 and b"JSON cannot hold this animation" in r.stderr
    assert not (tmp_path / "s.json").exists()
    r = run_fk("convert", SAMPLES / "gltf" / "SimpleSkin" / "glTF-Embedded" / "SimpleSkin.gltf", "--time", "0",
               "-o", tmp_path / "s.json")
    assert r.returncode == 0, r.stderr.decode()
    assert_same(table(SAMPLES / "gltf" / "SimpleSkin" / "glTF-Embedded" / "SimpleSkin.gltf"),
                table(tmp_path / "s.json"), 1e-12)


def test_random_hierarchies_round_trip_through_gltf_usd_and_json(tmp_path):
    from hypothesis import HealthCheck, given, settings

    from fk_cli.main import main
    from tests.test_kinematics import hierarchies, random_frames

    counter = iter(range(10_000))

    @settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                      HealthCheck.too_slow])
    @given(hierarchies(max_joints=7))
    def check(doc):
        n = next(counter)
        src = tmp_path / f"h{n}.json"
        src.write_text(json.dumps(doc))
        frames = random_frames(doc, 3, n)
        angles = tmp_path / f"h{n}.angles.json"
        angles.write_text(json.dumps({"frames": frames}))
        scene = fkcore.load(src)
        original = fkcore.forward(scene.skeleton, fkcore.read_angles(angles, scene.skeleton))
        for ext in ("glb", "usda", "json"):
            out = tmp_path / f"o{n}.{ext}"
            assert main(["convert", str(src), "-a", str(angles), "-o", str(out), "-q"]) == 0
            conv = fkcore.load(out)
            if ext == "json":
                poses = fkcore.read_angles(tmp_path / f"o{n}.angles.json", conv.skeleton)
                world, tol = fkcore.forward(conv.skeleton, poses), 1e-9
            else:
                from fkcore.sampling import animation_poses

                times = [k / FPS for k in range(3)] if ext == "glb" else [0.0, 1.0, 2.0]
                # nothing moves: no animation is written, and the rest pose is every frame
                poses = animation_poses(conv, None, times, None) if conv.animations else fkcore.Poses(
                    np.zeros((3, conv.skeleton.n_values)))
                world, tol = fkcore.forward(conv.skeleton, poses), 1e-4
            names = [nm.rsplit("/", 1)[-1] for nm in conv.skeleton.names]
            for j, name in enumerate(scene.skeleton.names):
                k = names.index(name)
                np.testing.assert_allclose(world[:, k, 3, :3], original[:, j, 3, :3], atol=tol * 10)

    check()


def mesh_points(*args):
    import trimesh

    return np.asarray(trimesh.load(args[-1], process=False).vertices) if run_fk("mesh", *args[:-1], "-o",
                                                                               args[-1], "-q").returncode == 0 else None


@pytest.mark.parametrize("path, ext", [
    (SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb", "glb"),
    (SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb", "usda"),
    (SAMPLES / "usd" / "openusd" / "testUsdSkelBakeSkinning" / "lbs.usda", "glb"),
    (SAMPLES / "usd" / "usdwg_RiggedSimple" / "RiggedSimple.usdz", "usdc"),
], ids=lambda v: getattr(v, "name", v))
def test_skinned_meshes_travel_with_their_skins(tmp_path, path, ext):
    out = tmp_path / f"c.{ext}"
    r = run_fk("convert", path, "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    scene = fkcore.load(path)
    start = scene.animations[0].start if scene.format == "gltf" else float(scene.default_times[0])
    for k in (0, 7, 20):
        src_t = start + k / FPS if scene.format == "gltf" else start + k
        if scene.format == "gltf":
            out_t = k / FPS if ext in ("glb", "gltf") else k
        else:       # a stage's code k: k / timeCodesPerSecond seconds in glTF, the same code in USD
            out_t = k / scene.times_per_second if ext in ("glb", "gltf") else src_t
        original = mesh_points(path, "--time", repr(float(src_t)), "--merge", tmp_path / f"o{k}.ply")
        converted = mesh_points(out, "--time", repr(float(out_t)), "--merge", tmp_path / f"c{k}.ply")
        assert original is not None and converted is not None
        assert converted.shape == original.shape
        np.testing.assert_allclose(converted, original, atol=2e-5 * max(1, np.abs(original).max()))
    if ext in ("glb", "gltf"):
        assert validate_gltf(out)[0]["numErrors"] == 0
    else:
        assert usd_validation_errors(out) == []


@pytest.mark.parametrize("suffix", [".glb", ".gltf", ".usda"])
@pytest.mark.parametrize("source, pose", [
    (SAMPLES / "arm4" / "arm4.json", ["--set", "link1=45", "--set", "link2=-30"]),
    (SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb", ["--time", "1.0"]),
], ids=["json-set", "gltf-one-time"])
def test_one_pose_converted_is_the_pose_the_file_shows(tmp_path, suffix, source, pose):
    """One frame is not an animation: the written file shows that pose (its
    nodes' or restTransforms), and skinned meshes follow it."""
    out = tmp_path / f"posed{suffix}"
    assert run_fk("convert", source, *pose, "-o", out, "-q").returncode == 0
    _, expected = table_positions(run_fk("pose", source, *pose).stdout)
    _, written = table_positions(run_fk("pose", out).stdout)
    assert np.allclose(written, expected, atol=1e-5 * max(1.0, np.abs(expected).max()))
    if suffix != ".usda" and source.suffix == ".glb":
        import trimesh

        assert validate_gltf(out)[0]["numErrors"] == 0
        original = run_fk("mesh", source, *pose, "-o", tmp_path / "a.ply", "-q")
        converted = run_fk("mesh", out, "-o", tmp_path / "b.ply", "-q")
        assert original.returncode == 0 and converted.returncode == 0, converted.stderr
        a = trimesh.load(tmp_path / "a.ply", process=False).vertices
        b = trimesh.load(tmp_path / "b.ply", process=False).vertices
        assert np.allclose(a, b, atol=1e-4)
