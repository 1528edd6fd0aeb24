"""``{stem}`` in -o names one input's output as it names a batch's, so a
shell loop over files (``for f in *.json; do fk pose "$f" -o out/{stem}.csv``)
writes a file per input, not ``out/{stem}.csv`` over and over (found in a
fresh-clone walk-through: pose, plot and convert took it literally, mesh
refused it)."""

import pytest

from tests.conftest import SAMPLES, run_fk

ARM4 = SAMPLES / "arm4" / "arm4.json"


@pytest.mark.parametrize("command, suffix", [("pose", "csv"), ("plot", "png"), ("convert", "glb"),
                                             ("mesh", "ply")])
def test_one_input_fills_stem_in_the_output(tmp_path, command, suffix):
    r = run_fk(command, ARM4, "-o", tmp_path / "out" / f"{{stem}}.{suffix}", "-q")
    assert r.returncode == 0, r.stderr.decode()
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [f"arm4.{suffix}"]


def test_stem_and_frame_name_each_frame_of_one_input(tmp_path):
    r = run_fk("mesh", ARM4, "--set", "link1=30", "--time", "0,1", "-o", tmp_path / "{stem}_{frame}.ply", "-q")
    # (arm4 has no animation: --time is refused, naming the option, as without {stem})
    assert r.returncode == 2 and b"--time" in r.stderr
    angles = tmp_path / "two.angles.json"
    angles.write_text('{"frames": [{"link1": 0}, {"link1": 30}]}')
    r = run_fk("mesh", ARM4, "-a", angles, "-o", tmp_path / "{stem}_{frame}.ply", "-q")
    assert r.returncode == 0, r.stderr.decode()
    assert sorted(p.name for p in tmp_path.glob("*.ply")) == ["arm4_0.ply", "arm4_1.ply"]


def test_one_inputs_error_is_one_line(tmp_path):
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    r = run_fk("pose", broken, "-o", tmp_path / "{stem}.csv")
    assert r.returncode == 2
    lines = r.stderr.decode().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"fk: error: {broken}: ")
    assert list(tmp_path.iterdir()) == [broken]


@pytest.mark.parametrize("extra", [[SAMPLES / "planar2" / "planar2.json"], ["--jobs", "2"],
                                   ["-o", "out/{stem}.csv"]])
def test_explain_in_a_batch_is_refused_not_printed_as_rows(tmp_path, extra):
    r = run_fk("pose", ARM4, *extra, "--explain", "link1", cwd=tmp_path)
    assert r.returncode == 2 and r.stdout == b""
    lines = r.stderr.decode().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fk: error: --explain: prints one hierarchy's walk")
    assert list(tmp_path.iterdir()) == []


def test_stdin_has_no_stem(tmp_path):
    r = run_fk("pose", "-", "-o", tmp_path / "{stem}.csv", stdin=ARM4.read_bytes())
    assert r.returncode == 2 and b"stdin has no file name to put in {stem}" in r.stderr
    assert list(tmp_path.iterdir()) == []
