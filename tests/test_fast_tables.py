"""The bulk path for large CSV/TSV tables (fkcore.fast_tables) against the
general code it stands in for: the writer gives the same bytes for every
table option, the reader the same Poses or the same error, on random
tables with extreme values and hostile cells; and fk pose on a large input
gives what it gives with the bulk path switched off."""

from __future__ import annotations

import contextlib
import math
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import fkcore
from fkcore import fast_tables, poses, tables
from fkcore.errors import InputError
from fkcore.skeleton import Channels, Skeleton
from tests.conftest import SAMPLES, run_fk

HUMANOID = SAMPLES / "humanoid" / "humanoid.json"
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# Doubles whose shortest text takes each form: integers written "1.0",
# exponents (1e16, 1e-7), the extremes, subnormals, -0.0.
EXTREMES = [0.0, -0.0, 1.0, -1.0, 0.1, 1 / 3, 100.0, 123456789.0, 1e15, 1e16, 1e17, 1e21, 1e22, 1e-4, 1e-5,
            1e-7, 1.5e-7, 12345678901234567890.0, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
            -1.7976931348623157e308, 9007199254740993.0, 0.30000000000000004]
numbers = st.one_of(st.sampled_from(EXTREMES), st.floats(allow_nan=False, allow_infinity=False),
                    st.floats(-1e3, 1e3), st.integers(-10 ** 6, 10 ** 6).map(float))


@contextlib.contextmanager
def general_code_only():
    """The general reader and writer, whatever the size."""
    with mock.patch.object(tables, "BULK_ROWS", 1 << 62), mock.patch.object(poses, "BULK_TABLE_BYTES", 1 << 62):
        yield


@contextlib.contextmanager
def bulk_code_always():
    with mock.patch.object(tables, "BULK_ROWS", 0), mock.patch.object(poses, "BULK_TABLE_BYTES", 0):
        yield


def outcome(fn):
    try:
        return ("ok", fn())
    except InputError as err:
        return ("error", str(err))


# -- writing -----------------------------------------------------------------

names = st.text(alphabet="ab,\"\t\n\r é'", min_size=1, max_size=5)


@st.composite
def tables_to_write(draw):
    joint_names = draw(st.lists(names, min_size=1, max_size=4, unique=True))
    n = len(joint_names)
    parents = [-1] + [draw(st.integers(-1, j - 1)) for j in range(1, n)]
    attributes = {}
    if draw(st.booleans()):
        attributes["node"] = tuple(draw(st.lists(st.integers(0, 99), min_size=n, max_size=n)))
    if draw(st.booleans()):
        attributes["label"] = tuple(draw(st.lists(st.none() | names, min_size=n, max_size=n)))
    skeleton = Skeleton(joint_names, parents, np.tile(np.eye(4), (n, 1, 1)), [Channels()] * n, attributes=attributes)
    n_frames = draw(st.integers(1, 4))
    matrices = draw(hnp.arrays(np.float64, (n_frames, n, 4, 4), elements=numbers))
    if draw(st.booleans()):                   # rotations that give finite quaternions, mostly
        matrices[..., :3, :3] = np.eye(3) * draw(st.sampled_from([1.0, -1.0, 1e-200, 1e200]))
    times = draw(st.none() | hnp.arrays(np.float64, (n_frames,), elements=numbers))
    columns = tuple(draw(st.lists(st.sampled_from(tables.EXTRA_COLUMNS), unique=True, max_size=3)))
    joints = np.array(draw(st.permutations(range(n)))[:draw(st.integers(1, n))])
    first = draw(st.integers(0, 10 ** 7))
    sep = draw(st.sampled_from([b",", b"\t"]))
    return skeleton, matrices, tables.TableSpec(columns=columns), joints, times, first, sep


@SETTINGS
@given(tables_to_write())
def test_the_bulk_writer_gives_the_general_writers_bytes(case):
    skeleton, matrices, spec, joints, times, first, sep = case
    args = (skeleton, matrices, spec, joints, times, first, sep)
    general = outcome(lambda: tables._delimited_rows(*args))
    bulk = outcome(lambda: bytes(fast_tables.delimited_rows(*args)))
    assert bulk == general


