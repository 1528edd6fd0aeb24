"""Hostile inputs found in the fifth hunt (fk diff / fk check's joint
tables, fk plot's drawing work, fk check --junit), each pinned here: fk
refuses them in one line (or reads them right), within its limits."""

from __future__ import annotations

import numpy as np
import pytest

from tests.hostile import assert_refused, run_in_process


def _parquet(path, columns: dict, **write):
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table(columns), path, **write)
    return path


# -- Parquet frames of uint64 past int64 ---------------------------------------------------------------------------

def test_a_uint64_parquet_frame_beyond_int64_is_refused_not_wrapped(tmp_path):
    """Frame 2**64 - 1 (uint64) was cast to int64 -1 and matched the other
    table's frame -1: the two compared equal. CSV refuses the same frame."""
    import pyarrow as pa

    wide = _parquet(tmp_path / "wide.parquet", {"frame": pa.array([2**64 - 1], pa.uint64()), "joint": ["a"],
                                                "x": [1.0]})
    (tmp_path / "minus.csv").write_text("frame,joint,x\n-1,a,1\n")
    assert_refused(run_in_process("diff", wide, tmp_path / "minus.csv"), str(wide),
                   "row 1: frame 18446744073709551615 is beyond what fk compares (a 64-bit integer)")


def test_uint64_parquet_frames_within_int64_are_read(tmp_path):
    import pyarrow as pa

    table = _parquet(tmp_path / "u.parquet", {"frame": pa.array([0, 2**63 - 1], pa.uint64()), "joint": ["a", "a"],
                                              "x": [1.0, 2.0]})
    (tmp_path / "t.csv").write_text("frame,joint,x\n0,a,1\n9223372036854775807,a,2\n")
    outcome = run_in_process("diff", table, tmp_path / "t.csv")
    assert outcome.code == 0, outcome.stderr


# -- Parquet text that a dictionary expands ------------------------------------------------------------------------

