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
