"""``fk check --junit OUT``: the report is never written over a file the
suite reads (its manifest, a case's input, angle set or expected file), and
that is refused before any case runs, not after the whole suite."""

from __future__ import annotations

import shutil

import pytest

from tests.conftest import SAMPLES
from tests.hostile import assert_refused, run_in_process, snapshot


@pytest.fixture
def suite(tmp_path):
    for name in ("arm4", "planar2"):
        shutil.copytree(SAMPLES / name, tmp_path / name)
    manifest = tmp_path / "suite.toml"
    manifest.write_text('[[case]]\ncommand = "pose"\ninput = "arm4/arm4.json"\nargs = ["-a", "arm4/arm4.angles.csv"]\n'
                        'expected = "arm4/arm4.expected.csv"\n\n'
                        '[[case]]\ncommand = "pose"\ninput = "planar2/planar2.json"\n'
                        'args = ["-a", "planar2/planar2.angles.json"]\nexpected = "planar2/planar2.expected.csv"\n')
    return manifest


@pytest.mark.parametrize("target", ["suite.toml", "arm4/arm4.json", "planar2/planar2.angles.json",
                                    "planar2/planar2.expected.csv"])
def test_the_report_over_a_file_of_the_suite_is_refused_before_any_case_runs(suite, target, monkeypatch):
    from fk_cli import running

    ran = []
    original = running.run_command
    monkeypatch.setattr(running, "run_command", lambda run, *a, **k: ran.append(run.__module__) or original(run, *a, **k))
    folder = suite.parent
    before = snapshot(folder)
    assert_refused(run_in_process("check", suite, "--junit", folder / target), target.rsplit("/", 1)[-1])
    assert ran == ["fk_cli.check"]            # fk check alone: no case ran (and nothing was printed)
    assert snapshot(folder) == before


def test_a_report_beside_the_suite_is_written(suite):
    report = suite.parent / "report.xml"
    done = run_in_process("check", suite, "--junit", report)
    assert done.code == 0, done.stderr
    assert done.stdout.decode().splitlines()[-1] == "2 passed, 0 failed"
    assert report.read_text().count("<testcase ") == 2


def test_update_never_replaces_a_file_another_case_read(tmp_path):
    """Case "part" poses a hierarchy whose link mesh is part.obj (a file
    the manifest does not name); case "obj" expects its own mesh in
    part.obj. --update rewrote part.obj, the first case's input, with the
    second's output; now it is refused and the file is left as it was."""
    import json

    (tmp_path / "part.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "linked.json").write_text(json.dumps({"joints": [
        {"name": "root", "rotate": "y", "geometry": {"shape": "mesh", "file": "part.obj"}}]}))
    shutil.copy(SAMPLES / "arm4" / "arm4.json", tmp_path / "arm4.json")
    manifest = tmp_path / "suite.toml"
    manifest.write_text('[[case]]\nname = "part"\ncommand = "mesh"\ninput = "linked.json"\nexpected = "linked.obj"\n\n'
                        '[[case]]\nname = "obj"\ncommand = "mesh"\ninput = "arm4.json"\nexpected = "part.obj"\n')
    from tests.conftest import run_fk

    assert run_fk("mesh", tmp_path / "linked.json", "-o", tmp_path / "linked.obj").returncode == 0
    before = (tmp_path / "part.obj").read_bytes()
    done = run_in_process("check", manifest, "--update")
    assert done.code == 2
    assert "part.obj" in done.stderr.decode() and "Traceback" not in done.stderr.decode()
    assert (tmp_path / "part.obj").read_bytes() == before
