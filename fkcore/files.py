"""Reading input files: one set of clear errors, a size limit enforced while
reading, and a record of every file read.

The limit is counted on the bytes actually read, never taken from
``st_size``: ``/dev/zero``, a FIFO or a symlink to either report a size of 0.
Every file read is recorded (device and inode), so that ``fkcore.output``
can refuse to write over any input of the command, whichever reader found it
(a glTF buffer, a USD sublayer, a link mesh).
"""

from __future__ import annotations

import os
import sys

from .errors import InputError
from .limits import LIMITS

# (st_dev, st_ino) -> the path as given, for every input read so far
_INPUTS: dict[tuple[int, int], str] = {}

CHUNK = 1 << 20


def record_input(path) -> None:
    """Remember ``path`` as an input of this command (nothing if it is gone)."""
    try:
        st = os.stat(path)
    except OSError:
        return
    _INPUTS.setdefault((st.st_dev, st.st_ino), str(path))


def input_named_by(st: os.stat_result) -> str | None:
    """The input that is the file ``st`` describes, if one was read."""
    return _INPUTS.get((st.st_dev, st.st_ino))


def inputs_read() -> list[str]:
    """The inputs recorded so far, as they were named."""
    return list(_INPUTS.values())


def forget_inputs() -> None:
    """Start a new command's record (a batch runs many in one process)."""
    _INPUTS.clear()


def stdin_stream():
    """Standard input as bytes; InputError when the process has none (``<&-``)."""
    stream = getattr(sys.stdin, "buffer", None)
    if stream is None or stream.closed:
        raise InputError("standard input is closed", "<stdin>")
    return stream


def checked_file(path, what: str, source: str) -> None:
    """For libraries that read a file by name (USD, OpenImageIO): it must be
    a regular file (a FIFO would hang them, /dev/zero never end) within
    --max-input-mib, and is recorded as an input; else an InputError."""
    import math
    from pathlib import Path

    from .limits import over

    p = Path(path)
    if not p.is_file():
        raise InputError("no such file" if not p.exists() else "is not a regular file", source)
    size = p.stat().st_size
    if size > LIMITS.input_bytes:
        raise over("input_mib", math.ceil(size / (1 << 20)), f"{what} (MiB)", source)
    record_input(p)


def read_input(path, *, what: str, max_bytes: int | None = None) -> bytes:
    """The bytes of ``path`` (``"-"``: stdin), or an InputError naming it:
    missing, a directory (not ``what``), unreadable, or longer than
    ``max_bytes`` (default: the ``--max-input-mib`` limit), counted as it is
    read."""
    source = "<stdin>" if str(path) == "-" else str(path)
    limit = LIMITS.input_bytes if max_bytes is None else min(max_bytes, LIMITS.input_bytes)
    raises = " (--max-input-mib raises it)" if limit == LIMITS.input_bytes else ""
    try:
        if str(path) == "-":
            return _read_limited(stdin_stream(), limit, what, source, raises)
        with open(path, "rb") as stream:
            record_input(path)
            return _read_limited(stream, limit, what, source, raises)
    except InputError:
        raise
    except FileNotFoundError:
        raise InputError("no such file", source) from None
    except IsADirectoryError:
        raise InputError(f"is a directory, not {what}", source) from None
    except (OSError, ValueError) as err:      # ValueError: stdin was closed
        reason = getattr(err, "strerror", None) or "the stream is closed"
        raise InputError(f"cannot read: {reason}", source) from None


def read_named_file(path, *, what: str) -> bytes:
    """The bytes of a file that another file names (an OBJ's material
    library, a glTF's buffer), as ``read_input`` reads them, once it is
    known to be a regular file: opening a FIFO waits for a writer, for ever
    in a folder handed to fk, and a device may never end. (Files the user
    names may be pipes: ``<(fk pose ...)``.) Opened without waiting, then
    looked at, so that a name swapped for a FIFO meanwhile is no wait
    either; an InputError names what it is instead."""
    import stat

    source = str(path)
    try:
        regular = stat.S_ISREG(os.stat(path).st_mode)
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)) if regular else None
    except FileNotFoundError:
        raise InputError("no such file", source) from None
    except (OSError, ValueError) as err:          # a loop of links, a NUL byte
        raise InputError(f"cannot read: {getattr(err, 'strerror', None) or err}", source) from None
    if fd is None:
        raise InputError("is not a regular file", source)
    with os.fdopen(fd, "rb") as stream:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise InputError("is not a regular file", source)
        os.set_blocking(fd, True)
        record_input(path)
        return _read_limited(stream, LIMITS.input_bytes, what, source, " (--max-input-mib raises it)")


def _read_limited(stream, limit: int, what: str, source: str, raises: str) -> bytes:
    parts, total = [], 0
    step = max(CHUNK, _regular_file_size(stream) + 1)     # a regular file in one read: no copy to join
    while True:
        chunk = stream.read(min(step, limit + 1 - total))
        if not chunk:
            return b"".join(parts)
        parts.append(chunk)
        total += len(chunk)
        if total > limit:
            raise InputError(f"longer than {_mib(limit)}, fk's limit for {what}{raises}", source)


def _regular_file_size(stream) -> int:
    """The size of the regular file behind ``stream``, or 0 (a pipe, a
    terminal, a stream without a descriptor): a hint, as the file may grow
    or shrink while it is read."""
    import stat

    try:
        info = os.fstat(stream.fileno())
    except (OSError, AttributeError, ValueError):
        return 0
    return info.st_size if stat.S_ISREG(info.st_mode) else 0


def _mib(n: int) -> str:
    return f"{n / (1 << 20):g} MiB"
