"""Reading a line stream as it arrives: batches of the lines already there.

A pipeline's producer may write a frame every 33 ms or a million a second.
Waiting for a fixed batch would hold the slow one's rows for minutes; taking
one line at a time would cost the fast one its throughput. So a batch is
every complete line readable without waiting, up to ``max_lines``: when the
input pauses, what has arrived is handed on at once.
"""

from __future__ import annotations

import os
import select

from .errors import InputError

READ_SIZE = 1 << 16


def line_batches(stream, *, max_lines: int, max_line_bytes: int, source: str = "<stdin>"):
    """Lists of complete lines (bytes, newlines kept) from a binary stream,
    each list all that was readable at once (at most ``max_lines``); a last
    line without a newline counts. A line longer than ``max_line_bytes`` is
    an InputError naming the line and the --max-input-mib option."""
    fd = _descriptor(stream)
    partial: list[bytes] = []          # pieces of the line not yet ended
    partial_size = 0
    lines: list[bytes] = []
    number = 0
    while True:
        if lines and not _readable_now(fd):
            yield lines
            lines = []
        chunk = os.read(fd, READ_SIZE) if fd is not None else stream.read1(READ_SIZE)
        if not chunk:
            break
        start = 0
        while (end := chunk.find(b"\n", start)) >= 0:
            line = chunk[start:end + 1]
            if partial:
                line = b"".join(partial) + line
                partial, partial_size = [], 0
            number += 1
            _check_length(len(line), max_line_bytes, number, source)
            lines.append(line)
            start = end + 1
            if len(lines) == max_lines:
                yield lines
                lines = []
        if start < len(chunk):
            partial.append(chunk[start:])
            partial_size += len(chunk) - start
            _check_length(partial_size, max_line_bytes, number + 1, source)
    if partial:
        lines.append(b"".join(partial))
    if lines:
        yield lines


def _descriptor(stream) -> int | None:
    """The stream's file descriptor, read directly so that select can tell
    whether more is waiting (the caller must not have read through the
    stream's buffer before); None for in-memory streams."""
    try:
        return stream.fileno()
    except (AttributeError, OSError, ValueError):
        return None


def _readable_now(fd: int | None) -> bool:
    if fd is None:
        return True                     # an in-memory stream: everything is there
    readable, _, _ = select.select([fd], [], [], 0)
    return bool(readable)


def _check_length(size: int, limit: int, number: int, source: str) -> None:
    if size > limit:
        raise InputError(f"line {number} is longer than {limit >> 20} MiB, fk's limit for one line "
                         "(--max-input-mib raises it)", source)