@pytest.mark.parametrize("fmt", ["csv", "tsv"])
@pytest.mark.parametrize("columns", [(), ("parent", "quat", "matrix")])
def test_write_table_in_bulk_is_the_same_table_in_every_batch(fmt, columns):
    """Several batches, numbered from an offset, with and without a header,
    a time column: the whole table the same bytes either way."""
    import io

    skeleton = fkcore.load(HUMANOID).skeleton
    rng = np.random.default_rng(0)
    poses_ = fkcore.Poses(rng.uniform(-3, 3, (300, skeleton.n_values)), times=np.arange(300) / 7.0)
    world = fkcore.forward(skeleton, poses_)
    spec = tables.TableSpec(fmt=fmt, columns=columns, joints=[3, 0, 7])

    def table(with_header):
        out = io.BytesIO()
        tables.write_table(out, skeleton, world, spec, times=poses_.times, frame_offset=40, with_header=with_header)
        return out.getvalue()

    with mock.patch.object(tables, "ROWS_PER_BATCH", 100):
        with general_code_only():
            expected = [table(True), table(False)]
        with bulk_code_always(), mock.patch.object(fast_tables, "row_pieces",
                                                   wraps=fast_tables.row_pieces) as bulk:
            assert [table(True), table(False)] == expected
    assert bulk.call_count == 2 * 10                  # 300 frames of 3 rows, 33 frames a batch


def test_write_table_in_bulk_stops_where_the_general_writer_stops():
    """A matrix that overflowed in a later batch: the same error, after the
    same rows; a file that fails to take a batch: its error, from the
    writing thread."""
    import io

    skeleton = fkcore.load(HUMANOID).skeleton
    world = fkcore.forward(skeleton, fkcore.Poses(np.zeros((50, skeleton.n_values))))
    world[37, 5, 0, 0] = np.inf
    spec = tables.TableSpec(columns=("matrix",))

    def attempt():
        out = io.BytesIO()
        return outcome(lambda: tables.write_table(out, skeleton, world, spec)), out.getvalue()

    with mock.patch.object(tables, "ROWS_PER_BATCH", 24 * 4):
        with general_code_only():
            expected = attempt()
        with bulk_code_always():
            assert attempt() == expected
    assert expected[0][0] == "error" and "frame 37" in expected[0][1] and expected[1].count(b"\n") == 1 + 36 * 24

    class FullDisk(io.BytesIO):
        def write(self, data):
            if self.tell() > 1000:
                raise OSError(28, "No space left on device")
            return super().write(data)

    with mock.patch.object(tables, "ROWS_PER_BATCH", 24 * 4), bulk_code_always(), pytest.raises(OSError):
        tables.write_table(FullDisk(), skeleton, world[:30], tables.TableSpec())


@pytest.mark.parametrize("parts", [[300], [1, 299], [120, 7, 173], [65] * 4 + [40]])
@pytest.mark.parametrize("columns", [(), ("parent", "quat")])
def test_a_delimited_writer_given_a_table_in_parts_writes_it_whole(parts, columns):
    """One writer for every part (write_posed's blocks): the bytes of the
    general writer for all frames at once, batches of even length."""
    import io

    skeleton = fkcore.load(HUMANOID).skeleton
    rng = np.random.default_rng(3)
    poses_ = fkcore.Poses(rng.uniform(-3, 3, (300, skeleton.n_values)), times=np.arange(300) / 7.0)
    world = fkcore.forward(skeleton, poses_)
    spec = tables.TableSpec(columns=columns, joints=[5, 1])
    with general_code_only():
        expected = io.BytesIO()
        tables.write_table(expected, skeleton, world, spec, times=poses_.times, frame_offset=9, with_header=False)
    out = io.BytesIO()
    with mock.patch.object(tables, "ROWS_PER_BATCH", 64), \
            fast_tables.DelimitedWriter(out, skeleton, spec, np.array([5, 1]), b",", 32) as writer:
        start = 0
        for n in parts:
            writer.write(world[start:start + n], poses_.times[start:start + n], 9 + start)
            start += n
    assert out.getvalue() == expected.getvalue()


