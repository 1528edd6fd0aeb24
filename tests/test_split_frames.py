"""--split-frames N: fk pose of one long input in tasks of N frames (local
workers or Dask), joined into one table with the same bytes as one run."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import SAMPLES, run_fk
from tests.hostile import assert_refused, run_in_process

ARM4 = SAMPLES / "arm4" / "arm4.json"
CESIUM = SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"


def _angles(folder, n_frames):
    """``n_frames`` frames of random arm4 angles, as a wide CSV angle set."""
    path = folder / f"angles{n_frames}.csv"
    values = np.random.default_rng(7).uniform(-170, 170, (n_frames, 4))
    lines = ["frame,link0,link1,link2,link3"] + [f"{f},{a:.4f},{b:.4f},{c:.4f},{d:.4f}"
                                                  for f, (a, b, c, d) in enumerate(values)]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def long_angles(tmp_path_factory):
    return _angles(tmp_path_factory.mktemp("long"), 100_000)


@pytest.fixture(scope="module")
def angles(tmp_path_factory):
    return _angles(tmp_path_factory.mktemp("some"), 5_000)


def test_a_split_100000_frame_table_is_the_same_bytes_as_one_run(tmp_path, long_angles):
    whole, split = tmp_path / "whole.csv", tmp_path / "split.csv"
    assert run_fk("pose", ARM4, "-a", long_angles, "-o", whole, "-q").returncode == 0
    r = run_fk("pose", ARM4, "-a", long_angles, "--split-frames", 25_000, "--jobs", 2, "-o", split)
    assert r.returncode == 0, r.stderr
    assert split.read_bytes() == whole.read_bytes()
    assert "100,000 frames in 4 parts" in r.stderr.decode()


@pytest.mark.parametrize("fmt, size", [("parquet", 1_500), ("jsonl", 1_666), ("tsv", 7)])
def test_a_split_table_is_the_same_bytes_as_one_run(tmp_path, angles, fmt, size):
    long_angles = angles
    whole, split = tmp_path / f"whole.{fmt}", tmp_path / f"split.{fmt}"
    assert run_fk("pose", ARM4, "-a", long_angles, "-o", whole, "-q").returncode == 0
    r = run_fk("pose", ARM4, "-a", long_angles, "--split-frames", size, "--jobs", 2, "-o", split)
    assert r.returncode == 0, r.stderr
    assert split.read_bytes() == whole.read_bytes()


def test_a_split_animation_to_stdout_is_the_same_bytes(tmp_path):
    whole = run_fk("pose", CESIUM, "--fps", 2000)
    split = run_fk("pose", CESIUM, "--fps", 2000, "--split-frames", 1000, "--jobs", 2)
    assert split.returncode == 0, split.stderr
    assert split.stdout == whole.stdout and whole.stdout.count(b"\n") > 80_000


def test_a_split_runs_on_dask_workers_too(tmp_path, angles):
    whole = run_fk("pose", ARM4, "-a", angles)
    split = run_fk("pose", ARM4, "-a", angles, "--split-frames", 2_000, "--executor", "dask", "--jobs", 2)
    assert split.returncode == 0, split.stderr
    assert split.stdout == whole.stdout


@pytest.mark.parametrize("args, names", [
    (["pose", ARM4, "--split-frames", "10", "--format", "json"], ["--split-frames", "json"]),
    (["pose", ARM4, ARM4, "--split-frames", "10", "-o", "x/{stem}.csv"], ["--split-frames", "one long input"]),
    (["pose", ARM4, "-a", "-", "--split-frames", "10"], ["--split-frames"]),
    (["info", ARM4, "--split-frames", "10"], ["--split-frames", "fk pose"]),
    (["pose", ARM4, "--split-frames", "0"], ["--split-frames", "at least 1"]),
])
def test_what_cannot_be_split_is_refused(tmp_path, args, names):
    assert_refused(run_in_process(*args, cwd=tmp_path), *names)
