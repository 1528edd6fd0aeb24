"""fk diff and fk check: comparisons with tolerances, exit codes, the sample suite."""

import json
from xml.etree import ElementTree as ET

import pytest

from tests.conftest import SAMPLES, run_fk

ARM4_TABLE = SAMPLES / "arm4" / "arm4.expected.csv"


def shifted_table(tmp_path, delta, row=5, column=4, name="b.csv"):
    lines = ARM4_TABLE.read_text().splitlines()
    cells = lines[row].split(",")
    cells[column] = repr(float(cells[column]) + delta)
    lines[row] = ",".join(cells)
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path, cells[0], cells[1]


def test_equal_tables_exit_0(tmp_path):
    r = run_fk("diff", ARM4_TABLE, ARM4_TABLE)
    assert r.returncode == 0 and r.stdout.startswith(b"tables equal")


def test_different_tables_exit_1_and_name_the_worst(tmp_path):
    other, frame, joint = shifted_table(tmp_path, 0.25)
    r = run_fk("diff", ARM4_TABLE, other)
    assert r.returncode == 1
    text = r.stdout.decode()
    assert "1 of" in text and f"worst: frame {frame}, joint {joint!r}, z" in text
    r = run_fk("diff", ARM4_TABLE, other, "--atol", "0.3")
    assert r.returncode == 0
    doc = json.loads(run_fk("diff", ARM4_TABLE, other, "--json").stdout)
    assert doc["equal"] is False and doc["worst"][0]["joint"] == joint and doc["worst"][0]["error"] == pytest.approx(0.25)


def test_tables_in_other_formats_compare_with_csv(tmp_path):
    hierarchy, angles = SAMPLES / "planar2" / "planar2.json", SAMPLES / "planar2" / "planar2.angles.json"
    for ext in ("tsv", "json", "jsonl"):
        out = tmp_path / f"t.{ext}"
        assert run_fk("pose", hierarchy, "-a", angles, "-o", out, "-q").returncode == 0
        assert run_fk("diff", out, SAMPLES / "planar2" / "planar2.expected.csv", "--atol", "1e-12").returncode == 0


def test_missing_rows_differ(tmp_path):
    lines = ARM4_TABLE.read_text().splitlines()
    short = tmp_path / "short.csv"
    short.write_text("\n".join(lines[:-1]) + "\n")
    r = run_fk("diff", ARM4_TABLE, short)
    assert r.returncode == 1 and b"rows differ: 1 only in the first table" in r.stdout


def test_meshes_and_images(tmp_path):
    cesium = SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
    a, b = tmp_path / "a.ply", tmp_path / "b.ply"
    assert run_fk("mesh", cesium, "--time", "1", "-o", a, "-q").returncode == 0
    assert run_fk("mesh", cesium, "--time", "1.2", "-o", b, "-q").returncode == 0
    assert run_fk("diff", a, a).returncode == 0
    r = run_fk("diff", a, b)
    assert r.returncode == 1 and b"meshes differ" in r.stdout
    png = SAMPLES / "arm4" / "arm4.plot.png"
    other = tmp_path / "other.png"
    assert run_fk("plot", SAMPLES / "arm4" / "arm4.json", "--size", "480x360", "-o", other, "-q").returncode == 0
    assert run_fk("diff", png, png).returncode == 0
    r = run_fk("diff", png, other)
    assert r.returncode == 1 and b"images differ" in r.stdout
    assert run_fk("diff", png, other, "--fail-fraction", "1").returncode == 0


def test_bad_input_exit_2(tmp_path):
    assert run_fk("diff", ARM4_TABLE, tmp_path / "missing.csv").returncode == 2
    r = run_fk("diff", ARM4_TABLE, SAMPLES / "arm4" / "arm4.plot.png")
    assert r.returncode == 2 and b"nothing to compare" in r.stderr
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    assert run_fk("diff", ARM4_TABLE, bad).returncode == 2


def test_the_sample_suite_passes_and_writes_junit(tmp_path):
    junit = tmp_path / "report.xml"
    r = run_fk("check", SAMPLES / "check.toml", "--junit", junit)
    assert r.returncode == 0, r.stdout.decode()
    lines = r.stdout.decode().splitlines()
    assert lines[-1] == f"{len(lines) - 1} passed, 0 failed" and len(lines) - 1 >= 10
    suite = ET.parse(junit).getroot().find("testsuite")
    assert suite.get("tests") == str(len(lines) - 1) and suite.get("failures") == "0"
    # every sample folder is covered by the suite
    manifest = (SAMPLES / "check.toml").read_text()
    for name in ("arm4", "planar2", "humanoid", "SimpleSkin", "CesiumMan", "RiggedFigure", "testUsdSkelBakeSkinning",
                 "usdwg_RiggedFigure", "cmu_01_01", "bvhio_example", "urdf_tutorial", "kdl_parser_tests"):
        assert name in manifest


def test_a_failing_case_fails_and_update_rewrites_it(tmp_path):
    other, _, _ = shifted_table(tmp_path, 0.5, name="arm4.expected.csv")
    (tmp_path / "arm4.json").write_bytes((SAMPLES / "arm4" / "arm4.json").read_bytes())
    (tmp_path / "arm4.angles.csv").write_bytes((SAMPLES / "arm4" / "arm4.angles.csv").read_bytes())
    manifest = tmp_path / "m.toml"
    manifest.write_text('[[case]]\ncommand = "pose"\ninput = "arm4.json"\nargs = ["-a", "arm4.angles.csv"]\n'
                        'expected = "arm4.expected.csv"\n')
    r = run_fk("check", manifest)
    assert r.returncode == 1 and r.stdout.decode().splitlines()[-1] == "0 passed, 1 failed"
    assert r.stdout.startswith(b"FAIL    arm4.expected.csv: tables differ")
    r = run_fk("check", manifest, "--update")
    assert r.returncode == 0 and b"UPDATED" in r.stdout
    assert run_fk("check", manifest).returncode == 0
    assert run_fk("diff", other, ARM4_TABLE).returncode == 0