def test_a_delimited_writer_writes_nothing_after_a_failed_write():
    """The file's error comes out of the writer; no batch after it reaches
    the file (the batches in hand when it failed are dropped)."""
    import io

    skeleton = fkcore.load(HUMANOID).skeleton
    world = fkcore.forward(skeleton, fkcore.Poses(np.zeros((200, skeleton.n_values))))
    written = []

    class FailsOnce(io.BytesIO):
        def write(self, data):
            written.append(bytes(data))
            if len(written) == 3:
                raise OSError(28, "No space left on device")
            return len(data)

    with pytest.raises(OSError):
        with fast_tables.DelimitedWriter(FailsOnce(), skeleton, tables.TableSpec(), np.arange(24), b",", 10) as w:
            w.write(world, None, 0)
    assert len(written) == 3


def test_write_posed_in_bulk_stops_where_the_general_writer_stops(monkeypatch):
    """An overflow in a later block: the rows of the blocks before it, then
    the error, as without the bulk writer."""
    import io

    monkeypatch.setattr(tables, "BLOCK_JOINT_FRAMES", 300)            # blocks of 100 frames of three joints
    monkeypatch.setattr(tables, "BULK_ROWS", 10)
    rest = np.tile(np.eye(4), (3, 1, 1))
    rest[1, 3, 0] = rest[2, 3, 0] = 1e308                           # b at 1e308 (1 + cos a) along x
    skeleton = Skeleton(["root", "a", "b"], [-1, 0, 1], rest, [Channels(), Channels("z"), Channels()])
    values = np.full((700, 1), np.pi)
    values[437] = 0.0                                                 # b at 2e308: inf

    def attempt():
        out = io.BytesIO()
        return outcome(lambda: tables.write_posed(out, skeleton, fkcore.Poses(values), tables.TableSpec())), \
            out.getvalue()

    with mock.patch.object(fast_tables.DelimitedWriter, "write", autospec=True,
                           side_effect=fast_tables.DelimitedWriter.write) as bulk_writes:
        bulk = attempt()
    assert bulk_writes.call_count == 4                                 # blocks 0-3; block 4 failed to pose
    with general_code_only():
        general = attempt()
    assert bulk == general
    assert general[0][0] == "error" and "frame 437" in general[0][1]
    assert general[1].count(b"\n") == 1 + 400 * 3


def test_a_precision_table_stays_with_the_general_writer():
    import io

    skeleton = fkcore.load(HUMANOID).skeleton
    world = fkcore.forward(skeleton, fkcore.Poses(np.zeros((2, skeleton.n_values))))
    with bulk_code_always(), mock.patch.object(fast_tables, "write_delimited") as bulk:
        tables.write_table(io.BytesIO(), skeleton, world, tables.TableSpec(precision=5))
    assert not bulk.called


# -- reading -----------------------------------------------------------------

READ_SKELETON = Skeleton(["a", "b", "c,d", "e"], [-1, 0, 1, 0], np.tile(np.eye(4), (4, 1, 1)),
                         [Channels("ypr"), Channels("x"), Channels(None, "xyz"), Channels()])
COLUMNS = ["frame", "time", "a.0", "a.yaw", "a.1", "a.roll", "b", "b.0", '"c,d.tx"', '"c,d.1"', "c,d.2", "e",
           "a.7", "zz", " b ", "#a.0"]
good_cells = st.one_of(numbers.map(repr), numbers.map(lambda v: f"{v:.3e}"), numbers.map(lambda v: f"{v:g}"),
                       st.integers(-999, 999).map(str),
                       st.sampled_from(["+1", "-0", "1.", ".5", "-.5", "+.5e-3", "1E5", "1e+5", "007", "0.1e1"])
                       ).filter(lambda text: math.isfinite(float(text)))          # "%.3e" rounds 1.797e308 up
