"""Frames a second mean seconds whatever the file's time unit: a USD stage's
time codes run at its timeCodesPerSecond, so --fps samples it per second,
GIFs play it in real time, and converted or animated files last as long as
the source (found by a user: a 24 codes/s stage sampled per code, 697
frames for ``--fps 24``, a 30 s GIF of a 1.2 s animation)."""

import numpy as np
import OpenImageIO as oiio
import pytest

import fkcore
from tests.conftest import SAMPLES, read_csv_table, run_fk

LBS = SAMPLES / "usd" / "openusd" / "testUsdSkelBakeSkinning" / "lbs.usda"      # codes 1-30, 24 a second
CMU = SAMPLES / "bvh" / "cmu_01_01" / "01_01.bvh"


def pose_times(*args) -> list[float]:
    r = run_fk("pose", *args)
    assert r.returncode == 0, r.stderr.decode()
    header, rows = read_csv_table(r.stdout)
    return sorted({float(row[header.index("time")]) for row in rows})


def test_the_samples_are_what_these_tests_need():
    scene = fkcore.load(LBS)
    assert scene.times_per_second == 24.0 and list(scene.default_times) == list(np.arange(1.0, 31.0))
    assert fkcore.load(CMU).times_per_second == 1.0


@pytest.mark.parametrize("fps, expected", [
    ("24", list(np.arange(1.0, 31.0))),                      # every code: one a 24th of a second
    ("12", list(np.arange(1.0, 31.0, 2.0)) + [30.0]),        # every other code, the end included
    ("10", list(1.0 + np.arange(13) / (10 / 24)) + [30.0]),  # 2.4 codes apart
])
def test_fps_samples_a_stage_per_second_not_per_time_code(fps, expected):
    assert pose_times(LBS, "--fps", fps) == pytest.approx(expected, abs=1e-12)


def test_fps_over_a_long_stage_is_refused_in_seconds(tmp_path):
    r = run_fk("pose", LBS, "--fps", "1e9")
    assert r.returncode == 2
    # 29 codes at 24 a second: 1.20833 s, not 29 s
    assert b"1e+09 fps over 1.20833 s is more than fk samples at once" in r.stderr


def gif_rate_and_frames(path) -> tuple[float, int]:
    image = oiio.ImageInput.open(str(path))
    try:
        numerator, denominator = image.spec().getattribute("FramesPerSecond")
        count = 0
        while image.seek_subimage(count, 0):
            count += 1
    finally:
        image.close()
    return numerator / denominator, count


def test_a_gif_of_a_stage_plays_in_real_time(tmp_path):
    out = tmp_path / "lbs.gif"
    assert run_fk("plot", LBS, "-o", out, "-q").returncode == 0
    # 30 codes at 24 a second; GIF's delays are whole hundredths: 4 of them
    assert gif_rate_and_frames(out) == (25.0, 30)


def test_a_stage_converted_to_bvh_keeps_its_rate(tmp_path):
    out = tmp_path / "lbs.bvh"
    assert run_fk("convert", LBS, "-o", out, "-q").returncode == 0
    text = out.read_text()
    assert "Frames: 30\n" in text
    frame_time = float(text.split("Frame Time:")[1].split()[0])
    assert frame_time == pytest.approx(1 / 24, abs=1e-12)


def test_a_stage_converted_to_usd_keeps_its_codes_and_rate_with_fps_too(tmp_path):
    out = tmp_path / "lbs.usda"
    assert run_fk("convert", LBS, "--fps", "12", "-o", out, "-q").returncode == 0
    written = fkcore.load(out)
    assert written.times_per_second == 24.0
    assert list(written.animations[0].tracks[0].times) == list(np.arange(1.0, 31.0, 2.0)) + [30.0]


def glb_duration(path) -> float:
    return fkcore.load(path).animations[0].duration


SMALL_BVH = """HIERARCHY
ROOT hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT knee
  {
    OFFSET 0 -1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -1 0
    }
  }
}
MOTION
Frames: 5
Frame Time: 0.1
""" + "".join(f"0 0 0 0 0 0 {10 * k} 0 0\n" for k in range(5))


