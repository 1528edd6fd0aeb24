"""Batches to stdout: one table with a leading file column, one JSON array or
JSON Lines, rows in input order whatever --jobs is."""

from __future__ import annotations

import csv
import io
import json

import pytest

from tests.conftest import SAMPLES, run_fk

ARM = SAMPLES / "arm4" / "arm4.json"
PLANAR = SAMPLES / "planar2" / "planar2.json"
SKIN = SAMPLES / "gltf" / "SimpleSkin" / "glTF-Embedded" / "SimpleSkin.gltf"


def rows_of(data: bytes, delimiter=","):
    return list(csv.reader(io.StringIO(data.decode()), delimiter=delimiter))


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_a_batch_to_stdout_is_one_table_with_a_file_column(jobs):
    batch = run_fk("pose", ARM, PLANAR, "--jobs", jobs)
    assert batch.returncode == 0, batch.stderr.decode()
    rows = rows_of(batch.stdout)
    assert rows[0] == ["file", "frame", "joint", "x", "y", "z"]
    expected = []
    for path in (ARM, PLANAR):
        single = rows_of(run_fk("pose", path).stdout)
        expected += [[str(path), *row] for row in single[1:]]
    assert rows[1:] == expected


def test_the_same_bytes_whatever_jobs_is():
    files = [ARM, PLANAR, SKIN, ARM.parent.parent / "humanoid" / "humanoid.json"]
    one = run_fk("pose", *files, "--jobs", "1", "--columns", "quat")
    two = run_fk("pose", *files, "--jobs", "3", "--columns", "quat")
    assert one.returncode == two.returncode == 0
    assert one.stdout == two.stdout and len(one.stdout) > 1000


def test_files_with_other_columns_join_on_the_union_of_columns():
    batch = run_fk("pose", ARM, SKIN, "--format", "tsv")
    rows = rows_of(batch.stdout, "\t")
    assert rows[0] == ["file", "frame", "joint", "x", "y", "z", "node"]
    arm_rows = [r for r in rows[1:] if r[0] == str(ARM)]
    skin_rows = [r for r in rows[1:] if r[0] == str(SKIN)]
    assert arm_rows and skin_rows and all(r[-1] == "" for r in arm_rows)
    assert all(r[-1].isdigit() for r in skin_rows)
    assert [r[0] for r in rows[1:]] == [str(ARM)] * len(arm_rows) + [str(SKIN)] * len(skin_rows)


def test_json_lines_rows_carry_their_file():
    batch = run_fk("pose", ARM, PLANAR, "--format", "jsonl")
    rows = [json.loads(line) for line in batch.stdout.splitlines()]
    assert [r["file"] for r in rows] == [str(ARM)] * 6 + [str(PLANAR)] * 3
    assert list(rows[0]) == ["file", "frame", "joint", "x", "y", "z"]


@pytest.mark.parametrize("argv", [["pose", "--format", "json"], ["info", "--json"]])
def test_json_documents_become_one_array(argv):
    batch = run_fk(argv[0], ARM, PLANAR, *argv[1:])
    assert batch.returncode == 0, batch.stderr.decode()
    documents = json.loads(batch.stdout)
    assert [d["file"] for d in documents] == [str(ARM), str(PLANAR)]
    single = json.loads(run_fk(argv[0], PLANAR, *argv[1:]).stdout)
    assert {k: v for k, v in documents[1].items() if k != "file"} == single


def test_a_failed_file_is_reported_and_the_others_still_written(tmp_path):
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    batch = run_fk("pose", ARM, broken, PLANAR)
    assert batch.returncode == 2
    assert {r[0] for r in rows_of(batch.stdout)[1:]} == {str(ARM), str(PLANAR)}
    err = batch.stderr.decode().splitlines()
    assert err[0].startswith(f"fk: error: {broken}:") and err[-1] == "fk: 1 of 3 files failed"