bad_cells = st.sampled_from(["", "nan", "NaN", "inf", "-inf", "1e", ".", "+", "-", " 1", "1 ", '"1"', "1_0", "0x1",
                             "1e999", "-1e400", "1e-400", "#", "\u0663", "1,5", "1..2", "--1", "e5", "\t2", "1\xa0"])


@st.composite
def angle_tables(draw):
    delimiter = draw(st.sampled_from([",", "\t"]))
    header = draw(st.lists(st.sampled_from(COLUMNS[:12]), min_size=1, max_size=5, unique=True))
    if draw(st.integers(0, 9)) == 0:
        header.append(draw(st.sampled_from(COLUMNS[12:])))
    n_rows = draw(st.integers(0, 5))
    lines = [delimiter.join(header)]
    for _ in range(n_rows):
        cells = draw(st.lists(good_cells, min_size=len(header), max_size=len(header)))
        if draw(st.integers(0, 6)) == 0:
            cells[draw(st.integers(0, len(cells) - 1))] = draw(bad_cells)
        if draw(st.integers(0, 12)) == 0:
            cells = cells[:-1] if draw(st.booleans()) else cells + ["1"]
        lines.append(delimiter.join(cells))
    if draw(st.integers(0, 5)) == 0:
        lines.insert(draw(st.integers(0, len(lines))), draw(st.sampled_from(["", "  ", "# a comment", "\t"])))
    ends = draw(st.lists(st.sampled_from(["\n", "\n", "\r\n", "\r"]), min_size=len(lines), max_size=len(lines)))
    text = "".join(line + end for line, end in zip(lines, ends))
    if draw(st.booleans()):
        text = text.rstrip("\r\n")
    return text, "tsv" if delimiter == "\t" else "csv"


def read(text, fmt):
    def parse():
        p = poses.parse_angles(text, READ_SKELETON, fmt=fmt, source="t." + fmt)
        return p.values.tolist(), None if p.times is None else p.times.tolist()
    return outcome(parse)


@SETTINGS
@given(angle_tables())
def test_the_bulk_reader_gives_the_general_readers_poses_or_error(case):
    text, fmt = case
    with general_code_only():
        general = read(text, fmt)
    with bulk_code_always():
        bulk = read(text, fmt)
    assert bulk == general


@SETTINGS
@given(angle_tables(), st.sampled_from(["", "\ufeff"]), st.sampled_from([b"", b"\xff", b"glTF"]),
       st.sampled_from([".csv", ".tsv", ".txt", ".json"]), st.sampled_from([None, "rad", "bogus"]))
def test_read_angles_in_bulk_gives_the_general_poses_or_error_for_any_file(case, bom, odd, suffix, unit):
    """From the file's bytes, without decoding them first: a BOM, a byte
    that is not UTF-8 or a hierarchy's magic, the format from the suffix or
    the first line, the angle unit checked where the general path checks it."""
    import tempfile
    from pathlib import Path

    text, _ = case
    data = (bom + text).encode()
    if odd:
        at = len(data) // 2
        data = odd + data if odd == b"glTF" else data[:at] + odd + data[at:]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / ("a" + suffix)
        path.write_bytes(data)

        def attempt():
            p = poses.read_angles(path, READ_SKELETON, angle_unit=unit)
            return p.values.tolist(), None if p.times is None else p.times.tolist()

        with general_code_only():
            general = outcome(attempt)
        with bulk_code_always():
            assert outcome(attempt) == general


@given(st.lists(st.lists(good_cells, min_size=3, max_size=3), min_size=1, max_size=6),
       st.sampled_from(["\n", "\r\n"]))
@settings(max_examples=50, deadline=None)
def test_the_bulk_reader_takes_a_plain_table(rows, end):
    text = "frame,a.0,b" + end + "".join(",".join(r) + end for r in rows)
    taken = fast_tables.plain_numbers(text.encode(), 0, ",", 1000)
    assert taken is not None
    header, chunks = taken
    assert header == ["frame", "a.0", "b"]
    assert np.vstack([np.column_stack(columns) for columns in chunks]).tolist() == [[float(c) for c in r] for r in rows]


