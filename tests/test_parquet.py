"""Parquet joint tables (fk pose -o t.parquet) and Parquet angle sets (-a
a.parquet): the CSV columns, typed, with the exact doubles; read back with
pyarrow (Apache Arrow's own reader)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from tests.conftest import SAMPLES, read_csv_table, run_fk
from tests.hostile import assert_refused, run_in_process, snapshot

ARM4 = SAMPLES / "arm4" / "arm4.json"
ARM4_ANGLES = SAMPLES / "arm4" / "arm4.angles.csv"
HUMANOID = SAMPLES / "humanoid" / "humanoid.json"
WALK = SAMPLES / "humanoid" / "walk.angles.json"
CESIUM = SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"


def _csv_and_parquet(tmp_path, *args):
    csv = run_fk("pose", *args, "-o", tmp_path / "t.csv", "-q")
    par = run_fk("pose", *args, "-o", tmp_path / "t.parquet", "-q")
    assert csv.returncode == 0 and par.returncode == 0, (csv.stderr, par.stderr)
    return read_csv_table((tmp_path / "t.csv").read_bytes()), pq.read_table(tmp_path / "t.parquet")


@pytest.mark.parametrize("args", [
    (HUMANOID, "-a", WALK, "--columns", "parent,quat,matrix"),
    (CESIUM, "--fps", "4"),
    (ARM4, "-a", ARM4_ANGLES, "--joints", "tip2,link1", "--space", "local"),
], ids=["humanoid-columns", "gltf-times-node", "arm4-subset-local"])
def test_a_parquet_table_holds_the_csv_tables_columns_typed_and_exact(tmp_path, args):
    (header, rows), table = _csv_and_parquet(tmp_path, *args)
    assert table.schema.names == header
    assert table.num_rows == len(rows)
    for c, name in enumerate(header):
        column = table.column(name)
        cells = [r[c] for r in rows]
        if name in ("frame", "node"):
            assert pa.types.is_int64(column.type)
            assert column.to_pylist() == [int(v) for v in cells]
        elif name in ("joint", "parent", "short_name"):
            assert pa.types.is_string(column.type)
            assert column.to_pylist() == [v if v != "" else None for v in cells]
        else:
            assert pa.types.is_float64(column.type)
            # CSV holds the shortest text that reads back as the same double: equal, not close
            assert np.array_equal(column.to_numpy(), np.array([float(v) for v in cells])), name


def test_a_parquet_table_is_the_same_bytes_each_time(tmp_path):
    for name in ("a.parquet", "b.parquet"):
        assert run_fk("pose", HUMANOID, "-a", WALK, "-o", tmp_path / name, "-q").returncode == 0
    assert (tmp_path / "a.parquet").read_bytes() == (tmp_path / "b.parquet").read_bytes()
    r = run_fk("pose", HUMANOID, "-a", WALK, "--format", "parquet", "-o", "-")      # stdout, not a terminal
    assert r.returncode == 0 and r.stdout == (tmp_path / "a.parquet").read_bytes()


def _angle_set_as_parquet(tmp_path, name="a.parquet", edit=None):
    header, rows = read_csv_table(ARM4_ANGLES.read_bytes())
    columns = {h: [float(r[c]) for r in rows] for c, h in enumerate(header)}
    columns["frame"] = [int(v) for v in columns["frame"]] if "frame" in columns else None
    columns = {k: v for k, v in columns.items() if v is not None}
    table = pa.table(columns)
    if edit:
        table = edit(table)
    path = tmp_path / name
    pq.write_table(table, path)
    return path


def test_a_parquet_angle_set_poses_as_its_csv_does(tmp_path):
    path = _angle_set_as_parquet(tmp_path)
    from_csv = run_fk("pose", ARM4, "-a", ARM4_ANGLES)
    from_parquet = run_fk("pose", ARM4, "-a", path)
    assert from_parquet.returncode == 0, from_parquet.stderr
    assert from_parquet.stdout == from_csv.stdout
    rad = run_fk("pose", ARM4, "-a", path, "--angle-unit", "rad")
    assert rad.returncode == 0 and rad.stdout != from_csv.stdout      # the unit is honoured


@pytest.mark.parametrize("case, edit, names", [
    ("text-column", lambda t: t.set_column(t.schema.get_field_index("link1"), "link1", pa.array(["x"] * t.num_rows)),
     ["column 'link1'", "not numbers"]),
    ("missing-value", lambda t: t.set_column(t.schema.get_field_index("link1"), "link1",
                                             pa.array([None] + [1.0] * (t.num_rows - 1), pa.float64())),
     ["row 1", "column 'link1'", "no value"]),
    ("unknown-joint", lambda t: t.append_column("elbow", pa.array([1.0] * t.num_rows)), ["elbow"]),
    ("nan", lambda t: t.set_column(t.schema.get_field_index("link1"), "link1",
                                   pa.array([float("nan")] * t.num_rows)), ["link1", "not finite"]),
])
def test_a_bad_parquet_angle_set_is_one_clean_refusal(tmp_path, case, edit, names):
    path = _angle_set_as_parquet(tmp_path, edit=edit)
    before = snapshot(tmp_path)
    assert_refused(run_in_process("pose", ARM4, "-a", path, "-o", tmp_path / "out.csv"), str(path), *names)
    assert snapshot(tmp_path) == before


def test_a_parquet_angle_set_over_the_frame_limit_is_refused_from_its_footer(tmp_path):
    path = _angle_set_as_parquet(tmp_path)
    n = pq.ParquetFile(path).metadata.num_rows
    assert_refused(run_in_process("pose", ARM4, "-a", path, "--max-frames", str(n - 1)), str(path), "--max-frames")


def test_a_truncated_parquet_file_is_refused(tmp_path):
    path = _angle_set_as_parquet(tmp_path)
    cut = tmp_path / "cut.parquet"
    cut.write_bytes(path.read_bytes()[:-40])
    assert_refused(run_in_process("pose", ARM4, "-a", cut), str(cut), "Parquet")


def test_parquet_tables_refuse_text_only_options_and_stdout_batches(tmp_path):
    assert_refused(run_in_process("pose", ARM4, "-o", tmp_path / "t.parquet", "--precision", "5"), "--precision")
    assert not (tmp_path / "t.parquet").exists()
    assert_refused(run_in_process("pose", ARM4, HUMANOID, "--format", "parquet"), "Parquet", "{stem}")
    ok = run_in_process("pose", ARM4, HUMANOID, "-o", str(tmp_path) + "/{stem}.parquet", "-q")
    assert ok.code == 0, ok.stderr
    assert pq.read_table(tmp_path / "humanoid.parquet").num_rows == 24


def test_a_parquet_angle_set_on_stdin_is_refused_as_such(tmp_path):
    path = tmp_path / "a.parquet"
    pq.write_table(pa.table({"link0": [1.0, 2.0]}), path)
    r = run_fk("pose", ARM4, "-a", "-", stdin=path.read_bytes())
    assert r.returncode == 2 and r.stdout == b""
    assert r.stderr.decode() == ("fk: error: <stdin>: a Parquet angle set is read from a file (-a FILE.parquet), "
                                 "not streamed from stdin\n")
