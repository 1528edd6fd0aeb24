"""Output files written whole or not at all."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from pathlib import Path

from fkcore.errors import InputError


@contextlib.contextmanager
def open_output(path):
    """A binary stream for ``path`` (``None`` or ``-``: stdout).

    A file is written beside its target under a temporary name and renamed
    over it only when everything was written, so a failure never leaves a
    half-written or half-overwritten file.
    """
    if path in (None, "-"):
        yield sys.stdout.buffer
        sys.stdout.buffer.flush()
        return
    target = Path(path)
    if target.is_dir():
        raise InputError("is a directory; give a file name for the output", str(path))
    folder = target.parent
    if not folder.is_dir():
        raise InputError(f"output folder {str(folder)!r} does not exist", str(path))
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    except OSError as err:
        raise InputError(f"cannot write here: {err.strerror}", str(path)) from None
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; match a plain open()
        with os.fdopen(fd, "wb") as stream:
            yield stream
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