@pytest.mark.parametrize("text", [
    "frame,a.0\n1,2\n  \n3,4\n",            # a line of spaces: the general reader skips it
    "a.0\n1\n  \n3\n",
    "frame,a.0\n1,2\n# note\n3,4\n",       # a comment line
    "frame,a.0\n1,2\n3,nan(1)\n",           # Arrow's nan, not a number to the general reader
    "frame,a.0\nnan(1),2\n3,4\n",           # ... in a column no value comes from
    "frame,a.0\n1,2\n3,1e999\n",            # a number beyond float64's range
    "frame,a.0\n1,2\n3,\u0663\n",           # a digit of another script
    "frame,a.0\n1,2\n3,4\x0b\n",            # a line break to str.splitlines
    "frame,a.0\n1,2\n3,nan\n",             # not finite
    "frame,a.0\n1,2\r3,4\n",               # a lone carriage return ends a line
    "# note\nframe,a.0\n1,2\n",            # the header is not the first line
    'frame,a.0\n"1",2\n',                  # a quoted cell
    "frame,a.0\n1,2\n3\n",                 # a short row
    "frame,a.0\n1,0." + "1" * 140_000 + "\n",  # a cell over the csv module's field limit
])
def test_the_bulk_reader_leaves_other_tables_to_the_general_reader(text):
    assert fast_tables.plain_numbers(text.encode(), 0, ",", 1000) is None
    with general_code_only():
        general = read(text, "csv")
    with bulk_code_always():
        assert read(text, "csv") == general


@pytest.mark.parametrize("text", ["frame,a.0\n1,2\n 3,4\n", "frame,a.0\n1 ,2\n3,\t4\n", "frame\ta.0\n 1\t2 \n"])
def test_the_bulk_reader_takes_spaces_around_numbers_as_the_general_reader_does(text):
    """Arrow trims spaces and tabs around a number as parse_number does."""
    fmt = "tsv" if "\t" in text.split("\n")[0] else "csv"
    assert fast_tables.plain_numbers(text.encode(), 0, "\t" if fmt == "tsv" else ",", 1000) is not None
    with general_code_only():
        general = read(text, fmt)
    with bulk_code_always():
        assert read(text, fmt) == general
    assert general[0] == "ok"


def _arrow_number(cell: str):
    """The float Arrow's CSV reader makes of ``cell`` in the bulk reader's
    options, or None where it refuses it."""
    import pyarrow as pa
    import pyarrow.csv as pa_csv

    try:
        table = pa_csv.read_csv(
            pa.BufferReader(cell.encode() + b"\n"), read_options=pa_csv.ReadOptions(column_names=["a"]),
            parse_options=pa_csv.ParseOptions(quote_char=False, escape_char=False, ignore_empty_lines=True),
            convert_options=pa_csv.ConvertOptions(column_types={"a": pa.float64()}, null_values=[],
                                                  strings_can_be_null=False, quoted_strings_can_be_null=False))
    except pa.ArrowInvalid:
        return None
    values = table.column(0).to_pylist()
    return values[0] if len(values) == 1 else None


ARROW_ALPHABET = "0123456789eE+-. \tnaifINAFtyxXp_#'\"dD\x00\x0b\x0c\u0663"


@given(st.one_of(st.text(alphabet=ARROW_ALPHABET, min_size=1, max_size=8), good_cells, bad_cells,
                 st.sampled_from([chr(b) for b in range(256) if chr(b) not in "\r\n,"]),
                 st.sampled_from(["nan", "-nan", "NaN", "inf", "+inf", "-Infinity", "nan(1)", "0x1p3", "1e5", ".5e-3",
                                  "5.", "+.5", "1_0", "1d", "1f", "infinity", "INF"])))