@pytest.mark.parametrize("text, message", [
    ("", "no [[case]] entries"),
    ('[[case]]\ncommand = "dance"\ninput = "a"\nexpected = "b.csv"\n', "command 'dance'"),
    ('[[case]]\ninput = "a"\nexpected = "b.csv"\n', "'command' is missing"),
    ('[[case]]\ncommand = "pose"\ninput = "a"\nexpected = "b.csv"\ncolour = 1\n', "unknown key colour"),
    ("[[case]\n", "not a valid manifest"),
])
def test_bad_manifests_exit_2(tmp_path, text, message):
    manifest = tmp_path / "m.toml"
    manifest.write_text(text)
    r = run_fk("check", manifest)
    assert r.returncode == 2 and message.encode() in r.stderr, r.stderr


def _batch_inputs(tmp_path, n=12, bad=True):
    folder = tmp_path / "in"
    folder.mkdir()
    files = []
    for i in range(n):
        src = [SAMPLES / "arm4" / "arm4.json", SAMPLES / "planar2" / "planar2.json",
               SAMPLES / "humanoid" / "humanoid.json"][i % 3]
        path = folder / f"h{i:02d}.json"
        path.write_bytes(src.read_bytes())
        files.append(path)
    if bad:
        broken = folder / "broken.json"
        broken.write_text('{"joints": [{"name": "a", "parent": "b"}]}')
        files.insert(5, broken)
    return files


def test_batch_writes_the_good_files_and_reports_the_bad(tmp_path):
    files = _batch_inputs(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    r = run_fk("pose", *files, "-o", out / "{stem}.csv", "-q")
    assert r.returncode == 2
    err = r.stderr.decode()
    assert "broken.json: joint 'a': unknown parent 'b'" in err and "fk: 1 of 13 files failed" in err
    assert sorted(p.name for p in out.iterdir()) == [f"h{i:02d}.csv" for i in range(12)]
    # an option that fails for some files names the file it failed for
    r = run_fk("pose", *files[:3], "--set", "link0=10", "-o", out / "{stem}.csv", "-q")
    assert r.returncode == 2 and f"fk: error: {files[1]}: --set: unknown joint 'link0'".encode() in r.stderr


def test_jobs_give_the_same_bytes_and_from_list_reads_paths(tmp_path):
    files = _batch_inputs(tmp_path, bad=False)
    one, two = tmp_path / "one", tmp_path / "two"
    one.mkdir()
    two.mkdir()
    listing = tmp_path / "list.txt"
    listing.write_text("\n".join(map(str, files[1:])) + "\n")
    assert run_fk("pose", files[0], "--from-list", listing, "--columns", "quat", "-o", one, "-q",
                  "--jobs", "1").returncode == 0
    assert run_fk("pose", files[0], "--from-list", listing, "--columns", "quat", "-o", two, "-q",
                  "--jobs", "2").returncode == 0
    names = sorted(p.name for p in one.iterdir())
    assert len(names) == 12 and names == sorted(p.name for p in two.iterdir())
    for name in names:
        assert (one / name).read_bytes() == (two / name).read_bytes()


def test_batch_needs_a_pattern_or_folder(tmp_path):
    files = _batch_inputs(tmp_path, n=2, bad=False)
    r = run_fk("pose", *files, "-o", tmp_path / "one.csv")
    assert r.returncode == 2 and b"need {stem} in the output" in r.stderr
    # one input writes the file named, --jobs or not (it was taken for a folder)
    r = run_fk("pose", files[0], "--jobs", "2", "-o", tmp_path / "one.csv", "-q")
    assert r.returncode == 0, r.stderr.decode()
    assert (tmp_path / "one.csv").read_bytes() == run_fk("pose", files[0]).stdout
    r = run_fk("pose", *files, "--jobs", "-1", "-o", tmp_path / "{stem}.csv")
    assert r.returncode == 2 and r.stderr == b"fk: error: --jobs: must be 0 (one per usable core) or more, got -1\n"


def test_glob_expands_in_the_tool(tmp_path):
    files = _batch_inputs(tmp_path, n=6, bad=False)
    out = tmp_path / "out"
    out.mkdir()
    r = run_fk("pose", "--glob", str(files[0].parent / "h0*.json"), "-o", out / "{stem}.csv", "-q")
    assert r.returncode == 0, r.stderr.decode()
    assert sorted(p.name for p in out.iterdir()) == [f"h{i:02d}.csv" for i in range(6)]
    r = run_fk("pose", "--glob", str(tmp_path / "nothing*.json"), "-o", out / "{stem}.csv")
    assert r.returncode == 2 and b"matches no file" in r.stderr
    assert run_fk("pose").returncode == 2


def test_batch_keeps_option_values_that_look_like_inputs(tmp_path):
    """Each file runs on a copy of the parsed options: an option's value that
    is also a batch input's path stays the option's value."""
    files = _batch_inputs(tmp_path, n=2, bad=False)
    angles = tmp_path / "one.angles.json"
    angles.write_text('{"frames": [{}, {}]}')
    r = run_fk("pose", files[0], "-a", angles, files[1], "--jobs", "2", "-q", "-o", tmp_path / "o" / "{stem}.csv")
    assert r.returncode == 0, r.stderr.decode()
    for path in files:
        table = (tmp_path / "o" / f"{path.stem}.csv").read_text().splitlines()
        assert {row.split(",")[0] for row in table[1:]} == {"0", "1"}        # both files got the 2 frames
