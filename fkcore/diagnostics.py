"""What C++ libraries print while fk reads a file: kept off fk's stderr.

usd-core (and libpng inside OpenImageIO) write warnings straight to file
descriptor 2 (``Warning: in _ReportErrors at line 3326 of stage.cpp ...``),
where Python's ``sys.stderr`` cannot catch them; they would come before fk's
one error line, or after a successful run. ``library_output()`` points
descriptor 2 at a temporary file while a library works, and keeps what was
written in ``captured()``. With ``SHOW_LIBRARY_OUTPUT`` true (``fk
--debug``) the text is passed on to stderr, the one place fkcore prints.

Library errors that matter come back to fk some other way (an exception, an
error flag) and become fk's own message; ``tf_error_message`` picks the
useful part out of a ``pxr.Tf.ErrorException``.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys

SHOW_LIBRARY_OUTPUT = False

_last: list[str] = [""]
_depth = [0]


@contextlib.contextmanager
def library_output():
    """Run the block with descriptor 2 going to a temporary file; nested
    blocks share the outermost one."""
    if _depth[0]:
        _depth[0] += 1
        try:
            yield
        finally:
            _depth[0] -= 1
        return
    _flush_python_stderr()
    saved = os.dup(2)
    sink = _anonymous_file()
    _depth[0] = 1
    try:
        os.dup2(sink.fileno(), 2)
        yield
    finally:
        _depth[0] = 0
        os.dup2(saved, 2)
        os.close(saved)
        sink.seek(0)
        _last[0] = sink.read().decode("utf-8", "replace")
        sink.close()
        if SHOW_LIBRARY_OUTPUT and _last[0]:
            sys.stderr.write(_last[0])
            sys.stderr.flush()


def _anonymous_file():
    """A file with no name for descriptor 2 to go to: a memfd where the
    system has one (no file system touched, and no import of tempfile, which
    with shutil, random and the compression modules it brings was 4-10 ms of
    ``fk pose STAGE``'s start-up), else a temporary file."""
    create = getattr(os, "memfd_create", None)
    if create is not None:
        try:
            return os.fdopen(create("fk-library-output"), "w+b")
        except OSError:          # a kernel without memfd, or one that refuses it
            pass
    import tempfile

    return tempfile.TemporaryFile()


def captured() -> str:
    """What the libraries wrote during the last ``library_output`` block."""
    return _last[0]


def _flush_python_stderr() -> None:
    # Text Python has buffered for descriptor 2 must go out before it moves.
    with contextlib.suppress(Exception):
        sys.stderr.flush()


_TF_ENTRY = re.compile(r"Error in '[^']*' at line \d+ in file [^:]* : '(.*?)'\s*(?=\n\s*Error in '|\Z)", re.S)
_NAMESPACE = re.compile(r"pxrInternal_v\w+?__pxrReserved__::")


def tf_error_message(err) -> str:
    """The first (root-cause) message of a Tf.ErrorException, on one line,
    without USD's internal namespaces: ``/x/bad.usda:4:1: parse error
    matching ListValueClose at '}' in </S.joints>``."""
    text = str(err)
    found = _TF_ENTRY.findall(text)
    message = found[0] if found else text
    message = _NAMESPACE.sub("", message)
    message = re.sub(r"\b\w+::(?=\w)", "", message)          # Sdf_TextFileFormatParser::ListValueClose
    return " ".join(message.split()) or "unreadable"