def test_animated_meshes_last_as_long_as_their_source(tmp_path):
    # A BVH's motion at its Frame Time (it was written at 30 a second), and
    # its frames picked a second apart, a second apart.
    bvh = tmp_path / "small.bvh"
    bvh.write_text(SMALL_BVH)
    whole = tmp_path / "whole.glb"
    assert run_fk("mesh", bvh, "--animate", "-o", whole, "-q").returncode == 0
    assert glb_duration(whole) == pytest.approx(0.4, abs=1e-6)
    picked = tmp_path / "picked.glb"
    assert run_fk("mesh", CMU, "--frames", "0:2", "--animate", "-o", picked, "-q").returncode == 0
    assert glb_duration(picked) == pytest.approx(2.0, abs=1e-6)


def test_fps_given_is_the_rate_written(tmp_path):
    out = tmp_path / "lbs.glb"
    assert run_fk("convert", LBS, "--fps", "12", "-o", out, "-q").returncode == 0
    # 16 frames (codes 1, 3, ..., 29 and the end, 30) at 12 a second
    assert glb_duration(out) == pytest.approx(15 / 12, abs=1e-6)


def test_a_stages_frames_are_labelled_by_time_code(monkeypatch, tmp_path):
    from fk_cli import plot as plot_command

    seen = []
    real = plot_command._time_labels
    monkeypatch.setattr(plot_command, "_time_labels", lambda *a: seen.append(real(*a)) or seen[-1])
    assert run_fk("plot", LBS, "--frames", "1:30:10", "-o", tmp_path / "a.png", "-q").returncode == 0
    assert seen == [["code 1", "code 11", "code 21"]]
    assert run_fk("plot", CMU, "--frames", "0:1:0.5", "-o", tmp_path / "b.png", "-q").returncode == 0
    assert seen[-1] == ["t = 0.0", "t = 0.5", "t = 1.0"]     # one column of decimals


def test_frames_picked_from_a_gltf_are_written_as_far_apart_as_they_were(tmp_path):
    man = SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
    out = tmp_path / "picked.glb"
    assert run_fk("convert", man, "--frames", "0:1.5:0.5", "-o", out, "-q").returncode == 0
    assert glb_duration(out) == pytest.approx(1.5, abs=1e-6)         # (written 1/30 s apart, it lasted 0.1 s)
    whole = tmp_path / "whole.glb"
    assert run_fk("convert", man, "-o", whole, "-q").returncode == 0   # every 30th of a second, as it was
    assert glb_duration(whole) == pytest.approx(fkcore.load(man).animations[0].duration, abs=1 / 30)


MAN = SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"


@pytest.mark.parametrize("command", ["pose", "plot", "mesh"])
@pytest.mark.parametrize("options, named", [(["--time", "1", "--frames", "0:1"], "--frames"),
                                            (["--time", "1", "--fps", "10"], "--fps"),
                                            (["--frames", "0:1", "--fps", "10"], "--fps")])
def test_two_choices_of_the_times_sampled_are_refused(tmp_path, command, options, named):
    # (each of them chooses the times: one of the two went unused without a word)
    out = tmp_path / {"pose": "t.csv", "plot": "p.png", "mesh": "m{frame}.ply"}[command]
    r = run_fk(command, MAN, *options, "-o", out)
    err = r.stderr.decode()
    assert r.returncode == 2 and err.count("\n") == 1 and err.startswith(f"fk: error: {named}: "), err
    assert list(tmp_path.iterdir()) == []


def test_fps_beside_chosen_times_is_the_rate_an_animation_is_written_at(tmp_path):
    out = tmp_path / "picked.glb"
    assert run_fk("convert", MAN, "--frames", "0:1:0.5", "--fps", "10", "-o", out, "-q").returncode == 0
    assert glb_duration(out) == pytest.approx(0.2, abs=1e-6)     # three frames, a tenth of a second apart


def test_a_list_of_times_starting_below_zero_is_given_with_an_equals_sign(tmp_path):
    r = run_fk("pose", MAN, "--time=-1,100", "-q")
    assert r.returncode == 0, r.stderr.decode()
    rows = r.stdout.decode().splitlines()[1:]
    assert sorted({row.split(",")[0] for row in rows}) == ["0", "1"]
