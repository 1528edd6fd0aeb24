"""Joint tables for fk diff and fk check, read by column: the general
reader's batches and Arrow's bulk reader give the same tables, numbers to
the bit, and the same first error in the file's order whatever batch it
falls in; a large table takes memory about its own size, not thirty times it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fkcore import limits
from fkcore.compare import compare, tables
from fkcore.errors import InputError
from tests.conftest import SAMPLES, run_fk
from tests.hostile import assert_refused, run_in_process, run_subprocess

HEADER = "frame,joint,x,y,z,parent\n"


def _rows(n_frames: int, joints=("root", "arm", "hand")) -> list[str]:
    rows = []
    for f in range(n_frames):
        for k, j in enumerate(joints):
            rows.append(f"{f},{j},{f * 0.1 + k},{-k / 3},{1e-7 * f},{joints[k - 1] if k else ''}\n")
    return rows


def _read(path, monkeypatch, bulk: bool, batch: int = 2):
    """The table as the bulk reader (Arrow, from any size) or the general
    reader (in batches of ``batch`` rows) reads it."""
    monkeypatch.setattr(tables, "ARROW_TABLE_BYTES", 0 if bulk else 1 << 62)
    monkeypatch.setattr(tables, "BATCH_ROWS", batch)
    return tables.read_table(path)


def _as_rows(table) -> dict:
    return {(int(f), table.names[c]): tuple((table.values[k][i].item() if isinstance(table.values[k], np.ndarray)
                                             else table.values[k][i]) for k in table.columns)
            for i, (f, c) in enumerate(zip(table.frames, table.codes))}


def _same(a: dict, b: dict) -> bool:
    """Equal rows, numbers to the bit (a NaN equal to a NaN here)."""
    def key(v):
        return ("nan",) if isinstance(v, float) and math.isnan(v) else (v, math.copysign(1, v)) \
            if isinstance(v, float) else (v,)
    return a.keys() == b.keys() and all(list(map(key, a[k])) == list(map(key, b[k])) for k in a)


def test_both_readers_give_fk_poses_table(tmp_path, monkeypatch):
    out = tmp_path / "h.csv"
    angles = SAMPLES / "humanoid" / "humanoid.angles.json"
    assert run_fk("pose", SAMPLES / "humanoid" / "humanoid.json", "-a", angles, "--columns", "parent,quat",
                  "-o", out).returncode == 0
    general = _read(out, monkeypatch, bulk=False, batch=7)
    bulk = _read(out, monkeypatch, bulk=True)
    assert len(general) == len(bulk) > 20
    assert _same(_as_rows(general), _as_rows(bulk))
    # the values are the text's own: float() of each cell
    lines = out.read_text().splitlines()[1:]
    first = lines[0].split(",")
    assert _as_rows(bulk)[(int(first[0]), first[1])][:3] == (float(first[2]), float(first[3]), float(first[4]))


CELL = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.from_regex(r"\A[+-]?[0-9_]{0,4}(\.[0-9]{0,3})?([eE][+-]?[0-9]{1,3})?\Z"),
    st.sampled_from(["inf", "-inf", "nan", "NaN", "Infinity", " 1", "1 ", "", "0x10", "1e", ".", "+.5", "-0",
                     "1_000", "\u0663", "\u00a01"]),
)


@given(st.lists(st.tuples(st.integers(-3, 3).map(str) | st.sampled_from(["1.0", "+2", " 3", "9" * 20, "x"]),
                          st.sampled_from(["a", "b", "c ", "é"]), CELL), min_size=1, max_size=12))
@settings(max_examples=200, deadline=None)
def test_both_readers_agree_on_any_table(tmp_path_factory, rows):
    """Whatever the cells, Arrow's reader gives the general reader's table
    or stands aside (then the general reader reads it): the same table, or
    the same error."""
    path = tmp_path_factory.mktemp("t") / "t.csv"
    path.write_text("frame,joint,x,note\n" + "".join(f"{f},{j},{x},{x}\n" for f, j, x in rows))
    outcomes = []
    for bulk in (False, True):
        with pytest.MonkeyPatch.context() as mp:
            try:
                outcomes.append(("table", _as_rows(_read(path, mp, bulk))))
            except InputError as err:
                outcomes.append(("error", str(err)))
    (kind_a, a), (kind_b, b) = outcomes
    assert kind_a == kind_b
    assert _same(a, b) if kind_a == "table" else a == b


# -- the first error in the file's order, whatever batch it is in --------------------------------------------

BODY = _rows(4)          # rows 2-13 of the file


def _with(changes: dict[int, str]) -> str:
    """The table with rows (file rows, 2 = the first after the header) replaced."""
    body = list(BODY)
    for row, text in changes.items():
        body[row - 2] = text
    return HEADER + "".join(body)


@pytest.mark.parametrize("changes, expected", [
    ({7: "1,root,0,0,0,\n", 11: "3,arm,abc,0,0,root\n"},          # a repeat before a bad cell
     "row 7: frame 1, joint 'root' is in the table twice (first at row 5)"),
    ({4: "0,hand,abc,0,0,arm\n", 9: "0,root,0,0,0,\n"},           # a bad cell before a repeat
     "row 4: column 'x' holds 'abc', not a number"),
    ({6: "0,hand,zz,0,0,arm\n"},                                  # a repeat with a bad cell: the repeat
     "row 6: frame 0, joint 'hand' is in the table twice (first at row 4)"),
    ({6: "1.5,hand,0,0,0,arm\n", 9: "0,root,0,0,0,\n"},           # a bad frame before a repeat
     "row 6: frame '1.5' is not a whole number"),
    ({5: "1,root,abc,0,0,\n", 10: "3,root,0,0\n"},                # a bad cell before a ragged row
     "row 5: column 'x' holds 'abc', not a number"),
    ({10: "3,root,0,0\n"}, "row 10 has 4 fields, the header 6"),
    ({3: "0,arm,0,0,0,root\n\n\n"},                               # blank lines count as lines, not rows
     None),
    ({12: "99999999999999999999,arm,0,0,0,root\n"},
     "row 12: frame 99999999999999999999 is beyond what fk compares (a 64-bit integer)"),
])
@pytest.mark.parametrize("batch", [1, 2, 3, 5, 100])
def test_the_first_error_in_the_file_is_named_whatever_batch_holds_it(tmp_path, monkeypatch, changes, expected,
                                                                      batch):
    path = tmp_path / "t.csv"
    path.write_text(_with(changes))
    for bulk in (False, True):
        if expected is None:
            assert len(_read(path, monkeypatch, bulk, batch)) == 12
            continue
        with pytest.raises(InputError) as err:
            _read(path, monkeypatch, bulk, batch)
        assert (err.value.source, err.value.message) == (str(path), expected)


def test_blank_lines_keep_the_rows_line_numbers(tmp_path, monkeypatch):
    path = tmp_path / "t.csv"
    path.write_text(HEADER + "\n" + BODY[0] + "\n\n" + BODY[1] + BODY[0])
    for bulk in (False, True):
        with pytest.raises(InputError) as err:
            _read(path, monkeypatch, bulk)
        assert err.value.message == "row 7: frame 0, joint 'root' is in the table twice (first at row 3)"


@pytest.mark.parametrize("layout", ["jsonl", "json"])
def test_json_tables_name_their_first_error_across_batches(tmp_path, monkeypatch, layout):
    import json

    if layout == "jsonl":
        lines = [json.dumps({"frame": f, "joint": j, "x": 0.5, "y": 0, "z": 0}) for f in range(3) for j in "ab"]
        lines[4] = json.dumps({"frame": 0, "joint": "a", "x": 0.5, "y": 0, "z": 0})
        lines[5] = json.dumps({"frame": 9, "joint": "a", "x": "no", "y": 0, "z": 0})
        text, expected = "\n".join(lines) + "\n", "line 5: frame 0, joint 'a' is in the table twice (first at line 1)"
    else:
        frames = [{"frame": f, "positions": [[0, 0, 0], [1, 1, 1]]} for f in range(3)]
        frames[2]["positions"][1][2] = 1e400
        text = json.dumps({"joints": ["a", "b"], "frames": frames}).replace("Infinity", "1e400")
        expected = ("frames[2] joint 1: column 'z' holds a number too large for a double (it overflows to infinity; "
                    "JSON has no infinity)")
    path = tmp_path / f"t.{layout}"
    path.write_text(text)
    monkeypatch.setattr(tables, "BATCH_ROWS", 2)
    with pytest.raises(InputError) as err:
        tables.read_table(path)
    assert err.value.message == expected


@pytest.mark.parametrize("bulk", [False, True])
def test_the_cell_limit_is_met_at_the_row_that_goes_over(tmp_path, monkeypatch, bulk):
    path = tmp_path / "t.csv"
    path.write_text(HEADER + "".join(BODY))
    monkeypatch.setattr(limits.LIMITS, "elements", 6 * 5 - 1)       # 6 cells a row: the fifth row goes over
    with pytest.raises(InputError) as err:
        _read(path, monkeypatch, bulk)
    assert err.value.message == "table cells: 30 is over fk's limit of 29 (--max-elements raises it)"


# -- comparing ----------------------------------------------------------------------------------------------

def test_rows_only_in_one_table_are_counted_and_the_first_named(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text(HEADER + "".join(BODY))
    b.write_text(HEADER + "".join(BODY[:6] + ["2,zed,0,0,0,\n", "1,aa,0,0,0,\n"] + BODY[7:]))
    result = compare(a, b)
    assert result.summary == ("rows differ: 1 only in the first table, 2 only in the second "
                              "(e.g. frame 2, joint 'root' in the first)")
    # the first in (frame, joint) order, not the file's: frame 1's "aa"
    result = compare(b, a)
    assert result.summary.endswith("(e.g. frame 1, joint 'aa' in the first)")


def test_the_worst_differences_are_ranked_in_frame_and_joint_order(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text(HEADER + "".join(BODY))
    shifted = [r.replace(",arm,", ",arm,").split(",") for r in BODY]
    for r in shifted:
        if r[1] in ("arm", "hand"):
            r[3] = repr(float(r[3]) + 0.25)                     # y off by 0.25 on two joints a frame
    b.write_text(HEADER + "".join(",".join(r) for r in shifted))
    result = compare(a, b, worst=3)
    assert not result.equal
    assert [(w["frame"], w["joint"], w["column"]) for w in result.worst] == [(0, "arm", "y"), (0, "hand", "y"),
                                                                            (1, "arm", "y")]
    assert result.summary.startswith("tables differ: 8 of 36 values beyond atol")


def test_text_columns_that_differ_are_counted_and_the_first_named(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text(HEADER + "".join(BODY))
    b.write_text(HEADER + "".join(r.replace(",root\n", ",ROOT\n") for r in BODY))
    result = compare(a, b)
    assert result.summary == ("tables differ: 0 of 36 values beyond atol 1e-09, rtol 1e-09, 4 text cells differ; "
                              "first: frame 0, joint 'arm', parent: 'root' vs 'ROOT'")


def test_a_large_diff_takes_memory_about_its_tables_size(tmp_path):
    """20,000 frames of a 24-joint chain (480,000 rows, 24 MB of CSV): the
    rows as dicts took some 700 MB for the two tables."""
    import json

    names = [f"j{k}" for k in range(24)]
    hierarchy = tmp_path / "chain.json"
    hierarchy.write_text(json.dumps({"joints": [{"name": n, "parent": names[k - 1] if k else None,
                                                 "offset": [0, 0, 1], "rotate": "x"} for k, n in enumerate(names)]}))
    rng = np.random.default_rng(3)
    angles = tmp_path / "a.csv"
    angles.write_text("frame," + ",".join(names) + "\n" + "".join(
        f"{f}," + ",".join(f"{v:.3f}" for v in row) + "\n" for f, row in enumerate(rng.uniform(-30, 30, (20_000, 24)))))
    table = tmp_path / "t.csv"
    assert run_fk("pose", hierarchy, "-a", angles, "-o", table).returncode == 0
    assert table.stat().st_size > 20e6
    done = run_subprocess("diff", table, table)
    assert done.code == 0, done.stderr
    assert b"480000 rows" in done.stdout
    assert done.max_rss_mib < 400, done.max_rss_mib     # numpy, pyarrow and both tables: some 150 MB


def test_a_broken_large_table_is_one_line(tmp_path):
    body = "".join(_rows(300_000 // 3 // 3))
    path = tmp_path / "t.csv"
    path.write_text(HEADER + body + "5,root,0,0\n")
    assert path.stat().st_size > tables.ARROW_TABLE_BYTES
    lines = len(body.splitlines()) + 2
    done = run_subprocess("diff", path, path)
    assert_refused(done, str(path), f"row {lines} has 4 fields, the header 6")


# -- Parquet ------------------------------------------------------------------------------------------------

def _humanoid(tmp_path, name, *columns):
    out = tmp_path / name
    args = ["--columns", ",".join(columns)] if columns else []
    assert run_fk("pose", SAMPLES / "humanoid" / "humanoid.json", "-a", SAMPLES / "humanoid" / "humanoid.angles.json",
                  *args, "-o", out).returncode == 0
    return out


def test_a_parquet_table_equals_the_same_table_as_csv_to_the_bit(tmp_path):
    parquet, text = _humanoid(tmp_path, "h.parquet", "parent", "quat"), _humanoid(tmp_path, "h.csv", "parent", "quat")
    assert compare(parquet, text, atol=0, rtol=0).summary == (
        "tables equal within atol 0, rtol 0: 96 rows, largest difference 0")
    assert compare(parquet, SAMPLES / "humanoid" / "humanoid.expected.csv", atol=0, rtol=0).equal


def test_a_parquet_table_that_differs_is_reported(tmp_path):
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    parquet = _humanoid(tmp_path, "h.parquet")
    table = pq.read_table(parquet)
    moved = table.set_column(table.schema.get_field_index("y"), "y", pc.add(table.column("y"), pa.scalar(0.5)))
    pq.write_table(moved, tmp_path / "moved.parquet")
    result = compare(parquet, tmp_path / "moved.parquet")
    assert not result.equal and result.summary.startswith("tables differ: 96 of 288 values beyond")


def _parquet(path, columns: dict):
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table(columns), path)
    return path


@pytest.mark.parametrize("columns, names", [
    ({"frame": [0.5], "joint": ["a"], "x": [0.0]}, ["column 'frame' holds double, not whole numbers"]),
    ({"frame": [0], "joint": [1], "x": [0.0]}, ["column 'joint' holds int64, not names"]),
    ({"frame": [0, 1], "joint": ["a", "a"], "x": [0.0, None]}, ["row 2, column 'x': no value"]),
    ({"frame": [0, 0], "joint": ["a", "a"], "x": [0.0, 1.0]},
     ["row 2: frame 0, joint 'a' is in the table twice (first at row 1)"]),
    ({"frame": [0], "name": ["a"], "x": [0.0]}, ["the header has no 'joint' column"]),
    ({"frame": [0], "joint": ["a"], "x": ["zero"]}, ["column 'x' holds string, not numbers"]),
])
def test_broken_parquet_tables_are_one_line(tmp_path, columns, names):
    bad = _parquet(tmp_path / "bad.parquet", columns)
    good = _parquet(tmp_path / "good.parquet", {"frame": [0], "joint": ["a"], "x": [0.0]})
    assert_refused(run_in_process("diff", good, bad), str(bad), *names)


def test_a_parquet_table_over_the_cell_limit_is_refused_from_its_footer(tmp_path, monkeypatch):
    path = _parquet(tmp_path / "t.parquet", {"frame": list(range(100)), "joint": ["a"] * 100, "x": [0.0] * 100})
    monkeypatch.setattr(limits.LIMITS, "elements", 299)
    read = []
    import pyarrow.parquet as pq

    original = pq.ParquetFile.read
    monkeypatch.setattr(pq.ParquetFile, "read", lambda self, *a, **k: read.append(1) or original(self, *a, **k))
    with pytest.raises(InputError) as err:
        tables.read_table(path)
    assert err.value.message == "table cells: 300 is over fk's limit of 299 (--max-elements raises it)"
    assert read == []


def test_a_truncated_parquet_table_is_one_line(tmp_path):
    parquet = _humanoid(tmp_path, "h.parquet")
    cut = tmp_path / "cut.parquet"
    cut.write_bytes(parquet.read_bytes()[:-40])
    assert_refused(run_in_process("diff", parquet, cut), str(cut), "not a readable Parquet file")
