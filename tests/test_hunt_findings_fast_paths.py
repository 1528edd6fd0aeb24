"""Findings of a hostile-input hunt against the fast paths (bulk angle-set
reader, bulk table writer, raster triangle fill): each test failed before
its fix."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import threading
import time
import warnings
from unittest import mock

import numpy as np
import pytest

import fkcore
from fkcore import fast_tables, poses, tables
from fkcore.raster import triangles
from tests.conftest import ROOT, SAMPLES
from tests.in_process import child_environment
from tests.test_fast_tables import READ_SKELETON, _humanoid_angles, bulk_code_always, general_code_only
from tests.test_raster_triangles import box_filtered, dense, drawn, sample_winners

HUMANOID = SAMPLES / "humanoid" / "humanoid.json"


# -- bulk reader: finite values whose sum overflows ------------------------------------------------

def test_the_bulk_reader_says_nothing_of_finite_values_whose_sum_overflows():
    """Two finite values of 1e308 in a column: the bulk reader's finiteness
    check summed them to inf and numpy printed "RuntimeWarning: overflow
    encountered in reduce" on stderr (fk pose showed it for a valid file);
    now it is as quiet as the general reader, and gives the same poses."""
    text = "b\n" + "".join(f"{v}\n" for v in ["1e308", "1e308", "0.5"] * 4)
    with general_code_only():
        general = poses.parse_angles(text, READ_SKELETON, fmt="csv", source="t.csv")
    with bulk_code_always(), warnings.catch_warnings():
        warnings.simplefilter("error")
        assert fast_tables.plain_numbers(text.encode(), 0, ",", 1000) is not None     # the bulk path takes it
        taken = poses.parse_angles(text, READ_SKELETON, fmt="csv", source="t.csv")
    assert taken.values.tobytes() == general.values.tobytes()


# -- bulk writer: a signal while the output blocks -------------------------------------------------

def test_an_interrupted_bulk_table_is_left_at_once_with_nothing_more_written():
    """KeyboardInterrupt while the file's first write blocks: the writer
    thread was left blocked and close() waited for it (forever, on a pipe
    nobody reads); now the writes are the caller's, an interruption writes
    nothing more, and no thread of the writer is left waiting."""
    skeleton = fkcore.load(HUMANOID).skeleton
    world = fkcore.forward(skeleton, fkcore.Poses(np.zeros((40, skeleton.n_values))))
    release = threading.Event()
    writes = []

    class Blocking:
        def write(self, data):
            writes.append(len(data))
            release.wait(5)                      # a pipe nobody reads, for five seconds
            return len(data)

    calls = []
    original = fast_tables.row_pieces

    def interrupted_at_the_second_batch(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    start = time.monotonic()
    try:
        with mock.patch.object(fast_tables, "row_pieces", interrupted_at_the_second_batch), \
                pytest.raises(KeyboardInterrupt):
            with fast_tables.DelimitedWriter(Blocking(), skeleton, tables.TableSpec(), np.arange(24), b",", 10) as w:
                w.write(world, None, 0)
        took = time.monotonic() - start
    finally:
        release.set()
    assert took < 2.0
    assert writes == []
    assert not [t for t in threading.enumerate() if t.name.startswith("fk-table") and t.is_alive()]


def _wait_until_blocked_writing(pid: int, timeout: float = 60.0) -> None:
    """Until process ``pid`` has settled with its stdout's pipe full: a thread
    asleep in the kernel's pipe write (its wchan), none running, for 0.1 s.
    Where the kernel does not tell wchan, a second (as this test long waited)."""
    from pathlib import Path

    started, settled = time.monotonic(), None
    while True:
        channels, running = [], False
        for task in Path(f"/proc/{pid}/task").glob("*"):
            try:
                channels.append((task / "wchan").read_text().strip())
                running |= (task / "stat").read_text().rsplit(")", 1)[1].split()[0] == "R"
            except OSError:
                pass
        if any(channel.endswith("pipe_write") for channel in channels) and not running:
            settled = settled or time.monotonic()
            if time.monotonic() - settled >= 0.1:
                return
        else:
            settled = None
        if not any(channel.isidentifier() for channel in channels) and time.monotonic() - started >= 1.0:
            return                                       # wchan hidden ("0" for every thread)
        assert time.monotonic() - started < timeout, f"fk never blocked writing to the pipe: {channels}"
        time.sleep(0.01)


def test_fk_pose_writing_to_a_pipe_nobody_reads_ends_on_one_signal(tmp_path):
    """fk pose of a large table into a pipe that is never read, then one
    SIGTERM: the general writer ends at once (exit 143); the bulk writer's
    thread stayed blocked in the write and fk waited for it, hanging."""
    angles = tmp_path / "big.csv"
    _humanoid_angles(angles, 9000)                       # 216,000 rows: the bulk writer
    read_end, write_end = os.pipe()
    try:
        child = subprocess.Popen([sys.executable, "-m", "fk_cli.main", "pose", str(HUMANOID), "-a", str(angles)],
                                 stdout=write_end, stderr=subprocess.PIPE, cwd=ROOT, env=child_environment())
        os.close(write_end)
        write_end = None
        try:
            assert select.select([read_end], [], [], 60)[0], "fk wrote nothing"
            _wait_until_blocked_writing(child.pid)      # the pipe full, the write blocked
            child.send_signal(signal.SIGTERM)
            try:
                code = child.wait(timeout=20)
            except subprocess.TimeoutExpired:
                code = None
        finally:
            if child.poll() is None:
                child.kill()
                child.wait()
        stderr = child.stderr.read().decode()
        child.stderr.close()
    finally:
        os.close(read_end)
        if write_end is not None:
            os.close(write_end)
    assert code == 128 + signal.SIGTERM, "fk hung after SIGTERM"
    assert stderr == "fk: interrupted (SIGTERM)\n"


# -- raster triangle fill --------------------------------------------------------------------------

def test_a_triangle_with_a_subnormal_height_is_filled_without_a_warning():
    """An edge 1e17 pixels wide and 5e-324 high: its slope overflowed to inf
    and numpy printed "RuntimeWarning: overflow encountered in divide" (fk
    plot --mesh showed it on stderr); now the fill is quiet, and gives the
    brute-force reference's pixels."""
    points = np.array([[[1.0, 5e-324], [1e17, 0.0], [0.0, 3.0]],
                       [[1.0, 1.0], [4.0, 1.0], [1.0, 4.0]]])
    shades = np.array([[0.5, 0.5, 0.5], [1.0, 0.0, 0.0]])
    size = (6, 5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cover, rgb = dense(triangles.triangle_cover(points, shades, size), size)
    keep = drawn(points, shades)
    want_cover, want_rgb = box_filtered(sample_winners(points[keep], size), shades[keep], size)
    np.testing.assert_array_equal(cover, want_cover)
    np.testing.assert_array_equal(rgb, want_rgb)


@pytest.mark.parametrize("seed", range(6))
def test_a_lone_mixed_pixel_adds_its_samples_row_by_row(seed):
    """A canvas of one pixel, the pixel's samples of several triangles: the
    colour was numpy's pairwise sum of the nine samples (a reduction of one
    column), not the sum in order row by row the fill promises and the
    reference makes: a last bit off in a third of the cases; now in order."""
    rng = np.random.default_rng(seed)
    size = (1, 1)
    for _ in range(20):
        points = rng.uniform(-1.5, 2.5, (6, 3, 2))
        shades = rng.uniform(0, 1, (6, 3))
        cover, rgb = dense(triangles.triangle_cover(points, shades, size), size)
        keep = drawn(points, shades)
        want_cover, want_rgb = box_filtered(sample_winners(points[keep], size), shades[keep], size)
        np.testing.assert_array_equal(cover, want_cover)
        np.testing.assert_array_equal(rgb, want_rgb)


def test_a_batch_that_fails_to_be_joined_ends_the_table_there():
    """The second batch's rows fail to be joined (a MemoryError in Arrow,
    say): the error came out, but the batches after it were still written,
    leaving a hole in the table on stdout; now nothing after the first
    batch is written, as the general writer would stop there."""
    skeleton = fkcore.load(HUMANOID).skeleton
    world = fkcore.forward(skeleton, fkcore.Poses(np.zeros((60, skeleton.n_values))))
    written = []

    class Collect:
        def write(self, data):
            written.append(bytes(data))
            return len(data)

    calls = []
    original = fast_tables.join_rows
    third = threading.Event()

    def fails_second(pieces):
        calls.append(1)
        if len(calls) == 2:
            # fail once a later batch is being joined (the other join thread):
            # the hole this test is about, whatever the threads' timing
            third.wait(10)
            raise MemoryError
        if len(calls) == 3:
            third.set()
        return original(pieces)

    with mock.patch.object(fast_tables, "join_rows", fails_second), pytest.raises(MemoryError):
        with fast_tables.DelimitedWriter(Collect(), skeleton, tables.TableSpec(), np.arange(24), b",", 10) as w:
            w.write(world, None, 0)
    assert len(calls) >= 3                         # batches after the failed one were joined
    assert len(written) == 1 and written[0].count(b"\n") == 10 * 24
    assert written[0].startswith(b"0,") and b"\n10," not in written[0]
