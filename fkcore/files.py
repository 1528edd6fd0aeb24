"""Reading input files with one set of clear errors."""

from __future__ import annotations

import sys
from pathlib import Path

from .errors import InputError


def read_input(path, *, max_bytes: int, what: str) -> bytes:
    """The bytes of ``path`` (``"-"``: stdin), or an InputError naming it:
    missing, a directory (not ``what``), unreadable, or larger than
    ``max_bytes`` (checked before reading)."""
    source = "<stdin>" if str(path) == "-" else str(path)
    try:
        if str(path) == "-":
            return sys.stdin.buffer.read()
        p = Path(path)
        if p.stat().st_size > max_bytes:
            raise InputError(f"file is larger than {max_bytes >> 20} MiB; not {what}", source)
        return p.read_bytes()
    except FileNotFoundError:
        raise InputError("no such file", source) from None
    except IsADirectoryError:
        raise InputError(f"is a directory, not {what}", source) from None
    except OSError as err:
        raise InputError(f"cannot read: {err.strerror}", source) from None
