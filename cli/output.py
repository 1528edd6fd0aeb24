"""Output files written whole or not at all."""

from __future__ import annotations

import contextlib
import os
import sys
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
    fd, tmp = _create_beside(target)
    try:
        with os.fdopen(fd, "wb") as stream:
            yield stream
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _create_beside(target: Path) -> tuple[int, str]:
    """A new hidden file next to ``target``, created exclusively.

    (tempfile.mkstemp would do, but importing it costs more than the rest of
    a small ``fk pose``, and it makes files 0600 rather than honouring umask.)
    """
    for _ in range(100):
        tmp = str(target.parent / f".{target.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp")
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
        except OSError as err:
            raise InputError(f"cannot write here: {err.strerror}", str(target)) from None
    raise InputError("cannot create a temporary file beside it", str(target))


@contextlib.contextmanager
def atomic_path(path):
    """A temporary path beside ``path`` (same extension) for writers that
    want a file name; renamed over ``path`` only when the block succeeds."""
    target = Path(path)
    if target.is_dir():
        raise InputError("is a directory; give a file name for the output", str(path))
    if not target.parent.is_dir():
        raise InputError(f"output folder {str(target.parent)!r} does not exist", str(path))
    tmp = target.parent / f".{target.stem}.{os.getpid()}.{os.urandom(4).hex()}{target.suffix}"
    try:
        yield str(tmp)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
