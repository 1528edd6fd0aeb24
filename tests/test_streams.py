"""Streams that answer: rows for the frames that have arrived are written as
soon as the input pauses, not when a batch fills or the input ends."""

from __future__ import annotations

import io
import os
import select
import subprocess
import sys

import pytest

from fkcore.errors import InputError
from fkcore.streams import line_batches
from tests.conftest import ROOT, SAMPLES

ARM = SAMPLES / "arm4" / "arm4.json"


class PipeLines:
    """Lines from a pipe, each waited for at most ``timeout`` seconds (read
    with os.read, so no line hides in a buffer that select cannot see)."""

    def __init__(self, stream):
        self.fd, self.pending = stream.fileno(), b""

    def next(self, timeout: float) -> bytes:
        while b"\n" not in self.pending:
            ready, _, _ = select.select([self.fd], [], [], timeout)
            assert ready, f"no output within {timeout} s"
            chunk = os.read(self.fd, 65536)
            assert chunk, "the output ended"
            self.pending += chunk
        line, _, self.pending = self.pending.partition(b"\n")
        return line


@pytest.mark.parametrize("header, rows", [(b"link0,link1\n", [b"10,20\n", b"30,40\n"]),
                                          (None, [b'{"link0": 10}\n', b'{"link0": 30}\n'])])
def test_rows_come_out_while_the_producer_is_still_running(header, rows):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "fk_cli.main", "pose", ARM, "-a", "-", "--joints", "tip3"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    out = PipeLines(proc.stdout)
    try:
        if header:
            proc.stdin.write(header)
        for k, row in enumerate(rows):
            proc.stdin.write(row)
            proc.stdin.flush()
            if k == 0:
                assert out.next(30).startswith(b"frame,joint")
            # the producer pauses here, stdin stays open: the row must arrive now
            assert out.next(30).startswith(f"{k},tip3,".encode())
    finally:
        proc.stdin.close()
        proc.wait(30)
    assert proc.returncode == 0, proc.stderr.read()


def test_a_fast_input_is_batched_up_to_the_batch_size():
    data = b"".join(f"{i}\n".encode() for i in range(10_000))
    batches = list(line_batches(io.BytesIO(data), max_lines=4096, max_line_bytes=100))
    assert [len(b) for b in batches] == [4096, 4096, 1808]
    assert b"".join(line for b in batches for line in b) == data


def test_lines_split_across_reads_are_joined_and_a_last_line_counts():
    read_fd, write_fd = os.pipe()
    os.write(write_fd, b"ab")
    os.write(write_fd, b"c\nde")
    os.close(write_fd)
    with os.fdopen(read_fd, "rb") as stream:
        lines = [line for batch in line_batches(stream, max_lines=10, max_line_bytes=100) for line in batch]
    assert lines == [b"abc\n", b"de"]


def test_a_line_over_the_limit_is_refused_before_it_is_all_read():
    with pytest.raises(InputError, match="line 2 is longer"):
        list(line_batches(io.BytesIO(b"ok\n" + b"x" * 5000), max_lines=10, max_line_bytes=1000))