def _dictionary_bomb(path, rows: int, name_bytes: int):
    """``rows`` rows of one joint name of ``name_bytes`` bytes, dictionary
    encoded: the footer counts the name once, reading it expands it per row."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    joint = pa.DictionaryArray.from_arrays(pa.array(np.zeros(rows, np.int32)), pa.array(["j" * name_bytes]))
    table = pa.table({"frame": pa.array(np.arange(rows)), "joint": joint, "x": pa.array(np.zeros(rows))})
    pq.write_table(table, path, store_schema=False, compression="zstd")
    return path


def test_a_parquet_name_a_dictionary_repeats_is_counted_as_decoded(tmp_path):
    """A 1 MB file of one 4 kB joint name on 100,000 rows (400 MB once
    read) passed the footer's check of 16 MiB and was read whole; it is
    refused now before its text is expanded, in a fraction of the memory."""
    from tests.hostile import run_subprocess

    bomb = _dictionary_bomb(tmp_path / "bomb.parquet", 100_000, 4000)
    assert bomb.stat().st_size < 2 << 20
    outcome = run_subprocess("diff", bomb, bomb, "--max-input-mib", "16", memory_mib=4096)
    assert_refused(outcome, str(bomb), "MiB of Parquet columns once decoded", "--max-input-mib")
    assert outcome.max_rss_mib < 300, outcome.max_rss_mib


def test_a_parquet_name_a_dictionary_repeats_within_the_limit_is_read(tmp_path):
    bomb = _dictionary_bomb(tmp_path / "names.parquet", 1000, 100)
    outcome = run_in_process("diff", bomb, bomb)
    assert outcome.code == 0 and b"1000 rows" in outcome.stdout, outcome.stderr


@pytest.mark.parametrize("column, shown", [("struct", "struct<a: string>"), ("list", "list<element: string>")])
def test_a_nested_parquet_text_column_is_one_line(tmp_path, column, shown):
    import pyarrow as pa

    cell = {"a": "x"} if column == "struct" else ["x"]
    bad = _parquet(tmp_path / "nested.parquet", {"frame": [0], "joint": pa.array([cell]), "x": [1.0]})
    assert_refused(run_in_process("diff", bad, bad), str(bad), f"column 'joint' holds {shown}, not names")


# -- CSV tables the Arrow reader took another way ------------------------------------------------------------------

def _both_readers(path, monkeypatch):
    """The table as the general reader reads it and as the bulk reader
    (Arrow, from any size) does: (rows, first error) of each."""
    from fkcore.compare import tables
    from fkcore.errors import InputError

    outcomes = []
    for bulk in (False, True):
        monkeypatch.setattr(tables, "ARROW_TABLE_BYTES", 0 if bulk else 1 << 62)
        try:
            table = tables.read_table(path)
            outcomes.append(sorted(zip(table.frames.tolist(), table.codes.tolist(), table.values["x"].tolist())))
        except InputError as err:
            outcomes.append(err.message)
    return outcomes


def test_a_csv_header_ended_by_a_lone_cr_keeps_its_first_row(tmp_path, monkeypatch):
    """The csv module ends the header at a lone CR; Arrow's body began at the
    first newline, after row 0: a table over 2 MB lost its first row."""
    path = tmp_path / "cr.csv"
    path.write_bytes(b"frame,joint,x\r0,a,99\n1,a,1\n2,a,2\n")
    general, bulk = _both_readers(path, monkeypatch)
    assert general == [(0, 0, 99.0), (1, 0, 1.0), (2, 0, 2.0)]
    assert bulk == general


@pytest.mark.parametrize("frame, x", [("0x10", "1"), ("0XFFFFFFFFFFFFFFFF", "1"), ("3", "nan(1)")])
def test_a_cell_only_arrow_reads_as_a_number_is_refused_by_both_readers(tmp_path, monkeypatch, frame, x):
    """Arrow read frame 0x10 as 16 (0XFFFFFFFFFFFFFFFF as -1) and nan(1) as
    NaN, where the general reader refuses them: a table over 2 MB holding
    one was compared, the same table under 2 MB refused."""
    path = tmp_path / "t.csv"
    path.write_text(f"frame,joint,x\n1,a,1\n{frame},a,{x}\n")
    general, bulk = _both_readers(path, monkeypatch)
    assert isinstance(general, str) and general.startswith("row 3: "), general
    assert bulk == general


# -- JSON Lines rows holding a Unicode line separator --------------------------------------------------------------

@pytest.mark.parametrize("separator", ["\u2028", "\u2029", "\x85"])
def test_a_json_lines_name_holding_a_unicode_line_separator_is_one_row(tmp_path, separator):
    """JSON allows U+2028, U+2029 and U+0085 unescaped in a string, and
    str.splitlines split the row there: "not JSON: Unterminated string"."""
    name = f"a{separator}b"
    (tmp_path / "t.jsonl").write_text('{"frame": 0, "joint": "%s", "x": 1}\r\n{"frame": 1, "joint": "c", "x": 2}\r'
                                      '{"frame": 2, "joint": "c", "x": 3}\n' % name, encoding="utf-8")
    (tmp_path / "t.csv").write_text(f"frame,joint,x\n0,{name},1\n1,c,2\n2,c,3\n", encoding="utf-8")
    outcome = run_in_process("diff", tmp_path / "t.jsonl", tmp_path / "t.csv")
    assert outcome.code == 0 and b"3 rows" in outcome.stdout, outcome.stderr


@pytest.mark.parametrize("separator", ["\u2028", "\u2029", "\x85"])
def test_a_json_lines_angle_set_keyed_by_such_a_name_poses(tmp_path, separator):
    """The same in a JSON Lines angle set: its key (a joint's name) was cut."""
    import json

    name = f"a{separator}b"
    (tmp_path / "h.json").write_text(json.dumps({"joints": [{"name": name, "rotate": "z"},
                                                            {"name": "tip", "parent": name, "offset": [1, 0, 0]}]}),
                                     encoding="utf-8")
    (tmp_path / "a.jsonl").write_text('{"%s": 90}\n{"%s": 0}\n' % (name, name), encoding="utf-8")
    outcome = run_in_process("pose", tmp_path / "h.json", "-a", tmp_path / "a.jsonl")
    assert outcome.code == 0, outcome.stderr
    rows = outcome.stdout.decode().split("\n")[:-1]          # (the name's separator is no row's end)
    assert rows[0] == "frame,joint,x,y,z" and len(rows) == 5
    assert rows[1] == f"0,{name},0.0,0.0,0.0"
    tips = [[float(v) for v in r.split(",")[2:4]] for r in rows if r.startswith(("0,tip", "1,tip"))]
    assert np.allclose(tips, [[0, 1], [1, 0]], atol=1e-12)


# -- fk plot: a long joint name shortened a character at a time -----------------------------------------------------

def _characters_measured(monkeypatch) -> list:
    """Counts the characters the font lays out (text_width and the like)."""
    from fkcore.raster import text

    counted = [0]
    original = text._Font.numbers

    def numbers(self, string):
        counted[0] += len(string)
        return original(self, string)

    monkeypatch.setattr(text._Font, "numbers", numbers)
    return counted


def _long_named_chain(path, length: int):
    import json

    name = "a" * length
    path.write_text(json.dumps({"format": "fk-hierarchy", "version": 1, "name": "n", "joints": [
        {"name": name, "parent": None, "offset": [0, 0, 0]}, {"name": "b", "parent": name, "offset": [0, 1, 0]}]}))
    return path


def test_a_long_joint_label_is_shortened_in_one_measure(tmp_path, monkeypatch):
    """A 200 kB hierarchy of one 100,000-character joint name took 18 s to
    plot with --labels: its label was cut a character at a time, each cut
    measured whole (quadratic). Now the prefixes are measured once."""
    hierarchy = _long_named_chain(tmp_path / "long.json", 5000)
    counted = _characters_measured(monkeypatch)
    outcome = run_in_process("plot", hierarchy, "--labels", "-o", tmp_path / "long.png")
    assert outcome.code == 0, outcome.stderr
    assert counted[0] < 20 * 5000, counted[0]


@pytest.mark.parametrize("text, room", [("a" * 300, 100.0), ("joint, joint, joint, joint", 70.0), ("abc", 1.0),
                                        ("abc", 1000.0), ("", 0.0), ("x, y, z, w", 30.0)])
def test_shortened_text_is_what_cutting_a_character_at_a_time_gave(text, room):
    from fkcore.plot.canvas import shortened
    from fkcore.raster import text_width

    def cut_one_at_a_time(text, size, room):             # the old way, the oracle
        if text_width(text, size) <= room:
            return text
        while text and text_width(text + "...", size) > room:
            text = text[:-1]
        return text.rstrip(", ") + "..."

    assert shortened(text, 13, room) == cut_one_at_a_time(text, 13, room)


# -- fk check --junit over a file a case read but the manifest does not name ----------------------------------------

def test_the_report_over_a_gltf_buffer_a_case_read_is_refused(tmp_path):
    """A case posing a .gltf reads its .bin, which the manifest does not
    name; every case forgets the last one's inputs, so by the time the
    report was written nothing knew: --junit CesiumMan_data.bin replaced
    the buffer with XML. Now refused after the case that read it."""
    import shutil

    from tests.conftest import SAMPLES
    from tests.hostile import snapshot

    for item in (SAMPLES / "gltf" / "CesiumMan" / "glTF").iterdir():
        shutil.copy(item, tmp_path)
    shutil.copy(SAMPLES / "gltf" / "CesiumMan" / "CesiumMan.expected.csv", tmp_path)
    shutil.copytree(SAMPLES / "arm4", tmp_path / "arm4")
    manifest = tmp_path / "suite.toml"
    manifest.write_text('[[case]]\ncommand = "pose"\ninput = "CesiumMan.gltf"\nargs = ["--fps", "10"]\n'
                        'expected = "CesiumMan.expected.csv"\n\n'
                        '[[case]]\ncommand = "pose"\ninput = "arm4/arm4.json"\nargs = ["-a", "arm4/arm4.angles.csv"]\n'
                        'expected = "arm4/arm4.expected.csv"\n')
    buffer = tmp_path / "CesiumMan_data.bin"
    (tmp_path / "link.bin").symlink_to(buffer.name)
    before = snapshot(tmp_path)
    for report in (buffer, tmp_path / "link.bin"):
        outcome = run_in_process("check", manifest, "--junit", report)
        assert outcome.code == 2 and outcome.error_lines[-1].startswith(f"fk: error: {report}: "), outcome.stderr
        assert "destroy" in outcome.error_lines[-1] and "case 1 read it" in outcome.error_lines[-1]
        assert len(outcome.error_lines) == 1
        assert snapshot(tmp_path) == before
    assert run_in_process("check", manifest, "--junit", tmp_path / "report.xml").code == 0
