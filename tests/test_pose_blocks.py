"""fk pose into a file poses and writes a block of frames at a time
(fkcore.tables.write_posed): the same bytes as posing every frame at
once, errors naming the frame of the whole run, nothing left behind."""

import numpy as np
import pytest

from tests.conftest import SAMPLES, run_fk

HUMANOID = SAMPLES / "humanoid" / "humanoid.json"


def _angle_set(path, n_frames, seed=0):
    names = ["spine.0", "spine.1", "r_elbow", "chest.2", "l_shoulder.2", "root.4"]
    values = np.random.default_rng(seed).uniform(0, 30, size=(n_frames, len(names)))
    lines = [",".join(names)] + [",".join(repr(float(v)) for v in row) for row in values]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def small_blocks(monkeypatch):
    """Blocks of 100 humanoid frames (24 joints): a few thousand frames make many."""
    from fkcore import tables

    monkeypatch.setattr(tables, "BLOCK_JOINT_FRAMES", 2400)


@pytest.mark.parametrize("n_frames", [99, 700, 730, 765])       # one block; many; tails under and over 65
@pytest.mark.parametrize("name, options", [("t.csv", ()), ("t.tsv", ("--format", "tsv", "--columns", "quat,matrix")),
                                           ("t.jsonl", ("--format", "jsonl", "--joints", "l_hand,r_toe")),
                                           ("t.csv", ("--space", "local"))])
def test_blocks_write_what_one_pass_writes(tmp_path, small_blocks, n_frames, name, options):
    angles = _angle_set(tmp_path / "a.csv", n_frames)
    whole = run_fk("pose", HUMANOID, "-a", angles, *options)             # stdout: posed at once
    assert whole.returncode == 0, whole.stderr
    blocked = run_fk("pose", HUMANOID, "-a", angles, *options, "-o", tmp_path / name)
    assert blocked.returncode == 0, blocked.stderr
    assert (tmp_path / name).read_bytes() == whole.stdout


def test_blocks_in_bulk_write_what_one_pass_writes(tmp_path, monkeypatch):
    """Past BULK_ROWS the table goes to the bulk writer, whole or in blocks
    alike (the decision is the whole table's, not a block's)."""
    from fkcore import tables

    monkeypatch.setattr(tables, "BLOCK_JOINT_FRAMES", 24 * 3000)
    angles = _angle_set(tmp_path / "a.csv", 9000)
    whole = run_fk("pose", HUMANOID, "-a", angles)
    blocked = run_fk("pose", HUMANOID, "-a", angles, "-o", tmp_path / "t.csv")
    assert blocked.returncode == 0, blocked.stderr
    assert (tmp_path / "t.csv").read_bytes() == whole.stdout


def test_an_animation_in_blocks_writes_what_one_pass_writes(tmp_path, small_blocks):
    model = SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
    whole = run_fk("pose", model, "--fps", "400")
    blocked = run_fk("pose", model, "--fps", "400", "-o", tmp_path / "t.csv")
    assert blocked.returncode == 0, blocked.stderr
    assert whole.stdout.count(b"\n") > 10_000
    assert (tmp_path / "t.csv").read_bytes() == whole.stdout


def _far(tmp_path):
    """b lies at 1e308 (1 + cos a) along x: finite at a = 180, inf at a = 0
    (frame 437 of 700)."""
    far = tmp_path / "far.json"
    far.write_text('{"joints": [{"name": "root"}, {"name": "a", "parent": "root", "offset": [1e308, 0, 0],'
                   ' "rotate": "z"}, {"name": "b", "parent": "a", "offset": [1e308, 0, 0]}]}')
    angles = tmp_path / "a.csv"
    angles.write_text("a\n" + "".join("0\n" if f == 437 else "180\n" for f in range(700)))
    return far, angles


def test_an_overflow_in_a_later_block_names_its_frame_and_leaves_nothing(tmp_path, monkeypatch):
    from fkcore import tables

    monkeypatch.setattr(tables, "BLOCK_JOINT_FRAMES", 300)          # blocks of 100 frames of these 3 joints
    far, angles = _far(tmp_path)
    out = tmp_path / "t.csv"
    out.write_text("kept\n")
    r = run_fk("pose", far, "-a", angles, "-o", out)
    err = r.stderr.decode()
    assert r.returncode == 2, err
    assert "joint 'b': its world position is not finite in frame 437 " in err and err.count("\n") == 1, err
    assert out.read_text() == "kept\n"                        # the old file stands; no temporary left
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "far.json", "t.csv"]
    assert run_fk("pose", far, "-a", angles).stderr == r.stderr   # as posed whole


def test_an_overflow_in_a_later_part_of_split_frames_names_its_frame_in_the_whole_run(tmp_path):
    far, angles = _far(tmp_path)
    r = run_fk("pose", far, "-a", angles, "--split-frames", 100, "--jobs", 2, "-o", tmp_path / "t.csv")
    err = r.stderr.decode()
    assert r.returncode == 2, err
    assert "not finite in frame 437 " in err, err
    assert not (tmp_path / "t.csv").exists()