@settings(max_examples=2000, deadline=None)
def test_arrows_numbers_are_the_general_readers_numbers(cell):
    """What the bulk reader leans on (it checks no byte of the body itself):
    a cell Arrow reads as a finite number is one parse_number reads as the
    same number; anything else Arrow refuses, or reads as inf or nan, which
    the bulk reader refuses."""
    value = _arrow_number(cell)
    if value is None or not math.isfinite(value):
        return
    assert poses.parse_number(cell) == value


def test_the_bulk_reader_measures_lines_from_its_probes():
    """A line over the csv field limit is found wherever it lies; lines just
    within it are not refused."""
    limit = 100
    lines = [b"1" * 50] * 20
    for at in range(len(lines)):
        for length in (limit, limit + 1):
            body = b"\n".join(lines[:at] + [b"2" * length] + lines[at + 1:])
            for end in (b"", b"\n"):
                assert fast_tables._lines_within(body + end, 0, limit) == (length <= limit)
    assert fast_tables._lines_within(b"x\n" + b"1" * 101, 2, 100) is False
    assert fast_tables._lines_within(b"x" * 500 + b"\n1\n", 501, 100) is True
    assert fast_tables._lines_within(b"1\n", 0, 1) is False                 # no probe fits a limit of 1


@given(st.lists(st.integers(0, 130), min_size=1, max_size=30), st.integers(2, 120), st.booleans())
@settings(max_examples=300, deadline=None)
def test_the_line_probes_agree_with_measuring_every_line(lengths, limit, newline_at_end):
    body = b"\n".join(b"7" * n for n in lengths) + (b"\n" if newline_at_end else b"")
    assert fast_tables._lines_within(body, 0, limit) == (max(lengths) <= limit)


def test_the_bulk_reader_leaves_tables_over_the_frame_limit_to_the_general_reader():
    assert fast_tables.plain_numbers(b"a.0\n1\n2\n3\n", 0, ",", 2) is None
    assert fast_tables.plain_numbers(b"a.0\n1\n2\n3\n", 0, ",", 4) is not None


def test_read_angles_in_bulk_from_a_file_with_a_bom_and_crlf(tmp_path):
    plain_numbers = fast_tables.plain_numbers
    path = tmp_path / "a.csv"
    path.write_bytes(b"\xef\xbb\xbfframe,a.0,b\r\n" + b"".join(b"%d,%d.5,-%d\r\n" % (i, i, i) for i in range(50)))
    with general_code_only():
        expected = poses.read_angles(path, READ_SKELETON)
    taken = []
    with bulk_code_always(), mock.patch.object(fast_tables, "plain_numbers",
                                               lambda *a: taken.append(plain_numbers(*a)) or taken[-1]):
        got = poses.read_angles(path, READ_SKELETON)
    assert taken and taken[0] is not None                # the bulk reader read it
    assert np.array_equal(got.values, expected.values) and got.times is expected.times is None
    assert got.values[3, [0, 3]].tolist() == [np.radians(3.5), np.radians(-3.0)]     # a.0 and b


# -- fk pose on large inputs ---------------------------------------------------

def _humanoid_angles(path, n_frames, *, times=False, bad_row=None):
    skeleton = fkcore.load(HUMANOID).skeleton
    values = np.round(np.random.default_rng(1).uniform(-20, 20, (n_frames, skeleton.n_values)), 4)
    values = np.clip(values, *np.degrees(skeleton.limits.T))      # the humanoid limits only angles
    header = ["frame"] + (["time"] if times else []) + list(skeleton.value_labels())
    lines = [",".join(header)]
    for i, row in enumerate(values.tolist()):
        cells = [str(i)] + ([repr(i / 30)] if times else []) + [repr(v) for v in row]
        if i == bad_row:
            cells[-3] = "nan"
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("args", [(), ("--columns", "parent,quat", "--joints", "l_hand,root", "--format", "tsv")],
                         ids=["csv", "tsv-columns-times"])
def test_fk_pose_of_a_large_angle_set_writes_the_same_bytes_in_bulk(tmp_path, args):
    angles = tmp_path / "big.csv"
    _humanoid_angles(angles, 9000, times=bool(args))          # 3.3 MB, 216,000 rows
    assert angles.stat().st_size > poses.BULK_TABLE_BYTES
    with general_code_only():
        general = run_fk("pose", HUMANOID, "-a", angles, *args)
    with mock.patch.object(fast_tables, "row_pieces", wraps=fast_tables.row_pieces) as writer, \
            mock.patch.object(fast_tables, "plain_numbers", wraps=fast_tables.plain_numbers) as reader, \
            mock.patch.object(tables, "BULK_ROWS", 10_000):          # two joints: 18,000 rows
        bulk = run_fk("pose", HUMANOID, "-a", angles, *args)
    assert general.returncode == bulk.returncode == 0, bulk.stderr
    assert reader.called and writer.called
    assert bulk.stdout == general.stdout
    assert len(bulk.stdout) > 10 ** 6


def test_fk_pose_of_a_large_bad_angle_set_names_the_row_and_column(tmp_path):
    angles = tmp_path / "big.csv"
    _humanoid_angles(angles, 9000, bad_row=6000)
    out = tmp_path / "t.csv"
    r = run_fk("pose", HUMANOID, "-a", angles, "-o", out)
    with general_code_only():
        general = run_fk("pose", HUMANOID, "-a", angles, "-o", out)
    assert r.returncode == general.returncode == 2
    assert r.stderr == general.stderr
    assert r.stderr.decode().count("\n") == 1 and "big.csv" in r.stderr.decode()
    assert "row 6001 (frame 6000): joint 'r_ankle'" in r.stderr.decode() and "not finite (nan)" in r.stderr.decode()
    assert not out.exists()


# -- checks on the values read --------------------------------------------------

@given(hnp.arrays(np.float64, st.tuples(st.integers(0, 200), st.integers(1, 6)),
                  elements=st.one_of(st.floats(-10, 10), st.sampled_from([np.nan, np.inf, -np.inf, 1e308, -0.0]))),
       st.sampled_from([(-5.0, 5.0), (-np.inf, np.inf), (0.0, 0.0), (-10.0, 1.0)]), st.booleans())
@settings(max_examples=300, deadline=None)
def test_all_within_is_finite_and_inside_the_limits(values, bounds, fortran):
    """The one-reduction check ahead of the limits' messages agrees with
    checking every value, for arrays in either order and of any length."""
    if fortran:
        values = np.asfortranarray(values)
    lo, hi = np.full(values.shape[1], bounds[0]), np.full(values.shape[1], bounds[1])
    exact = bool(np.isfinite(values).all() and not ((values < lo) | (values > hi)).any())
    assert poses._all_within(values, lo, hi) == exact


def test_read_angles_in_bulk_over_many_chunks_gives_the_general_poses(tmp_path):
    """A file Arrow reads in several chunks (a few MB), with times: every
    row in its place, and the limits checked on all of them."""
    skeleton = fkcore.load(HUMANOID).skeleton
    path = tmp_path / "big.csv"
    _humanoid_angles(path, 12_000, times=True)
    assert path.stat().st_size > 3 * (1 << 20)
    with general_code_only():
        expected = poses.read_angles(path, skeleton)
    chunks = []
    plain_numbers = fast_tables.plain_numbers
    with mock.patch.object(fast_tables, "plain_numbers", lambda *a: chunks.append(plain_numbers(*a)) or chunks[-1]):
        got = poses.read_angles(path, skeleton)
    assert chunks[0] is not None and len(chunks[0][1]) > 2
    assert np.array_equal(got.values, expected.values) and np.array_equal(got.times, expected.times)
    lines = path.read_text().splitlines()
    cells = lines[9000].split(",")
    cells[lines[0].split(",").index("r_knee.0")] = "170"              # past its limit (150), in a later chunk
    lines[9000] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with general_code_only():
        general = outcome(lambda: poses.read_angles(path, skeleton))
    assert general[0] == "error" and "frame 8999" in general[1]
    assert outcome(lambda: poses.read_angles(path, skeleton)) == general
